"""The pick -> lift -> handover primitive and the stages it judges.

``pick_and_handover``: the primitive, from a top-down ``GraspPose``
(``robots.grasp_pose``). Pre-grasp above, straight descent (it stops where a
fingertip lands on something), close, straight lift, hold 3 s, move to the
``HandoverPose``, hold, release over the ``ReceiverZone``. It moves the robot only
through the ``Motion`` functions and judges each stage only through the ``Sense``
functions it is given, so it runs against fakes in tests; ``robots.sim_adapters``
builds both for the simulated Panda. This module owns those interfaces, the
primitive's parameters (``PickConfig``, ``HandoverPose``, ``ReceiverZone``) and its
result (``ExecutionResult``).

Stages are read from the simulation, never from the plan: grasped = both
fingers touch the object; execution = the object rose >= 0.1 m and is still
held (both fingers) 3 s of simulated time later (the paper's "picked up and
held for 3 seconds"); handover = still held at the handover pose, then after
release it lies inside the receiver zone. "The object" is the one the grasp
was for, or, when after the lift neither finger touches it, the one both touch
(``robots.sim_adapters.SimSense``: the record then names the object really picked).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from robots.grasp_pose import GraspPose
from robots.panda import MAX_OPENING, Unreachable, wrap_angle
from robots.sim import Shape, Sim
from robots.trajectory import TrajectoryError

OUTCOMES = ("handed_over", "unreachable", "grasp_failed", "dropped")

RECEIVER_FLOOR_Z = 0.25  # [m] top of the receiver tray's floor (default)
RIM_MARGIN = 0.005  # [m] an object whose bottom is this near the rim lies on it, not in the tray


@dataclass(frozen=True)
class HandoverPose:
    """Where the object is handed over: the TCP ``position`` [m] in front of the robot at
    a person's chest height (the table top is z = 0, about 0.75 m above the floor),
    gripper pointing down, fingers closing along ``yaw`` [rad] (mod pi). After the
    hold there, the object is lowered straight down until its bottom is at
    ``release_z`` [m] (just above the receiver's floor) and let go; None lets go at
    the pose itself."""

    position: tuple[float, float, float] = (0.35, -0.55, 0.45)
    yaw: float = 0.0
    release_z: float | None = RECEIVER_FLOOR_Z + 0.01


@dataclass(frozen=True)
class ReceiverZone:
    """An open tray held out beside the table, under the handover pose: a floor whose
    top is at ``floor_z`` [m] and walls ``wall`` [m] high around an inner area of half
    extents ``half`` [m] centred on ``center`` (x, y) [m]."""

    center: tuple[float, float] = (0.35, -0.55)
    floor_z: float = RECEIVER_FLOOR_Z
    half: tuple[float, float] = (0.16, 0.16)
    wall: float = 0.06
    thickness: float = 0.01
    rgba: tuple[float, float, float, float] = (0.25, 0.45, 0.75, 1.0)

    def shapes(self) -> list[Shape]:
        """Floor and four walls, in a body frame at (center, floor_z)."""
        hx, hy, t, hw = self.half[0], self.half[1], self.thickness / 2, self.wall / 2
        return [
            Shape("box", (hx + 2 * t, hy + 2 * t, t), (0.0, 0.0, -t), rgba=self.rgba),
            Shape("box", (t, hy + 2 * t, hw), (hx + t, 0.0, hw), rgba=self.rgba),
            Shape("box", (t, hy + 2 * t, hw), (-hx - t, 0.0, hw), rgba=self.rgba),
            Shape("box", (hx, t, hw), (0.0, hy + t, hw), rgba=self.rgba),
            Shape("box", (hx, t, hw), (0.0, -hy - t, hw), rgba=self.rgba),
        ]

    def spawn(self, sim: Sim, name: str = "receiver") -> str:
        """Add the tray as a static body; returns its name."""
        sim.add_compound(name, self.shapes(), mass=0.0,
                         pos=(self.center[0], self.center[1], self.floor_z), friction=0.9)
        return name

    def contains(self, point: Sequence[float]) -> bool:
        """Whether a world point [m] is inside the tray (above its floor, below its rim)."""
        x, y, z = (float(v) for v in point)
        return (abs(x - self.center[0]) <= self.half[0] and abs(y - self.center[1]) <= self.half[1]
                and self.floor_z - 0.005 <= z <= self.floor_z + self.wall)

    def holds(self, lo: Sequence[float], hi: Sequence[float]) -> bool:
        """Whether an object of world bounds ``lo``, ``hi`` [m] lies in the tray: its
        centre is inside (``contains``), or it stands there, the middle of its footprint
        inside the walls and its bottom on the floor, below the rim (the centre of an
        object standing taller than twice the wall is above the rim)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        middle = (lo + hi) / 2.0
        return self.contains(middle) or (self.contains((middle[0], middle[1], lo[2]))
                                         and bool(lo[2] < self.floor_z + self.wall - RIM_MARGIN))


@dataclass(frozen=True)
class PickConfig:
    """Distances [m], speeds [m/s] and waits [s] of the pick and handover."""

    pre_grasp_height: float = 0.12  # TCP above the grasp before the descent
    min_pre_grasp_z: float = 0.15  # ... and at least this high
    lift_height: float = 0.2  # TCP rise after closing...
    carry_z: float = 0.4  # ... to at least this height, above the receiver's rim
    # [m] the lowest point of what is held stays this high until the handover pose: above
    # the receiver's rim (0.31), though the object hangs below the TCP by up to the grasp's
    # height above the table (a bottle held near its neck hung into the tray's wall)
    carry_clearance: float = 0.35
    descent_speed: float = 0.08
    lift_speed: float = 0.15
    place_speed: float = 0.1  # lowering into the receiver, and backing out of it
    back_off: float = 0.1  # TCP rise after letting go, before going home
    min_lift: float = 0.1  # the object must rise this much (the paper's pick-up)
    hold_s: float = 3.0  # held this long after the lift (the paper's execution test)
    handover_hold_s: float = 1.0  # still held this long at the handover pose
    release_wait_s: float = 1.5  # after opening, for the object to land
    release_attempts: int = 4  # openings to let go: as grasped, wide, then regrip + wide
    speed_scale: float = 0.5  # of the Panda's joint limits for free moves


@dataclass(frozen=True)
class Motion:
    """The functions a primitive moves the robot with (positions [m], yaw [rad])."""

    move_to: Callable[[Sequence[float], float], None]  # joint-space move to a top-down TCP
    move_line: Callable[[Sequence[float], float, float], None]  # straight TCP line, speed
    open_gripper: Callable[[float], None]  # to an opening [m], waits until done
    close_gripper: Callable[[], None]  # with the force limit, waits until the fingers stop
    wait: Callable[[float], None]  # simulated seconds, holding still
    best_yaw: Callable[[Sequence[float], float], float]  # the same grasp, the wrist's choice
    go_home: Callable[[], None]
    # frictionless fingers (True) while letting go, their own friction back (False);
    # None: the hand has no such switch
    slip_fingers: Callable[[bool], None] | None = None
    # the descent: a straight TCP line that stops where the hand is held back (a finger
    # landed on something) and returns how far short of the end it stopped [m] (0: it got
    # there); None: ``move_line``, which pushes on to the end
    descend: Callable[[Sequence[float], float, float], float] | None = None
    # the grip raised once the fingers have closed (to the hand's continuous force, for
    # the lift and the carry); None: the hand keeps the force it closed with
    squeeze: Callable[[], None] | None = None


@dataclass(frozen=True)
class Sense:
    """The functions a primitive judges the stages with, reading the simulation."""

    finger_contacts: Callable[[], tuple[bool, bool]]  # on the object being picked
    object_bounds: Callable[[], tuple[np.ndarray, np.ndarray]]  # [3], [3] m world AABB
    in_receiver: Callable[[], bool]
    sim_time: Callable[[], float]  # [s]
    # after the lift: when the fingers hold another object than expected, follow it and
    # give its centre [3] m before the pick; None when it stays (no grip: it always does)
    grip: Callable[[], np.ndarray | None] | None = None


@dataclass(frozen=True)
class ExecutionResult:
    """What happened to one pick and handover.

    outcome: one of ``OUTCOMES``; stages: grasped, lifted, held (the
    execution test), at_handover, released (into the receiver zone), each
    True/False, or None when not reached; execution and handover are the
    trial record's stages; sim_time [s] of simulated time per phase.
    """

    outcome: str
    stages: dict[str, bool | None]
    detail: str | None = None
    yaw: float | None = None
    sim_time: dict[str, float] = field(default_factory=dict)
    wall_time: dict[str, float] = field(default_factory=dict)

    @property
    def execution(self) -> bool | None:
        return self.stages.get("held")

    @property
    def handover(self) -> bool | None:
        """Handed over into the receiver; None when the execution did not succeed."""
        if self.stages.get("held") is not True:
            return None
        return bool(self.stages.get("released"))


STAGES = ("grasped", "lifted", "held", "at_handover", "released")


def pick_and_lift(pose: GraspPose, motion: Motion, sense: Sense,
                  config: PickConfig = PickConfig()) -> ExecutionResult:
    """The pick alone: descend to ``pose``, close, lift; outcome ``lifted`` when the
    object rose ``config.min_lift`` with both fingers on it (the robot stays there,
    holding it), else as ``pick_and_handover``'s failures. The automatic grasp labels
    (``objects.labeller``) are checked with it."""
    stages: dict[str, bool | None] = dict.fromkeys(STAGES)
    clock = _Clock(sense.sim_time)
    picked = _pick(pose, motion, sense, config, stages, clock)[0]
    if picked.outcome == "lifted":
        clock.lap("end")
    return picked


def _result(outcome: str, stages: dict[str, bool | None], clock: _Clock, blocked: str | None,
            detail: str | None = None, yaw: float | None = None) -> ExecutionResult:
    """The primitive's result at its end: what the descent met (``blocked``) said with
    whatever came of the rest."""
    clock.lap("end")
    detail = "; ".join(d for d in (blocked, detail) if d) or None
    return ExecutionResult(outcome, stages, detail, yaw, clock.sim, clock.wall)


def _pick(pose: GraspPose, motion: Motion, sense: Sense, config: PickConfig,
          stages: dict[str, bool | None], clock: _Clock) -> tuple[ExecutionResult, np.ndarray]:
    """``pick_and_lift``: the result (its ``detail``, when lifted, is what the descent
    met) and the object's centre before the pick."""
    grasp_at = np.asarray(pose.position, float)
    pre = grasp_at.copy()
    pre[2] = max(grasp_at[2] + config.pre_grasp_height, config.min_pre_grasp_z)
    lift = grasp_at.copy()
    lift[2] = max(grasp_at[2] + config.lift_height, config.carry_z,
                  grasp_at[2] + config.carry_clearance)
    try:
        yaw = motion.best_yaw(grasp_at, pose.yaw)
        motion.open_gripper(pose.opening)
        motion.move_to(pre, yaw)
        try:
            short = _descend(motion, grasp_at, yaw, config.descent_speed)
        except Unreachable as e:  # planned before it moves: the wrist turned by pi instead
            yaw, short = _descend_turned(motion, pre, grasp_at, yaw, config.descent_speed, e)
    except (Unreachable, TrajectoryError) as e:
        _retreat(motion)
        return _result("unreachable", stages, clock, None, str(e)), np.zeros(3)
    blocked = (f"the descent stopped {short * 1000:.0f} mm short (a finger landed on "
               f"something)" if short > 0.0 else None)
    start = _centre(sense)
    motion.close_gripper()
    if motion.squeeze is not None:
        motion.squeeze()
    stages["grasped"] = all(sense.finger_contacts())
    clock.lap("pick")
    try:
        _lift(motion, grasp_at, lift, yaw, config)
    except (Unreachable, TrajectoryError) as e:
        _retreat(motion)
        return _result("unreachable", stages, clock, blocked, f"lift: {e}", yaw), start
    other_start = sense.grip() if sense.grip is not None else None
    if other_start is not None:  # the fingers came up with another object: judge that one
        start = np.asarray(other_start, float)
    rise = float(_centre(sense)[2] - start[2])
    stages["lifted"] = bool(rise >= config.min_lift and all(sense.finger_contacts()))
    clock.lap("lift")
    if not stages["lifted"]:
        _retreat(motion)
        what = "no contact on both fingers" if not stages["grasped"] else (
            f"object rose {rise:.3f} m (needs {config.min_lift} m) or slipped out")
        return _result("grasp_failed", stages, clock, blocked, what, yaw), start
    # no "end" lap yet: the handover goes on from here
    return ExecutionResult("lifted", stages, blocked, yaw, clock.sim, clock.wall), start


def pick_and_handover(pose: GraspPose, motion: Motion, sense: Sense,
                      handover: HandoverPose = HandoverPose(),
                      config: PickConfig = PickConfig()) -> ExecutionResult:
    """Pick the object at ``pose``, hold it 3 s, hand it over, release it into the receiver.

    Never raises for a robot failure: an unreachable pose gives outcome
    ``unreachable``, an empty or lost grip ``grasp_failed`` (before the
    lift) or ``dropped`` (after it), both with a ``detail``. A descent that cannot be
    planned is tried once more with the wrist turned by pi (``_descend_turned``).
    """
    stages: dict[str, bool | None] = dict.fromkeys(STAGES)
    clock = _Clock(sense.sim_time)
    picked, start = _pick(pose, motion, sense, config, stages, clock)
    if picked.outcome != "lifted":
        return picked
    yaw, blocked = picked.yaw, picked.detail

    def result(outcome: str, detail: str | None = None, yaw: float | None = None
               ) -> ExecutionResult:
        return _result(outcome, stages, clock, blocked, detail, yaw)

    motion.wait(config.hold_s)
    rise = float(_centre(sense)[2] - start[2])
    stages["held"] = bool(rise >= config.min_lift and all(sense.finger_contacts()))
    clock.lap("hold")
    if not stages["held"]:
        _retreat(motion)
        return result("dropped", f"lost during the {config.hold_s:.0f} s hold", yaw)
    try:
        hand_yaw = motion.best_yaw(handover.position, handover.yaw)
        over = np.array(handover.position, float)  # in over the rim, then down to the pose
        over[2] = max(over[2], float(pose.position[2]) + config.carry_clearance)
        motion.move_to(over, hand_yaw)
        if over[2] > handover.position[2]:
            motion.move_line(handover.position, hand_yaw, config.place_speed)
    except (Unreachable, TrajectoryError) as e:
        _retreat(motion)
        return result("unreachable", f"handover pose: {e}", yaw)
    motion.wait(config.handover_hold_s)
    stages["at_handover"] = all(sense.finger_contacts())
    clock.lap("transfer")
    if not stages["at_handover"]:
        _retreat(motion)
        return result("dropped", "lost on the way to the handover pose", yaw)
    _release(handover, hand_yaw, pose.opening, motion, sense, config)
    stages["released"] = bool(sense.in_receiver())
    stuck = any(sense.finger_contacts())
    clock.lap("release")
    _retreat(motion)
    if not stages["released"]:
        return result("dropped", "let go, but the object stayed on a finger" if stuck
                      else "let go, but the object landed outside the receiver zone", yaw)
    return result("handed_over", None, yaw)


def _descend_turned(motion: Motion, pre: np.ndarray, to: np.ndarray, yaw: float,
                    speed: float, error: Unreachable) -> tuple[float, float]:
    """The descent once more after the first could not be planned (``error``: its IK
    jumps between waypoints where the arm changes branch, close in front of the base),
    with the yaw turned by pi (the same grasp: the jaws' yaw is defined mod pi), from
    ``pre``; that yaw and how far short the hand stopped. ``Unreachable`` naming both
    tries when this one fails too."""
    turned = wrap_angle(yaw + np.pi)
    try:
        motion.move_to(pre, turned)
        return turned, _descend(motion, to, turned, speed)
    except (Unreachable, TrajectoryError) as e:
        raise Unreachable(f"{error}; turned by pi: {e}") from e


def _descend(motion: Motion, to: np.ndarray, yaw: float, speed: float) -> float:
    """The straight descent to ``to``; how far short of it the hand stopped [m]."""
    if motion.descend is None:
        motion.move_line(to, yaw, speed)
        return 0.0
    return float(motion.descend(to, yaw, speed))


def _lift(motion: Motion, grasp_at: np.ndarray, lift: np.ndarray, yaw: float,
          config: PickConfig) -> None:
    """Straight up to ``lift``; where that line crosses an IK branch change (the arm would
    jump), straight up clear of the clutter first and the rest as a free move."""
    try:
        motion.move_line(lift, yaw, config.lift_speed)
        return
    except (Unreachable, TrajectoryError) as line_error:
        clear = grasp_at.copy()
        clear[2] = min(lift[2], grasp_at[2] + config.min_lift + 0.03)
        try:
            motion.move_line(clear, yaw, config.lift_speed)
        except (Unreachable, TrajectoryError):
            raise line_error from None
    motion.move_to(lift, yaw)


def _centre(sense: Sense) -> np.ndarray:
    lo, hi = sense.object_bounds()
    return (np.asarray(lo) + np.asarray(hi)) / 2.0


@contextmanager
def _slipping(motion: Motion) -> Iterator[None]:
    """Frictionless fingers inside, their own friction back after (also on an error)."""
    if motion.slip_fingers is None:
        yield
        return
    motion.slip_fingers(True)
    try:
        yield
    finally:
        motion.slip_fingers(False)


def _release(handover: HandoverPose, yaw: float, opening: float, motion: Motion, sense: Sense,
             config: PickConfig) -> None:
    """Lower the object onto the receiver, let go, back off straight up and wait for it
    to land (``config.release_wait_s``).

    Letting go opens to the ``opening`` [m] the fingers came down with (so they
    push nothing aside); while the object stays on a finger, wide open, then
    regrip and open wide again (``config.release_attempts`` in all). From the first
    opening until the wait is over the fingers slip (``Motion.slip_fingers``)."""
    at = np.asarray(handover.position, float)
    low = at.copy()
    if handover.release_z is not None:
        low[2] -= max(float(sense.object_bounds()[0][2]) - handover.release_z, 0.0)
    lowered = low[2] < at[2] - 1e-3 and _try_line(motion, low, yaw, config.place_speed)
    with _slipping(motion):
        for attempt in range(config.release_attempts):
            if attempt > 1:
                motion.close_gripper()  # still stuck on a finger: regrip, then let go again
            motion.open_gripper(opening if attempt == 0 else MAX_OPENING)
            if not any(sense.finger_contacts()):
                break
        if lowered:
            _try_line(motion, low + [0.0, 0.0, config.back_off], yaw, config.place_speed)
        motion.wait(config.release_wait_s)


def _try_line(motion: Motion, to: np.ndarray, yaw: float, speed: float) -> bool:
    """A straight move that may fail (unreachable) without failing the trial."""
    try:
        motion.move_line(to, yaw, speed)
    except (Unreachable, TrajectoryError):
        return False
    return True


def _retreat(motion: Motion) -> None:
    """Open and go home; a failure to get home is not the trial's outcome."""
    try:
        motion.open_gripper(MAX_OPENING)
        motion.go_home()
    except (Unreachable, TrajectoryError):
        pass


class _Clock:
    """Simulated and wall time per phase [s]."""

    def __init__(self, sim_time: Callable[[], float]) -> None:
        self._sim_time = sim_time
        self._t_sim, self._t_wall = sim_time(), time.perf_counter()
        self.sim: dict[str, float] = {}
        self.wall: dict[str, float] = {}

    def lap(self, name: str) -> None:
        t_sim, t_wall = self._sim_time(), time.perf_counter()
        self.sim[name] = round(t_sim - self._t_sim, 4)
        self.wall[name] = round(t_wall - self._t_wall, 4)
        self._t_sim, self._t_wall = t_sim, t_wall
