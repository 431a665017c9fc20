"""Int8 inference (``cgnet.model.int8``): calibration, the twin, checkpoints and errors."""

from __future__ import annotations

import copy
import dataclasses

import pytest
import torch

from cgnet.checkpoint import DEFAULT_WEIGHTS, CheckpointError, load_checkpoint, save_checkpoint
from cgnet.model import CGNet, CGNetConfig
from cgnet.model.int8 import (
    FLOAT_CONVS,
    CalibrationError,
    _swap_convs,
    calibrate,
    check_calibration,
)
from cgnet.settings import InferenceSettings, SettingsError
from cgnet.synthetic import synthetic_scenes, synthetic_vocabulary

SIZE = 96


@pytest.fixture(scope="module")
def calibrated() -> tuple[CGNet, list[dict]]:
    torch.manual_seed(0)
    vocab = synthetic_vocabulary()
    model = CGNet(dataclasses.replace(CGNetConfig.small(), image_size=SIZE), len(vocab),
                  InferenceSettings(test_flips=("hflip", "rot90"), view_rois=8)).eval()
    items = synthetic_scenes(6, seed=2, size=SIZE)
    model.int8_ranges = calibrate(model, [(it["image"], it["commands"], it["lengths"])
                                          for it in items[:4]])
    return model, items


def _detect(model: CGNet, item: dict, precision: str) -> list:
    model.configure(precision=precision)
    try:
        return model.detect([item["image"]], [item["commands"]], [item["lengths"]])[0]
    finally:
        model.configure(precision="float32")


def test_calibration_covers_every_convolution_but_the_stem_and_the_map_block(calibrated):
    model, _ = calibrated
    ranges = model.int8_ranges
    convs = {name for name, m in model.named_modules() if isinstance(m, torch.nn.Conv2d)
             and not name.startswith("rpn.")}
    assert set(ranges) == {n for n in convs if not n.startswith(FLOAT_CONVS)}
    assert {n for n in convs if n.startswith(FLOAT_CONVS)} == {
        "backbone.stem.0.0", "backbone.stem.1.0", "grasp_head.roi_features.map_block.conv1",
        "grasp_head.roi_features.map_block.conv2",
        "grasp_head.roi_features.map_block.downsample.0"}
    for s_in, z_in, s_out, z_out in ranges.values():
        assert s_in > 0 and s_out > 0 and 0 <= z_in <= 127 and 0 <= z_out <= 127


def test_int8_features_track_the_float_ones(calibrated):
    """The int8 encoder's ROI map is the float one within a few per cent of its range."""
    model, items = calibrated
    batch, _ = model.transform([items[5]["image"]])
    with torch.no_grad():
        want = model.grasp_head.roi_features.map_features(model.backbone(batch.tensors))
        model.configure(precision="int8")
        encoder, _, _ = model._test_stages()
        got = encoder(batch.tensors)[1]
        model.configure(precision="float32")
    assert got.shape == want.shape
    assert (got - want).abs().max() < 0.1 * want.abs().max()


def _tensors(out: object) -> list[torch.Tensor]:
    """The tensors of a nested tuple, in order."""
    if isinstance(out, torch.Tensor):
        return [out]
    return [t for o in out for t in _tensors(o)]


def test_the_traced_encoder_is_the_int8_modules_exactly(calibrated):
    """The twin's traced, frozen encoder gives its int8 modules' own numbers, on frames of
    other sizes than it was traced on too."""
    from cgnet.model.backbone import MapEncoder

    model, _ = calibrated
    model.configure(precision="int8")
    try:
        traced, _, head = model._test_stages()
        twin = model._twin
    finally:
        model.configure(precision="float32")
    backbone = copy.deepcopy(model.backbone).eval()
    _swap_convs(backbone, "backbone", model.int8_ranges)
    plain = MapEncoder(backbone, head.roi_features).eval()
    g = torch.Generator().manual_seed(0)
    for shape in ((1, 3, SIZE, SIZE), (2, 3, 64, SIZE), (1, 3, 112, 80)):
        x = torch.randn(shape, generator=g)
        with torch.no_grad():
            got, want = _tensors(twin.encoder(x)), _tensors(plain(x))
        assert len(got) == len(want) >= 2
        assert all(torch.equal(a, b) for a, b in zip(got, want, strict=True))


def test_float32_answers_exactly_as_before_int8_ran(calibrated):
    model, items = calibrated
    before = _detect(model, items[4], "float32")
    int8 = _detect(model, items[4], "int8")
    after = _detect(model, items[4], "float32")
    assert len(int8) == len(before)
    assert all(torch.equal(a, b) for a, b in zip(before, after, strict=True))
    assert all(a.shape[1] == 6 for a in int8)


def test_the_twin_follows_new_weights(calibrated):
    """Weights loaded or trained after the int8 twin was built are what int8 runs next."""
    model, items = calibrated
    before = _detect(model, items[5], "int8")
    state = {k: v.clone() for k, v in model.state_dict().items()}
    model.load_state_dict({k: v * 0.5 if k.endswith("map_block.conv1.weight") else v
                           for k, v in state.items()})
    changed = _detect(model, items[5], "int8")
    model.load_state_dict(state)
    assert not all(torch.equal(a, b) for a, b in zip(before, changed, strict=True))
    assert all(torch.equal(a, b) for a, b in
               zip(before, _detect(model, items[5], "int8"), strict=True))


def test_training_drops_the_ranges_of_the_old_weights(calibrated, tmp_path):
    """A model trained on (cgnet.train --init with shipped weights) forgets ranges measured
    on weights it no longer has, and answers in float32 until it is calibrated again."""
    model, _ = calibrated
    path = save_checkpoint(tmp_path / "m.pt", model, synthetic_vocabulary())
    loaded = load_checkpoint(path).model
    loaded.configure(precision="int8")
    loaded.train()
    assert loaded.int8_ranges is None and loaded.settings.precision == "float32"
    with pytest.raises(SettingsError, match="int8 ranges"):
        loaded.configure(precision="int8")


def test_int8_answers_are_deterministic(calibrated):
    model, items = calibrated
    first = _detect(model, items[5], "int8")
    assert all(torch.equal(a, b) for a, b in
               zip(first, _detect(model, items[5], "int8"), strict=True))


def test_the_ranges_travel_in_the_checkpoint(calibrated, tmp_path):
    model, items = calibrated
    vocab = synthetic_vocabulary()
    model.configure(precision="int8")
    try:
        path = save_checkpoint(tmp_path / "m.pt", model, vocab, half=False)
    finally:
        model.configure(precision="float32")
    loaded = load_checkpoint(path).model
    assert loaded.settings.precision == "int8"
    assert loaded.int8_ranges == model.int8_ranges
    got = loaded.detect([items[5]["image"]], [items[5]["commands"]], [items[5]["lengths"]])[0]
    want = _detect(model, items[5], "int8")
    assert all(torch.equal(a, b) for a, b in zip(got, want, strict=True))


def test_int8_without_ranges_is_a_clear_error(tmp_path):
    vocab = synthetic_vocabulary()
    model = CGNet(CGNetConfig.small(), len(vocab))
    with pytest.raises(SettingsError, match="int8 ranges"):
        model.configure(precision="int8")
    with pytest.raises(SettingsError, match="precision 'int4' unknown"):
        model.configure(precision="int4")
    path = save_checkpoint(tmp_path / "m.pt", model, vocab)
    raw = torch.load(path, weights_only=True)
    raw["settings"]["precision"] = "int8"
    torch.save(raw, path)
    with pytest.raises(CheckpointError, match="int8 ranges"):
        load_checkpoint(path)


def test_ranges_that_do_not_fit_are_refused(calibrated):
    model, _ = calibrated
    ranges = dict(model.int8_ranges)
    name = sorted(ranges)[0]
    with pytest.raises(CalibrationError, match="none for"):
        check_calibration(model, {k: v for k, v in ranges.items() if k != name})
    with pytest.raises(CalibrationError, match="some for unknown"):
        check_calibration(model, {**ranges, "backbone.extra": [1.0, 0, 1.0, 0]})
    with pytest.raises(CalibrationError, match="scale > 0"):
        check_calibration(model, {**ranges, name: [0.0, 0, 1.0, 0]})
    with pytest.raises(CalibrationError, match="at least one scene"):
        calibrate(model, [])


def test_ship_calibrates_and_ships_int8(tmp_path):
    """cgnet.ship --calibrate DATA --precision int8: the file carries the ranges and the
    setting, its card measures it so; --precision int8 with no ranges is refused."""
    from cgnet.ship import FIXTURE, card_path, main

    vocab = load_checkpoint(DEFAULT_WEIGHTS).vocab
    torch.manual_seed(0)
    src = save_checkpoint(tmp_path / "run.pt", CGNet(CGNetConfig.small(), len(vocab)), vocab)
    out = tmp_path / "w.pt"
    out.write_bytes(b"the weights before")
    common = ["--checkpoint", str(src), "--data", str(FIXTURE), "--out", str(out),
              "--threads", "1", "--test-flips", "none", "--accept-mass", "none"]
    assert main([*common, "--precision", "int8"]) == 2  # no ranges to answer in int8 with
    # the fixture has no train split to calibrate on: refused, the file left as it was
    assert main([*common, "--calibrate", str(FIXTURE), "--precision", "int8"]) == 2
    assert out.read_bytes() == b"the weights before"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.pt", "w.pt"]
    assert main([*common, "--calibrate", str(FIXTURE), "--calibration-split", "test",
                 "--calibration-scenes", "3", "--precision", "int8"]) == 0
    shipped = load_checkpoint(out).model
    assert shipped.settings.precision == "int8" and shipped.int8_ranges
    card = card_path(out).read_text()
    assert '"precision": "int8"' in card and '"scenes": 3' in card
    with pytest.raises(SystemExit):
        main([*common, "--calibrate", str(FIXTURE), "--calibration-scenes", "0"])


def test_the_fps_benchmark_times_each_precision_in_one_run(capsys):
    import json

    from benchmarks import cgnet_fps

    assert cgnet_fps.main(["--configs", "small", "--iters", "1", "--threads", "1",
                           "--checkpoint", str(DEFAULT_WEIGHTS),
                           "--precisions", "float32,int8"]) == 0
    small = json.loads(capsys.readouterr().out)["configs"]["small"]
    assert set(small["precisions"]) == {"float32", "int8"}
    assert all(v["fps"] > 0 for v in small["precisions"].values())
    with pytest.raises(SystemExit):
        cgnet_fps.main(["--configs", "small", "--checkpoint", str(DEFAULT_WEIGHTS),
                        "--precisions", "int4"])


def test_the_resnet50_network_runs_in_int8_too():
    """The paper's network: its conv1 stays float, layer4 (run on each ROI) is int8; it
    calibrates, detects and keeps float32 apart."""
    torch.manual_seed(0)
    vocab = synthetic_vocabulary()
    model = CGNet(dataclasses.replace(CGNetConfig.resnet50(), image_size=64), len(vocab),
                  InferenceSettings(test_flips=("hflip",), view_rois=4)).eval()
    item = synthetic_scenes(1, seed=3, size=64)[0]
    scene = (item["image"], item["commands"], item["lengths"])
    model.int8_ranges = calibrate(model, [scene])
    assert "backbone.conv1" not in model.int8_ranges
    assert any(k.startswith("grasp_head.roi_features.layer4.") for k in model.int8_ranges)
    float_answers = _detect(model, item, "float32")
    int8_answers = _detect(model, item, "int8")
    assert len(int8_answers) == len(float_answers) == item["commands"].shape[0]
    assert all(torch.equal(a, b) for a, b in
               zip(float_answers, _detect(model, item, "float32"), strict=True))
