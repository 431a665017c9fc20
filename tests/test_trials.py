"""Trial batches (demo.trials), spec lines and experiments (demo.experiments), summaries
(demo.summary): resume, bad lines, workers, the paper's three experiments, the tables."""

from __future__ import annotations

import json
import os
import re
import subprocess
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from cgnet.commands import mentions, registry_aliases, templates
from demo import experiments, hearing, summary, trials
from demo.detectors import OracleDetector
from demo.experiments import (
    ESPEAK_VOICES,
    PIPER_VOICES,
    TEST_OBJECTS,
    SpecEntry,
    SpecError,
    experiment_specs,
    parse_lines,
    spec_from_dict,
)
from demo.record import TrialRecord
from demo.session import NUDGE_TOP
from demo.speech import VOICES, Transcript
from demo.trials import RunOptions, main, run_batch, run_trial
from objects.scene import COVERS, NOT_COVERING, SUPPORTS

# Quick trials: the object alone; absent-object trials never move the robot.
QUICK = [
    {"text": "pass me the pliers", "objects": ["pliers"], "scene": "single", "seed": 1,
     "unseen": True},
    {"text": "hand me the apple", "objects": ["banana"], "target": None, "scene": "single",
     "seed": 2},
    {"text": "give me the wrench", "objects": ["tape"], "target": None, "scene": "single",
     "seed": 3},
]


def write_spec(path: Path, rows: list, extra_lines: tuple[str, ...] = ()) -> Path:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + "".join(
        line + "\n" for line in extra_lines))
    return path


def lines_of(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


# ---------------------------------------------------------------- real trials
def test_spec_batch_writes_records_and_resumes(tmp_path: Path):
    spec = write_spec(tmp_path / "batch.jsonl", QUICK)
    out = tmp_path / "out"
    args = ["--spec", str(spec), "--out", str(out), "--detector", "oracle"]
    assert main([*args, "--limit", "1"]) == 0  # a batch stopped after its first trial
    first = (out / "trials.jsonl").read_text()
    assert len(first.splitlines()) == 1
    assert main(args) == 0  # restarted: the other two run, the first is not redone
    records = lines_of(out / "trials.jsonl")
    assert (out / "trials.jsonl").read_text().startswith(first)
    assert [r["trial_id"] for r in records] == ["0000", "0001", "0002"]
    assert [r["index"] for r in records] == [0, 1, 2]
    assert records[0]["target"] == "pliers" and records[0]["outcome"] == "handed_over"
    assert [r["outcome"] for r in records[1:]] == ["not_found", "not_found"]
    assert all(r["tool"] == "oracle" and r["timings"]["trial"] > 0 for r in records)
    assert all((out / "frames" / f"{r['trial_id']}.png").is_file() for r in records)
    assert lines_of(out / "spec.jsonl") == QUICK
    text = (out / "summary.md").read_text()
    assert "| pliers | 1 | 1/1 | 1/1 | 1/1 |" in text and "| (absent) | 2 |" in text
    assert main(args) == 0 and len(lines_of(out / "trials.jsonl")) == 3  # nothing left


def test_workers_run_trials_in_spawned_processes(tmp_path: Path):
    spec = write_spec(tmp_path / "batch.jsonl", QUICK[1:], ("not json",))
    out = tmp_path / "out"
    assert main(["--spec", str(spec), "--out", str(out), "--detector", "oracle",
                 "--workers", "2"]) == 1  # the bad line's trial errored
    records = lines_of(out / "trials.jsonl")
    assert sorted(r["trial_id"] for r in records) == ["0000", "0001", "0002"]
    by_id = {r["trial_id"]: r for r in records}
    assert by_id["0000"]["outcome"] == by_id["0001"]["outcome"] == "not_found"
    assert by_id["0002"]["outcome"] == "error" and "line 3" in by_id["0002"]["error"]


@pytest.mark.parametrize("voice", [
    "piper-joe",  # from PyPI (the speech extra): runs on a fresh machine
    pytest.param("espeak-en-us", marks=pytest.mark.system_package("espeak-ng")),
])
def test_spoken_trial_text_never_reaches_a_shell(tmp_path: Path, monkeypatch, voice: str):
    """A voice synthesizes the text (piper in-process; espeak-ng as an argument list, the
    text on stdin); a fake recogniser hears it; the oracle serves it. No shell runs it."""
    calls = []
    real_run, real_popen = subprocess.run, subprocess.Popen

    def spy_run(*a, **k):
        calls.append((a, k))
        return real_run(*a, **k)

    class SpyPopen(real_popen):
        def __init__(self, *a, **k):
            calls.append((a, k))
            super().__init__(*a, **k)

    def no_shell(*a, **k):
        raise AssertionError(f"a shell was asked to run {a!r}")

    monkeypatch.setattr(subprocess, "run", spy_run)
    monkeypatch.setattr(subprocess, "Popen", SpyPopen)
    monkeypatch.setattr(os, "system", no_shell)
    monkeypatch.setattr(os, "popen", no_shell)
    marker = tmp_path / "owned"
    text = f"pass me the pliers; touch {marker} $(touch {marker}) `touch {marker}`"

    class Echo:
        def transcribe(self, audio, rate):
            return Transcript(text, "fake", 0.01, None)

    monkeypatch.setattr(hearing, "transcriber", lambda *a, **k: Echo())
    spec = spec_from_dict({"text": text, "objects": ["pliers"], "scene": "single", "seed": 1,
                           "voice": voice, "snr_db": 30, "id": "spoken"})
    record = run_trial(SpecEntry(0, "spoken", spec), RunOptions(tmp_path), OracleDetector())
    assert record.outcome != "error", record.error
    assert record.transcript == text and record.stages["voice"] is True
    assert record.extra["stt"] == "fake" and record.extra["voice"] == voice
    assert record.timings["tts"] > 0
    assert calls or voice == "piper-joe"  # espeak-ng is a program; piper is not
    assert all(not k.get("shell") and isinstance(a[0], list) for a, k in calls)
    assert not marker.exists()


def test_cgnet_detector_from_a_checkpoint(tmp_path: Path):
    torch = pytest.importorskip("torch")
    from cgnet.checkpoint import save_checkpoint
    from cgnet.commands import training_vocabulary
    from cgnet.model import CGNet, CGNetConfig

    torch.manual_seed(0)
    vocab = training_vocabulary()
    ckpt = save_checkpoint(tmp_path / "tiny.pt", CGNet(CGNetConfig.small(), len(vocab)), vocab)
    spec = write_spec(tmp_path / "batch.jsonl", QUICK[1:2])
    out = tmp_path / "out"
    assert main(["--spec", str(spec), "--out", str(out), "--checkpoint", str(ckpt)]) == 0
    (record,) = lines_of(out / "trials.jsonl")
    assert record["tool"] == "cgnet" and record["checkpoint"] == str(ckpt)
    assert record["outcome"] != "error", record["error"]
    assert "cgnet (1)" in (out / "summary.md").read_text()


@pytest.mark.parametrize("detector", ["ret-gr", "obj-gr"])
def test_the_baselines_run_as_detectors_of_a_batch(tmp_path: Path, detector: str):
    """The paper's baselines with the shipped networks: the pliers alone, an absent apple;
    the cascade's records say what its retrieval box found."""
    pytest.importorskip("torch")
    spec = write_spec(tmp_path / "batch.jsonl", QUICK[:2])
    out = tmp_path / "out"
    assert main(["--spec", str(spec), "--out", str(out), "--detector", detector]) == 0
    present, absent = lines_of(out / "trials.jsonl")
    for record in (present, absent):
        assert record["tool"] == detector and record["outcome"] != "error", record["error"]
        assert record["checkpoint"] == {"agnostic": "shipped", "retrieval": "shipped"}
    text = (out / "summary.md").read_text()
    assert f"{detector} (2)" in text
    if detector == "ret-gr":
        assert present["retrieved"] == "pliers" and present["retrieval_correct"]
        assert "retrieval_box" in absent and "retrieval_correct" in absent
        assert "| object retrieval |" in text
    else:
        assert present["told_category"] == "pliers" and absent["told_category"] == "apple"
        assert "object retrieval" not in text


def test_missing_weights_fail_before_any_trial(tmp_path: Path, capsys):
    spec = write_spec(tmp_path / "batch.jsonl", QUICK[:1])
    code = main(["--spec", str(spec), "--out", str(tmp_path / "out"),
                 "--checkpoint", str(tmp_path / "absent.pt")])
    assert code == 2 and "no checkpoint" in capsys.readouterr().err
    assert not (tmp_path / "out" / "trials.jsonl").exists()


# ---------------------------------------------------------------- the batch machinery
def fake_trial(entry: SpecEntry, options: RunOptions, detector) -> TrialRecord:
    """A record without a simulation (the batch machinery alone)."""
    spec = entry.spec
    if spec is None:
        return run_trial(entry, options, detector)  # a bad line: no simulation either
    record = TrialRecord(command=spec.text, transcript=None, target=spec.target,
                         seed=spec.seed, objects=spec.objects or (), grasps=(),
                         stages={"grasp_detection": spec.target is None},
                         outcome="not_found", timings={"trial": 0.01})
    return trials.with_extras(record, {"trial_id": entry.id, "index": entry.index}, {})


def test_a_killed_batch_resumes_without_redoing_trials(tmp_path: Path, monkeypatch):
    ran: list[str] = []

    def dies_after_first(entry, options, detector):
        if ran:
            raise KeyboardInterrupt  # the batch is killed during its second trial
        ran.append(entry.id)
        return fake_trial(entry, options, detector)

    spec = write_spec(tmp_path / "batch.jsonl", [dict(r, id=f"t{i}") for i, r in
                                                  enumerate(QUICK)])
    out = tmp_path / "out"
    args = ["--spec", str(spec), "--out", str(out), "--detector", "oracle"]
    monkeypatch.setattr(trials, "run_trial", dies_after_first)
    assert main(args) == 130
    assert [r["trial_id"] for r in lines_of(out / "trials.jsonl")] == ["t0"]
    with (out / "trials.jsonl").open("a") as f:
        f.write('{"command": "torn')  # killed mid-write
    again: list[str] = []
    monkeypatch.setattr(trials, "run_trial",
                        lambda e, o, d: again.append(e.id) or fake_trial(e, o, d))
    assert main(args) == 0
    assert again == ["t1", "t2"]
    ids = [r["trial_id"] for r in summary.read_records(out / "trials.jsonl")]
    assert ids == ["t0", "t1", "t2"] and len(set(ids)) == 3


def test_retry_errors_reruns_only_error_records(tmp_path: Path, monkeypatch):
    spec = write_spec(tmp_path / "batch.jsonl", QUICK[:2], ('{"text": 3}',))
    out = tmp_path / "out"
    monkeypatch.setattr(trials, "run_trial", fake_trial)
    entries = trials.prepare(out, spec.read_text().splitlines(), "batch")
    options = RunOptions(out, detector="oracle")
    first = run_batch(entries, options, progress=False)
    assert [r.outcome for r in first] == ["not_found", "not_found", "error"]
    again: list[str] = []
    monkeypatch.setattr(trials, "run_trial",
                        lambda e, o, d: again.append(e.id) or trials.error_record(e, "still"))
    run_batch(entries, options, retry_errors=True, progress=False)
    assert again == ["0002"]


def test_a_directory_of_another_batch_is_refused(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(trials, "run_trial", fake_trial)
    out = tmp_path / "out"
    assert main(["--experiment", "single", "--out", str(out), "--detector", "oracle",
                 "--limit", "1"]) == 0
    with pytest.raises(SpecError, match="another batch"):
        trials.prepare(out, trials.spec_lines(experiment_specs("single", seed=1)), "single")
    assert main(["--experiment", "single", "--seed", "1", "--out", str(out),
                 "--detector", "oracle"]) == 2
    # the same batch, extended (more lines appended to a spec file), resumes
    lines = (out / "spec.jsonl").read_text().splitlines()
    assert len(trials.prepare(out, lines, "single")) == 120


# ---------------------------------------------------------------- spec lines
GOOD = {"text": "pass me the pliers", "objects": ["pliers", "cup"], "seed": 3}


@pytest.mark.parametrize("line, message", [
    ("{not json", "bad JSON"),
    ("[1, 2]", "JSON object"),
    (json.dumps(dict(GOOD, colour="red")), "unknown keys \\['colour'\\]"),
    (json.dumps(dict(GOOD, objects=["pliers", "dragon"])), "unknown category 'dragon'"),
    (json.dumps(dict(GOOD, target="unicorn")), "unknown category 'unicorn'"),
    (json.dumps(dict(GOOD, voice="hal-9000")), "unknown voice 'hal-9000'"),
    (json.dumps(dict(GOOD, text="")), "'text'"),
    (json.dumps(dict(GOOD, seed="3")), "'seed' must be an integer"),
    (json.dumps(dict(GOOD, scene="kitchen")), "unknown scene kind"),
    (json.dumps(dict(GOOD, arrangement="stacked")), "unknown arrangement"),
    (json.dumps(dict(GOOD, target="cup")), "does not name the target 'cup'"),
    (json.dumps(dict(GOOD, target=None)), "names \\['pliers'\\]"),
    (json.dumps({"text": "pass me the pliers", "target": None}), "needs 'objects'"),
    (json.dumps(dict(GOOD, snr_db=10)), "needs a 'voice'"),
    (json.dumps(dict(GOOD, id="../escape")), "id '../escape'"),
    (json.dumps(dict(GOOD, scene="single")), "single-object scene"),
])
def test_bad_spec_lines_are_named_by_line(line: str, message: str):
    entries = parse_lines([json.dumps(GOOD), "", line], source="batch.jsonl")
    assert entries[0].spec is not None and entries[0].error is None
    bad = entries[1]
    assert bad.spec is None and bad.error.startswith("batch.jsonl line 3: ")
    assert re.search(message, bad.error), bad.error


def test_bad_line_becomes_an_error_record_and_the_batch_goes_on(tmp_path: Path, capsys,
                                                               monkeypatch):
    monkeypatch.setattr(trials, "run_trial", fake_trial)
    spec = write_spec(tmp_path / "batch.jsonl", [GOOD], ('{"text": "pass me the pliers", '
                                                          '"voice": "nobody"}', "{oops"))
    out = tmp_path / "out"
    assert main(["--spec", str(spec), "--out", str(out), "--detector", "oracle"]) == 1
    err = capsys.readouterr().err
    assert "line 2: unknown voice 'nobody'" in err and "line 3: bad JSON" in err
    assert "2 of the batch's 3 trial(s) errored" in err
    records = lines_of(out / "trials.jsonl")
    assert [r["outcome"] for r in records] == ["not_found", "error", "error"]
    assert records[1]["command"] == "pass me the pliers" and records[1]["bad_spec"]
    assert "line 2" in records[1]["error"] and "line 3" in records[2]["error"]
    assert "## Errors" in (out / "summary.md").read_text()


def test_spec_defaults_and_round_trip():
    spec = spec_from_dict({"text": "Could you hand me the pair of pliers?"})
    assert spec.target == "pliers" and spec.scene == "clutter" and spec.seed == 0
    assert spec.voice is None and spec.objects is None and not spec.unseen
    assert spec_from_dict(spec.to_dict()) == spec
    config = spec_from_dict(dict(GOOD, scene="clutter")).scene_config()
    assert config.n_objects == 2 and config.target == "pliers"


# ---------------------------------------------------------------- experiments
def test_single_experiment():
    specs = experiment_specs("single")
    assert len(specs) == 120 and len({s.id for s in specs}) == 120
    test_texts = {t.fill(a) for t in templates("test") for names in registry_aliases().values()
                  for a in names}
    for obj in TEST_OBJECTS:
        mine = [s for s in specs if s.objects == (obj,)]
        named = [s for s in mine if s.target == obj]
        other = [s for s in mine if s.target is None]
        assert len(named) == 10 and len(other) == 5
        assert all(mentions(s.text, registry_aliases()) == [obj] for s in named)
        assert all(obj not in mentions(s.text, registry_aliases()) for s in other)
        if len(registry_aliases()[obj]) > 1:  # aliases vary
            assert len({a for s in named for a in registry_aliases()[obj]
                        if a in s.text.lower()}) > 1
    assert all(s.text in test_texts for s in specs)
    assert all(s.unseen and s.scene == "single" and s.experiment == "single" for s in specs)


def test_multi_experiment():
    specs = experiment_specs("multi")
    assert len(specs) == 80 and len({s.id for s in specs}) == 80
    for obj in TEST_OBJECTS:
        mine = [s for s in specs if s.target == obj]
        assert Counter(s.arrangement for s in mine) == {"on_top": 5, "covered": 5}
        assert all(len(set(s.objects)) == 5 and s.objects[0] == obj for s in mine)
        lead = {"on_top": SUPPORTS, "covered": COVERS}
        assert all(s.objects[1] in lead[s.arrangement] for s in mine)
        assert not any(s.objects[1] in NOT_COVERING.get(obj, ())
                       for s in mine if s.arrangement == "covered")
    assert all(s.unseen and s.scene == "multi" and s.voice is None for s in specs)


@pytest.mark.parametrize("cover", [c for c in COVERS
                                   if c not in NOT_COVERING["apple"]])
def test_every_cover_left_for_the_apple_settles_over_it(cover: str):
    from objects.scene import SceneConfig, build_scene
    from robots.sim import Sim

    config = SceneConfig(kind="multi", objects=("apple", cover), n_objects=2, target="apple",
                         split="unseen", arrangement="covered")
    with Sim() as sim:
        scene = build_scene(sim, np.random.default_rng(0), config, max_attempts=12)
    assert [o.category for o in scene.objects][:2] == ["apple", cover]


def test_voice_experiment():
    specs = experiment_specs("voice")
    assert len(specs) == 33 and len({s.id for s in specs}) == 33
    assert Counter(s.arrangement for s in specs) == {"scatter": 17, "covered": 16}
    voices = [s.voice for s in specs]
    assert all(v in VOICES for v in voices)
    assert all(v in PIPER_VOICES for v in voices[::2])
    assert all(v in ESPEAK_VOICES for v in voices[1::2])
    added = ("please", "on the table", "could you")
    assert all(any(w in s.text for w in added) for s in specs)
    assert all(any(w in s.text for s in specs) for w in added)
    assert all(mentions(s.text, registry_aliases()) == [s.target] for s in specs)
    assert set(TEST_OBJECTS) == {s.target for s in specs}
    assert all(s.unseen and s.scene == "multi" and s.snr_db is not None for s in specs)


@pytest.mark.parametrize("name", list(experiments.EXPERIMENTS))
def test_experiments_are_deterministic_and_valid_spec_lines(name: str):
    specs = experiment_specs(name, seed=5)
    assert specs == experiment_specs(name, seed=5)
    assert specs != experiment_specs(name, seed=6)
    assert [e.spec for e in parse_lines(trials.spec_lines(specs))] == specs


def test_unknown_experiment():
    with pytest.raises(SpecError, match="unknown experiment 'dual'"):
        experiment_specs("dual")


# ---------------------------------------------------------------- summary
def made_record(trial_id: str, experiment: str, target: str | None, objects: list[str],
                grasp: bool, execution: bool | None = None, handover: bool | None = None,
                arrangement: str = "scatter", voice: bool | None = None,
                refused: bool = False) -> dict:
    outcome = "handed_over" if handover else "not_found" if refused or not grasp and \
        execution is None else "grasp_failed"
    return {"trial_id": trial_id, "experiment": experiment, "command": "c",
            "transcript": "c" if voice is not None else None, "target": target, "seed": 0,
            "objects": objects, "grasps": [] if refused else [dict(x=1, y=1, theta=0, w=1, h=1,
                                                                   score=1)],
            "stages": {"voice": voice, "grasp_detection": grasp, "execution": execution,
                       "handover": handover},
            "outcome": outcome, "error": None, "timings": {"trial": 2.0}, "tool": "cgnet",
            "arrangement": arrangement}


def hand_made(multi: bool = False) -> list[dict]:
    rows = []
    for i in range(10):  # apple named: 9 grasps, 8 executions, 7 handovers
        rows.append(made_record(f"a{i}", "single", "apple", ["apple"], i < 9,
                                i < 8 if i < 9 else None, i < 7 if i < 9 else None))
    for i in range(5):  # apple, another object named: 4 refused
        rows.append(made_record(f"ao{i}", "single", None, ["apple"], i < 4, None, None,
                                refused=i < 4))
    for i in range(10):  # pliers named: all handed over
        rows.append(made_record(f"p{i}", "single", "pliers", ["pliers"], True, True, True))
    for i in range(4):  # voice: 2 visible (1 exact), 2 covered (both exact, 1 handed over)
        covered = i >= 2
        rows.append(made_record(f"v{i}", "voice", "tape", ["tape", "cup"], True, True,
                                i == 0 or i == 3, "covered" if covered else "scatter",
                                voice=i != 1))
    if multi:  # wrench: 4 of 5 on top, 2 of 5 covered picked up
        for i in range(10):
            arrangement = "on_top" if i < 5 else "covered"
            rows.append(made_record(f"m{i}", "multi", "wrench", ["wrench"] * 5, True,
                                    i < 4 or 5 <= i < 7, i < 4, arrangement))
    return rows


def test_summary_renders_paper_tables_from_records(tmp_path: Path):
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in hand_made()))
    assert main(["--summarize", str(tmp_path)]) == 0
    text = (tmp_path / "summary.md").read_text()
    assert "| grasp detection, naming it | 9/10 | 10/10 | 9.50/10 | 9.86/10 |" in text
    assert "| execution, naming it | 8/10 | 10/10 | 9.00/10 | 9.25/10 |" in text
    assert "| handover, naming it | 7/10 | 10/10 | 8.50/10 | - |" in text
    assert "| refused, naming another object | 4/5 | - | 4.00/5 | - |" in text
    assert "|  | apple | pliers | mean | paper (CGNet) |" in text
    assert "|  | all (of 4) | visible (of 2) | covered (of 2) | paper (CGNet) |" in text
    assert "| speech exact | 3/4 | 1/2 | 2/2 | 19/33 |" in text
    assert "| handover | 2/4 | 1/2 | 1/2 | - |" in text
    assert "- trials: 29" in text and "cgnet (29)" in text and "2.0 s" in text
    assert "| handed_over | 17 | 2 | 19 |" in text
    assert (tmp_path / "summary.png").stat().st_size > 1000


def test_summary_multi_table_by_arrangement():
    text = summary.render(hand_made(multi=True))
    assert "| execution | 6/10 | 6.00/10 | 7.50/10 |" in text
    assert "| execution, on top | 4/5 | 4.00/5 | - |" in text
    assert "| execution, covered | 2/5 | 2.00/5 | - |" in text


def test_summary_adds_the_cascades_object_retrieval():
    rows = [dict(r, tool="ret-gr", retrieval_correct=i < 7) for i, r in
            enumerate(hand_made()[:10])]
    text = summary.render(rows)
    assert "| object retrieval, naming it | 7/10 | 7.00/10 | - |" in text
    assert "object retrieval" not in summary.render(hand_made()[:10])


def test_compare_puts_each_detector_in_the_papers_columns(tmp_path: Path):
    cascade, ours = tmp_path / "ret", tmp_path / "cg"
    for d, rows in ((cascade, [dict(r, tool="ret-gr", retrieval_correct=i < 6)
                               for i, r in enumerate(hand_made()[:15])]),
                    (ours, hand_made()[:15])):
        d.mkdir()
        (d / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["--compare", str(ours), str(cascade), "--out", str(tmp_path / "c")]) == 0
    text = (tmp_path / "c" / "comparison.md").read_text()
    assert ("|  | Cascade Obj | Cascade Grp | Cascade Exe | CGNet Grp | CGNet Exe |" in text)
    assert "| apple | 6/10 | 9/10 | 8/10 | 9/10 | 8/10 |" in text
    assert "| mean | 6.00/10 | 9.00/10 | 8.00/10 | 9.00/10 | 8.00/10 |" in text
    assert "Refused, commands naming an absent object: Cascade 4/5, CGNet 4/5." in text
    assert main(["--compare", str(tmp_path), "--out", str(tmp_path / "c")]) == 2


def test_summary_counts_a_retried_trial_once(tmp_path: Path):
    rows = hand_made()[:2]
    failed = dict(rows[0], outcome="error", error="boom")
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n"
                                                   for r in [failed, *rows]))
    records = summary.read_records(tmp_path / "trials.jsonl")
    assert len(records) == 2 and records[0]["outcome"] != "error"


def test_summarize_without_records_fails_clearly(tmp_path: Path, capsys):
    assert main(["--summarize", str(tmp_path)]) == 2
    assert "no trials.jsonl" in capsys.readouterr().err


def test_summary_does_not_count_a_wrong_object_handed_over():
    right = made_record("w0", "multi", "wrench", ["wrench"] * 5, True, True, True, "on_top")
    wrong = made_record("w1", "multi", "wrench", ["wrench"] * 5, False, True, True, "on_top")
    wrong["grasped_object"] = "cup"
    right["grasped_object"] = "wrench"
    assert summary.count([right, wrong], "execution") == (1, 2)
    assert summary.count([right, wrong], "handover") == (1, 2)


def test_nudge_top_is_a_batch_option_kept_in_each_record(tmp_path: Path):
    with pytest.raises(SystemExit):
        trials.parse_args(["--experiment", "multi", "--out", str(tmp_path), "--nudge-top", "-1"])
    args = trials.parse_args(["--experiment", "multi", "--out", str(tmp_path), "--nudge-top", "0"])
    assert args.nudge_top == 0
    assert trials.parse_args(["--experiment", "multi", "--out", "x"]).nudge_top == NUDGE_TOP
    spec = spec_from_dict(QUICK[1])  # the apple asked for, a banana on the table
    record = run_trial(SpecEntry(0, "absent", spec), RunOptions(tmp_path, nudge_top=0),
                       OracleDetector())
    assert record.outcome == "not_found" and record.extra["nudge_top"] == 0
