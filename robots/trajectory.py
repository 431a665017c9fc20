"""Jerk-limited joint trajectories with ruckig, computed offline and sampled per sim step.

As in ruckig's ``examples/02_position_offline.py``: fill an ``InputParameter``,
call ``Ruckig.calculate(inp, trajectory)`` once, then sample
``trajectory.at_time(t)`` at every 1/240 s step. Ruckig Community has no
intermediate waypoints, so a path through waypoints (the straight Cartesian
descent and lift) is a chain of segments, each from the previous segment's
end state to the next waypoint with a target velocity along the path and a
minimum duration taken from a trapezoidal Cartesian speed profile: the joint
velocity, acceleration and jerk stay within the limits in every segment and
are continuous at the joints between them (acceleration 0 there).

Units: rad, rad/s, rad/s^2, rad/s^3 and seconds throughout.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from robots.panda import RobotError, Unreachable
from robots.sim import TIMESTEP

DOF = 7


class TrajectoryError(RobotError):
    """Ruckig could not compute a trajectory for the given states and limits."""


@dataclass(frozen=True)
class JointLimits:
    """Per-joint kinematic limits: velocity [rad/s], acceleration [rad/s^2], jerk [rad/s^3]."""

    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]
    jerk: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("velocity", "acceleration", "jerk"):
            values = getattr(self, name)
            if len(values) != DOF or min(values) <= 0:
                raise TrajectoryError(f"{name} limits must be {DOF} positive values, got {values}")

    def scaled(self, scale: float) -> JointLimits:
        """Limits of the same motion slowed down in time by ``scale`` in (0, 1]:
        velocity x scale, acceleration x scale^2, jerk x scale^3."""
        if not 0.0 < scale <= 1.0:
            raise TrajectoryError(f"speed scale must be in (0, 1], got {scale}")
        return JointLimits(
            tuple(v * scale for v in self.velocity),
            tuple(a * scale**2 for a in self.acceleration),
            tuple(j * scale**3 for j in self.jerk),
        )


# Franka datasheet (docs/design.md).
PANDA_LIMITS = JointLimits(
    velocity=(2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61),
    acceleration=(15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
    jerk=(7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),
)


class JointTrajectory:
    """One or more ruckig trajectories played back to back.

    ``at_time(t)`` -> (position, velocity, acceleration), each [7]; ``t`` [s]
    is clamped to [0, duration], so sampling past the end holds the final state.
    """

    def __init__(self, segments: Sequence[Trajectory]) -> None:
        if not segments:
            raise TrajectoryError("a trajectory needs at least one segment")
        self.segments = list(segments)
        durations = [s.duration for s in self.segments]
        self.starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        self.duration = float(np.sum(durations))

    def at_time(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = min(max(float(t), 0.0), self.duration)
        k = int(np.searchsorted(self.starts, t, side="right")) - 1
        seg = self.segments[k]
        p, v, a = seg.at_time(min(t - self.starts[k], seg.duration))
        return np.asarray(p), np.asarray(v), np.asarray(a)

    def sample(self, dt: float = TIMESTEP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations [N, 7] at t = 0, dt, ..., >= duration."""
        n = int(np.ceil(self.duration / dt)) + 1
        out = [self.at_time(k * dt) for k in range(n)]
        return tuple(np.stack([o[i] for o in out]) for i in range(3))


def _segment(q0: np.ndarray, q1: np.ndarray, limits: JointLimits,
             v0: np.ndarray | None = None, a0: np.ndarray | None = None,
             v1: np.ndarray | None = None, minimum_duration: float | None = None,
             position_bounds: tuple[np.ndarray, np.ndarray] | None = None) -> Trajectory:
    otg = Ruckig(DOF)
    inp = InputParameter(DOF)
    inp.current_position = list(map(float, q0))
    inp.current_velocity = [0.0] * DOF if v0 is None else list(map(float, v0))
    inp.current_acceleration = [0.0] * DOF if a0 is None else list(map(float, a0))
    inp.target_position = list(map(float, q1))
    inp.target_velocity = [0.0] * DOF if v1 is None else list(map(float, v1))
    inp.target_acceleration = [0.0] * DOF
    inp.max_velocity = list(limits.velocity)
    inp.max_acceleration = list(limits.acceleration)
    inp.max_jerk = list(limits.jerk)
    if minimum_duration is not None:
        inp.minimum_duration = float(minimum_duration)
    if position_bounds is not None:
        inp.min_position = list(map(float, position_bounds[0]))
        inp.max_position = list(map(float, position_bounds[1]))
    traj = Trajectory(DOF)
    result = otg.calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise TrajectoryError(
            f"ruckig failed ({result.name}) from {np.round(q0, 3).tolist()} to "
            f"{np.round(q1, 3).tolist()} rad")
    return traj


def point_to_point(q0: Sequence[float], q1: Sequence[float],
                   limits: JointLimits = PANDA_LIMITS,
                   position_bounds: tuple[np.ndarray, np.ndarray] | None = None
                   ) -> JointTrajectory:
    """Time-optimal, time-synchronised rest-to-rest move from ``q0`` to ``q1`` [rad]."""
    return JointTrajectory([_segment(np.asarray(q0, float), np.asarray(q1, float), limits,
                                     position_bounds=position_bounds)])


def through_waypoints(waypoints: np.ndarray, velocities: np.ndarray,
                      durations: Sequence[float], limits: JointLimits = PANDA_LIMITS
                      ) -> JointTrajectory:
    """A chain of ruckig segments through ``waypoints`` [N, 7] reaching waypoint i with
    velocity ``velocities[i]`` [N, 7] (first and last: 0 for rest), segment i taking at
    least ``durations[i]`` [s] (N - 1 values). Each segment starts from the exact end
    state of the previous one."""
    q = np.asarray(waypoints, float)
    v = np.asarray(velocities, float)
    if q.ndim != 2 or q.shape[1] != DOF or len(q) < 2 or v.shape != q.shape:
        raise TrajectoryError(f"need waypoints and velocities of shape [N >= 2, {DOF}], got "
                              f"{q.shape} and {v.shape}")
    if len(durations) != len(q) - 1:
        raise TrajectoryError(f"need {len(q) - 1} segment durations, got {len(durations)}")
    segments = []
    p0, v0, a0 = q[0], v[0], np.zeros(DOF)
    for i in range(1, len(q)):
        seg = _segment(p0, q[i], limits, v0, a0, v[i], durations[i - 1])
        segments.append(seg)
        p0, v0, a0 = (np.asarray(x) for x in seg.at_time(seg.duration))
    return JointTrajectory(segments)


def line_profile(length: float, speed: float, acceleration: float,
                 s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A trapezoidal speed profile along a path of ``length`` [m]: for arc lengths ``s``
    [m] the times [s] they are reached and the speeds [m/s] there."""
    s = np.asarray(s, float)
    ramp = min(speed**2 / (2 * acceleration), length / 2)
    top = np.sqrt(2 * acceleration * ramp)  # peak speed (below ``speed`` on short paths)
    t_ramp = top / acceleration
    t_cruise = (length - 2 * ramp) / top if top > 0 else 0.0

    def time_at(x: float) -> float:
        if x <= ramp:
            return np.sqrt(2 * x / acceleration)
        if x <= length - ramp:
            return t_ramp + (x - ramp) / top
        return 2 * t_ramp + t_cruise - np.sqrt(max(2 * (length - x) / acceleration, 0.0))

    speeds = np.minimum(top, np.sqrt(2 * acceleration * np.minimum(s, length - s).clip(0)))
    return np.array([time_at(x) for x in s]), speeds


def cartesian_line(ik: Callable[[np.ndarray, np.ndarray], np.ndarray], q0: Sequence[float],
                   start: Sequence[float], end: Sequence[float], speed: float = 0.1,
                   acceleration: float = 0.5, spacing: float = 0.01,
                   limits: JointLimits = PANDA_LIMITS, max_joint_step: float = 0.25
                   ) -> JointTrajectory:
    """A straight TCP line from ``start`` to ``end`` [m] at up to ``speed`` [m/s].

    ``ik(position, seed) -> q`` solves one waypoint (every ``spacing`` [m]),
    seeded with the previous solution; ``q0`` are the joints at ``start``.
    Raises ``Unreachable`` when a waypoint has no solution or consecutive
    solutions jump by more than ``max_joint_step`` [rad] (an IK branch switch).
    """
    start, end = np.asarray(start, float), np.asarray(end, float)
    length = float(np.linalg.norm(end - start))
    if length < 1e-6:
        raise TrajectoryError("a Cartesian line needs distinct start and end points")
    n = max(int(np.ceil(length / spacing)), 1)
    s = np.linspace(0.0, length, n + 1)
    qs = [np.asarray(q0, float)]
    for x in s[1:]:
        q = np.asarray(ik(start + (end - start) * x / length, qs[-1]), float)
        jump = float(np.abs(q - qs[-1]).max())
        if jump > max_joint_step:
            raise Unreachable(f"IK along the line {np.round(start, 3).tolist()} -> "
                              f"{np.round(end, 3).tolist()} jumps {jump:.2f} rad between waypoints")
        qs.append(q)
    q = np.stack(qs)
    times, _ = line_profile(length, speed, acceleration, s)
    velocities = np.zeros_like(q)
    if n > 1:
        velocities[1:-1] = (q[2:] - q[:-2]) / (times[2:] - times[:-2])[:, None]
    velocities = np.clip(velocities, -np.array(limits.velocity), np.array(limits.velocity))
    return through_waypoints(q, velocities, np.diff(times), limits)


def execute(trajectory: JointTrajectory, command: Callable[[np.ndarray, np.ndarray], None],
            step: Callable[[], None], dt: float = TIMESTEP,
            stop: Callable[[np.ndarray], bool] | None = None) -> int:
    """Play ``trajectory`` in simulated time: before each step of ``dt`` [s] send
    ``command(position, velocity)`` for the end of that step. After each step, ``stop(
    position)`` (the position commanded for it) true ends the play early. Returns the
    steps taken."""
    n = int(np.ceil(trajectory.duration / dt))
    for k in range(1, n + 1):
        q, qd, _ = trajectory.at_time(k * dt)
        command(q, qd)
        step()
        if stop is not None and stop(q):
            return k
    return n
