"""Checkpoint round trip (weights_only, float16) and the errors of incomplete checkpoints."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from cgnet import checkpoint
from cgnet.checkpoint import CheckpointError, load_checkpoint, load_model, save_checkpoint
from cgnet.model import CGNet, CGNetConfig
from cgnet.synthetic import synthetic_vocabulary


@pytest.fixture
def model() -> CGNet:
    torch.manual_seed(0)
    return CGNet(CGNetConfig.small(image_size=64), len(synthetic_vocabulary()))


def test_round_trip_weights_only(tmp_path: Path, model: CGNet):
    vocab = synthetic_vocabulary()
    path = save_checkpoint(tmp_path / "m.pt", model, vocab, train={"step": 7})
    raw = torch.load(path, weights_only=True)
    assert raw["config"] == model.config.to_dict() and raw["vocab"] == vocab.to_dict()
    ckpt = load_checkpoint(path)
    assert ckpt.vocab == vocab and ckpt.model.config == model.config
    assert ckpt.train == {"step": 7} and not ckpt.model.training
    for k, v in model.state_dict().items():
        assert torch.equal(ckpt.model.state_dict()[k], v), k


def test_half_weights_are_smaller_and_close(tmp_path: Path, model: CGNet):
    vocab = synthetic_vocabulary()
    full = save_checkpoint(tmp_path / "full.pt", model, vocab)
    half = save_checkpoint(tmp_path / "half.pt", model, vocab, half=True)
    assert half.stat().st_size < 0.6 * full.stat().st_size
    loaded, _ = load_model(half)
    w = loaded.grasp_head.cls.weight
    assert w.dtype == torch.float32
    assert torch.allclose(w, model.grasp_head.cls.weight, atol=1e-3)


@pytest.mark.parametrize("key, message", [("vocab", "no vocabulary"),
                                          ("config", "no network config"),
                                          ("model", "no weights")])
def test_missing_parts_fail_clearly(tmp_path: Path, model: CGNet, key: str, message: str):
    path = save_checkpoint(tmp_path / "m.pt", model, synthetic_vocabulary())
    raw = torch.load(path, weights_only=True)
    del raw[key]
    torch.save(raw, path)
    with pytest.raises(CheckpointError, match=message):
        load_checkpoint(path)


def test_other_files_fail_clearly(tmp_path: Path, model: CGNet):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "absent.pt")
    torch.save(model.state_dict(), tmp_path / "bare.pt")
    with pytest.raises(CheckpointError, match="not a CGNet checkpoint"):
        load_checkpoint(tmp_path / "bare.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot read"):
        load_checkpoint(tmp_path / "junk.pt")


def test_mismatched_vocabulary_or_config(tmp_path: Path, model: CGNet):
    vocab = synthetic_vocabulary()
    path = save_checkpoint(tmp_path / "m.pt", model, vocab)
    raw = torch.load(path, weights_only=True)
    raw["config"]["roi_feature_dim"] = 256
    torch.save(raw, path)
    with pytest.raises(CheckpointError, match="does not fit its config"):
        load_checkpoint(path)
    raw["config"]["backbone"] = "vgg"
    torch.save(raw, path)
    with pytest.raises(CheckpointError, match="backbone"):
        load_checkpoint(path)
    small_model = CGNet(CGNetConfig.small(image_size=64), 5)
    with pytest.raises(CheckpointError, match="vocabulary of"):
        save_checkpoint(tmp_path / "x.pt", small_model, vocab)


def test_default_weights_missing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(checkpoint, "DEFAULT_WEIGHTS", tmp_path / "cgnet_small.pt")
    with pytest.raises(CheckpointError, match="shipped weights"):
        load_model()


def test_a_version_1_file_loads_with_its_settings_taken_from_the_config(tmp_path: Path,
                                                                        model: CGNet):
    """Version 1 kept the test-time settings in the config; they come out as settings,
    and a never-shipped check switched on is refused."""
    path = save_checkpoint(tmp_path / "v2.pt", model, synthetic_vocabulary())
    raw = torch.load(path, weights_only=True)
    raw["version"] = 1
    raw["config"].update(test_flips=["hflip"], box_accept_mass=0.6, box_score="target",
                         box_probe_margin=0.0)
    raw.pop("settings", None)
    torch.save(raw, tmp_path / "v1.pt")
    loaded = load_checkpoint(tmp_path / "v1.pt").model
    assert loaded.settings.test_flips == ("hflip",) and loaded.settings.accept_mass == 0.6
    raw["config"]["box_probe_margin"] = 0.5
    torch.save(raw, tmp_path / "v1_on.pt")
    with pytest.raises(CheckpointError, match="box_probe_margin"):
        load_checkpoint(tmp_path / "v1_on.pt")
