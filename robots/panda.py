"""The Franka Panda of pybullet_data: arm, parallel gripper, top-down IK.

Frames (world: z up, Panda base at the origin):

- ``panda_hand``: the hand link of the URDF (z along the fingers, y the
  fingers' closing axis).
- TCP (tool centre point): the point midway between the finger pads,
  ``TCP_OFFSET`` = 0.105 m along the hand's z axis from ``panda_hand`` (the
  URDF's ``panda_grasptarget``). The fingertips end 0.00825 m beyond it
  (``FINGERTIP_BELOW_TCP``: where they touch in the simulation), the palm is
  0.039 m behind it (``PALM_ABOVE_TCP``).
- A top-down TCP pose is ``(position [m], yaw [rad])``: the gripper points
  straight down (hand z = world -z) and the fingers close along the world
  direction ``(cos yaw, sin yaw, 0)``. A parallel gripper is symmetric, so
  yaw and yaw + pi grasp alike; ``best_yaw`` picks the one the wrist prefers.

Joints and links are found by name. Forward kinematics is computed in numpy
from the URDF's joint origins (no simulation state is touched), so IK
solutions can be checked without moving the robot.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet_data

from robots.sim import Sim

URDF = "franka_panda/panda.urdf"
ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
FINGER_LINKS = ("panda_leftfinger", "panda_rightfinger")
HAND_LINK = "panda_hand"

TCP_OFFSET = 0.105  # [m] TCP along the hand's z axis from the panda_hand frame
# [m] fingertips beyond the TCP where they touch: the finger mesh ends 0.1122 m from the hand
# (7.2 mm beyond the TCP) and Bullet's collision margin around its convex hull adds 1.05 mm
# (tests/test_grasping.py measures it against the table)
FINGERTIP_BELOW_TCP = 0.00825
PALM_ABOVE_TCP = 0.039  # [m] lowest point of the palm (0.066 from the hand) behind the TCP
MAX_OPENING = 0.08  # [m] gripper opening range 0..0.08 (two fingers of 0..0.04)

# Arm folded back, gripper pointing down (fingers closing along world y): TCP at about
# (0.28, 0, 0.375), out of the top-down camera's view (checked in tests/test_panda.py).
HOME = (0.0, -0.9, 0.0, -2.7, 0.0, 1.8, np.pi / 4)

POSITION_TOLERANCE = 0.005  # [m] an IK solution must put the TCP this close...
ANGLE_TOLERANCE = np.radians(3.0)  # [rad] ...and orient it this close
IK_RESTARTS = 6  # pybullet IK calls per seed, each from the previous solution


class RobotError(RuntimeError):
    """A robot request that cannot be carried out."""


class Unreachable(RobotError):
    """No verified IK solution for a TCP pose (outside the reach or the joint limits)."""


# ---------------------------------------------------------------- small transforms
def rotation_matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) of a 3x3 rotation matrix."""
    m = np.asarray(R, float)
    t = np.trace(m)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def quat_to_rotation_matrix(q: Sequence[float]) -> np.ndarray:
    """3x3 rotation matrix of a quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def top_down_rotation(yaw: float) -> np.ndarray:
    """World rotation of the hand pointing down with the fingers closing along ``yaw``.

    Columns: hand x = (-sin yaw, cos yaw, 0), hand y = (cos yaw, sin yaw, 0)
    (the closing axis), hand z = (0, 0, -1).
    """
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[-s, c, 0.0], [c, s, 0.0], [0.0, 0.0, -1.0]])


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle [rad] of the rotation between two rotation matrices."""
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def wrap_angle(a: float) -> float:
    """Wrap an angle [rad] to [-pi, pi)."""
    return float((a + np.pi) % (2 * np.pi) - np.pi)


# ---------------------------------------------------------------- kinematics
@dataclass(frozen=True)
class _ChainJoint:
    name: str
    kind: str  # "revolute" or "fixed"
    origin: np.ndarray  # [4, 4] parent link -> joint frame
    axis: np.ndarray  # [3] in the joint frame


def _origin(el: ET.Element | None) -> np.ndarray:
    T = np.eye(4)
    if el is not None:
        xyz = [float(v) for v in el.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
        T[:3, :3] = _rpy_matrix(*rpy)
        T[:3, 3] = xyz
    return T


def load_chain(urdf: Path, tip_link: str) -> list[_ChainJoint]:
    """The joints from the URDF's root link to ``tip_link``, root first."""
    root = ET.parse(urdf).getroot()
    by_child = {j.find("child").get("link"): j for j in root.iter("joint")}
    chain: list[_ChainJoint] = []
    link = tip_link
    while link in by_child:
        j = by_child[link]
        axis = j.find("axis")
        chain.append(_ChainJoint(
            name=j.get("name"),
            kind=j.get("type"),
            origin=_origin(j.find("origin")),
            axis=np.array([float(v) for v in (axis.get("xyz") if axis is not None
                                              else "1 0 0").split()]),
        ))
        link = j.find("parent").get("link")
    if not chain:
        raise RobotError(f"link {tip_link!r} is not in {urdf}")
    return chain[::-1]


class Kinematics:
    """Forward kinematics of the arm from the URDF: base -> hand -> TCP, numpy only."""

    def __init__(self, urdf: Path, base_T: np.ndarray | None = None) -> None:
        self.chain = load_chain(urdf, HAND_LINK)
        movable = [j.name for j in self.chain if j.kind != "fixed"]
        if tuple(movable) != ARM_JOINTS:
            raise RobotError(f"unexpected arm joints {movable}; expected {list(ARM_JOINTS)}")
        self.base_T = np.eye(4) if base_T is None else np.asarray(base_T, float)
        self.hand_T_tcp = np.eye(4)
        self.hand_T_tcp[2, 3] = TCP_OFFSET

    def hand(self, q: Sequence[float]) -> np.ndarray:
        """World pose [4, 4] of the panda_hand frame for arm joints ``q`` [rad] (7)."""
        T = self.base_T.copy()
        qi = iter(q)
        for j in self.chain:
            T = T @ j.origin
            if j.kind != "fixed":
                R = np.eye(4)
                R[:3, :3] = _axis_angle(j.axis, float(next(qi)))
                T = T @ R
        return T

    def tcp(self, q: Sequence[float]) -> np.ndarray:
        """World pose [4, 4] of the TCP for arm joints ``q`` [rad]."""
        return self.hand(q) @ self.hand_T_tcp


# ---------------------------------------------------------------- the robot
class Panda:
    """A fixed-base Panda in a ``Sim``, controlled by joint position targets.

    Arm joint order is panda_joint1..7; the gripper opening [m] is the sum of
    the two finger joints.
    """

    ARM_FORCES = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # [N m] URDF efforts
    # Lateral friction, multiplied by the object's (about 0.9): a 30 N grip holds several
    # kg; more friction (1.5 was tried) jams the fingers on edge contacts at release.
    FINGER_FRICTION = 1.0
    FINGER_SPINNING_FRICTION = 0.05  # torsional, keeps off-centre grasps from pivoting
    GRIP_FORCE = 30.0  # [N] per finger when closing
    # [N] per finger once the fingers have closed at GRIP_FORCE, for the lift, the hold and
    # the carry: the Franka hand's continuous force (at 30 N a tall object held near its
    # top swung out of the fingers as the arm turned; closing at 70 N at once pushed a
    # thin shaft out from under a cover)
    CARRY_FORCE = 70.0
    OPEN_FORCE = 70.0  # [N] per finger when opening (the Franka hand's continuous force)
    GEAR_FORCE = 50.0  # [N] of the constraint that keeps the fingers symmetric
    PAD_STIFFNESS = 3.0e5  # [N/m] finger contacts (the URDF's 3e4 lets pads sink 1-3 mm)
    PAD_DAMPING = 3.0e3  # [N s/m]
    DAMPING = 0.01  # IK joint damping

    def __init__(self, sim: Sim, name: str = "panda",
                 base_pos: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.sim = sim
        self.name = name
        urdf = Path(pybullet_data.getDataPath()) / URDF
        sim.load_urdf(name, URDF, pos=base_pos, fixed=True)
        base_T = np.eye(4)
        base_T[:3, 3] = base_pos
        self.kinematics = Kinematics(urdf, base_T)
        joints = {j.name: j for j in sim.joints(name)}
        links = {j.link_name: j.index for j in sim.joints(name)}
        missing = [n for n in (*ARM_JOINTS, *FINGER_JOINTS) if n not in joints]
        if missing:
            raise RobotError(f"{URDF} lacks joints {missing}; it has {sorted(joints)}")
        self.arm = [joints[n].index for n in ARM_JOINTS]
        self.fingers = [joints[n].index for n in FINGER_JOINTS]
        self.finger_links = [links[n] for n in FINGER_LINKS]
        self.hand_link = links[HAND_LINK]
        self.lower = np.array([joints[n].lower for n in ARM_JOINTS])
        self.upper = np.array([joints[n].upper for n in ARM_JOINTS])
        movable = [j for j in sim.joints(name) if j.kind != "fixed"]
        self._ik_slot = {j.index: k for k, j in enumerate(movable)}
        self._ik_lower = [j.lower for j in movable]
        self._ik_upper = [j.upper for j in movable]
        for link in self.finger_links:
            sim.set_friction(name, link, self.FINGER_FRICTION, self.FINGER_SPINNING_FRICTION)
            # The URDF's friction anchors and soft pads (30 kN/m) let the pads sink into
            # the seams of compound objects and jam there: the fingers then do not open
            # although the motors pull them apart. Stiffer pads, no anchors.
            sim.set_contact(name, link, friction_anchor=False, stiffness=self.PAD_STIFFNESS,
                            damping=self.PAD_DAMPING)
        # The real fingers are linked mechanically; uncoupled, a held object drifts to one side.
        sim.add_gear(name, self.finger_links[0], self.finger_links[1], -1.0, self.GEAR_FORCE)
        # IK runs in a private kinematic copy, so seeding it never moves the simulated robot.
        self._ik_sim = Sim(gravity=0.0)
        self._ik_sim.load_urdf(name, URDF, pos=base_pos, fixed=True)
        self.reset(HOME, MAX_OPENING)

    def close(self) -> None:
        """Close the private IK client (the robot in ``sim`` stays)."""
        self._ik_sim.close()

    def __enter__(self) -> Panda:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------ state
    def reset(self, q: Sequence[float], opening: float) -> None:
        """Teleport the arm to ``q`` [rad] and the gripper to ``opening`` [m] and hold there."""
        self.sim.reset_joints(self.name, self.arm, q)
        half = float(np.clip(opening, 0.0, MAX_OPENING)) / 2.0
        self.sim.reset_joints(self.name, self.fingers, [half, half])
        self.hold_arm(q)
        self.set_gripper(opening)

    def q(self) -> np.ndarray:
        """Arm joint positions [rad] (7)."""
        return self.sim.joint_positions(self.name, self.arm)

    def qd(self) -> np.ndarray:
        """Arm joint velocities [rad/s] (7)."""
        return self.sim.joint_velocities(self.name, self.arm)

    def opening(self) -> float:
        """Current gripper opening [m] (distance the fingers moved apart)."""
        return float(self.sim.joint_positions(self.name, self.fingers).sum())

    def finger_speed(self) -> float:
        """Largest finger joint speed [m/s]."""
        return float(np.abs(self.sim.joint_velocities(self.name, self.fingers)).max())

    def tcp_pose(self) -> np.ndarray:
        """World pose [4, 4] of the TCP from the simulation's link state."""
        pos, quat = self.sim.link_pose(self.name, self.hand_link)
        T = np.eye(4)
        T[:3, :3] = quat_to_rotation_matrix(quat)
        T[:3, 3] = pos
        return T @ self.kinematics.hand_T_tcp

    # ------------------------------------------------------------ control
    def set_arm_targets(self, q: Sequence[float], qd: Sequence[float] | None = None) -> None:
        """Position control of the arm towards ``q`` [rad] with feed-forward ``qd`` [rad/s]."""
        self.sim.set_joint_targets(self.name, self.arm, q, self.ARM_FORCES, qd)

    def hold_arm(self, q: Sequence[float] | None = None) -> None:
        """Keep the arm at ``q`` (default: where it is) with zero target velocity."""
        self.set_arm_targets(self.q() if q is None else q)

    def set_gripper(self, opening: float, force: float | None = None) -> None:
        """Drive the fingers towards an opening [m] in [0, 0.08] with at most ``force`` [N]
        per finger (default: ``GRIP_FORCE`` closing, ``OPEN_FORCE`` opening)."""
        if not 0.0 <= opening <= MAX_OPENING + 1e-9:
            raise RobotError(f"gripper opening {opening:.4f} m outside [0, {MAX_OPENING}]")
        if force is None:
            force = self.GRIP_FORCE if opening < self.opening() else self.OPEN_FORCE
        half = opening / 2.0
        self.sim.set_joint_targets(self.name, self.fingers, [half, half], [force, force],
                                   position_gain=0.2, velocity_gain=1.0)

    def slip_fingers(self, slip: bool) -> None:
        """Frictionless fingers (``slip``) or their own friction back. For letting go
        only: opening needs no friction, and pybullet's contacts at the seams of objects
        built from primitives otherwise hold open fingers shut or keep an object hanging
        on one (docs/decisions.md, "Letting go"). Turning slip on also drops the
        fingers' cached contact points (``Sim.forget_contacts``): one kept with a stale
        normal held both fingers shut at any force (docs/decisions.md)."""
        lateral, spinning = (0.0, 0.0) if slip else (self.FINGER_FRICTION,
                                                     self.FINGER_SPINNING_FRICTION)
        for link in self.finger_links:
            self.sim.set_friction(self.name, link, lateral, spinning)
        if slip:
            self.sim.forget_contacts(self.name, self.finger_links)

    def finger_contacts(self, body: str) -> tuple[bool, bool]:
        """Whether the left and the right finger touch body ``body``."""
        touching = {c.link_a for c in self.sim.contacts(self.name, body)}
        return self.finger_links[0] in touching, self.finger_links[1] in touching

    # ------------------------------------------------------------ kinematics
    def top_down_T(self, position: Sequence[float], yaw: float) -> np.ndarray:
        """World pose [4, 4] of a top-down TCP at ``position`` [m] closing along ``yaw`` [rad]."""
        T = np.eye(4)
        T[:3, :3] = top_down_rotation(yaw)
        T[:3, 3] = position
        return T

    def pose_error(self, q: Sequence[float], target_T: np.ndarray) -> tuple[float, float]:
        """TCP position error [m] and orientation error [rad] of joints ``q`` vs ``target_T``."""
        T = self.kinematics.tcp(q)
        return (float(np.linalg.norm(T[:3, 3] - target_T[:3, 3])),
                rotation_angle(T[:3, :3], target_T[:3, :3]))

    def ik(self, position: Sequence[float], yaw: float,
           seeds: Sequence[Sequence[float]] | None = None) -> np.ndarray:
        """Arm joints [rad] (7) that put a top-down TCP at ``position`` [m] with ``yaw`` [rad].

        pybullet's damped IK with joint limits and a rest pose, started from
        each seed (default: the current joints, then the home pose turned
        towards the target) with that seed as the rest pose. The first
        solution within 5 mm and 3 deg by forward kinematics is returned;
        otherwise ``Unreachable`` is raised.
        """
        target = self.top_down_T(position, yaw)
        hand_target = target @ np.linalg.inv(self.kinematics.hand_T_tcp)
        quat = rotation_matrix_to_quat(hand_target[:3, :3])
        if seeds is None:
            seeds = self.default_seeds(position)
        best = (np.inf, np.inf)
        for seed in seeds:
            q = self._ik_from(hand_target[:3, 3], quat, np.asarray(seed, float), target)
            err = self.pose_error(q, target)
            if err[0] <= POSITION_TOLERANCE and err[1] <= ANGLE_TOLERANCE:
                return q
            best = min(best, err)
        raise Unreachable(
            f"no IK solution for the TCP at {np.round(position, 3).tolist()} m, yaw "
            f"{np.degrees(yaw):.1f} deg: best miss {best[0] * 1000:.1f} mm / "
            f"{np.degrees(best[1]):.1f} deg (allowed {POSITION_TOLERANCE * 1000:.0f} mm / "
            f"{np.degrees(ANGLE_TOLERANCE):.0f} deg)"
        )

    def default_seeds(self, position: Sequence[float]) -> list[np.ndarray]:
        """IK seeds: the current joints, home turned towards ``position``, and home."""
        facing = np.array(HOME)
        facing[0] = float(np.clip(np.arctan2(position[1], position[0]), self.lower[0],
                                  self.upper[0]))
        return [self.q(), facing, np.array(HOME)]

    def _ik_from(self, pos: np.ndarray, quat: np.ndarray, seed: np.ndarray,
                 target: np.ndarray) -> np.ndarray:
        """Solve from ``seed`` in the private kinematic client, restarting from each
        solution (pybullet's null-space IK trades accuracy for the rest pose)."""
        ik = self._ik_sim
        n = len(self._ik_slot)
        rest = np.zeros(n)
        for j, qj in zip(self.arm, seed, strict=True):
            rest[self._ik_slot[j]] = qj
        lower, upper = np.array(self._ik_lower), np.array(self._ik_upper)
        q = np.clip(seed, self.lower, self.upper)
        for k in range(IK_RESTARTS):
            ik.reset_joints(self.name, self.arm, q)
            if k > 0:  # rest at the last solution: no null-space pull away from the target
                for j, qj in zip(self.arm, q, strict=True):
                    rest[self._ik_slot[j]] = qj
            sol = ik.inverse_kinematics(self.name, self.hand_link, pos, quat, lower, upper,
                                        upper - lower, rest, [self.DAMPING] * n,
                                        max_iterations=200, threshold=1e-6)
            q = np.clip([sol[self._ik_slot[j]] for j in self.arm], self.lower, self.upper)
            err = self.pose_error(q, target)
            if err[0] <= POSITION_TOLERANCE / 10 and err[1] <= ANGLE_TOLERANCE / 10:
                break
        return q

    def best_yaw(self, position: Sequence[float], yaw: float) -> float:
        """Of ``yaw`` and ``yaw + pi`` (the same grasp), the one whose IK solution keeps the
        wrist (panda_joint7) farthest from its limits; ``Unreachable`` if neither works."""
        best, best_margin, last_error = None, -np.inf, None
        for candidate in (wrap_angle(yaw), wrap_angle(yaw + np.pi)):
            try:
                q = self.ik(position, candidate)
            except Unreachable as e:
                last_error = e
                continue
            margin = min(q[6] - self.lower[6], self.upper[6] - q[6])
            if margin > best_margin:
                best, best_margin = candidate, margin
        if best is None:
            raise last_error
        return best
