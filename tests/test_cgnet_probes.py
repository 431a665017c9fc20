"""The probe commands of ``--probe-margin`` (``CGNetConfig.box_probe_margin``) on a network:
``load_checkpoint`` gives it one plain command per alias, the check without them is a clear
error, and on the shipped weights it only ever removes grasps."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest
import torch

from cgnet.checkpoint import load_model
from cgnet.commands import mentions, probe_commands, registry_aliases
from cgnet.data.records import read_index
from cgnet.model import CGNet, CGNetConfig
from cgnet.synthetic import synthetic_scenes, synthetic_vocabulary
from cgnet.vocab import UNK_ID

FIXTURE = Path(__file__).parent / "data" / "cgnet_test20"

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_one_probe_per_alias_each_naming_its_category_in_known_words():
    aliases = registry_aliases()
    probes = probe_commands()
    assert len(probes) == sum(len(a) for a in aliases.values())
    assert all(len(mentions(p, aliases)) >= 1 for p in probes)
    model, vocab = load_model()
    ids, lengths = model.probe_tokens()
    assert "probe_ids" not in model.state_dict()  # set at load, never saved
    assert ids.shape[0] == len(probes) and (lengths > 0).all()
    assert not (ids == UNK_ID).any()  # every probe word is one the network was trained on


def test_the_check_needs_probes():
    item = synthetic_scenes(1, seed=3, size=64)[0]
    model = CGNet(CGNetConfig.small(image_size=64), len(synthetic_vocabulary())).eval()
    model.set_probe_margin(0.2)
    with pytest.raises(ValueError, match="set_probes"):
        model.detect([item["image"]], [item["commands"]], [item["lengths"]])
    with pytest.raises(ValueError, match=r"\[P, L\]"):
        model.set_probes(torch.zeros(3, dtype=torch.long), torch.ones(3, dtype=torch.long))


def test_on_the_shipped_weights_the_check_only_removes_grasps():
    """The fixture set's first scenes and their commands: every grasp the check keeps is a
    grasp of the unchecked output, with its score and in its order; a tight margin removes
    some. (The check filters candidates before NMS, so in general a candidate that a
    dropped one suppressed could surface; on these scenes none does.)"""
    model, vocab = load_model()
    removed = 0
    for record in read_index(FIXTURE)[:6]:
        image = cv2.cvtColor(cv2.imread(str(FIXTURE / record["image"])), cv2.COLOR_BGR2RGB)
        texts = [s["text"] for s in record["samples"]]
        model.set_probe_margin(None)
        full = model.predict_many(image, texts, vocab)
        model.set_probe_margin(0.05)
        kept = model.predict_many(image, texts, vocab)
        for a, b in zip(full, kept, strict=True):
            rows = [(g.x, g.y, g.theta, g.score) for g in a]
            left = [(g.x, g.y, g.theta, g.score) for g in b]
            assert left == [r for r in rows if r in left]  # a subsequence of the full output
            removed += len(rows) - len(left)
    assert removed > 0
