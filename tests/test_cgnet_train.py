"""cgnet.train and cgnet.evaluate end to end on tiny synthetic data (CLI entry points)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from cgnet import evaluate, train
from cgnet.checkpoint import load_checkpoint
from cgnet.model.threads import torch_threads
from cgnet.synthetic import write_synthetic_dataset

TINY = ["--tiny", "--threads", "1", "--no-progress", "--log-every", "2", "--ckpt-every", "2",
        "--val-every", "2"]


@pytest.fixture(autouse=True)
def _one_thread():
    with torch_threads(1):
        yield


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
