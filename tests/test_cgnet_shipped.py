"""The shipped weights: they load safely, belong to their figures, and still score them."""

from __future__ import annotations

import hashlib
import json

import pytest
import torch

from cgnet.checkpoint import DEFAULT_WEIGHTS, load_checkpoint
from cgnet.model.config import FLIPS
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
    config = ckpt.model.config
    assert config.backbone == "small" and not ckpt.model.training
    # grown from the small config (python -m cgnet.grow, docs/cgnet_network.md): 4
    # residual blocks at stride 16, a 64-channel ROI map pooled at stride 8
    assert (config.backbone_blocks16, config.backbone_widths[4], config.roi_stride) == (4, 64, 8)
    # the test-time settings: all eight views of the frame (session 31; three mirrors since
    # session 15), a mass acceptance (0.6 in session 15, 0.55 with the eight views)
    assert (config.test_flips, config.box_accept_mass) == (FLIPS, 0.55)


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


CANDIDATES = sorted((DEFAULT_WEIGHTS.parent / "candidates").glob("*.pt"))


@pytest.mark.parametrize("path", CANDIDATES, ids=[p.name for p in CANDIDATES])
def test_committed_candidates_load_safely_and_still_detect(path):
    """cgnet/weights/candidates/*.pt are what their README says (a later session judges
    or trains on from them): safe files, the shipped vocabulary, working detections."""
    raw = torch.load(path, weights_only=True)
    assert {"model", "config", "vocab"} <= set(raw)
    ckpt = load_checkpoint(path)
    assert ckpt.vocab == load_checkpoint(DEFAULT_WEIGHTS).vocab
    with torch_threads(1):
        got = evaluate_dir(ckpt.model, ckpt.vocab, FIXTURE)["metrics"]
    # 20 scenes of the default test split (the shipped weights find 16 of the 17 targets
    # and refuse 1 of the 3 absent ones); a candidate's quality is judged on the
    # validation set and the end targets (docs/cgnet_network.md); this checks a working file
    assert got["R@1"] >= 0.7 and got["no_target_success"] >= 1 / 3


def test_ship_writes_the_test_time_settings_given(tmp_path):
    """cgnet.ship --test-flips / --accept-mass: the shipped config carries them, the card
    measures the file with them (session 18 shipped a run trained before the settings)."""
    from cgnet.ship import ROOT, main

    src = ROOT / "tests" / "data" / "cgnet_small_session6.pt"
    out = tmp_path / "w.pt"
    assert main(["--checkpoint", str(src), "--data", str(FIXTURE), "--out", str(out),
                 "--threads", "1", "--test-flips", "hflip", "--accept-mass", "0.6"]) == 0
    config = load_checkpoint(out).model.config
    assert (config.test_flips, config.box_accept_mass) == (("hflip",), 0.6)
    assert load_checkpoint(src).model.config.test_flips == ()
    assert json.loads(card_path(out).read_text())["test"]["metrics"]["n_samples"] == 20
    assert main(["--checkpoint", str(src), "--data", str(FIXTURE), "--out", str(out),
                 "--test-flips", "sideways"]) == 2
