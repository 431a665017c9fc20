"""The trial record (docs/design.md): one frozen type for every tool (oracle, demo, trials).

A record is what one trial did, stage by stage, serialisable to one JSON line.
Required keys (docs/design.md): command, transcript, target, seed, objects,
grasps, stages {voice, grasp_detection, execution, handover}, outcome, error,
timings. The rest describe the scene and the robot's side and may be absent
in older records. Keys this version does not know are kept in ``extra`` and
written back, so a record survives a round trip through an older tool.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from typing import Any

OUTCOMES = ("handed_over", "not_found", "no_grasp", "grasp_failed", "dropped", "unreachable",
            "error")
STAGES = ("voice", "grasp_detection", "execution", "handover")
REQUIRED = ("command", "transcript", "target", "seed", "objects", "grasps", "stages", "outcome",
            "error", "timings")
GRASP_KEYS = ("x", "y", "theta", "w", "h", "score")


class RecordError(ValueError):
    """A record that breaks the schema (unknown outcome or stage, missing key...)."""


@dataclass(frozen=True)
class TrialRecord:
    """One trial.

    command: what was said or typed; transcript: what speech-to-text heard
    (None for typed text); target: the commanded category present in the
    scene (None when absent); objects: the scene's categories; grasps: the
    ranked image grasps ``{x, y, theta, w, h, score}`` [px, px, deg, px, px];
    stages: voice, grasp_detection, execution, handover as True/False, None
    when not applicable or not reached; outcome: one of ``OUTCOMES``;
    error: a message, or None; timings: wall seconds per stage.

    Optional: tool ("oracle", "cgnet", ...), scene kind, arrangement,
    unseen (instances of the unseen split), chosen_grasp (index into
    grasps), gripper_pose ({position [m], yaw [rad], opening [m], top [m], clear,
    nudge: {shift, slide, turn, widen} [m, m, deg, m] or None, executed: the nudged
    image rectangle {x, y, theta, w, h} or None}),
    robot_stages (grasped, lifted, held, at_handover, released), detail (why
    the robot side failed), sim_time [s] (simulated seconds of the trial),
    meshes (the names of the mesh objects on the table, ``objects.meshes``; their
    categories are among ``objects``, "" for a nameless one).
    """

    command: str
    transcript: str | None
    target: str | None
    seed: int
    objects: tuple[str, ...]
    grasps: tuple[dict[str, float | None], ...]
    stages: dict[str, bool | None]
    outcome: str
    error: str | None = None
    timings: dict[str, float] = field(default_factory=dict)
    tool: str | None = None
    scene: str | None = None
    arrangement: str | None = None
    unseen: bool | None = None
    chosen_grasp: int | None = None
    gripper_pose: dict[str, Any] | None = None
    robot_stages: dict[str, bool | None] | None = None
    detail: str | None = None
    sim_time: float | None = None
    meshes: tuple[str, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.outcome not in OUTCOMES:
            raise RecordError(f"unknown outcome {self.outcome!r}; use one of {OUTCOMES}")
        unknown = set(self.stages) - set(STAGES)
        if unknown:
            raise RecordError(f"unknown stages {sorted(unknown)}; stages are {STAGES}")
        stages = {s: self.stages.get(s) for s in STAGES}
        for s, v in stages.items():
            if v is not None and not isinstance(v, bool):
                raise RecordError(f"stage {s!r} must be true, false or null, got {v!r}")
        object.__setattr__(self, "stages", stages)
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "meshes", tuple(self.meshes))
        grasps = []
        for g in self.grasps:
            missing = [k for k in GRASP_KEYS[:5] if k not in g]
            if missing:
                raise RecordError(f"grasp {g} lacks {missing}; a grasp has {GRASP_KEYS}")
            grasps.append({k: (None if g.get(k) is None else float(g[k])) for k in GRASP_KEYS})
        object.__setattr__(self, "grasps", tuple(grasps))
        if self.chosen_grasp is not None and not 0 <= self.chosen_grasp < len(grasps):
            raise RecordError(f"chosen_grasp {self.chosen_grasp} is not an index of the "
                              f"{len(grasps)} grasps")

    @property
    def success(self) -> bool:
        return self.outcome == "handed_over"

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: the fields (extra keys merged in at the top level)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.name == "extra":
                continue
            v = getattr(self, f.name)
            out[f.name] = [dict(g) for g in v] if f.name == "grasps" else (
                list(v) if isinstance(v, tuple) else v)
        out.update(self.extra)
        return out

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, sort_keys=False)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialRecord:
        missing = [k for k in REQUIRED if k not in d]
        if missing:
            raise RecordError(f"record lacks {missing}; required: {REQUIRED}")
        names = {f.name for f in fields(cls)} - {"extra"}
        known = {k: v for k, v in d.items() if k in names}
        extra = {k: v for k, v in d.items() if k not in names}
        return cls(**known, extra=extra)

    @classmethod
    def from_json(cls, text: str) -> TrialRecord:
        return cls.from_dict(json.loads(text))
