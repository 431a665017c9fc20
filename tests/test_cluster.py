"""Ray: a batch of trials and a dataset made on a local Ray are the same as the local
path's (records and files), a failing task is an error record, and a missing Ray is
said before any work."""

from __future__ import annotations

import builtins
import json
import re
from pathlib import Path

import pytest

from cgnet import cluster
from cgnet.data.generate import generate
from demo import trials

ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")

SPEC = [{"text": "pass me the pliers", "objects": ["pliers"], "scene": "single", "seed": 1,
         "id": "t0"},
        {"text": "hand me the apple", "objects": ["banana"], "target": None,
         "scene": "single", "seed": 2, "id": "t1"},
        {"text": "give me the wrench", "objects": ["wrench", "tape"], "scene": "multi",
         "seed": 3, "id": "t2"}]


@pytest.fixture(scope="module")
def local_ray():
    r = cluster.start_ray(cluster.LOCAL)
    yield r
    r.shutdown()


def records_of(out: Path) -> dict[str, dict]:
    rows = [json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()]
    for r in rows:
        r.pop("timings")
    return {r["trial_id"]: r for r in rows}


def untimed(path: Path) -> str:
    return re.sub(r"\d+\.\d+ s\b", "T s", path.read_text())


def test_a_batch_on_ray_gives_the_local_records_and_files(tmp_path: Path, local_ray):
    spec = tmp_path / "batch.jsonl"
    spec.write_text("".join(json.dumps(r) + "\n" for r in SPEC) + "{oops\n")
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    base = ["--spec", str(spec), "--detector", "oracle"]
    assert trials.main([*base, "--out", str(local)]) == 1  # the bad line errored
    assert trials.main([*base, "--out", str(on_ray), "--ray", "--workers", "2"]) == 1
    assert records_of(on_ray) == records_of(local)
    assert records_of(on_ray)["0003"]["outcome"] == "error"
    for sub in ("frames", "logs"):
        names = sorted(p.name for p in (local / sub).iterdir())
        assert names == sorted(p.name for p in (on_ray / sub).iterdir())
    for name in ("t0.log", "t2.log"):  # the same stages, times aside
        assert untimed(on_ray / "logs" / name) == untimed(local / "logs" / name)
    # resumed: nothing left to run, the records stand
    assert trials.main([*base, "--out", str(on_ray), "--ray"]) == 1
    assert len((on_ray / "trials.jsonl").read_text().splitlines()) == 4


def test_a_failing_task_is_an_error_and_the_others_go_on(local_ray):
    def half(x: int) -> int:
        if x == 2:
            raise ValueError("two")
        return x // 2

    got = {item: (result, error) for item, result, error in
           cluster.map_tasks(local_ray, half, [1, 2, 4])}
    assert got[1] == (0, None) and got[4] == (2, None)
    assert got[2][0] is None and "two" in str(got[2][1])


def test_scenes_made_on_ray_are_the_local_ones(tmp_path: Path, local_ray):
    generate(tmp_path / "local", 6, workers=1, seed=5, test_share=0.34, progress=False)
    generate(tmp_path / "ray", 6, seed=5, test_share=0.34, progress=False,
             ray_address=cluster.LOCAL)
    index = {d: (tmp_path / d / "index.jsonl").read_text() for d in ("local", "ray")}
    assert index["ray"] == index["local"] and len(index["local"].splitlines()) == 6
    for png in sorted((tmp_path / "local").rglob("*.png")):
        assert (tmp_path / "ray" / png.relative_to(tmp_path / "local")).read_bytes() == \
            png.read_bytes()


def test_without_ray_the_option_says_how_to_get_it(tmp_path: Path, monkeypatch, capsys):
    real = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray":
            raise ImportError("No module named 'ray'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    spec = tmp_path / "batch.jsonl"
    spec.write_text(json.dumps(SPEC[0]) + "\n")
    assert trials.main(["--spec", str(spec), "--out", str(tmp_path / "o"), "--detector",
                        "oracle", "--ray"]) == 2
    assert "pip install -e '.[ray]'" in capsys.readouterr().err
    assert not (tmp_path / "o" / "trials.jsonl").exists() or \
        not (tmp_path / "o" / "trials.jsonl").read_text()
