"""The shipped weights: they load safely, belong to their figures, and still score them."""

from __future__ import annotations

import hashlib
import json

import pytest
import torch

from cgnet.checkpoint import DEFAULT_WEIGHTS, load_checkpoint
from cgnet.model.threads import torch_threads
from cgnet.ship import FIXTURE, card_path, evaluate_dir

CARD = card_path(DEFAULT_WEIGHTS)


@pytest.fixture(scope="module")
def card() -> dict:
    return json.loads(CARD.read_text())


def test_shipped_weights_load_with_weights_only():
    raw = torch.load(DEFAULT_WEIGHTS, weights_only=True)
    assert {"model", "config", "vocab"} <= set(raw)
    assert DEFAULT_WEIGHTS.stat().st_size < 50 * 2**20
    ckpt = load_checkpoint(DEFAULT_WEIGHTS)
    assert ckpt.model.config.backbone == "small" and not ckpt.model.training


def test_the_figures_belong_to_the_shipped_file(card: dict):
    assert card["sha256"] == hashlib.sha256(DEFAULT_WEIGHTS.read_bytes()).hexdigest(), (
        "cgnet_small.pt changed without its figures: run python -m cgnet.ship")
    assert card["test"]["metrics"]["n_samples"] >= 1800  # the whole default test split


def test_shipped_weights_score_their_fixture_figures(card: dict):
    ckpt = load_checkpoint(DEFAULT_WEIGHTS)
    with torch_threads(1):
        got = evaluate_dir(ckpt.model, ckpt.vocab, FIXTURE)["metrics"]
    want = card["fixture"]["metrics"]
    assert got["n_samples"] == want["n_samples"] == 20
    # within one sample's worth (float rounding can flip a near tie)
    for k in ("R@1", "R@5", "no_target_success"):
        n = want["n_no_target"] if k == "no_target_success" else want["n_target"]
        assert got[k] == pytest.approx(want[k], abs=1.0 / n + 1e-6), k
    assert got["P@1"] == pytest.approx(want["P@1"], abs=0.1), "P@1"


CANDIDATE = DEFAULT_WEIGHTS.parent / "candidates" / "grow13.pt"


def test_the_committed_candidate_is_the_grown_network_and_still_detects():
    """cgnet/weights/candidates/grow13.pt is what its README says (the next session
    trains on from it): a safe file, the grown config, and working detections."""
    raw = torch.load(CANDIDATE, weights_only=True)
    assert {"model", "config", "vocab"} <= set(raw)
    ckpt = load_checkpoint(CANDIDATE)
    config = ckpt.model.config
    assert (config.backbone_blocks16, config.backbone_widths[4], config.roi_stride) == (4, 64, 8)
    assert ckpt.vocab == load_checkpoint(DEFAULT_WEIGHTS).vocab
    with torch_threads(1):
        got = evaluate_dir(ckpt.model, ckpt.vocab, FIXTURE)["metrics"]
    # 20 scenes of the default test split: the shipped weights find 15 of the 17 targets;
    # grow13.pt finds 16 and refuses 1 of the 3 absent ones (79.5% of val_d's 600: its
    # quality is judged there, docs/cgnet_network.md; this checks a working file)
    assert got["R@1"] >= 0.7 and got["no_target_success"] >= 1 / 3
