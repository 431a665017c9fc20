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


def test_scaled_instance_grows_shapes_grasps_and_mass_together():
    from objects.model import MAX_OPENING, draw_scale, fitting_scale, scaled

    inst = sample_instance("box", np.random.default_rng(3))
    big = scaled(inst, 1.2)
    assert big.params["scale"] == 1.2 and big.category == "box"
    for a, b in zip(inst.body.shapes, big.body.shapes, strict=True):
        assert np.allclose(b.size, np.multiply(a.size, 1.2))
        assert np.allclose(b.pos, np.multiply(a.pos, 1.2))
        assert b.quat == a.quat
    kept = [g for g in inst.body.grasps if 1.2 * g.opening <= MAX_OPENING]
    assert len(big.body.grasps) == len(kept) >= 2
    for a, b in zip(kept, big.body.grasps, strict=True):
        assert np.allclose(b.center, np.multiply(a.center, 1.2))
        assert b.opening == pytest.approx(1.2 * a.opening) and b.jaw == pytest.approx(1.2 * a.jaw)
    assert big.body.mass == pytest.approx(inst.body.mass * 1.2**3)
    small = scaled(inst, 0.7)
    assert len(small.body.grasps) == len(inst.body.grasps)
    with pytest.raises(ObjectError, match="2 grasps must fit"):
        scaled(inst, fitting_scale(inst.body) * 1.01)
    with pytest.raises(ObjectError, match="outside"):
        scaled(inst, 0.0)
    rng = np.random.default_rng(0)
    factors = [draw_scale(rng, inst.body, 0.5) for _ in range(200)]
    assert 1 / 1.5 - 1e-9 <= min(factors) < 0.8 and max(factors) <= fitting_scale(inst.body)
    assert draw_scale(np.random.default_rng(0), inst.body, 0.0) == 1.0
    with pytest.raises(ObjectError, match=">= 0"):
        draw_scale(rng, inst.body, -0.1)


def test_scaled_mesh_shapes_scale_their_vertices():
    from objects.model import scaled

    inst = sample_instance("bottle", np.random.default_rng(1))  # a lathed mesh body
    big = scaled(inst, 1.1)
    meshes = [(a, b) for a, b in zip(inst.body.shapes, big.body.shapes, strict=True)
              if a.kind == "mesh"]
    assert meshes
    for a, b in meshes:
        assert np.allclose(np.asarray(b.mesh[0]), 1.1 * np.asarray(a.mesh[0]))
        assert b.mesh[1] == a.mesh[1]
