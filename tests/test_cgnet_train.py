"""cgnet.train and cgnet.evaluate end to end on tiny synthetic data (CLI entry points)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from cgnet import evaluate, train
from cgnet.checkpoint import load_checkpoint
from cgnet.data.records import DataError
from cgnet.synthetic import write_synthetic_dataset

TINY = ["--tiny", "--threads", "1", "--no-progress", "--log-every", "2", "--ckpt-every", "2",
        "--val-every", "2"]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _log(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]


def test_tiny_run_writes_log_plot_and_checkpoints(tmp_path: Path):
    run = tmp_path / "run"
    assert train.main([*TINY, "--out", str(run), "--steps", "4"]) == 0
    for name in ("log.jsonl", "loss.png", "last.pt", "model.pt", "config.json"):
        assert (run / name).is_file(), name
    log = _log(run)
    losses = [r for r in log if "loss" in r]
    assert [r["step"] for r in losses] == [2, 4]
    assert all(r["loss"] > 0 and "loss_grasp_classifier" in r for r in losses)
    assert [r["step"] for r in log if "val" in r] == [2, 4]
    assert load_checkpoint(run / "last.pt").train["step"] == 4
    assert train.main([*TINY, "--out", str(run), "--steps", "4"]) == 2  # no silent overwrite


def test_resume_continues_exactly(tmp_path: Path):
    straight, resumed = tmp_path / "a", tmp_path / "b"
    assert train.main([*TINY, "--out", str(straight), "--steps", "4"]) == 0
    assert train.main([*TINY, "--out", str(resumed), "--steps", "2"]) == 0
    assert train.main([*TINY, "--out", str(resumed), "--steps", "4", "--resume"]) == 0
    assert [r["step"] for r in _log(resumed) if "loss" in r] == [2, 4]
    a = load_checkpoint(straight / "model.pt").model.state_dict()
    b = load_checkpoint(resumed / "model.pt").model.state_dict()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_train_then_evaluate_on_a_dataset_dir(tmp_path: Path):
    data = write_synthetic_dataset(tmp_path / "data", n_train=3, n_test=3, size=128)
    run = tmp_path / "run"
    assert train.main([*TINY, "--data", str(data), "--out", str(run), "--steps", "2"]) == 0
    out = tmp_path / "eval" / "metrics.json"
    assert evaluate.main(["--checkpoint", str(run / "model.pt"), "--data", str(data),
                          "--json", str(out), "--fps-iters", "2", "--threads", "1",
                          "--n-images", "2"]) == 0
    result = json.loads(out.read_text())
    assert result["metrics"]["n_samples"] == 9 and result["metrics"]["n_no_target"] == 3
    assert set(result["metrics"]) >= {"R@1", "R@3", "R@5", "R@10", "P@1", "P@3", "P@5",
                                      "P@10", "no_target_success"}
    assert result["fps"]["fps"] > 0 and result["paper"]["R@1"] == 0.749
    assert sum(result["top1"].values()) == pytest.approx(1.0)
    table = out.with_suffix(".md").read_text()
    assert "CGNet (paper, VMRD+C, GPU) | 74.9" in table and "| FPS |" in table
    assert len(result["images"]) == 3 and all(Path(p).is_file() for p in result["images"])


def test_evaluate_reports_missing_data_and_weights(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture,
                                                   monkeypatch: pytest.MonkeyPatch):
    data = write_synthetic_dataset(tmp_path / "data", n_train=1, n_test=0, size=64)
    run = tmp_path / "run"
    assert train.main([*TINY, "--out", str(run), "--steps", "1"]) == 0
    assert evaluate.main(["--checkpoint", str(run / "model.pt"), "--data",
                          str(tmp_path / "nowhere"), "--json", str(tmp_path / "x.json")]) == 2
    assert "cgnet.data.generate" in capsys.readouterr().err
    assert evaluate.main(["--checkpoint", str(run / "model.pt"), "--data", str(data),
                          "--json", str(tmp_path / "x.json")]) == 2
    assert "no test scenes" in capsys.readouterr().err
    monkeypatch.setattr(evaluate, "DEFAULT_WEIGHTS", tmp_path / "none.pt")
    assert evaluate.main(["--data", str(data), "--json", str(tmp_path / "x.json")]) == 2
    assert "none.pt" in capsys.readouterr().err


def test_cosine_schedule_warms_up_then_decays_to_the_floor():
    base = 1e-3
    assert train.lr_at(0, base, 10, 100, "cosine") == pytest.approx(1e-4)
    assert train.lr_at(10, base, 10, 100, "cosine") == pytest.approx(base)
    mid = train.lr_at(55, base, 10, 100, "cosine")
    assert base * train.MIN_LR_RATIO < mid < base
    assert train.lr_at(100, base, 10, 100, "cosine") == pytest.approx(base * train.MIN_LR_RATIO)
    assert train.lr_at(50, base, 10, 100) == base
    with pytest.raises(ValueError, match="schedule"):
        train.lr_at(5, base, 0, 10, "step")


def test_init_starts_from_a_checkpoints_weights(tmp_path: Path):
    first, second = tmp_path / "a", tmp_path / "b"
    assert train.main([*TINY, "--out", str(first), "--steps", "2"]) == 0
    assert train.main([*TINY, "--out", str(second), "--steps", "2", "--init",
                       str(first / "last.pt"), "--target-weight", "3",
                       "--schedule", "cosine", "--lr", "1e-9"]) == 0
    cfg = json.loads((second / "config.json").read_text())
    assert cfg["model"]["box_target_weight"] == 3.0 and cfg["train"]["schedule"] == "cosine"
    a = load_checkpoint(first / "last.pt").model.state_dict()
    b = load_checkpoint(second / "last.pt").model.state_dict()
    for k in a:  # started from a's weights (a negligible lr moves them by ~nothing)
        if a[k].is_floating_point():
            assert torch.allclose(a[k], b[k], atol=1e-5), k
    assert train.main([*TINY, "--out", str(tmp_path / "c"), "--steps", "2", "--init",
                       str(tmp_path / "missing.pt")]) == 2


def test_top1_outcome_names_each_failure():
    import numpy as np

    scene = np.array([[50, 50, 0, 30, 10], [150, 150, 90, 30, 10]], np.float32)
    rec = {"target": 0, "gt": scene[:1], "scene_grasps": scene, "owner": np.array([0, 1])}

    def outcome(*pred):
        return evaluate.top1_outcome({**rec, "pred": np.array(pred, np.float32).reshape(-1, 6)})

    assert outcome() == "no_output"
    assert outcome([51, 50, 5, 30, 10, 0.9]) == "correct"
    assert outcome([150, 150, 90, 30, 10, 0.9]) == "other_object"
    assert outcome([50, 50, 60, 30, 10, 0.9]) == "target_angle"
    assert outcome([50, 62, 0, 30, 10, 0.9]) == "target_place"
    records = [{**rec, "pred": np.zeros((0, 6))}, {**rec, "target": -1, "pred": np.zeros((0, 6))}]
    assert evaluate.failure_breakdown(records)["no_output"] == 1.0


def test_per_category_splits_have_target_and_no_target_records():
    import numpy as np

    gt = np.array([[50, 50, 0, 30, 10]], np.float32)
    hit = np.array([[51, 50, 5, 30, 10, 0.9]], np.float32)
    base = {"gt": gt, "scene_grasps": gt, "owner": np.array([0])}
    records = [{**base, "scene_id": "s0", "command": 0, "target": 0, "pred": hit},
               {**base, "scene_id": "s0", "command": 1, "target": -1, "pred": np.zeros((0, 6))},
               {**base, "scene_id": "s1", "command": 0, "target": 0, "pred": np.zeros((0, 6))},
               {**base, "scene_id": "s1", "command": 1, "target": -1, "pred": hit}]
    named = {"s0": ["cup", "apple"], "s1": ["cup", "cup"]}
    out = evaluate.per_category(records, named)
    assert out["cup"] == {"n_target": 2, "correct": 0.5, "no_output": 0.5, "n_no_target": 1,
                          "no_target_success": 0.0}
    assert out["apple"] == {"n_target": 0, "correct": None, "no_output": None,
                            "n_no_target": 1, "no_target_success": 1.0}
    assert evaluate.per_category(records, {}) == {}


def test_per_placement_groups_by_where_the_target_lies():
    import numpy as np

    objects = [{"under": True}, {"under": False}, {"under": True}]
    scene = {"arrangement": "on_top", "arrangement_target": 1, "objects": objects}
    place = [evaluate.target_placement(scene, {"target": t}) for t in (1, 0, 2, -1)]
    assert place == ["on_top", "under_other", "under_other", "no_target"]
    covered = {**scene, "arrangement": "covered", "arrangement_target": 0}
    assert evaluate.target_placement(covered, {"target": 0}) == "covered"
    assert evaluate.target_placement({}, {"target": 0}) == "apart"  # no arrangement fields
    gt = np.array([[50, 50, 0, 30, 10]], np.float32)
    hit = np.array([[51, 50, 5, 30, 10, 0.9]], np.float32)
    none = np.zeros((0, 6), np.float32)
    base = {"gt": gt, "scene_grasps": gt, "owner": np.array([0]), "scene_id": "s0"}
    records = [{**base, "command": 0, "target": 0, "pred": hit},
               {**base, "command": 1, "target": 0, "pred": none},
               {**base, "command": 2, "target": 0, "pred": hit},
               {**base, "command": 3, "target": -1, "pred": none, "gt": np.zeros((0, 5))}]
    out = evaluate.per_placement(records, {"s0": ["on_top", "on_top", "apart", "no_target"]})
    assert list(out) == ["on_top", "apart", "no_target"]
    assert out["on_top"] == {"n": 2, "R@1": 0.5, "P@1": 1.0, "no_output": 0.5}
    assert out["apart"]["R@1"] == 1.0 and out["no_target"] == {"n": 1, "no_target_success": 1.0}


def test_stacked_repeat_shows_stacked_scenes_more_often(tmp_path: Path):
    from cgnet.data.records import read_index, write_index

    data = write_synthetic_dataset(tmp_path / "data", n_train=3, n_test=1, size=64)
    records = read_index(data)
    for r, arrangement in zip(records, ["scatter", "on_top", "covered", "scatter"],
                              strict=True):
        r["arrangement"] = arrangement
    write_index(data, records)
    once, _, _, _ = train.open_data(data, False, train.TrainConfig())
    thrice, _, _, _ = train.open_data(data, False, train.TrainConfig(stacked_repeat=3))
    assert once.n == 3 and thrice.n == 1 + 3 + 3
    assert [thrice.get(k)["scene_id"] for k in range(thrice.n)] == (
        ["train_00000"] + ["train_00001"] * 3 + ["train_00002"] * 3)
    assert "category" in thrice.get(0)
    with pytest.raises(SystemExit):
        train.main([*TINY, "--out", str(tmp_path / "r"), "--stacked-repeat", "0"])


def test_two_datasets_train_together_and_must_share_a_vocabulary(tmp_path: Path):
    a = write_synthetic_dataset(tmp_path / "a", n_train=3, n_test=2, size=64)
    b = write_synthetic_dataset(tmp_path / "b", n_train=2, n_test=1, size=64, seed=1)
    both, test, _, _ = train.open_data([a, b], False, train.TrainConfig())
    assert both.n == 5 and test is not None and test.n == 2  # validation from the first
    ids = [both.get(k)["scene_id"] for k in range(both.n)]
    assert ids[:3] == ["train_00000", "train_00001", "train_00002"] and len(ids) == 5
    run = tmp_path / "run"
    assert train.main([*TINY, "--data", str(a), "--data", str(b), "--out", str(run),
                       "--steps", "2"]) == 0
    assert json.loads((run / "config.json").read_text())["data"] == [str(a), str(b)]
    vocab = json.loads((b / "vocab.json").read_text())
    vocab["itos"] = [*vocab["itos"], "zebra"]
    (b / "vocab.json").write_text(json.dumps(vocab))
    with pytest.raises(DataError, match="another vocabulary"):
        train.open_data([a, b], False, train.TrainConfig())


def test_a_stride8_roi_map_trains_from_scratch(tmp_path: Path, capsys):
    run = tmp_path / "fine"
    assert train.main([*TINY, "--out", str(run), "--steps", "2", "--roi-stride", "8"]) == 0
    assert load_checkpoint(run / "model.pt").model.config.roi_stride == 8
    assert all(r["loss"] > 0 for r in _log(run) if "loss" in r)
    assert train.main([*TINY, "--config", "resnet50", "--out", str(tmp_path / "r"),
                       "--roi-stride", "8"]) == 2
    assert "small backbone" in capsys.readouterr().err


def test_ranks_share_a_step_without_overlap(tmp_path: Path):
    """Two processes take the interleaved halves of what one process takes with twice
    the batch: every scene of the step once."""

    class Numbered:
        def __init__(self, n: int) -> None:
            self.n = n

        def __len__(self) -> int:
            return self.n

        def set_epoch(self, epoch: int) -> None:
            pass

        def get(self, k: int) -> dict:
            return {"k": k}

    scenes = Numbered(7)
    for step in range(3):
        one = [s["k"] for s in train.batch_at(scenes, step, 4, seed=5)]
        ranks = [[s["k"] for s in train.batch_at(scenes, step, 2, seed=5, rank=r, world=2)]
                 for r in range(2)]
        assert sorted(ranks[0] + ranks[1]) == sorted(one)
        assert ranks[0] == one[0::2] and ranks[1] == one[1::2]


def test_torchrun_two_processes_on_gloo_train_one_model(tmp_path: Path):
    """``torchrun --nproc_per_node 2 -m cgnet.train`` on the CPU (gloo): rank 0 writes the
    run, the weights load, and the run says it had two processes."""
    import os
    import subprocess
    import sys

    out = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone",
         "--nproc_per_node", "2", "-m", "cgnet.train", "--tiny", "--steps", "3",
         "--threads", "1", "--no-progress", "--out", str(out)],
        cwd=Path(__file__).resolve().parents[1], env=env, capture_output=True, text=True,
        timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    config = json.loads((out / "config.json").read_text())
    assert config["world_size"] == 2 and config["device"] == "cpu"
    steps = [json.loads(x)["step"] for x in (out / "log.jsonl").read_text().splitlines()]
    assert steps and max(steps) == 3
    ckpt = load_checkpoint(out / "model.pt")
    assert ckpt.model is not None
