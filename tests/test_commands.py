import numpy as np
import pytest

from cgnet import commands
from cgnet.commands import (
    STRUCTURES,
    Template,
    TemplateError,
    ambiguities,
    is_plural,
    mentions,
    sample_absent,
    sample_command,
    templates,
    training_vocabulary,
)
from cgnet.vocab import UNK_ID

FAKE = {
    "cans": ("cans", "can", "soda can"),
    "mobile phone": ("mobile phone", "phone", "cell phone"),
    "charger": ("charger", "phone charger"),
    "glasses": ("glasses", "spectacles"),
    "pliers": ("pliers",),
}


def test_count_and_held_out_share_per_structure():
    all_t = templates()
    assert len(all_t) >= 120
    assert len(templates("test")) >= 0.2 * len(all_t)
    for s in STRUCTURES:
        group = [t for t in all_t if t.structure == s]
        held = [t for t in group if t.split == "test"]
        assert group and len(held) >= 0.2 * len(group), s


def test_no_test_template_in_train():
    train = {t.text.lower() for t in templates("train")}
    test = {t.text.lower() for t in templates("test")}
    assert not train & test
    assert {t.id for t in templates("train")}.isdisjoint(t.id for t in templates("test"))


def test_agreement():
    t = Template("x", "object_first", "train", "The {obj} {be} the one; pass {it}.")
    assert t.fill("pliers") == "The pliers are the one; pass them."
    assert t.fill("cup") == "The cup is the one; pass it."
    assert is_plural("glasses") and is_plural("soda cans")
    assert not is_plural("glass") and not is_plural("bus") and not is_plural("box")


def test_mentions_longest_match_and_modal_can():
    assert mentions("Can you hand me the can?", FAKE) == ["cans"]
    assert mentions("It's the can I need.", FAKE) == ["cans"]
    assert mentions("Can I have the phone charger?", FAKE) == ["charger"]
    assert mentions("pass the phone and the pliers", FAKE) == ["mobile phone", "pliers"]
    assert mentions("nothing here", FAKE) == []


def test_every_template_with_fake_aliases_is_unambiguous():
    assert ambiguities(FAKE) == []


def test_ambiguities_found():
    bad = dict(FAKE, headset=("headset", "phone"))
    assert any("'phone'" in p for p in ambiguities(bad))
    t = Template("x", "verb_object", "train", "Put the pliers down and pass the {obj}.")
    assert ambiguities(FAKE, [t])


def test_real_registry_is_unambiguous():
    aliases = commands.registry_aliases()
    assert len(aliases) == 31
    assert ambiguities(aliases) == []


def test_sample_command_is_deterministic_and_in_split():
    a = sample_command(np.random.default_rng(3), "pliers", FAKE, "test")
    b = sample_command(np.random.default_rng(3), "pliers", FAKE, "test")
    assert a == b
    assert a.template_id in {t.id for t in templates("test")}
    assert "pliers" in a.text


def test_sample_absent():
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert sample_absent(rng, ["pliers", "cans"], FAKE) not in ("pliers", "cans")
    with pytest.raises(TemplateError):
        sample_absent(rng, list(FAKE), FAKE)
    with pytest.raises(TemplateError):
        sample_command(rng, "zebra", FAKE)
    with pytest.raises(TemplateError):
        templates("val")


def test_training_vocabulary_covers_train_not_all_test():
    v = training_vocabulary(FAKE)
    for t in templates("train"):
        for names in FAKE.values():
            assert UNK_ID not in v.encode(t.fill(names[-1])), t.text
    assert "thing" not in v.words
