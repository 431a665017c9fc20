"""Bad input to the demo's command lines (demo.run, demo.oracle, demo.trials,
objects.gallery): a clear message and exit status 2 before any work, never a traceback,
nothing lost; a recording with no speech is heard as nothing; a command naming two objects
says which it took; a batch says how many trials errored (exit 1), resumes after SIGTERM
(exit 143) and repairs a torn last record."""

from __future__ import annotations

import ast
import json
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from demo import cli, hearing, oracle, run, trials
from demo.detectors import FixedDetector
from demo.experiments import SpecEntry
from demo.record import TrialRecord
from demo.session import DemoSession
from demo.speech import Transcript, only_filler, save_wav
from demo.speech.vad import holds_speech
from demo.summary import read_records
from demo.trials import RunOptions
from objects import gallery
from objects.scene import SceneConfig

ROOT = Path(__file__).resolve().parents[1]
SPEC = [{"text": "pass me the pliers", "objects": ["pliers"], "scene": "single", "seed": 1,
         "id": "t0"},
        {"text": "hand me the apple", "objects": ["banana"], "target": None,
         "scene": "single", "seed": 2, "id": "t1"},
        {"text": "give me the wrench", "objects": ["tape"], "target": None,
         "scene": "single", "seed": 3, "id": "t2"}]


def write_spec(path: Path, rows: list, extra: tuple[str, ...] = ()) -> Path:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows)
                    + "".join(line + "\n" for line in extra))
    return path


REAL_RUN_TRIAL = trials.run_trial


def fake_trial(entry: SpecEntry, options: RunOptions, detector) -> TrialRecord:
    """A record without a simulation (the batch machinery alone)."""
    if entry.spec is None:
        return REAL_RUN_TRIAL(entry, options, detector)  # a bad line: no simulation
    spec = entry.spec
    record = TrialRecord(command=spec.text, transcript=None, target=spec.target,
                         seed=spec.seed, objects=spec.objects or (), grasps=(),
                         stages={"grasp_detection": spec.target is None},
                         outcome="not_found", timings={"trial": 0.01})
    return trials.with_extras(record, {"trial_id": entry.id, "index": entry.index}, {})


@pytest.fixture
def no_work(monkeypatch):
    """Any detector, scene, batch or picture started fails the test: bad input must be
    refused before any of them."""

    def started(*a, **k):
        raise AssertionError("work started on bad input")

    for module, name in ((run, "CGNetDetector"), (run, "OracleDetector"),
                         (run, "DemoSession"), (oracle, "DemoSession"),
                         (trials, "run_batch"), (trials, "prepare"),
                         (gallery, "category_tile")):
        monkeypatch.setattr(module, name, started)


@pytest.fixture
def unwritable(tmp_path: Path) -> Path:
    """A directory no file can be made in (permission bits; as root, which ignores them,
    a read-only system directory)."""
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        try:
            with tempfile.NamedTemporaryFile(dir=locked):
                pass
        except OSError:
            yield locked
            return
    finally:
        locked.chmod(0o700)
    for place in (Path("/sys"), Path("/proc")):
        if place.is_dir():
            try:
                with tempfile.NamedTemporaryFile(dir=place):
                    pass
            except OSError:
                yield place
                return
    pytest.skip("no unwritable directory here")


def refused(main, argv: list[str], capsys) -> str:
    """argparse's exit status 2 for ``argv``; its message."""
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "error:" in err and "Traceback" not in err
    return err


# ---------------------------------------------------------------- numbers
@pytest.mark.parametrize("main, argv, message", [
    (run.main, ["--text", "pass me the apple", "--seed", "-3"], "below 0"),
    (run.main, ["--text", "pass me the apple", "--seed", "three"], "not a whole number"),
    (run.main, ["--text", "pass me the apple", "--nudge-top", "-1"], "below 0"),
    (run.main, ["--mic", "--seconds", "0"], "above 0"),
    (run.main, ["--mic", "--seconds", "nan"], "above 0"),
    (oracle.main, ["--target", "pliers", "--seed", "-3"], "below 0"),
    (trials.main, ["--experiment", "single", "--out", "{tmp}/b", "--seed", "-3"], "below 0"),
    (trials.main, ["--experiment", "single", "--out", "{tmp}/b", "--workers", "0"], "below 1"),
    (trials.main, ["--experiment", "single", "--out", "{tmp}/b", "--limit", "-1"], "below 0"),
    (trials.main, ["--experiment", "single", "--out", "{tmp}/b", "--nudge-top", "-2"],
     "below 0"),
    (gallery.main, ["--out", "{tmp}/g", "--seed", "-3"], "below 0"),
    (gallery.main, ["--out", "{tmp}/g", "--scenes", "-1"], "below 0"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_a_number_out_of_range_is_refused_before_any_work(main, argv, message, tmp_path,
                                                          capsys, no_work):
    err = refused(main, [a.format(tmp=tmp_path) for a in argv], capsys)
    assert message in err


# ---------------------------------------------------------------- object names
@pytest.mark.parametrize("main, argv, message", [
    (oracle.main, ["--target", "scissors"], "unknown object category 'scissors'"),
    (run.main, ["--text", "pass me the pliers", "--target", "scissors"],
     "unknown object category 'scissors'"),
    (run.main, ["--text", "pass me the pliers", "--objects", "apple,scissors"],
     "unknown object category 'scissors'"),
    (run.main, ["--text", "pass me the pliers", "--objects", ",,"], "names no object"),
    (run.main, ["--text", "pass me the pliers", "--objects", ""], "names no object"),
    (run.main, ["--text", "pass me the pliers", "--objects", "apple,,cup"], "empty name"),
    (oracle.main, ["--target", "pliers", "--objects", ",,"], "names no object"),
    (run.main, ["--text", "pass me the pliers", "--scene", "single", "--objects",
                "apple,cup"], "single-object scene"),
    (oracle.main, ["--target", "pliers", "--objects", "apple"], "single-object scene"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_an_unknown_or_empty_object_name_is_refused_before_any_work(main, argv, message,
                                                                    capsys, no_work):
    assert message in refused(main, argv, capsys)


def test_object_names_and_aliases_are_read_as_categories():
    assert cli.categories(" apple , roll of tape ") == ("apple", "tape")
    assert cli.category("Pliers") == "pliers"


# ---------------------------------------------------------------- output paths
def _paths(tmp_path: Path, unwritable: Path) -> dict[str, tuple[str, str]]:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    (tmp_path / "a_dir").mkdir()
    return {"out is a file": (str(a_file), "is a file, not a directory"),
            "out under a file": (str(a_file / "out"), "is a file, not a directory"),
            "out unwritable": (str(unwritable / "out"), "cannot be written"),
            "out an unwritable dir": (str(unwritable), "cannot be written"),
            "json is a dir": (str(tmp_path / "a_dir"), "is a directory"),
            "json under a file": (str(a_file / "r.json"), "is a file, not a directory"),
            "json unwritable": (str(unwritable / "r.json"), "cannot be written")}


@pytest.mark.parametrize("case", ["out is a file", "out under a file", "out unwritable",
                                  "out an unwritable dir"])
@pytest.mark.parametrize("tool", ["demo.run", "demo.trials", "objects.gallery"])
def test_an_output_directory_that_cannot_be_written_is_refused_before_any_work(
        case, tool, tmp_path, unwritable, capsys, no_work):
    path, message = _paths(tmp_path, unwritable)[case]
    main, argv = {"demo.run": (run.main, ["--text", "pass me the pliers", "--out", path]),
                  "demo.trials": (trials.main, ["--experiment", "single", "--out", path]),
                  "objects.gallery": (gallery.main, ["--out", path])}[tool]
    assert message in refused(main, argv, capsys)


@pytest.mark.parametrize("case", ["json is a dir", "json under a file", "json unwritable"])
@pytest.mark.parametrize("tool", ["demo.run", "demo.oracle"])
def test_a_json_path_that_cannot_be_written_is_refused_before_any_work(
        case, tool, tmp_path, unwritable, capsys, no_work):
    path, message = _paths(tmp_path, unwritable)[case]
    main, argv = {"demo.run": (run.main, ["--text", "pass me the pliers", "--json", path]),
                  "demo.oracle": (oracle.main, ["--target", "pliers", "--json", path])}[tool]
    assert message in refused(main, argv, capsys)


def test_writable_output_paths_pass_and_are_not_made_by_the_check(tmp_path: Path):
    assert cli.check_output_dir(tmp_path / "new" / "dir") == tmp_path / "new" / "dir"
    assert cli.check_output_file(tmp_path / "new" / "r.json") == tmp_path / "new" / "r.json"
    assert not (tmp_path / "new").exists() and os.listdir(tmp_path) == []


def test_outputs_that_fail_after_the_trial_keep_the_record(tmp_path: Path, capsys,
                                                          monkeypatch):
    """Checked up front, a path can still fail at the end (a full disk): the record is
    printed, and the run says what was not written."""
    args = run.parse_args(["--text", "pass me the pliers", "--json",
                           str(tmp_path / "r.json")])

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(run, "write_record", full)
    with DemoSession(SceneConfig("single", objects=("apple",)), seed=0,
                     report=None) as session:
        with pytest.raises(run.OutputLost, match="No space left"):
            run.serve_once(session, FixedDetector([]), "pass me the pliers", run.Heard(),
                           args)
    printed = capsys.readouterr().out
    assert json.loads(printed[printed.index("{"):])["command"] == "pass me the pliers"


# ---------------------------------------------------------------- the checkpoint
def test_a_text_file_as_checkpoint_is_not_a_checkpoint(tmp_path: Path, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("these are not weights\n")
    assert run.main(["--text", "pass me the apple", "--checkpoint", str(text)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "not a CGNet checkpoint" in err
    assert "cannot be read safely" in err and "weights_only" not in err
    assert "Traceback" not in err


@pytest.mark.parametrize("content", ["pickle", "empty"])
def test_an_unsafe_or_empty_checkpoint_never_suggests_weights_only_false(tmp_path: Path,
                                                                         content: str):
    from cgnet.checkpoint import CheckpointError, read_checkpoint

    path = tmp_path / "model.pt"
    path.write_bytes(pickle.dumps({"a": Path}) if content == "pickle" else b"")
    with pytest.raises(CheckpointError) as e:
        read_checkpoint(path)
    message = str(e.value)
    assert "not a CGNet checkpoint" in message and "weights_only" not in message
    assert ("never unpickled" if content == "pickle" else "empty") in message


def test_a_missing_checkpoint_is_named(tmp_path: Path, capsys):
    assert run.main(["--text", "pass me the apple", "--checkpoint",
                     str(tmp_path / "absent.pt")]) == 2
    assert "no checkpoint at" in capsys.readouterr().err


# ---------------------------------------------------------------- commands
def test_an_empty_command_is_refused_for_the_oracle_too(capsys, monkeypatch):
    monkeypatch.setattr(run, "DemoSession", lambda *a, **k: pytest.fail("a scene was built"))
    assert run.main(["--oracle", "--text", "  "]) == 2
    assert "the command is empty" in capsys.readouterr().err


def test_a_command_of_unknown_words_is_refused(capsys, monkeypatch):
    monkeypatch.setattr(run, "DemoSession", lambda *a, **k: pytest.fail("a scene was built"))
    assert run.main(["--text", "blorp zzxq"]) == 2
    assert "no word of 'blorp zzxq' is known" in capsys.readouterr().err


@pytest.mark.parametrize("named, on_table, target, line", [
    (["remote controller", "tape"], ["tape", "apple"], "tape",
     "the command names the remote controller and the tape; the tape is on the table: "
     "taking it"),
    (["remote controller", "tape"], ["apple"], None,
     "the command names the remote controller and the tape; neither is on the table "
     "(on the table: apple)"),
    (["remote controller", "tape"], ["tape", "remote controller"], "remote controller",
     "both are on the table: taking the remote controller (named first)"),
    (["apple", "cup", "pen"], ["pen", "cup", "apple"], "apple",
     "names the apple, the cup and the pen; all 3 are on the table: taking the apple"),
    (["apple", "cup", "pen"], ["pen", "cup"], "cup", "2 of them are on the table: taking "
     "the cup (named first)"),
    (["apple", "cup", "pen"], ["wrench"], None, "none of them is on the table"),
    (["pliers"], ["apple", "cup"], None,
     "the pliers is not on the table (on the table: apple, cup)"),
    (["pliers"], ["pliers"], "pliers", None),
    ([], ["pliers"], None, None),
])
def test_a_command_naming_several_objects_says_which_it_took(named, on_table, target, line):
    got, said = run.choose_target(named, on_table)
    assert got == target
    assert (said is None) if line is None else (line in said)


def test_two_objects_heard_one_on_the_table_is_said(tmp_path: Path, capsys):
    """"give me the roll of tape" heard as "give me the remote on tape": the tape alone is
    there, and the run says it takes the tape before the detector answers."""
    args = run.parse_args(["--text", "x", "--json", str(tmp_path / "r.json")])
    with DemoSession(SceneConfig("single", objects=("tape",)), seed=0,
                     report=print) as session:
        record = run.serve_once(session, FixedDetector([]), "give me the remote on tape",
                                run.Heard(), args)
    printed = capsys.readouterr().out
    assert ("the command names the remote controller and the tape; the tape is on the "
            "table: taking it") in printed
    assert printed.index("taking it") < printed.index("grasp detection")
    assert record.target == "tape" and record.extra["named"] == ["remote controller", "tape"]
    assert json.loads((tmp_path / "r.json").read_text())["named"] == [
        "remote controller", "tape"]


def test_two_objects_heard_neither_on_the_table_is_said(tmp_path: Path, capsys):
    out = tmp_path / "demo"
    assert run.main(["--oracle", "--text", "give me the remote on tape", "--scene", "single",
                     "--objects", "apple", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert ("the command names the remote controller and the tape; neither is on the "
            "table (on the table: apple)") in printed
    record = json.loads((out / "trial.json").read_text())
    assert record["outcome"] == "not_found" and record["target"] is None


# ---------------------------------------------------------------- speech
class Hears:
    """A recogniser that writes ``text`` whatever it is given (whisper on silence)."""

    engine = "whisper"

    def __init__(self, text: str) -> None:
        self.text, self.asked = text, 0

    def transcribe(self, audio, rate):
        self.asked += 1
        return Transcript(self.text, self.engine, 0.01, None)


def _wav(path: Path, seconds: float, level: float, tone: bool = False) -> Path:
    rate = 16000
    t = np.arange(int(seconds * rate)) / rate
    audio = (level * np.sin(2 * np.pi * 220 * t) if tone else
             level * np.random.default_rng(0).standard_normal(len(t)))
    return save_wav(path, audio.astype(np.float32), rate)


@pytest.mark.parametrize("seconds, level", [(60.0, 0.0), (5.0, 0.001)],
                         ids=["60 s of silence", "low hiss"])
@pytest.mark.parametrize("transcript", ["you you", "Thank you.", "Pass me the pliers."])
def test_a_recording_with_no_speech_is_heard_as_nothing(seconds, level, transcript,
                                                        tmp_path, capsys, monkeypatch):
    """Whatever a recogniser would write for it, a recording with no speech is not a
    command: the recogniser is not asked, no scene is built."""
    recogniser = Hears(transcript)
    monkeypatch.setattr(hearing, "transcriber", lambda *a, **k: recogniser)
    monkeypatch.setattr(run, "DemoSession", lambda *a, **k: pytest.fail("a scene was built"))
    wav = _wav(tmp_path / "quiet.wav", seconds, level)
    assert run.main(["--oracle", "--voice", str(wav)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: heard nothing in") and "hold no speech" in err
    assert recogniser.asked == 0


@pytest.mark.parametrize("transcript", ["you you", "Thank you.", "", "Um, thanks for watching!"])
def test_only_filler_from_a_recording_is_heard_as_nothing(transcript, tmp_path, capsys,
                                                          monkeypatch):
    recogniser = Hears(transcript)
    monkeypatch.setattr(hearing, "transcriber", lambda *a, **k: recogniser)
    monkeypatch.setattr(run, "DemoSession", lambda *a, **k: pytest.fail("a scene was built"))
    wav = _wav(tmp_path / "hum.wav", 2.0, 0.2, tone=True)
    assert run.main(["--oracle", "--voice", str(wav)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: heard nothing in") and "wrote only" in err
    assert recogniser.asked == 1


def test_filler_and_speech_energy():
    for text in ("", "you", "you you", "Thank you.", "Thanks for watching!", "uh, um"):
        assert only_filler(text), text
    for text in ("pass me the pliers", "you pass me the cup", "thank you, the apple"):
        assert not only_filler(text), text
    rng = np.random.default_rng(0)
    assert not holds_speech(np.zeros(16000 * 60, np.float32), 16000)
    assert not holds_speech(np.full(16000, 0.3, np.float32), 16000)  # DC offset: no sound
    assert not holds_speech((0.001 * rng.standard_normal(16000)).astype(np.float32), 16000)
    assert holds_speech((0.1 * rng.standard_normal(16000)).astype(np.float32), 16000)


def test_a_broken_wav_is_named(tmp_path: Path, capsys):
    wav = tmp_path / "broken.wav"
    wav.write_bytes(b"RIFF\x00\x00not a wav at all")
    assert run.main(["--voice", str(wav), "--oracle"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "broken.wav" in err and "not a WAV file" in err


def test_a_missing_speech_model_is_named_before_the_audio(tmp_path: Path, capsys,
                                                          monkeypatch):
    pytest.importorskip("vosk")
    monkeypatch.delenv("VOSK_MODEL_PATH", raising=False)
    wav = _wav(tmp_path / "silence.wav", 1.0, 0.0)
    assert run.main(["--voice", str(wav), "--stt", "vosk", "--oracle"]) == 2
    err = capsys.readouterr().err
    assert "no vosk model configured" in err and "heard nothing" not in err


# ---------------------------------------------------------------- batches
def test_a_batch_with_errored_trials_exits_1_after_the_summary(tmp_path: Path, capsys,
                                                               monkeypatch):
    monkeypatch.setattr(trials, "run_trial", fake_trial)
    spec = write_spec(tmp_path / "batch.jsonl", SPEC[:2], ("{oops",))
    out = tmp_path / "out"
    args = ["--spec", str(spec), "--out", str(out), "--detector", "oracle"]
    assert trials.main(args) == 1
    err = capsys.readouterr().err
    assert "error: 1 of the batch's 3 trial(s) errored" in err and "--retry-errors" in err
    assert (out / "summary.md").is_file() and "## Errors" in (out / "summary.md").read_text()
    assert trials.main(args) == 1  # resumed with nothing to do: still not a clean batch
    assert trials.main([*args, "--limit", "2"]) == 0  # the errored trial is not among these


def test_sigterm_mid_batch_says_how_to_resume_and_keeps_the_journal(tmp_path: Path):
    spec = write_spec(tmp_path / "batch.jsonl", SPEC)
    out = tmp_path / "out"
    started = tmp_path / "started"
    script = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from demo import trials\n"
        "from demo.record import TrialRecord\n"
        "def slow(entry, options, detector):\n"
        "    if entry.index >= 1:\n"
        "        Path(sys.argv[1]).write_text(entry.id)\n"
        "        time.sleep(120)\n"
        "    s = entry.spec\n"
        "    r = TrialRecord(command=s.text, transcript=None, target=s.target, seed=s.seed,\n"
        "                    objects=s.objects or (), grasps=(), stages={},\n"
        "                    outcome='not_found')\n"
        "    return trials.with_extras(r, {'trial_id': entry.id, 'index': entry.index}, {})\n"
        "trials.run_trial = slow\n"
        "sys.exit(trials.main(sys.argv[2:]))\n")
    args = ["--spec", str(spec), "--out", str(out), "--detector", "oracle"]
    proc = subprocess.Popen([sys.executable, "-c", script, str(started), *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not started.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert started.exists(), proc.communicate(timeout=10)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert "terminated (SIGTERM)" in err and "run the same command again to resume" in err
    assert "Traceback" not in err
    assert (out / "trials.jsonl").read_text().endswith("\n")
    assert [r["trial_id"] for r in read_records(out / "trials.jsonl")] == ["t0"]
    ran: list[str] = []

    def resumed(entry, options, detector):
        ran.append(entry.id)
        return fake_trial(entry, options, detector)

    with pytest.MonkeyPatch.context() as m:
        m.setattr(trials, "run_trial", resumed)
        assert trials.main(args) == 0
    assert ran == ["t1", "t2"]


def test_sigterm_while_a_record_is_written_stops_after_it(tmp_path: Path, monkeypatch):
    """The record being written when SIGTERM comes is written whole, then the batch stops."""
    path = tmp_path / "trials.jsonl"
    record = fake_trial(SpecEntry(0, "t0", trials.parse_lines([json.dumps(SPEC[0])],
                                                               "b")[0].spec), None, None)
    real_fsync = os.fsync

    def fsync_then_term(fd):
        os.kill(os.getpid(), signal.SIGTERM)
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync_then_term)
    with trials.stop_on_sigterm(), pytest.raises(trials.Terminated):
        trials.append_record(path, record)
    assert [r["trial_id"] for r in read_records(path)] == ["t0"]
    assert path.read_text().endswith("\n")


@pytest.mark.parametrize("torn", ['{"command": "torn', '{"command": "a"}{', "\x00\x00"],
                         ids=["cut", "two halves", "zeros"])
def test_a_torn_last_record_is_dropped_and_its_trial_rerun(torn: str, tmp_path: Path,
                                                           capsys, monkeypatch):
    ran: list[str] = []
    monkeypatch.setattr(trials, "run_trial",
                        lambda e, o, d: ran.append(e.id) or fake_trial(e, o, d))
    spec = write_spec(tmp_path / "batch.jsonl", SPEC[:2])
    out = tmp_path / "out"
    args = ["--spec", str(spec), "--out", str(out), "--detector", "oracle"]
    assert trials.main([*args, "--limit", "1"]) == 0
    with (out / "trials.jsonl").open("a") as f:
        f.write(torn)  # killed while writing t1's record
    ran.clear()
    assert trials.main(args) == 0
    assert "dropped line 2, not a whole record" in capsys.readouterr().err
    assert ran == ["t1"]
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert [json.loads(line)["trial_id"] for line in lines] == ["t0", "t1"]  # all parse


def test_a_spec_file_that_is_missing_is_named(tmp_path: Path, capsys, no_work):
    err = refused(trials.main, ["--spec", str(tmp_path / "absent.jsonl"), "--out",
                                str(tmp_path / "out")], capsys)
    assert "no such file" in err


# ---------------------------------------------------------------- no shell
@pytest.mark.parametrize("module", [
    "demo/run.py", "demo/oracle.py", "demo/cli.py", "demo/trials.py", "demo/experiments.py",
    "demo/summary.py", "demo/hearing.py", "demo/speech/vad.py", "demo/speech/text.py",
    "demo/speech/tts.py", "demo/speech/stt.py", "objects/gallery.py", "cgnet/recipe.py",
    "cgnet/cluster.py", "benchmarks/against.py", "benchmarks/speedup.py"])
def test_user_text_never_reaches_a_shell(module: str):
    tree = ast.parse((ROOT / module).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "shell":
            assert isinstance(node.value, ast.Constant) and node.value.value is False
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            assert (node.value.id, node.attr) not in {("os", "system"), ("os", "popen")}
