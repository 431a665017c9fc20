"""benchmarks.detection: a trial's grasp-detection stage without the robot."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.detection import compare, heard, main, verdict
from demo.detectors import FixedDetector, OracleDetector
from demo.experiments import TrialSpec
from objects.grasps import Grasp

PLIERS = TrialSpec(text="pass me the pliers", objects=("pliers",), target="pliers",
                   scene="single", seed=1, id="pliers")
ABSENT = TrialSpec(text="pass me the banana", objects=("pliers",), target=None,
                   scene="single", seed=1, id="absent")
CORNER = Grasp(5.0, 5.0, 0.0, 20.0, 10.0, score=0.9)  # on the table, far from the object


def test_found_refused_wrong_and_accepted() -> None:
    assert verdict(PLIERS, OracleDetector())["verdict"] == "found"
    refused = verdict(ABSENT, OracleDetector())
    assert refused["verdict"] == "refused" and refused["detected"]
    wrong = verdict(PLIERS, FixedDetector([CORNER]))
    assert wrong["verdict"] == "wrong" and not wrong["detected"] and wrong["on"] is None
    accepted = verdict(ABSENT, FixedDetector([CORNER]))
    assert accepted["verdict"] == "accepted" and not accepted["detected"]
    missed = verdict(PLIERS, FixedDetector([]))
    assert missed["verdict"] == "not_found" and not missed["detected"]


def test_compare_counts_agreement_with_a_batch(tmp_path: Path) -> None:
    records = [{"trial_id": "a", "stages": {"grasp_detection": True}},
               {"trial_id": "b", "stages": {"grasp_detection": False}},
               {"trial_id": "c", "stages": {}}]
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    verdicts = [{"id": "a", "detected": True}, {"id": "b", "detected": True},
                {"id": "c", "detected": False}, {"id": "not-run", "detected": True}]
    assert compare(verdicts, tmp_path) == {"batch": str(tmp_path), "trials": 3, "agree": 2,
                                           "differ": ["b"]}


def test_compare_needs_a_batch_dir(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit):
        main(["--compare", str(tmp_path), "--limit", "1"])
    assert "not a batch dir" in capsys.readouterr().err


def test_voice_reads_what_a_batch_heard(tmp_path: Path, capsys) -> None:
    records = [{"trial_id": "pliers", "transcript": "Pass me the players."},
               {"trial_id": "absent", "transcript": None}]  # an error trial: no transcript
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    specs = heard([PLIERS, ABSENT], tmp_path)
    assert [(s.id, s.text, s.target) for s in specs] == [
        ("pliers", "Pass me the players.", "pliers")]
    with pytest.raises(SystemExit):
        main(["--experiment", "voice"])
    assert "voice needs it" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--experiment", "multi", "--transcripts", str(tmp_path)])
    assert "goes with --experiment voice" in capsys.readouterr().err
