import numpy as np
import pytest

from objects.model import N_BANDS, ObjectError, categories, get_category, sample_instance

ALL = sorted(categories())


def _band(value: float, lo: float, hi: float) -> int:
    return int(np.clip((value - lo) / (hi - lo) * N_BANDS, 0, N_BANDS - 1))


@pytest.mark.parametrize("name", ALL)
def test_train_and_unseen_instances_are_disjoint(name: str):
    rng = np.random.default_rng(0)
    train = [sample_instance(name, rng, "train") for _ in range(15)]
    unseen = [sample_instance(name, rng, "unseen") for _ in range(15)]
    assert {i.color for i in train}.isdisjoint({i.color for i in unseen})
    # every parameter of a train instance comes from an even band / variant, unseen from odd
    assert all(b % 2 == 0 for i in train for b in i.bands.values())
    assert all(b % 2 == 1 for i in unseen for b in i.bands.values())
    assert all(i.bands for i in train), f"{name} draws no parameters"


def test_sampler_bands_are_disjoint():
    from objects.model import Sampler

    pal = (("a", (1, 0, 0)), ("b", (0, 1, 0)))
    rng = np.random.default_rng(1)
    tr = [Sampler(rng, "train", pal).uniform("p", 0.0, 1.0) for _ in range(300)]
    un = [Sampler(rng, "unseen", pal).uniform("p", 0.0, 1.0) for _ in range(300)]
    assert {_band(v, 0, 1) for v in tr} == {0, 2, 4}
    assert {_band(v, 0, 1) for v in un} == {1, 3}


@pytest.mark.parametrize("name", ALL)
def test_aliases_resolve(name: str):
    cat = get_category(name)
    assert cat.aliases[0] == name
    for alias in cat.aliases:
        assert get_category(alias).name == name


def test_aliases_are_unambiguous():
    seen: dict[str, str] = {}
    for cat in categories().values():
        for alias in cat.aliases:
            assert seen.setdefault(alias, cat.name) == cat.name, alias


def test_unknown_category_and_split():
    with pytest.raises(ObjectError, match="unknown object category"):
        get_category("flux capacitor")
    with pytest.raises(ObjectError, match="unknown split"):
        sample_instance("apple", np.random.default_rng(0), "validation")
