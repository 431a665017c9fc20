"""Ruckig joint trajectories: limits, continuity, chained waypoints, Cartesian lines."""

from __future__ import annotations

import numpy as np
import pytest

from robots.panda import Unreachable
from robots.sim import TIMESTEP
from robots.trajectory import (
    PANDA_LIMITS,
    JointLimits,
    JointTrajectory,
    TrajectoryError,
    cartesian_line,
    execute,
    line_profile,
    point_to_point,
    through_waypoints,
)

TOL = 1e-6


def assert_within(traj: JointTrajectory, limits: JointLimits) -> None:
    """Velocity and acceleration from ruckig's own derivatives at every sim step; jerk
    from finite differences of the acceleration over one step."""
    _, v, a = traj.sample(TIMESTEP)
    assert np.all(np.abs(v) <= np.array(limits.velocity) * (1 + TOL) + TOL)
    assert np.all(np.abs(a) <= np.array(limits.acceleration) * (1 + TOL) + TOL)
    jerk = np.abs(np.diff(a, axis=0)) / TIMESTEP
    assert np.all(jerk <= np.array(limits.jerk) * (1 + TOL) + TOL)


def random_pairs(n: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    lo = np.array([-2.8, -1.7, -2.8, -3.0, -2.8, 0.0, -2.8])
    hi = np.array([2.8, 1.7, 2.8, -0.1, 2.8, 3.7, 2.8])
    return [(rng.uniform(lo, hi), rng.uniform(lo, hi)) for _ in range(n)]


@pytest.mark.parametrize("scale", [1.0, 0.5, 0.2])
def test_point_to_point_stays_within_limits(scale: float) -> None:
    limits = PANDA_LIMITS.scaled(scale)
    for q0, q1 in random_pairs(10, seed=int(scale * 10)):
        traj = point_to_point(q0, q1, limits)
        assert_within(traj, limits)
        p, v, _ = traj.at_time(traj.duration)
        np.testing.assert_allclose(p, q1, atol=1e-9)
        np.testing.assert_allclose(v, 0.0, atol=1e-9)
        np.testing.assert_allclose(traj.at_time(0.0)[0], q0, atol=1e-12)


def test_scaled_limits_are_slower_in_time() -> None:
    q0, q1 = random_pairs(1)[0]
    full = point_to_point(q0, q1).duration
    half = point_to_point(q0, q1, PANDA_LIMITS.scaled(0.5)).duration
    assert half == pytest.approx(2 * full, rel=0.05)


def test_sampling_past_the_end_holds_the_target() -> None:
    q0, q1 = random_pairs(1)[0]
    traj = point_to_point(q0, q1)
    p, v, a = traj.at_time(traj.duration + 5.0)
    np.testing.assert_allclose(p, q1, atol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-9)
    np.testing.assert_allclose(a, 0.0, atol=1e-9)


def test_through_waypoints_is_continuous_and_within_limits() -> None:
    rng = np.random.default_rng(3)
    q = np.cumsum(rng.uniform(-0.05, 0.05, size=(8, 7)), axis=0)
    v = np.zeros_like(q)
    v[1:-1] = (q[2:] - q[:-2]) / 0.2
    traj = through_waypoints(q, v, [0.1] * 7)
    assert_within(traj, PANDA_LIMITS)
    for start, seg, target_q, target_v in zip(traj.starts[1:], traj.segments[:-1], q[1:-1], v[1:-1],
                                               strict=True):
        before = traj.at_time(start - 1e-9)
        after = traj.at_time(start + 1e-9)
        for x, y, tol in zip(before, after, (1e-9, 1e-6, 1e-4), strict=True):
            np.testing.assert_allclose(x, y, atol=tol)  # position, velocity, acceleration
        np.testing.assert_allclose(seg.at_time(seg.duration)[0], target_q, atol=1e-9)
        np.testing.assert_allclose(seg.at_time(seg.duration)[1], target_v, atol=1e-9)
    np.testing.assert_allclose(traj.at_time(traj.duration)[0], q[-1], atol=1e-9)
    assert traj.duration >= 0.7 - 1e-9  # no segment faster than asked


def test_through_waypoints_checks_shapes() -> None:
    with pytest.raises(TrajectoryError, match="shape"):
        through_waypoints(np.zeros((1, 7)), np.zeros((1, 7)), [])
    with pytest.raises(TrajectoryError, match="durations"):
        through_waypoints(np.zeros((3, 7)), np.zeros((3, 7)), [0.1])


def test_limits_are_validated() -> None:
    with pytest.raises(TrajectoryError, match="positive"):
        JointLimits((1.0,) * 6, (1.0,) * 7, (1.0,) * 7)
    with pytest.raises(TrajectoryError, match="scale"):
        PANDA_LIMITS.scaled(1.5)
    with pytest.raises(TrajectoryError, match="scale"):
        PANDA_LIMITS.scaled(0.0)


def test_line_profile_is_a_trapezoid() -> None:
    s = np.linspace(0.0, 0.2, 21)
    t, v = line_profile(0.2, 0.1, 0.5, s)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert v.max() == pytest.approx(0.1)
    assert v[0] == 0.0 and v[-1] == 0.0
    # cruise: 0.18 m at 0.1 m/s plus two ramps of 0.2 s
    assert t[-1] == pytest.approx(0.18 / 0.1 + 2 * 0.2)


def _linear_ik(p: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """A fake arm whose joints are a fixed linear map of the TCP position."""
    A = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.2], [0.3, 0.0, 1.0], [0.0, 0.0, -1.0],
                  [0.5, 0.5, 0.5], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return A @ p


def test_cartesian_line_follows_the_waypoints() -> None:
    start, end = np.array([0.5, 0.0, 0.2]), np.array([0.5, 0.0, 0.02])
    traj = cartesian_line(_linear_ik, _linear_ik(start, None), start, end, speed=0.1)
    assert_within(traj, PANDA_LIMITS)
    np.testing.assert_allclose(traj.at_time(traj.duration)[0], _linear_ik(end, None), atol=1e-9)
    # 0.18 m at <= 0.1 m/s with 0.2 s ramps
    assert traj.duration == pytest.approx(0.18 / 0.1 + 0.2, rel=0.05)


def test_cartesian_line_refuses_ik_branch_jumps() -> None:
    def jumpy(p: np.ndarray, seed: np.ndarray) -> np.ndarray:
        return _linear_ik(p, seed) + (1.0 if p[2] < 0.1 else 0.0)

    start, end = np.array([0.5, 0.0, 0.2]), np.array([0.5, 0.0, 0.02])
    with pytest.raises(Unreachable, match="jumps"):
        cartesian_line(jumpy, _linear_ik(start, None), start, end)


def test_execute_commands_every_step_and_ends_on_target() -> None:
    q0, q1 = random_pairs(1, seed=5)[0]
    traj = point_to_point(q0, q1)
    sent: list[np.ndarray] = []
    steps = []
    n = execute(traj, lambda q, qd: sent.append(q), lambda: steps.append(1))
    assert n == len(sent) == len(steps) == int(np.ceil(traj.duration / TIMESTEP))
    np.testing.assert_allclose(sent[-1], q1, atol=1e-9)


def test_execute_stops_after_the_step_its_stop_says() -> None:
    q0, q1 = random_pairs(1, seed=6)[0]
    traj = point_to_point(q0, q1)
    sent: list[np.ndarray] = []
    checked: list[np.ndarray] = []

    def stop(q: np.ndarray) -> bool:
        checked.append(q)
        return len(checked) == 7

    n = execute(traj, lambda q, qd: sent.append(q), lambda: None, stop=stop)
    assert n == len(sent) == len(checked) == 7 < int(np.ceil(traj.duration / TIMESTEP))
    assert all(a is b for a, b in zip(sent, checked, strict=True))  # told what it commanded
