"""cgnet.recipe: the committed recipe resolves and its modules take every option it
passes; stages run in order, are skipped once complete, rerun when their arguments or
inputs change, resume a stopped training run, and install only when all are done; a
miniature recipe runs end to end into weights that load."""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import re
from pathlib import Path

import pytest

from cgnet import recipe as rc

MODULES = {
    "cgnet.data.generate": "cgnet.data.generate",
    "cgnet.train": "cgnet.train",
    "cgnet.shape": "cgnet.shape",
    "cgnet.ship": "cgnet.ship",
}


def help_text(module: str) -> str:
    mod = __import__(module, fromlist=["main"])
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        mod.main(["--help"])
    return out.getvalue()


def test_the_committed_recipe_resolves_and_every_option_exists(tmp_path: Path):
    recipe = rc.load_recipe(rc.DEFAULT_RECIPE, work=tmp_path)
    sections = [s.kind.section for s in recipe.stages]
    assert sections == sorted(sections, key=["data", "train", "shape", "ship"].index)
    assert sections.count("train") == 14
    assert recipe.install == ["cgnet_small", "shape_check", "agnostic", "retrieval"]
    helps = {m: help_text(m) for m in MODULES}
    for stage in recipe.stages:
        assert not any("{" in a for a in stage.args), stage.name
        for opt in (a for a in stage.args if a.startswith("--")):
            assert re.search(rf"{re.escape(opt)}\b", helps[stage.kind.module]), (
                f"{stage.name}: {stage.kind.module} has no {opt}")
    # each of CGNet's training stages after the first starts from the previous one's
    # last.pt; the baselines' from CGNet's last stage
    train = [s for s in recipe.stages if s.kind.section == "train"]
    for before, after in zip(train[:12], train[1:12], strict=False):
        assert after.option("--init") == str(before.out / "last.pt")
    for baseline in train[12:]:
        assert baseline.option("--init") == str(train[11].out / "model.pt")


def test_dry_run_lists_every_stage_with_an_estimate_and_runs_nothing(tmp_path: Path,
                                                                      capsys):
    def never(*_):
        raise AssertionError("dry run launched a stage")

    assert rc.main(["--dry-run", "--work", str(tmp_path)], launch=never) == 0
    out = capsys.readouterr().out
    assert out.count("python") >= 23 and "estimated time left" in out
    assert not (tmp_path / "logs").exists()


def test_a_bad_recipe_is_refused_with_the_stage_named(tmp_path: Path, capsys):
    bad = tmp_path / "r.json"
    bad.write_text(json.dumps({"train": [{"name": "a", "args": ["--init", "{nothing}"]}]}))
    assert rc.main(["--recipe", str(bad), "--dry-run"]) == 2
    assert "stage a reads {nothing}, which is not an earlier stage" in capsys.readouterr().err


# ---------------------------------------------------------------- the runner, faked
SMALL = {
    "data": [{"name": "d1", "args": ["--out", "{out}", "--scenes", "10"]},
             {"name": "d2", "args": ["--out", "{out}", "--scenes", "10"]}],
    "train": [{"name": "t1", "args": ["--data", "{d1}", "--out", "{out}", "--steps", "5"]},
              {"name": "t2", "args": ["--data", "{d2}", "--init", "{t1}/last.pt",
                                      "--out", "{out}", "--steps", "5"]}],
    "shape": [{"name": "sc", "args": ["--data", "{d1}", "--out", "{out}"]}],
    "ship": [{"name": "w", "args": ["--checkpoint", "{t2}/model.pt", "--out", "{out}"]}],
    "install": ["w", "sc"],
}


RUNS = itertools.count()


class FakeLaunch:
    """Writes each module's outputs from its --out; ``fail`` names a stage that exits 1."""

    def __init__(self, fail: str | None = None) -> None:
        self.ran: list[list[str]] = []
        self.fail = fail

    def __call__(self, argv, log, tick, every) -> int:
        self.ran.append(argv)
        made = f"{' '.join(argv)} #{next(RUNS)}"  # a rerun makes different files
        out = Path(argv[argv.index("--out") + 1])
        if self.fail and out.stem == self.fail:
            return 1
        module = argv[2]
        if module == "cgnet.data.generate":
            out.mkdir(parents=True, exist_ok=True)
            for f in ("index.jsonl", "meta.json", "vocab.json"):
                (out / f).write_text(made)
        elif module == "cgnet.train":
            out.mkdir(parents=True, exist_ok=True)
            for f in ("last.pt", "model.pt"):
                (out / f).write_text(made)
        else:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(made)
            if module == "cgnet.ship":
                out.with_suffix(".json").write_text("{}")
        return 0

    def names(self) -> list[str]:
        return [Path(a[a.index("--out") + 1]).stem for a in self.ran]


def runner(tmp_path: Path, spec: dict, launch: FakeLaunch) -> rc.Runner:
    path = tmp_path / "recipe.json"
    path.write_text(json.dumps(spec))
    return rc.Runner(rc.load_recipe(path, work=tmp_path / "work"), launch,
                     echo=lambda s: None)


def test_stages_run_in_order_once_and_then_are_skipped(tmp_path: Path):
    launch = FakeLaunch()
    assert runner(tmp_path, SMALL, launch).run() == 0
    assert launch.names() == ["d1", "d2", "t1", "t2", "sc", "w"]
    again = FakeLaunch()
    assert runner(tmp_path, SMALL, again).run() == 0
    assert again.ran == []


def test_a_changed_stage_reruns_with_every_stage_that_reads_it(tmp_path: Path):
    assert runner(tmp_path, SMALL, FakeLaunch()).run() == 0
    changed = json.loads(json.dumps(SMALL))
    changed["data"][1]["args"][-1] = "20"  # d2: 20 scenes
    launch = FakeLaunch()
    assert runner(tmp_path, changed, launch).run() == 0
    assert launch.names() == ["d2", "t2", "w"]  # d1, t1 and the shape check stand


def test_a_failed_stage_stops_the_run_and_the_next_run_starts_there(tmp_path: Path):
    first = FakeLaunch(fail="t2")
    assert runner(tmp_path, SMALL, first).run() == 1
    assert first.names() == ["d1", "d2", "t1", "t2"]
    second = FakeLaunch()
    assert runner(tmp_path, SMALL, second).run() == 0
    assert second.names() == ["t2", "sc", "w"]


def test_a_stopped_training_run_resumes_from_its_last_checkpoint(tmp_path: Path):
    r = runner(tmp_path, SMALL, FakeLaunch())
    t1 = next(s for s in r.recipe.stages if s.name == "t1")
    assert "--resume" not in r.prepare(t1)  # started, then stopped after a checkpoint
    t1.out.mkdir(parents=True)
    (t1.out / "last.pt").write_text("step 3")
    assert r.prepare(t1)[-1] == "--resume"
    # a leftover from other arguments starts over instead
    other = json.loads(json.dumps(SMALL))
    other["train"][0]["args"][-1] = "9"
    r2 = runner(tmp_path, other, FakeLaunch())
    t1b = next(s for s in r2.recipe.stages if s.name == "t1")
    assert "--resume" not in r2.prepare(t1b) and not t1b.out.exists()


def test_install_copies_only_when_every_stage_is_complete(tmp_path: Path):
    r = runner(tmp_path, SMALL, FakeLaunch(fail="w"))
    assert r.run() == 1
    with pytest.raises(rc.RecipeError, match="w are not complete"):
        r.install(tmp_path / "weights")
    r = runner(tmp_path, SMALL, FakeLaunch())
    assert r.run() == 0
    copied = sorted(p.name for p in r.install(tmp_path / "weights"))
    assert copied == ["sc.pt", "w.json", "w.pt"]


# ---------------------------------------------------------------- the real modules
def test_a_miniature_recipe_runs_end_to_end_into_weights_that_load(tmp_path: Path):
    """The committed recipe's first data set, first training stage, shape check, shipping
    step and the baselines' stages (from the first stage in place of the last), in
    miniature (its 'mini' options), run as the real subprocesses."""
    full = json.loads(rc.DEFAULT_RECIPE.read_text())
    first = full["train"][0]
    last = "{" + next(t["name"] for t in full["train"] if t["name"] == "s13_aim") + "}"
    baselines = [t for t in full["train"] if t["name"].startswith("b0")]

    def from_first(stage: dict) -> dict:
        return {**stage, "args": [a.replace(last, "{s01_default}") for a in stage["args"]]}

    spec = {"data": [full["data"][0], next(d for d in full["data"]
                                           if d["name"] == "cgnet_val_d"),
                     next(d for d in full["data"] if d["name"] == "cgnet_v3_first1500")],
            "train": [first, *map(from_first, baselines)],
            "shape": [{**full["shape"][0], "args": [a.replace("{cgnet_shape}", "{cgnet_v3}")
                                                    for a in full["shape"][0]["args"]]}],
            "ship": [from_first(s) for s in full["ship"]],
            "install": full["install"], "mini": full["mini"]}
    path = tmp_path / "recipe.json"
    path.write_text(json.dumps(spec))
    work, into = tmp_path / "work", tmp_path / "weights"
    assert rc.main(["--recipe", str(path), "--mini", "--work", str(work), "--install",
                    "--install-dir", str(into)]) == 0
    assert {p.name for p in into.iterdir()} == {
        "cgnet_small.pt", "cgnet_small.json", "shape_check.pt", "agnostic.pt", "agnostic.json",
        "retrieval.pt", "retrieval.json"}
    from cgnet.checkpoint import load_model

    model, vocab = load_model(into / "cgnet_small.pt")
    assert model.settings.accept_mass == pytest.approx(0.55)
    assert len(model.settings.test_flips) == 7 and model.settings.view_rois == 32
    assert model.config.backbone_widths == (16, 32, 64, 128, 64)
    from cgnet.checkpoint import load_checkpoint

    for name, task in (("agnostic", "agnostic"), ("retrieval", "retrieval")):
        baseline = load_checkpoint(into / f"{name}.pt").model
        assert baseline.config.box_task == task
        assert baseline.settings.test_flips == () and baseline.settings.accept_mass is None
