"""cgnet.shape: height-map windows, the weights file, the CLI, and the detector's check."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from cgnet import shape
from cgnet.commands import registry_aliases
from cgnet.data.generate import generate

CATEGORIES = tuple(sorted(registry_aliases()))


def _bar(theta: float, size: int = 320, length: int = 60, width: int = 4) -> np.ndarray:
    """A height map with one raised bar through (160, 140) along image angle ``theta``."""
    import cv2

    h = np.zeros((size, size), np.float32)
    box = cv2.boxPoints(((160.0, 140.0), (float(length), float(width)), theta))
    cv2.fillPoly(h, [np.round(box).astype(np.int32)], 0.02)
    return h


@pytest.mark.parametrize("theta", [-60.0, 0.0, 35.0, 80.0])
def test_a_window_turns_the_grasp_axis_onto_its_x_axis(theta: float):
    """Whatever the grasp's angle, the bar along it lies along the window's middle row."""
    w = shape.crops(_bar(theta), np.array([[160.0, 140.0]]), np.array([theta]))[0]
    mid = shape.INPUT_PX // 2
    assert w.shape == (shape.INPUT_PX, shape.INPUT_PX)
    assert w[mid, mid - 10:mid + 10].min() > 0.3  # 0.02 m / HEIGHT_SCALE = 0.4 on the bar
    assert w[mid - 10, :].max() == 0.0 and w[:, mid - 12].max() > 0.3
    across = shape.crops(_bar(theta), np.array([[160.0, 140.0]]), np.array([theta + 90.0]))[0]
    assert across[mid - 10:mid + 10, mid].min() > 0.3 and across[mid, mid - 12] == 0.0


def test_a_window_off_the_frame_is_table():
    w = shape.crops(np.full((320, 320), 0.01, np.float32), np.array([[0.0, 0.0]]),
                    np.array([0.0]))[0]
    assert w[0, 0] == 0.0 and w[-1, -1] > 0.0


def _forced(category: str) -> shape.ShapeNet:
    """A net that names ``category`` for every window."""
    net = shape.ShapeNet(shape.ShapeConfig(categories=CATEGORIES))
    with torch.no_grad():
        net.classifier.weight.zero_()
        net.classifier.bias.fill_(-10.0)
        net.classifier.bias[CATEGORIES.index(category)] = 10.0
    return net.eval()


def test_the_weights_file_round_trips_and_bad_ones_are_clear(tmp_path: Path):
    path = tmp_path / "s.pt"
    shape.save(path, _forced("pliers"), 0.05, {"note": "forced"})
    check = shape.load(path)
    assert check.threshold == 0.05 and check.categories == CATEGORIES
    assert shape.load(path, 0.2).threshold == 0.2
    keep = check.keep(np.zeros((320, 320), np.float32), np.array([[100.0, 100.0]] * 2),
                      np.array([0.0, 45.0]), ["knife"])
    assert keep.tolist() == [False, False]
    assert check.keep(np.zeros((320, 320), np.float32), np.array([[1.0, 2.0]]),
                      np.array([0.0]), ["pliers", "knife"]).tolist() == [True]
    assert check.keep(np.zeros((9, 9)), np.array([[1.0, 2.0]]), np.array([0.0]),
                      ["no such thing"]).tolist() == [True]
    with pytest.raises(shape.ShapeError, match="not found; train them"):
        shape.load(tmp_path / "missing.pt")
    (tmp_path / "torn.pt").write_bytes(b"not a torch file")
    with pytest.raises(shape.ShapeError, match="not a shape-check weights file"):
        shape.load(tmp_path / "torn.pt")
    for bad in ("0", "1", "-0.1", "high"):
        with pytest.raises(shape.ShapeError, match="takes a number in"):
            shape.parse_threshold(bad)
    assert shape.parse_threshold("none") is None and shape.parse_threshold("0.1") == 0.1


def test_the_cli_trains_on_a_generated_set_and_reports_the_unseen_split(tmp_path: Path,
                                                                        capsys):
    data = tmp_path / "set"
    generate(data, n_scenes=6, test_share=0.34, progress=False)
    out, js = tmp_path / "s.pt", tmp_path / "s.json"
    assert shape.main(["--data", str(data), "--out", str(out), "--epochs", "1", "--threads",
                       "1", "--quiet", "--json", str(js), "--threshold", "0.02"]) == 0
    figures = json.loads(js.read_text())
    test = figures["test_split"]
    assert test["grasps"] > 0 and 0.0 <= test["accuracy"] <= 1.0
    assert set(test["thresholds"]) == {str(t) for t in shape.THRESHOLDS}
    assert shape.load(out).threshold == 0.02
    # a set made before height maps: a clear error, not a traceback
    index = data / "index.jsonl"
    lines = [json.loads(x) for x in index.read_text().splitlines()]
    index.write_text("".join(json.dumps({k: v for k, v in r.items() if k != "heights"}) + "\n"
                             for r in lines))
    capsys.readouterr()
    assert shape.main(["--data", str(data), "--out", str(out), "--quiet"]) == 2
    assert "no height map" in capsys.readouterr().err


def test_the_detector_drops_grasps_the_check_finds_on_another_category(tmp_path: Path):
    """A check that sees pliers everywhere: a command for the pliers keeps the network's
    grasps, one for the wrench loses them all; with the check off both are answered."""
    from demo.detectors import CGNET_STAGES, CGNetDetector
    from demo.session import DemoSession
    from objects.scene import SceneConfig

    path = tmp_path / "pliers.pt"
    shape.save(path, _forced("pliers"), 0.05, {})
    checked = CGNetDetector(threads=1, shape_weights=path)
    assert checked.settings["shape_check"] == 0.05
    assert checked.settings["shape_weights"] == str(path)
    plain = CGNetDetector(threads=1, shape_weights=path, shape_check="none")
    assert plain.shape is None and plain.settings["shape_check"] is None
    with DemoSession(SceneConfig("multi", objects=("pliers", "wrench", "apple")), seed=3,
                     report=None) as session:
        frame = session.capture()
        texts = ["pass me the pliers", "pass me the spanner"]
        free = plain.detect_many(frame, texts)
        assert free[0] and free[1]
        kept = checked.detect_many(frame, texts)
        assert kept[0] == free[0] and kept[1] == []
        detection = checked.detect(frame, texts[1], session)
        assert detection.grasps == []
        # nothing registered: the stages but the last
        assert [s.name for s in detection.stages] == list(CGNET_STAGES[:-1])
        assert [s.grasps for s in detection.stages] == [0, len(free[1]), 0]
        assert detection.fields == {"unknown_words": [],
                                    "shape_dropped": {"dropped": len(free[1]), "seen": "pliers"}}
        assert detection.notes == [f"shape check: dropped {len(free[1])} grasp(s) on what the "
                                   "height map reads as 'pliers', not what 'pass me the "
                                   "spanner' names"]
        record = session.serve(texts[1], checked, target="wrench").to_dict()
        assert record["outcome"] == "not_found"
        assert record["shape_dropped"] == {"dropped": len(free[1]), "seen": "pliers"}
        assert session.serve(texts[0], checked, target="pliers").to_dict().get(
            "shape_dropped") is None


FIXTURE = Path(__file__).parent / "data" / "shape_test6"  # 6 test scenes, unseen instances


def test_the_shipped_check_loads_safely_and_names_unseen_objects():
    """cgnet/weights/shape_check.pt: read with weights_only, its threshold the one its
    screening rule picked (docs/results.md), and on 6 scenes it was not trained on (unseen
    instances, seed 81) it names every object under its own grasps and refuses none of them
    at its threshold."""
    from objects.categories.paper_objects import TEST_OBJECTS

    raw = torch.load(shape.SHIPPED, weights_only=True)
    assert raw["format"] == shape.FORMAT and raw["threshold"] == 0.02
    assert shape.SHIPPED.stat().st_size < 5 * 2**20
    check = shape.load(shape.SHIPPED)
    assert check.categories == CATEGORIES
    with torch.no_grad():
        data = shape.read_samples([FIXTURE], "test", check.categories)
        figures = shape.evaluate(check.net, data, TEST_OBJECTS)
    assert figures["objects"] >= 12 and figures["accuracy"] >= 0.95
    assert figures["thresholds"]["0.02"]["own_refused"] == 0.0
