"""The Panda: joints by name, forward kinematics, verified top-down IK, home, gripper."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from robots.camera import Camera
from robots.panda import (
    ANGLE_TOLERANCE,
    FINGER_JOINTS,
    HOME,
    MAX_OPENING,
    POSITION_TOLERANCE,
    TCP_OFFSET,
    Panda,
    RobotError,
    Unreachable,
    quat_to_rotation_matrix,
    rotation_angle,
    rotation_matrix_to_quat,
    top_down_rotation,
)
from robots.sim import Shape, Sim


@pytest.fixture(scope="module")
def world() -> Iterator[tuple[Sim, Panda]]:
    with Sim() as sim, Panda(sim) as panda:
        sim.add_box("table", (0.35, 0.45, 0.02), (0.5, 0.0, -0.02))
        yield sim, panda


def link_T(sim: Sim, panda: Panda, link: int) -> np.ndarray:
    pos, quat = sim.link_pose(panda.name, link)
    T = np.eye(4)
    T[:3, :3] = quat_to_rotation_matrix(quat)
    T[:3, 3] = pos
    return T


def test_joints_and_links_are_found_by_name(world: tuple[Sim, Panda]) -> None:
    sim, panda = world
    names = {j.index: j.name for j in sim.joints(panda.name)}
    assert [names[i] for i in panda.arm] == [f"panda_joint{k}" for k in range(1, 8)]
    assert [names[i] for i in panda.fingers] == list(FINGER_JOINTS)
    assert panda.lower.shape == panda.upper.shape == (7,)
    assert np.all(panda.lower < panda.upper)


def test_forward_kinematics_matches_the_simulation(world: tuple[Sim, Panda]) -> None:
    sim, panda = world
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(panda.lower, panda.upper)
        sim.reset_joints(panda.name, panda.arm, q)
        np.testing.assert_allclose(panda.kinematics.hand(q), link_T(sim, panda, panda.hand_link),
                                   atol=1e-6)
        np.testing.assert_allclose(panda.kinematics.tcp(q), panda.tcp_pose(), atol=1e-6)
    panda.reset(HOME, MAX_OPENING)


def test_tcp_is_the_urdf_grasp_target(world: tuple[Sim, Panda]) -> None:
    sim, panda = world
    links = {j.link_name: j.index for j in sim.joints(panda.name)}
    np.testing.assert_allclose(panda.tcp_pose(), link_T(sim, panda, links["panda_grasptarget"]),
                               atol=1e-6)
    hand = link_T(sim, panda, panda.hand_link)
    offset = hand[:3, :3].T @ (panda.tcp_pose()[:3, 3] - hand[:3, 3])
    np.testing.assert_allclose(offset, [0.0, 0.0, TCP_OFFSET], atol=1e-9)


def test_quaternion_helpers_round_trip() -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = quat_to_rotation_matrix(q)
        q2 = rotation_matrix_to_quat(R)
        assert abs(abs(np.dot(q, q2)) - 1.0) < 1e-9


def test_home_points_down_out_of_the_cameras_view(world: tuple[Sim, Panda]) -> None:
    sim, panda = world
    panda.reset(HOME, MAX_OPENING)
    T = panda.tcp_pose()
    assert T[2, 2] == pytest.approx(-1.0, abs=1e-6)  # gripper axis straight down
    frame = Camera().capture(sim)
    assert not np.any(frame.seg == sim.body_id(panda.name))


@pytest.mark.parametrize("yaw", [0.0, 0.7, -1.2, 2.5])
def test_ik_then_fk_returns_the_target(world: tuple[Sim, Panda], yaw: float) -> None:
    sim, panda = world
    for x in (0.32, 0.5, 0.68):
        for y in (-0.2, 0.0, 0.2):
            for z in (0.01, 0.15, 0.35):
                target = panda.top_down_T((x, y, z), yaw)
                q = panda.ik((x, y, z), yaw)
                assert np.all(q >= panda.lower) and np.all(q <= panda.upper)
                T = panda.kinematics.tcp(q)
                assert np.linalg.norm(T[:3, 3] - target[:3, 3]) <= POSITION_TOLERANCE
                assert rotation_angle(T[:3, :3], target[:3, :3]) <= ANGLE_TOLERANCE
    # and in the simulation itself
    sim.reset_joints(panda.name, panda.arm, q)
    assert np.linalg.norm(panda.tcp_pose()[:3, 3] - [0.68, 0.2, 0.35]) <= POSITION_TOLERANCE
    panda.reset(HOME, MAX_OPENING)


def test_ik_does_not_move_the_simulated_robot(world: tuple[Sim, Panda]) -> None:
    sim, panda = world
    before = panda.q()
    panda.ik((0.5, 0.1, 0.1), 0.3)
    np.testing.assert_array_equal(panda.q(), before)


def test_unreachable_pose_raises(world: tuple[Sim, Panda]) -> None:
    _, panda = world
    with pytest.raises(Unreachable, match="no IK solution"):
        panda.ik((1.3, 0.0, 0.02), 0.0)
    with pytest.raises(Unreachable):
        panda.best_yaw((0.0, 0.0, -0.5), 0.0)


def test_best_yaw_is_the_same_grasp(world: tuple[Sim, Panda]) -> None:
    _, panda = world
    for yaw in (-3.0, -1.0, 0.5, 2.0):
        best = panda.best_yaw((0.5, 0.05, 0.05), yaw)
        d = (best - yaw) % np.pi
        assert min(d, np.pi - d) < 1e-9
        np.testing.assert_allclose(top_down_rotation(best)[:, 2], [0, 0, -1])


def test_gripper_opens_to_a_width_and_closes_on_a_box(world: tuple[Sim, Panda]) -> None:
    sim, panda = world
    panda.set_gripper(0.05)
    sim.step(120)
    assert panda.opening() == pytest.approx(0.05, abs=1e-3)
    with pytest.raises(RobotError, match="opening"):
        panda.set_gripper(0.1)
    # a 3 cm box between the fingers, held by a closing grip
    q = panda.ik((0.5, 0.0, 0.02), 0.0)
    panda.reset(q, 0.06)
    sim.add_compound("cube", [Shape("box", (0.015, 0.015, 0.015))], 0.1, pos=(0.5, 0.0, 0.015))
    panda.set_gripper(0.0)
    sim.step(120)
    assert panda.finger_contacts("cube") == (True, True)
    assert panda.opening() == pytest.approx(0.03, abs=3e-3)
    pos = sim.joint_positions(panda.name, panda.fingers)
    assert pos[0] == pytest.approx(pos[1], abs=1e-3)  # the fingers move as one
    sim.remove("cube")
    panda.reset(HOME, MAX_OPENING)


def test_fingers_slip_and_get_their_friction_back(world: tuple[Sim, Panda]) -> None:
    sim, panda = world
    bid = sim.body_id(panda.name)

    def dynamics() -> list[tuple[float, float, float]]:  # lateral, spinning, stiffness
        return [(info[1], info[7], info[9]) for info in
                (sim.client.getDynamicsInfo(bid, link) for link in panda.finger_links)]

    grip = dynamics()
    assert all(lat == pytest.approx(Panda.FINGER_FRICTION) for lat, _, _ in grip)
    panda.slip_fingers(True)
    assert [(lat, spin) for lat, spin, _ in dynamics()] == [(0.0, 0.0)] * 2
    assert [k for _, _, k in dynamics()] == [k for _, _, k in grip]  # the stiff pads stay
    panda.slip_fingers(False)
    assert np.allclose(dynamics(), grip)
