"""The oracle trial end to end: every test object handed over, failures named, determinism."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from demo.detectors import FixedDetector
from demo.oracle import main, run_trial
from demo.record import TrialRecord
from objects.grasps import Grasp

TEST_OBJECTS = ("apple", "banana", "wrist developer", "tape", "toothpaste", "wrench", "pliers",
                "screwdriver")


@pytest.mark.slow
@pytest.mark.parametrize("target", TEST_OBJECTS)
def test_each_test_object_alone_is_handed_over(target: str) -> None:
    rec = run_trial(target, seed=0, report=None)
    assert rec.outcome == "handed_over", (rec.detail, rec.error)
    assert rec.stages == {"voice": None, "grasp_detection": True, "execution": True,
                          "handover": True}
    assert all(rec.robot_stages.values())
    assert rec.objects == (target,) and rec.target == target and rec.grasps
    assert rec.timings["execution"] > 0 and rec.sim_time > 10.0


def test_grasp_outside_the_workspace_is_unreachable() -> None:
    far_corner = Grasp(5.0, 5.0, 0.0, 30.0, 10.0)  # the image corner farthest from the robot
    rec = run_trial("apple", seed=1, grasp=far_corner, report=None)
    assert rec.outcome == "unreachable" and rec.error is None
    assert "no IK solution" in rec.detail
    # the given grasp is not on the apple: detection failed, execution never started
    assert rec.stages["grasp_detection"] is False and rec.stages["execution"] is None


def test_grasp_in_empty_space_fails() -> None:
    bare_table = Grasp(300.0, 300.0, 0.0, 30.0, 10.0)  # near the robot, beside the workspace
    rec = run_trial("apple", seed=1, grasp=bare_table, report=None)
    assert rec.outcome == "grasp_failed"
    assert rec.robot_stages["grasped"] is False and rec.stages["execution"] is None


def test_same_seed_same_record() -> None:
    a = run_trial("pliers", seed=7, report=None).to_dict()
    b = run_trial("pliers", seed=7, report=None).to_dict()
    for rec in (a, b):
        rec.pop("timings")
    assert a == b


def test_cli_prints_stages_and_writes_the_record(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "trial.json"
    assert main(["--target", "tape", "--seed", "2", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    for stage in ("scene:", "grasp detection:", "execution:", "handover:", "outcome:"):
        assert stage in printed
    rec = TrialRecord.from_dict(json.loads(out.read_text()))
    assert rec.tool == "oracle" and rec.seed == 2 and rec.command == "pass me the tape"


def test_bad_configuration_raises_before_running() -> None:
    with pytest.raises(ValueError, match="unknown"):
        run_trial("hovercraft", report=None)


def test_pliers_are_grasped_across_both_grips_which_counts_as_on_the_pliers() -> None:
    from demo.session import DemoSession
    from objects.scene import SceneConfig

    config = SceneConfig(kind="single", target="pliers", split="unseen")
    with DemoSession(config, 3, report=None) as session:
        frame = session.capture()
        (body, grasps), = session.ground_truth(frame).items()
        between = [g for g in grasps  # the grip pair: table pixels under the centre
                   if session.sim.name_of(int(frame.seg[int(g.y), int(g.x)])) != body]
        assert between, "no grasp across both grips is visible"
        assert all(session.body_under(frame, g) == body for g in grasps)


def test_a_grasp_matching_the_targets_counts_on_it_with_its_support_under_the_centre() -> None:
    """Pliers lying open on a wallet: a grasp across both handles has the wallet under its
    centre; it matches one of the pliers' ground-truth grasps, so the detection is on the
    pliers, and the record names the object the fingers actually closed on."""
    import dataclasses

    from demo.experiments import multi_specs
    from demo.session import DemoSession
    from objects.grasps import is_correct

    spec = next(s for s in multi_specs(0) if s.id == "multi-pliers-on_top-02")
    with DemoSession(spec.scene_config(), spec.seed, report=None) as session:
        frame = session.capture()
        target = session.scene.target.name
        gts = session.ground_truth(frame)[target]
        shifted = [dataclasses.replace(g, x=g.x + dx, y=g.y + dy)
                   for g in gts for dx in range(-8, 9, 2) for dy in range(-8, 9, 2)]
        straddling = [g for g in shifted if session.body_under(frame, g) not in (target, None)
                      and is_correct(g.as_array(), [t.as_array() for t in gts])]
        assert straddling, "no correct grasp with the support under its centre"

        record = session.serve(spec.text, FixedDetector([straddling[0]]), target=spec.target)
    assert record.stages["grasp_detection"] is True
    assert record.extra["grasp_correct"] is True
    # the fingers close on the pliers' handles and lift the pliers, not the wallet
    assert record.extra["grasped_object"] == "pliers"
    assert record.outcome == "handed_over", record.detail


@pytest.mark.parametrize("nudge_top", [3, 0])
def test_a_grasp_that_does_not_come_down_clear_is_nudged(nudge_top: int) -> None:
    """A wrist developer on a box (multi seed 11): the shipped network's one grasp has a
    fingertip on the box, above the grip. Nudged, the fingers come down clear and the
    developer is handed over; executed as it is (``nudge_top=0``) the grip is empty."""
    from demo.experiments import multi_specs
    from demo.session import DemoSession
    from objects.grasps import Grasp

    spec = next(s for s in multi_specs(11) if s.id == "multi-wrist_developer-on_top-00")
    grasp = Grasp(201.451, 200.809, 75.789, 41.984, 11.983, 0.69)  # the network's
    with DemoSession(spec.scene_config(), spec.seed, report=None,
                     nudge_top=nudge_top) as session:
        record = session.serve(spec.text, FixedDetector([grasp]), target=spec.target)
    pose = record.gripper_pose
    assert record.stages["grasp_detection"] is True and record.chosen_grasp == 0
    if nudge_top:
        assert pose["clear"] and pose["nudge"] is not None
        assert pose["executed"]["x"] != grasp.x or pose["executed"]["theta"] != grasp.theta
        assert record.outcome == "handed_over", record.detail
        assert record.extra["grasped_object"] == "wrist developer"
    else:
        assert not pose["clear"] and pose["nudge"] is None and pose["executed"] is None
        assert record.outcome == "grasp_failed"
