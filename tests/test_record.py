"""The trial record: schema checks and JSON round trips."""

from __future__ import annotations

import json

import pytest

from demo.record import OUTCOMES, REQUIRED, STAGES, RecordError, TrialRecord


def make(**over: object) -> TrialRecord:
    base = dict(command="pass me the pliers", transcript=None, target="pliers", seed=3,
                objects=("pliers", "apple"),
                grasps=({"x": 10, "y": 20, "theta": -30, "w": 25, "h": 8, "score": 0.9},),
                stages={"grasp_detection": True, "execution": True, "handover": False},
                outcome="dropped", error=None, timings={"execution": 1.5})
    base.update(over)
    return TrialRecord(**base)


def test_round_trip_through_json() -> None:
    rec = make(tool="oracle", scene="single", chosen_grasp=0, robot_stages={"grasped": True},
               sim_time=12.5)
    d = json.loads(rec.to_json())
    assert set(REQUIRED) <= set(d)
    assert d["stages"] == {"voice": None, "grasp_detection": True, "execution": True,
                           "handover": False}
    assert d["grasps"][0] == {"x": 10.0, "y": 20.0, "theta": -30.0, "w": 25.0, "h": 8.0,
                              "score": 0.9}
    assert TrialRecord.from_dict(d) == rec
    assert TrialRecord.from_json(rec.to_json()) == rec


def test_unknown_keys_survive_a_round_trip() -> None:
    d = make().to_dict()
    d["voice_name"] = "joe"
    rec = TrialRecord.from_dict(d)
    assert rec.extra == {"voice_name": "joe"}
    assert rec.to_dict()["voice_name"] == "joe"


@pytest.mark.parametrize("outcome", OUTCOMES)
def test_every_outcome_is_accepted(outcome: str) -> None:
    assert make(outcome=outcome).success == (outcome == "handed_over")


def test_schema_errors_name_what_is_allowed() -> None:
    with pytest.raises(RecordError, match="handed_over"):
        make(outcome="exploded")
    with pytest.raises(RecordError, match="stages"):
        make(stages={"lift": True})
    with pytest.raises(RecordError, match="true, false or null"):
        make(stages={"voice": "yes"})
    with pytest.raises(RecordError, match="lacks"):
        make(grasps=({"x": 1.0},))
    with pytest.raises(RecordError, match="chosen_grasp"):
        make(chosen_grasp=4)
    d = make().to_dict()
    del d["timings"]
    with pytest.raises(RecordError, match="timings"):
        TrialRecord.from_dict(d)


def test_stages_are_complete() -> None:
    assert tuple(make().stages) == STAGES
