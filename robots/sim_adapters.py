"""``Motion`` and ``Sense`` for the simulated Panda, so ``pick_and_handover`` runs in the sim.

``sim_motion``: ruckig trajectories played in simulated time, with a guarded descent
that stops where the hand is held back (``DESCENT_LAG``). ``SimSense`` / ``sim_sense``:
the stages read from the simulation (finger contacts, the object's bounds, the
receiver), following the object the fingers really came up with.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from robots.grasping import Motion, ReceiverZone, Sense
from robots.panda import HOME, Panda
from robots.sim import TIMESTEP, Sim
from robots.trajectory import (
    PANDA_LIMITS,
    JointLimits,
    JointTrajectory,
    cartesian_line,
    execute,
    point_to_point,
)

# The descent stops where the TCP falls this far behind the commanded line: a fingertip
# landed on something (a sliver of a rim the depth image did not show). Pushing on, the
# wrist (12 N m) gives way and the hand is shoved centimetres sideways, tilted, with 50-80
# N on the fingertip, and the lift's IK then jumps; a real Panda stops on the contact.
DESCENT_LAG = 0.005  # [m]


def sim_motion(sim: Sim, panda: Panda, speed_scale: float = 0.5,
               limits: JointLimits = PANDA_LIMITS, realtime: bool = False) -> Motion:
    """``Motion`` for the simulated Panda: ruckig trajectories played in simulated time.

    Free moves use ``limits`` scaled by ``speed_scale``; straight lines the
    full limits (their Cartesian speed keeps them slow). ``realtime`` paces
    the stepping so simulated time does not run ahead of the wall clock (for
    watching in the GUI); it never changes what happens.
    """
    free = limits.scaled(speed_scale)
    bounds = (panda.lower, panda.upper)
    start = (time.perf_counter(), sim.time)

    def step() -> None:
        sim.step()
        if realtime:
            ahead = (sim.time - start[1]) - (time.perf_counter() - start[0])
            if ahead > 0:
                time.sleep(ahead)

    def play(trajectory) -> None:  # noqa: ANN001 - a JointTrajectory
        execute(trajectory, panda.set_arm_targets, step)
        settle_arm(trajectory.at_time(trajectory.duration)[0])

    def settle_arm(q: np.ndarray, max_s: float = 0.5) -> None:
        panda.hold_arm(q)
        for _ in range(int(max_s / TIMESTEP)):
            step()
            if np.abs(panda.qd()).max() < 0.01 and np.abs(panda.q() - q).max() < 2e-3:
                break

    def move_to(position: Sequence[float], yaw: float) -> None:
        q = panda.ik(position, yaw)
        play(point_to_point(panda.q(), q, free, bounds))

    def line(position: Sequence[float], yaw: float, speed: float) -> JointTrajectory:
        def ik(p: np.ndarray, seed: np.ndarray) -> np.ndarray:
            return panda.ik(p, yaw, seeds=[seed, *panda.default_seeds(p)])

        return cartesian_line(ik, panda.q(), panda.tcp_pose()[:3, 3], position, speed=speed,
                              limits=limits)

    def move_line(position: Sequence[float], yaw: float, speed: float) -> None:
        play(line(position, yaw, speed))

    def descend(position: Sequence[float], yaw: float, speed: float) -> float:
        trajectory = line(position, yaw, speed)
        stopped_at: list[np.ndarray] = []  # the TCP where the hand was held back

        def held_back(q: np.ndarray) -> bool:
            tcp = panda.tcp_pose()[:3, 3]
            if np.linalg.norm(panda.kinematics.tcp(q)[:3, 3] - tcp) > DESCENT_LAG:
                stopped_at.append(tcp)
            return bool(stopped_at)

        execute(trajectory, panda.set_arm_targets, step, stop=held_back)
        if stopped_at:
            settle_arm(panda.q())  # held back: stay where it is, stop pushing
            return float(np.linalg.norm(np.asarray(position, float) - stopped_at[0]))
        settle_arm(trajectory.at_time(trajectory.duration)[0])
        return 0.0

    def wait_fingers(max_s: float = 1.5, min_s: float = 0.1) -> None:
        for k in range(int(max_s / TIMESTEP)):
            step()
            if k * TIMESTEP >= min_s and panda.finger_speed() < 1e-3:
                break

    def open_gripper(opening: float) -> None:
        panda.set_gripper(opening)
        wait_fingers()

    def close_gripper() -> None:
        panda.set_gripper(0.0)
        wait_fingers()

    def wait(seconds: float) -> None:
        for _ in range(int(round(seconds / TIMESTEP))):
            step()

    def squeeze() -> None:
        panda.set_gripper(0.0, panda.CARRY_FORCE)

    def go_home() -> None:
        play(point_to_point(panda.q(), HOME, free, bounds))

    return Motion(move_to, move_line, open_gripper, close_gripper, wait, panda.best_yaw, go_home,
                  panda.slip_fingers, descend, squeeze)


class SimSense:
    """``Sense`` of the object a pick is for, in the simulation: ``body``, unless after
    the lift neither finger touches it and both touch one of ``others`` (a grasp whose
    centre lies on a support closes on what lies on it; one beside an object closes
    on its neighbour), then that one from there on. ``held`` is the body sensed now.
    Judged after the lift, not as the fingers close: a toothpaste lying on a wallet is
    touched first by fingertips pressing on the wallet, and comes up with the lift."""

    def __init__(self, sim: Sim, panda: Panda, body: str, receiver: ReceiverZone,
                 others: Sequence[str] = ()) -> None:
        self.sim, self.panda, self.receiver = sim, panda, receiver
        self.held = body
        self.others = [o for o in others if o != body]
        self.start = {o: self.centre(o) for o in self.others}  # before the pick

    def centre(self, body: str | None = None) -> np.ndarray:
        lo, hi = self.sim.aabb(body or self.held)
        return (lo + hi) / 2.0

    def grip(self) -> np.ndarray | None:
        """``Sense.grip``: call after the lift; the new object's centre before the pick
        when the sense now follows it, else None."""
        if any(self.panda.finger_contacts(self.held)):
            return None
        for other in self.others:
            if all(self.panda.finger_contacts(other)):
                self.held = other
                return self.start[other]
        return None

    def sense(self) -> Sense:
        return Sense(
            finger_contacts=lambda: self.panda.finger_contacts(self.held),
            object_bounds=lambda: self.sim.aabb(self.held),
            in_receiver=lambda: self.receiver.holds(*self.sim.aabb(self.held)),
            sim_time=lambda: self.sim.time,
            grip=self.grip,
        )


def sim_sense(sim: Sim, panda: Panda, body: str, receiver: ReceiverZone) -> Sense:
    """``Sense`` for the pick of ``body`` alone in the simulation (``SimSense`` without
    others to follow)."""
    return SimSense(sim, panda, body, receiver).sense()
