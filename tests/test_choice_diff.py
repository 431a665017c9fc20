"""benchmarks.choice_diff: a batch's records against the current grasp choice."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from benchmarks.choice_diff import diff_batch, main, spec_lines
from demo.experiments import parse_lines
from demo.session import DemoSession, choose_grasp, pose_record

SPEC = {"id": "single-pliers-00", "text": "pass me the pliers", "objects": ["pliers"],
        "target": "pliers", "scene": "single", "seed": 1, "unseen": True}


def batch_of_one(tmp_path: Path) -> tuple[Path, dict]:
    """A batch directory holding one trial whose record has the current choice."""
    entry = parse_lines([json.dumps(SPEC)])[0]
    with DemoSession(entry.spec.scene_config(), entry.spec.seed) as session:
        frame = session.capture()
        grasps = session.ground_truth(frame)[session.scene.target.name][:3]
        choice = choose_grasp(grasps, frame.depth, session.camera)
    record = {"trial_id": SPEC["id"], "outcome": "handed_over", "nudge_top": 3,
              "grasps": [asdict(g) for g in grasps], "chosen_grasp": choice.index,
              "gripper_pose": pose_record(choice, choice.pose.yaw + 3.14159)}
    out = tmp_path / "b1"
    out.mkdir()
    (out / "spec.jsonl").write_text(json.dumps(SPEC) + "\n")
    return out, record


def write_records(out: Path, *records: dict) -> None:
    (out / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


def test_an_unchanged_choice_is_not_listed_a_changed_one_is(tmp_path: Path, capsys) -> None:
    out, record = batch_of_one(tmp_path)
    not_run = {"trial_id": "x", "outcome": "not_found", "grasps": [], "chosen_grasp": None}
    write_records(out, record, not_run)
    res = diff_batch(out, progress=False)
    assert res["compared"] == 1 and res["changed"] == []  # the yaw as executed is not compared
    moved = json.loads(json.dumps(record))
    moved["gripper_pose"]["position"][2] += 0.003
    write_records(out, moved)
    spec_out = tmp_path / "replay.jsonl"
    capsys.readouterr()  # the scene line printed while making the batch
    assert main([str(out), "--spec-out", str(spec_out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["changed"] == 1 and printed["batches"][0]["changed"][0]["id"] == SPEC["id"]
    new = printed["batches"][0]["changed"][0]["new"]
    assert new["position"] == record["gripper_pose"]["position"]
    # the replay spec: the same trial under a prefixed id, a valid spec line
    entries = parse_lines(spec_out.read_text().splitlines())
    assert [e.id for e in entries] == ["b1-single-pliers-00"] and entries[0].error is None
    assert entries[0].spec.text == SPEC["text"] and entries[0].spec.seed == SPEC["seed"]
    assert spec_lines(out, []) == []


def test_not_a_batch_directory_is_a_clear_error(tmp_path: Path, capsys) -> None:
    assert main([str(tmp_path)]) == 2
    assert "not a batch directory" in capsys.readouterr().err
