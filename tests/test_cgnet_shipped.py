"""The shipped weights: they load safely, belong to their figures, and still score them."""

from __future__ import annotations

import hashlib
import json

import pytest
import torch

from cgnet.checkpoint import DEFAULT_WEIGHTS, load_checkpoint, save_checkpoint
from cgnet.model import CGNet, CGNetConfig
from cgnet.model.threads import torch_threads
from cgnet.settings import FLIPS, InferenceSettings
from cgnet.ship import FIXTURE, card_path, evaluate_dir

CARD = card_path(DEFAULT_WEIGHTS)


@pytest.fixture(scope="module")
def card() -> dict:
    return json.loads(CARD.read_text())


def test_shipped_weights_load_with_weights_only():
    raw = torch.load(DEFAULT_WEIGHTS, weights_only=True)
    assert {"model", "config", "settings", "vocab"} <= set(raw) and raw["version"] == 2
    assert DEFAULT_WEIGHTS.stat().st_size < 50 * 2**20
    ckpt = load_checkpoint(DEFAULT_WEIGHTS)
    config = ckpt.model.config
    assert config.backbone == "small" and not ckpt.model.training
    # the grown small config (docs/model_card.md): 4 residual blocks at stride 16, a
    # 64-channel ROI map pooled at stride 8
    assert (config.backbone_blocks16, config.backbone_widths[4], config.roi_stride) == (4, 64, 8)
    # the inference settings: all eight views of the frame (each command's 32 most
    # on-target ROIs seen again in them), a mass acceptance, in int8 with the file's ranges
    assert ckpt.model.settings == InferenceSettings(test_flips=FLIPS, accept_mass=0.55,
                                                    view_rois=32, precision="int8")
    assert ckpt.model.int8_ranges and "int8" in raw


def test_the_figures_belong_to_the_shipped_file(card: dict):
    assert card["sha256"] == hashlib.sha256(DEFAULT_WEIGHTS.read_bytes()).hexdigest(), (
        "cgnet_small.pt changed without its figures: run python -m cgnet.ship")
    assert card["test"]["metrics"]["n_samples"] >= 1800  # the whole default test split


def scores_its_fixture_figures(ckpt, card: dict) -> None:
    """The checkpoint's figures on the 20-sample fixture are its card's, within one
    sample's worth (float rounding can flip a near tie)."""
    with torch_threads(1):
        got = evaluate_dir(ckpt.model, ckpt.vocab, FIXTURE)["metrics"]
    want = card["fixture"]["metrics"]
    assert got["n_samples"] == want["n_samples"] == 20
    for k in ("R@1", "R@5", "no_target_success"):
        n = want["n_no_target"] if k == "no_target_success" else want["n_target"]
        assert got[k] == pytest.approx(want[k], abs=1.0 / n + 1e-6), k
    assert got["P@1"] == pytest.approx(want["P@1"], abs=0.1), "P@1"


def test_shipped_weights_score_their_fixture_figures(card: dict):
    scores_its_fixture_figures(load_checkpoint(DEFAULT_WEIGHTS), card)


def test_ship_writes_the_test_time_settings_given(tmp_path):
    """cgnet.ship --test-flips / --accept-mass: the shipped file carries them, the card
    measures the file with them."""
    from cgnet.ship import main

    vocab = load_checkpoint(DEFAULT_WEIGHTS).vocab
    torch.manual_seed(0)
    src = save_checkpoint(tmp_path / "run.pt", CGNet(CGNetConfig.small(), len(vocab)), vocab)
    out = tmp_path / "w.pt"
    assert main(["--checkpoint", str(src), "--data", str(FIXTURE), "--out", str(out),
                 "--threads", "1", "--test-flips", "hflip", "--accept-mass", "0.6"]) == 0
    settings = load_checkpoint(out).model.settings
    assert (settings.test_flips, settings.accept_mass) == (("hflip",), 0.6)
    assert load_checkpoint(src).model.settings == InferenceSettings()
    assert json.loads(card_path(out).read_text())["test"]["metrics"]["n_samples"] == 20
    assert main(["--checkpoint", str(src), "--data", str(FIXTURE), "--out", str(out),
                 "--test-flips", "sideways"]) == 2


@pytest.mark.parametrize("name", ["agnostic", "retrieval"])
def test_the_baselines_networks_ship_with_their_figures(name: str):
    """cgnet/weights/agnostic.pt and retrieval.pt (cgnet.baselines): safe to load, the task
    they were trained for, their card's file, and its fixture figures still scored."""
    path = DEFAULT_WEIGHTS.with_name(f"{name}.pt")
    card = json.loads(card_path(path).read_text())
    assert card["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest(), (
        f"{path.name} changed without its figures: run python -m cgnet.ship")
    ckpt = load_checkpoint(path)
    assert ckpt.model.config.box_task == name
    assert ckpt.model.settings == InferenceSettings()  # one view, the paper's rule
    if name == "agnostic":
        assert len(ckpt.categories) == ckpt.model.config.box_category_classes == 31
    scores_its_fixture_figures(ckpt, card)
