"""Image grasp -> gripper pose, the pick-and-handover primitive (fakes and the real sim)."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest

from objects.grasps import Grasp
from robots.camera import Camera
from robots.grasp_pose import (
    GRASP_DEPTH,
    HAND_LENGTH,
    HAND_WIDTH,
    LAYER_EDGE,
    MIN_GRIP,
    OPENING_MARGIN,
    TIP_CLEARANCE,
    GraspPose,
    finger_footprints,
    grasp_to_pose,
    lower_layer,
    rectangle_mask,
)
from robots.grasping import (
    OUTCOMES,
    HandoverPose,
    Motion,
    PickConfig,
    ReceiverZone,
    Sense,
    pick_and_handover,
)
from robots.nudge import NUDGE_TOP_TOLERANCE, NUDGES, nudge_to_clear
from robots.panda import (
    FINGERTIP_BELOW_TCP,
    HOME,
    MAX_OPENING,
    PALM_ABOVE_TCP,
    Panda,
    RobotError,
    Unreachable,
)
from robots.sim import Shape, Sim
from robots.sim_adapters import SimSense, sim_motion, sim_sense

CAM = Camera()


def depth_of(heights: np.ndarray) -> np.ndarray:
    """The depth image [m along the optical axis] of a height map [m] (camera straight down)."""
    return (CAM.config.eye[2] - heights).astype(np.float32)


def flat(height: float = 0.0) -> np.ndarray:
    return np.full((CAM.config.height, CAM.config.width), height)


def block(heights: np.ndarray, u0: int, u1: int, v0: int, v1: int, z: float) -> np.ndarray:
    out = heights.copy()
    out[v0:v1, u0:u1] = z
    return out


# ---------------------------------------------------------------- grasp -> pose
def test_rectangle_mask_area_is_w_times_h() -> None:
    for theta in (0.0, 30.0, -75.0):
        g = Grasp(160.0, 150.0, theta, 40.0, 12.0)
        assert rectangle_mask((320, 320), g).sum() == pytest.approx(40 * 12, rel=0.1)


def test_pose_of_a_box_top() -> None:
    heights = block(flat(), 150, 170, 140, 160, 0.05)  # a 5 cm block under the grasp
    g = Grasp(160.0, 150.0, 0.0, 30.0, 10.0)
    pose = grasp_to_pose(g, depth_of(heights), CAM)
    assert pose.top == pytest.approx(0.05, abs=1e-4)
    assert pose.position[2] == pytest.approx(0.05 - GRASP_DEPTH, abs=1e-4)
    ray = CAM.pixel_to_plane(160.0, 150.0, pose.position[2])
    np.testing.assert_allclose(pose.position, ray, atol=1e-9)
    assert pose.yaw == pytest.approx(CAM.image_theta_to_world_yaw(0.0))
    mpp = CAM.config.metres_per_pixel(pose.position[2])
    assert pose.opening == pytest.approx(30.0 * mpp + OPENING_MARGIN)


def test_flat_object_keeps_the_fingertips_off_the_table() -> None:
    heights = block(flat(), 150, 170, 140, 160, 0.008)
    pose = grasp_to_pose(Grasp(160.0, 150.0, 0.0, 30.0, 10.0), depth_of(heights), CAM)
    assert pose.position[2] == pytest.approx(FINGERTIP_BELOW_TCP + TIP_CLEARANCE, abs=1e-6)


def test_something_under_a_finger_raises_the_grasp() -> None:
    heights = block(flat(), 150, 170, 140, 160, 0.06)  # the object
    g = Grasp(160.0, 150.0, 0.0, 40.0, 10.0)
    free = grasp_to_pose(g, depth_of(heights), CAM)
    assert free.clear
    mpp = CAM.config.metres_per_pixel(free.position[2])
    right = finger_footprints(g, free.opening, mpp)[1]
    assert right.x > 160.0 + 20.0  # beside the rectangle, where the open finger is
    under = block(heights, int(right.x) - 2, int(right.x) + 3, 140, 160, 0.045)
    blocked = grasp_to_pose(g, depth_of(under), CAM)
    assert blocked.position[2] == pytest.approx(0.045 + FINGERTIP_BELOW_TCP + TIP_CLEARANCE,
                                                abs=1e-4)
    assert blocked.position[2] > free.position[2] and not blocked.clear


def test_opening_is_clamped_to_the_gripper() -> None:
    wide = grasp_to_pose(Grasp(160.0, 150.0, 0.0, 120.0, 10.0), depth_of(flat()), CAM)
    assert wide.opening == MAX_OPENING


def test_grasp_outside_the_image_is_refused() -> None:
    with pytest.raises(RobotError, match="outside"):
        grasp_to_pose(Grasp(400.0, 10.0, 0.0, 20.0, 10.0), depth_of(flat()), CAM)


def test_pose_reads_the_same_pixels_as_the_rectangle_mask() -> None:
    """The pose's heights come from each rectangle's bounding box: the same pixels as the
    whole-image mask, rotated or partly off the image."""
    from robots.grasp_pose import _values_in

    rng = np.random.default_rng(0)
    heights = rng.uniform(0.0, 0.1, (CAM.config.height, CAM.config.width))
    for _ in range(200):
        g = Grasp(*rng.uniform(-10, 330, 2), rng.uniform(-90, 90), *rng.uniform(0.5, 60, 2))
        expect = np.sort(heights[rectangle_mask(heights.shape, g)])
        np.testing.assert_array_equal(np.sort(_values_in(heights, g)), expect)


def blocked_bar() -> tuple[np.ndarray, Grasp]:
    """A 3 cm bar lying along the image y axis with a 4.5 cm block beside its right side,
    under where the grasp's right finger comes down; the grasp straddles the bar."""
    heights = block(flat(), 154, 166, 110, 190, 0.03)
    heights = block(heights, 172, 190, 140, 160, 0.045)
    return heights, Grasp(160.0, 150.0, 0.0, 20.0, 10.0)


def test_nudge_slides_a_blocked_grasp_along_the_object() -> None:
    heights, g = blocked_bar()
    assert not grasp_to_pose(g, depth_of(heights), CAM).clear
    found = nudge_to_clear(g, depth_of(heights), CAM)
    assert found is not None
    nudge, rect, pose = found
    assert pose.clear and pose.top == pytest.approx(0.03, abs=1e-4)
    assert pose.position[2] == pytest.approx(0.03 - 0.015, abs=1e-4)  # half-way down
    assert nudge.slide != 0.0 or nudge.turn != 0.0  # off the block, still on the bar
    assert 154 <= rect.x <= 166 and 110 <= rect.y <= 190
    # the smallest that works: no nudge of a smaller size is clear
    smaller = [n for n in NUDGES if n.size < nudge.size]
    assert all(nudge_to_clear(g, depth_of(heights), CAM, nudges=[n]) is None for n in smaller)


def test_nudge_widens_a_grasp_whose_fingers_land_on_its_own_object() -> None:
    heights = block(flat(), 150, 171, 140, 160, 0.03)  # 21 px wide, the grasp says 14
    g = Grasp(160.5, 150.0, 0.0, 14.0, 10.0)
    assert not grasp_to_pose(g, depth_of(heights), CAM).clear
    nudge, _, pose = nudge_to_clear(g, depth_of(heights), CAM)
    assert nudge.widen > 0 and pose.clear
    assert pose.opening > grasp_to_pose(g, depth_of(heights), CAM).opening


def test_no_nudge_when_the_object_is_blocked_all_round() -> None:
    """A 1.5 cm bump on a cover: every finger lands on the cover, and nudges that leave
    the bump see another top."""
    heights = block(flat(), 120, 200, 110, 190, 0.06)  # the cover
    heights = block(heights, 155, 165, 145, 155, 0.075)  # a 1.5 cm bump on it
    g = Grasp(160.0, 150.0, 0.0, 10.0, 10.0)
    assert not grasp_to_pose(g, depth_of(heights), CAM).clear
    assert nudge_to_clear(g, depth_of(heights), CAM) is None
    assert NUDGE_TOP_TOLERANCE < 0.015


def heights_at(heights: np.ndarray) -> np.ndarray:
    """The world heights ``grasp_to_pose`` reads back from ``depth_of(heights)``."""
    from robots.grasp_pose import _heights

    return _heights(depth_of(heights), CAM)


def tube_on_a_box() -> tuple[np.ndarray, Grasp]:
    """A 2 cm thick bar (top 6.5 cm) lying across a 4.5 cm box that is narrower (30 px)
    than the grasp's opening (40 px + margin): the open fingers come down on the table
    beside the box, and closing at the usual depth they would meet the box first."""
    heights = block(flat(), 145, 175, 120, 180, 0.045)  # the box
    heights = block(heights, 154, 166, 100, 200, 0.065)  # the bar on it
    return heights, Grasp(160.0, 150.0, 0.0, 40.0, 10.0)


def test_fingers_are_raised_above_a_support_narrower_than_the_opening() -> None:
    heights, g = tube_on_a_box()
    pose = grasp_to_pose(g, depth_of(heights), CAM)
    # half-way down from the bar's top to the box's, as from an object's top to the table
    assert pose.position[2] == pytest.approx((0.065 + 0.045) / 2, abs=1e-4)
    assert pose.position[2] - FINGERTIP_BELOW_TCP >= 0.045 + TIP_CLEARANCE  # above the box
    assert pose.clear and pose.grip >= MIN_GRIP
    # the depth the table alone would give puts the fingertips below the box's top
    assert 0.065 - GRASP_DEPTH - FINGERTIP_BELOW_TCP < 0.045
    mpp = CAM.config.metres_per_pixel(0.04)
    assert lower_layer(heights_at(heights), g, pose.opening, mpp, 0.033) == pytest.approx(
        0.045, abs=1e-4)


def test_a_layer_with_a_bevelled_edge_is_still_a_layer() -> None:
    """The box under the bar is 1.5 mm lower along its outer 3 px (a rounded edge, as a
    remote controller's): the flat run starts inside the edge, and the fingers are raised
    above the box as for a square one. (Read from the first pixel met, the run is 3 px
    long: a pliers on a remote controller closed on the remote in a `multi` batch.)"""
    heights, g = tube_on_a_box()
    for cols in ((145, 148), (172, 175)):
        heights[120:180, cols[0]:cols[1]] = 0.0435
    pose = grasp_to_pose(g, depth_of(heights), CAM)
    assert pose.position[2] == pytest.approx((0.065 + 0.045) / 2, abs=1e-4)
    assert pose.clear and pose.grip >= MIN_GRIP
    mpp = CAM.config.metres_per_pixel(0.04)
    assert round(LAYER_EDGE / mpp) >= 3
    assert lower_layer(heights_at(heights), g, pose.opening, mpp, 0.033) == pytest.approx(
        0.045, abs=1e-4)


def test_a_layer_with_a_step_before_the_object_is_still_a_layer() -> None:
    """The box under the bar has a 1.5 mm step on its top 4 px in from its edge (a remote
    controller's buttons): the flat run ends in that step, and the rise to the bar comes
    after it; still a layer (a toothpaste on a remote controller was handed over with
    the remote, `multi` seed 23)."""
    heights, g = tube_on_a_box()
    heights[120:180, 149:154] = 0.0465
    heights[120:180, 166:171] = 0.0465
    mpp = CAM.config.metres_per_pixel(0.04)
    assert 4 * mpp >= 0.005  # the run before the step is long enough
    assert lower_layer(heights_at(heights), g, 0.078, mpp, 0.033) == pytest.approx(
        0.045, abs=1e-4)
    pose = grasp_to_pose(g, depth_of(heights), CAM)
    assert pose.position[2] == pytest.approx((0.065 + 0.045) / 2, abs=1e-4)


def test_a_layer_right_at_the_open_fingertip_is_the_fingers_layer() -> None:
    """A support whose edge is right at an open fingertip's inner face: the fingertip comes
    down on the table beside it, and closing meets the support before the bar, which is
    a layer (a toothpaste on a towel, `multi` seed 23). When the fingertip comes down on
    the support itself, that is ``floor``'s (no layer)."""
    mpp = CAM.config.metres_per_pixel(0.04)
    g = Grasp(160.0, 150.0, 0.0, 30.0, 10.0)
    opening = 39.9 * mpp  # the profile spans columns 140-179 (40 px); the fingertips beyond
    bar = block(flat(), 154, 166, 100, 200, 0.065)
    at_face = block(block(flat(), 140, 180, 120, 180, 0.045), 154, 166, 100, 200, 0.065)
    under_tip = block(block(flat(), 130, 190, 120, 180, 0.045), 154, 166, 100, 200, 0.065)
    assert lower_layer(heights_at(at_face), g, opening, mpp, 0.033) == pytest.approx(
        0.045, abs=1e-4)
    assert lower_layer(heights_at(under_tip), g, opening, mpp, 0.033) is None
    assert lower_layer(heights_at(bar), g, opening, mpp, 0.033) is None


def test_a_layer_that_leaves_too_little_grip_is_not_climbed() -> None:
    """A 4 mm bar on a 1 cm slab narrower than the opening: above the slab the fingers
    would hold 2 mm of the bar, under ``MIN_GRIP``; the depth stays the table's."""
    heights = block(flat(), 145, 175, 120, 180, 0.010)
    heights = block(heights, 154, 166, 100, 200, 0.014)
    g = Grasp(160.0, 150.0, 0.0, 40.0, 10.0)
    mpp = CAM.config.metres_per_pixel(0.01)
    assert lower_layer(heights_at(heights), g, 0.078, mpp, 0.002) == pytest.approx(0.01, abs=1e-4)
    assert 0.014 - 0.010 - TIP_CLEARANCE < MIN_GRIP
    pose = grasp_to_pose(g, depth_of(heights), CAM)
    assert pose.position[2] == pytest.approx(FINGERTIP_BELOW_TCP + TIP_CLEARANCE, abs=1e-6)


def round_body(kind: str, radius: float, cx: float, cy: float, axis_deg: float) -> np.ndarray:
    """Heights of a sphere, or a cylinder lying along ``axis_deg`` (image), on the table,
    raised 2 mm on a foot: an apple, a banana's or a tube's cross-section."""
    zc = radius + 0.002
    mpp = CAM.config.metres_per_pixel(zc)
    v, u = np.mgrid[0:CAM.config.height, 0:CAM.config.width]
    du, dv = (u + 0.5 - cx) * mpp, (v + 0.5 - cy) * mpp
    if kind == "cylinder":
        t = np.radians(axis_deg)
        d2 = (-du * np.sin(t) + dv * np.cos(t)) ** 2  # squared distance from the axis
    else:
        d2 = du**2 + dv**2
    return np.where(d2 < radius**2, zc + np.sqrt(np.clip(radius**2 - d2, 0, None)), 0.0)


@pytest.mark.parametrize("kind", ["sphere", "cylinder"])
def test_a_round_object_is_no_layer_of_its_own(kind: str) -> None:
    """Round bodies on the table at random sub-pixel places, sizes and grasp angles (up to
    30 deg off square): their flanks rise too fast to read as a flat layer, so they are
    held at the table's depth rule. (Looser layer settings, a 3 mm run within 2 mm, took
    a banana's flank for a layer in a `multi` batch.)"""
    rng = np.random.default_rng(16)
    for _ in range(60):
        radius = rng.uniform(0.012, 0.035)
        cx, cy = 160.0 + rng.uniform(-1, 1), 150.0 + rng.uniform(-1, 1)
        axis = rng.uniform(-90, 90)
        heights = round_body(kind, radius, cx, cy, axis)
        mpp = CAM.config.metres_per_pixel(radius)
        theta = axis + 90.0 + rng.uniform(-30, 30)
        g = Grasp(cx, cy, theta, 2 * radius / mpp, rng.uniform(6, 14))
        pose = grasp_to_pose(g, depth_of(heights), CAM)
        table = max(pose.top - min(GRASP_DEPTH, pose.top / 2), FINGERTIP_BELOW_TCP + TIP_CLEARANCE)
        assert pose.position[2] == pytest.approx(table, abs=1e-6), (radius, axis, theta)
        assert lower_layer(heights_at(heights), g, pose.opening, mpp,
                           pose.position[2] - FINGERTIP_BELOW_TCP) is None


def test_a_tall_neighbour_under_the_hand_makes_the_grasp_not_clear() -> None:
    """A 3 cm bar with a 9 cm block along the closing direction, beyond the open fingers
    but under the hand: the hand would come down on the block. Across the closing
    direction, outside the hand's width, the same block is harmless."""
    bar = block(flat(), 154, 166, 100, 200, 0.03)
    g = Grasp(160.0, 150.0, 0.0, 20.0, 10.0)
    free = grasp_to_pose(g, depth_of(bar), CAM)
    assert free.clear
    mpp = CAM.config.metres_per_pixel(free.position[2])
    reach = HAND_LENGTH / 2 / mpp  # px from the centre along the closing direction
    assert reach > 50 > 20 + 0.0075 / mpp  # beyond the finger footprints, under the hand
    blocked = grasp_to_pose(g, depth_of(block(bar, 205, 215, 140, 160, 0.09)), CAM)
    assert not blocked.clear and blocked.grip < 0  # the fingers stop above the bar
    assert blocked.position[2] == pytest.approx(0.09 - PALM_ABOVE_TCP, abs=1e-4)
    aside = 150 + int(HAND_WIDTH / 2 / mpp) + 3
    assert grasp_to_pose(g, depth_of(block(bar, 150, 170, aside, aside + 10, 0.09)), CAM).clear


def test_hand_footprint_covers_the_simulated_hand() -> None:
    """``HAND_LENGTH`` x ``HAND_WIDTH`` around the TCP covers the panda_hand link's bounds
    with the gripper pointing down (to 1 mm: they reach 0.108 m one way and 0.104 m the
    other along the closing direction); its underside reaches at most 5 mm below the palm
    (``PALM_ABOVE_TCP``), which the check takes as the hand's: a neighbour that high is
    pushed aside, not stood on."""
    sim = Sim()
    try:
        panda = Panda(sim)
        for yaw, along in ((0.0, 0), (np.pi / 2, 1)):
            q = panda.ik((0.5, 0.0, 0.2), yaw)
            sim.reset_joints(panda.name, panda.arm, q)
            tcp = panda.tcp_pose()[:3, 3]
            bounds = sim.client.getAABB(sim.body_id(panda.name), panda.hand_link)
            lo, hi = (np.asarray(b) - tcp for b in bounds)
            assert max(-lo[along], hi[along]) <= HAND_LENGTH / 2 + 0.001
            assert max(-lo[1 - along], hi[1 - along]) <= HAND_WIDTH / 2
            assert lo[2] >= PALM_ABOVE_TCP - 0.005
    finally:
        sim.close()


def test_fingertips_touch_where_fingertip_below_tcp_says() -> None:
    """With the gripper pointing down and the TCP ``FINGERTIP_BELOW_TCP`` + g above a table,
    the simulated fingertips are g above it (to 0.1 mm, any yaw or opening): the finger
    mesh ends 7.2 mm beyond the TCP, and Bullet's collision margin adds 1.05 mm, so a
    clearance worked out from the mesh alone touches the table."""
    from objects.scene import TABLE_NAME, add_table

    sim = Sim()
    try:
        panda = Panda(sim)
        add_table(sim)
        robot, table = sim.body_id(panda.name), sim.body_id(TABLE_NAME)
        for yaw, opening in ((0.0, 0.08), (0.4, 0.05), (1.2, 0.02)):
            for gap in (0.0, 0.001, 0.002):
                panda.reset(panda.ik((0.5, 0.0, FINGERTIP_BELOW_TCP + gap), yaw), opening)
                tcp_z = panda.tcp_pose()[2, 3]
                for link in panda.finger_links:
                    points = sim.client.getClosestPoints(robot, table, 0.05, linkIndexA=link)
                    tip = min(pt[8] for pt in points)
                    assert tip == pytest.approx(tcp_z - FINGERTIP_BELOW_TCP, abs=1e-4)
    finally:
        sim.close()


def test_receiver_zone_contains_its_inside_only() -> None:
    zone = ReceiverZone()
    cx, cy = zone.center
    assert zone.contains((cx, cy, zone.floor_z + 0.02))
    assert not zone.contains((cx + zone.half[0] + 0.01, cy, zone.floor_z + 0.02))
    assert not zone.contains((cx, cy, zone.floor_z + zone.wall + 0.05))
    assert not zone.contains((cx, cy, 0.0))


def test_receiver_zone_holds_what_lies_or_stands_in_it() -> None:
    zone = ReceiverZone()
    cx, cy, f = zone.center[0], zone.center[1], zone.floor_z
    assert zone.holds((cx - 0.05, cy - 0.02, f), (cx + 0.05, cy + 0.02, f + 0.03))  # lying
    # a phone 13.4 cm tall standing on end: its centre is above the 6 cm wall, yet it is in
    assert zone.holds((cx - 0.005, cy - 0.033, f), (cx + 0.005, cy + 0.033, f + 0.134))
    assert not zone.contains((cx, cy, f + 0.067))
    # a screwdriver across the rim, its middle over the tray
    assert not zone.holds((cx - 0.02, cy - 0.22, f + zone.wall), (cx + 0.02, cy + 0.005,
                                                                   f + zone.wall + 0.027))
    # a banana draped over a wall, one end hanging below the floor, its centre in the tray
    assert zone.holds((cx - 0.06, cy - 0.18, f - 0.03), (cx + 0.06, cy + 0.05, f + 0.1))
    assert not zone.holds((cx + 0.3, cy, f), (cx + 0.34, cy + 0.04, f + 0.03))  # beside it
    assert not zone.holds((cx - 0.02, cy - 0.02, 0.0), (cx + 0.02, cy + 0.02, 0.04))  # under


# ---------------------------------------------------------------- the primitive, with fakes
@dataclass
class FakeWorld:
    """Records the motion calls; the object follows the gripper while both fingers hold it."""

    contact_from: float = 0.0  # sim time the fingers start touching (inf: never)
    lose_at: float = np.inf  # sim time the object falls out
    receiver_hit: bool = True
    unreachable: bool = False
    sticky: int = 0  # releases after which the object stays on a finger
    line_fails_above: float = np.inf  # straight lines ending higher than this are Unreachable
    slips: bool = False  # the hand has the frictionless-fingers switch (Motion.slip_fingers)
    squeezes: bool = False  # the hand raises its grip once closed (Motion.squeeze)

    def __post_init__(self) -> None:
        self.stuck = False
        self.t = 0.0
        self.calls: list[str] = []
        self.tcp = np.array([0.3, 0.0, 0.4])
        self.closed = False
        self.obj = np.array([0.5, 0.0, 0.02])

    def holding(self) -> bool:
        return self.closed and self.contact_from <= self.t < self.lose_at

    def advance(self, dt: float, tcp: np.ndarray | None = None) -> None:
        self.t += dt
        if tcp is not None:
            if self.holding():
                self.obj = self.obj + (tcp - self.tcp)
            self.tcp = np.asarray(tcp, float)
        if not self.holding():
            self.obj = np.array([self.obj[0], self.obj[1], 0.02])

    def motion(self) -> Motion:
        def move_to(p: np.ndarray, yaw: float) -> None:
            self.calls.append("move_to")
            self.advance(1.0, np.asarray(p, float))

        def move_line(p: np.ndarray, yaw: float, speed: float) -> None:
            if p[2] > self.line_fails_above:
                self.calls.append("line refused")
                raise Unreachable("fake: IK jumps along the line")
            self.calls.append("line")
            self.advance(1.0, np.asarray(p, float))

        def open_gripper(w: float) -> None:
            self.calls.append(f"open {w:.2f}")
            if self.holding():
                self.released_at = self.obj.copy()
            self.stuck = (self.closed or self.stuck) and self.sticky > 0
            self.sticky -= int(self.stuck)
            self.closed = False
            self.advance(0.2)

        def close_gripper() -> None:
            self.calls.append("close")
            self.closed = True
            self.advance(0.2)

        def wait(s: float) -> None:
            self.calls.append(f"wait {s:.0f}")
            self.advance(s)

        def best_yaw(p: np.ndarray, yaw: float) -> float:
            if self.unreachable:
                raise Unreachable("fake: out of reach")
            return yaw

        def go_home() -> None:
            self.calls.append("home")
            self.advance(1.0, np.array([0.3, 0.0, 0.4]))

        def slip_fingers(on: bool) -> None:
            self.calls.append(f"slip {'on' if on else 'off'}")

        def squeeze() -> None:
            self.calls.append("squeeze")

        return Motion(move_to, move_line, open_gripper, close_gripper, wait, best_yaw, go_home,
                      slip_fingers if self.slips else None, None,
                      squeeze if self.squeezes else None)

    def sense(self) -> Sense:
        return Sense(lambda: (self.holding() or self.stuck, self.holding()),
                     lambda: (self.obj - 0.02, self.obj + 0.02),
                     lambda: self.receiver_hit and not self.stuck, lambda: self.t)


POSE = GraspPose((0.5, 0.0, 0.02), 0.3, 0.05, 0.04)


def run(world: FakeWorld):  # noqa: ANN201 - ExecutionResult
    return pick_and_handover(POSE, world.motion(), world.sense())


def test_grip_switch_judges_the_object_held_from_where_it_lay() -> None:
    world = FakeWorld()
    expected = (np.array([0.3, 0.3, 0.48]), np.array([0.34, 0.34, 0.52]))  # another object
    switched = []

    def bounds() -> tuple[np.ndarray, np.ndarray]:
        return (world.obj - 0.02, world.obj + 0.02) if switched else expected

    def grip() -> np.ndarray:
        world.calls.append("grip")
        switched.append(True)
        return np.array([0.5, 0.0, 0.02])  # where the held object lay

    base = world.sense()
    sense = Sense(base.finger_contacts, bounds, base.in_receiver, base.sim_time, grip=grip)
    res = pick_and_handover(POSE, world.motion(), sense)
    # the rise is measured on the held object from where it lay (not from 0.5 m)
    assert res.outcome == "handed_over", res.detail
    close = world.calls.index("close")
    assert world.calls[close + 1:close + 3] == ["line", "grip"]  # judged after the lift
    assert world.calls.count("grip") == 1


def test_success_goes_through_every_stage_in_order() -> None:
    world = FakeWorld()
    res = run(world)
    assert res.outcome == "handed_over" and res.execution is True and res.handover is True
    assert all(res.stages.values())
    assert world.calls == ["open 0.05", "move_to", "line", "close", "line", "wait 3", "move_to",
                           "wait 1", "line", "open 0.05", "line", "wait 2", "open 0.08", "home"]
    # let go with the object's bottom lowered to the release height
    assert world.released_at[2] - 0.02 == pytest.approx(HandoverPose().release_z)
    assert res.sim_time["hold"] == pytest.approx(PickConfig().hold_s)


def test_the_grip_is_raised_once_closed_before_the_lift() -> None:
    world = FakeWorld()
    world.squeezes = True
    res = run(world)
    assert res.outcome == "handed_over", res.detail
    assert world.calls[3:6] == ["close", "squeeze", "line"]  # closed, raised, lifted
    assert world.calls.count("squeeze") == 1


def test_empty_grip_is_grasp_failed() -> None:
    res = run(FakeWorld(contact_from=np.inf))
    assert res.outcome == "grasp_failed" and res.outcome in OUTCOMES
    assert res.stages["grasped"] is False and res.stages["lifted"] is False
    assert res.execution is None and res.handover is None


def test_object_lost_during_the_hold_is_dropped() -> None:
    res = run(FakeWorld(lose_at=5.5))  # after the lift, before 3 s are up
    assert res.outcome == "dropped" and res.stages["lifted"] is True
    assert res.execution is False and res.handover is None


def test_object_lost_on_the_way_is_dropped_after_execution() -> None:
    res = run(FakeWorld(lose_at=8.0))
    assert res.outcome == "dropped" and res.execution is True and res.handover is False
    assert res.stages["at_handover"] is False


def test_missing_the_receiver_is_dropped() -> None:
    res = run(FakeWorld(receiver_hit=False))
    assert res.outcome == "dropped" and res.handover is False and res.stages["released"] is False


def test_object_stuck_on_a_finger_is_let_go_wide_then_regripped() -> None:
    world = FakeWorld(sticky=1)
    assert run(world).outcome == "handed_over"
    release = world.calls[world.calls.index("wait 1"):]
    assert release[:5] == ["wait 1", "line", "open 0.05", "open 0.08", "line"]
    world = FakeWorld(sticky=2)
    assert run(world).outcome == "handed_over"
    release = world.calls[world.calls.index("wait 1"):]
    assert release[:6] == ["wait 1", "line", "open 0.05", "open 0.08", "close", "open 0.08"]


def test_fingers_slip_only_while_letting_go() -> None:
    # lowered with the grip's friction, frictionless from the first opening until the
    # object has landed, friction back before the trial is judged and the arm goes home
    world = FakeWorld(sticky=1, slips=True)
    assert run(world).outcome == "handed_over"
    release = world.calls[world.calls.index("wait 1"):]
    assert release[:8] == ["wait 1", "line", "slip on", "open 0.05", "open 0.08", "line",
                           "wait 2", "slip off"]
    assert world.calls.count("slip on") == world.calls.count("slip off") == 1
    world = FakeWorld(sticky=10, slips=True)  # never lets go: friction back all the same
    assert run(world).outcome == "dropped"
    assert world.calls.count("slip on") == world.calls.count("slip off") == 1
    world = FakeWorld(lose_at=8.0, slips=True)  # lost before the handover: no release
    assert run(world).outcome == "dropped" and "slip on" not in world.calls


def test_object_that_never_lets_go_is_not_handed_over() -> None:
    world = FakeWorld(sticky=10)
    res = run(world)
    assert res.outcome == "dropped" and res.stages["released"] is False
    assert world.calls.count("close") == 1 + PickConfig().release_attempts - 2  # regrips


def test_lift_falls_back_to_a_short_line_then_a_free_move() -> None:
    world = FakeWorld(line_fails_above=0.3)
    res = run(world)
    assert res.outcome == "handed_over"
    assert world.calls[3:8] == ["close", "line refused", "line", "move_to", "wait 3"]
    world = FakeWorld(line_fails_above=0.05)  # not even clear of the table
    res = run(world)
    assert res.outcome == "unreachable" and res.detail.startswith("lift: fake: IK jumps")


def test_unreachable_grasp_is_reported_not_raised() -> None:
    world = FakeWorld(unreachable=True)
    res = run(world)
    assert res.outcome == "unreachable" and "out of reach" in res.detail
    assert res.execution is None and "close" not in world.calls


# ---------------------------------------------------------------- the real simulation
@contextlib.contextmanager
def table_and_box(half: tuple[float, float, float] = (0.02, 0.05, 0.025), mass: float = 0.15,
                  yaw: float = 0.4) -> Iterator[tuple[Sim, Panda, ReceiverZone]]:
    """The table, the Panda, the receiver and a box ("box") of half extents ``half`` [m]
    standing at (0.5, 0.1) turned by ``yaw`` [rad], settled."""
    with Sim() as sim, Panda(sim) as panda:
        sim.add_box("table", (0.35, 0.45, 0.02), (0.5, 0.0, -0.02))
        zone = ReceiverZone()
        zone.spawn(sim)
        sim.add_compound("box", [Shape("box", half)], mass, pos=(0.5, 0.1, half[2]),
                         quat=(0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)))
        sim.step(60)
        yield sim, panda, zone


@pytest.fixture
def box_world() -> Iterator[tuple[Sim, Panda, ReceiverZone]]:
    with table_and_box() as world:
        yield world


def box_grasp(sim: Sim, w: float = 0.06, half_z: float = 0.025, mpp_z: float = 0.025
              ) -> Grasp:
    """A grasp across the box's short (x) side at its top (``half_z`` above its centre),
    ``w`` [m] wide, sized in pixels at the height ``mpp_z``."""
    pos, quat = sim.pose("box")
    yaw = 2 * np.arctan2(quat[2], quat[3])
    (u, v), _ = CAM.world_to_pixel(pos + [0.0, 0.0, half_z])
    mpp = CAM.config.metres_per_pixel(mpp_z)
    return Grasp(float(u), float(v), CAM.world_yaw_to_image_theta(yaw), w / mpp, 0.02 / mpp)


def test_a_tall_carton_held_near_its_top_is_handed_over() -> None:
    # 16 cm tall, held 2.5 cm below its top: at the closing force alone (30 N) it swings out
    # of the fingers as the arm turns towards the handover pose (Panda.CARRY_FORCE)
    with table_and_box((0.022, 0.022, 0.08), 0.25, 0.2) as (sim, panda, zone):
        grasp = box_grasp(sim, 0.054, half_z=0.08, mpp_z=0.16)
        pose = grasp_to_pose(grasp, CAM.capture(sim).depth, CAM)
        assert pose.top - pose.position[2] == pytest.approx(0.025, abs=0.003)
        res = pick_and_handover(pose, sim_motion(sim, panda), sim_sense(sim, panda, "box", zone),
                                HandoverPose())
        assert res.outcome == "handed_over", res.detail
        assert panda.CARRY_FORCE > panda.GRIP_FORCE


def test_an_object_taller_than_the_receivers_rim_is_carried_over_it() -> None:
    # 22 cm tall, held 2.5 cm below its top: it hangs 19.5 cm below the TCP, so at the
    # usual carry height (0.4 m) its bottom would sweep the tray's wall (rim at 0.31 m);
    # it is lifted and brought in over the rim, then lowered to the handover pose
    with table_and_box((0.022, 0.022, 0.11), 0.25, 0.2) as (sim, panda, zone):
        grasp = box_grasp(sim, 0.054, half_z=0.11, mpp_z=0.22)
        pose = grasp_to_pose(grasp, CAM.capture(sim).depth, CAM)
        res = pick_and_handover(pose, sim_motion(sim, panda), sim_sense(sim, panda, "box", zone),
                                HandoverPose())
        assert res.outcome == "handed_over", res.detail


def test_box_is_picked_held_and_handed_over(box_world: tuple[Sim, Panda, ReceiverZone]) -> None:
    sim, panda, zone = box_world
    frame = CAM.capture(sim)
    pose = grasp_to_pose(box_grasp(sim), frame.depth, CAM)
    res = pick_and_handover(pose, sim_motion(sim, panda), sim_sense(sim, panda, "box", zone),
                            HandoverPose())
    assert res.outcome == "handed_over", res.detail
    lo, hi = sim.aabb("box")
    assert zone.holds(lo, hi)
    assert np.abs(panda.q() - np.array(HOME)).max() < 0.02  # back home


def test_sense_follows_the_object_the_fingers_closed_on(
        box_world: tuple[Sim, Panda, ReceiverZone]) -> None:
    sim, panda, zone = box_world
    sim.add_compound("other", [Shape("box", (0.02, 0.02, 0.02))], 0.1, pos=(0.65, 0.25, 0.02))
    sim.step(60)
    frame = CAM.capture(sim)
    pose = grasp_to_pose(box_grasp(sim), frame.depth, CAM)
    # expected "other" (say, under the grasp centre in the image): the fingers hold "box"
    sense = SimSense(sim, panda, "other", zone, others=["box"])
    res = pick_and_handover(pose, sim_motion(sim, panda), sense.sense(), HandoverPose())
    assert sense.held == "box"
    assert res.stages["lifted"] and res.stages["held"], res.detail


def test_sense_without_others_keeps_its_object(box_world: tuple[Sim, Panda, ReceiverZone]
                                               ) -> None:
    sim, panda, zone = box_world
    sim.add_compound("other", [Shape("box", (0.02, 0.02, 0.02))], 0.1, pos=(0.65, 0.25, 0.02))
    sim.step(60)
    frame = CAM.capture(sim)
    pose = grasp_to_pose(box_grasp(sim), frame.depth, CAM)
    sense = SimSense(sim, panda, "other", zone)
    res = pick_and_handover(pose, sim_motion(sim, panda), sense.sense(), HandoverPose())
    assert res.outcome == "grasp_failed" and sense.held == "other"


def test_grasp_in_empty_space_fails(box_world: tuple[Sim, Panda, ReceiverZone]) -> None:
    sim, panda, zone = box_world
    frame = CAM.capture(sim)
    empty = Grasp(60.0, 200.0, 0.0, 40.0, 12.0)  # on the bare table
    pose = grasp_to_pose(empty, frame.depth, CAM)
    res = pick_and_handover(pose, sim_motion(sim, panda), sim_sense(sim, panda, "box", zone))
    assert res.outcome == "grasp_failed" and res.stages["grasped"] is False


def test_descent_stops_where_a_fingertip_lands_on_something(
        box_world: tuple[Sim, Panda, ReceiverZone]) -> None:
    """A descent whose fingertip comes down on the box's top stops there, the hand upright
    and where it was heading in x, y (pushing on, the wrist gives way and the hand is shoved
    sideways); a descent beside the box gets to its end."""
    sim, panda, _ = box_world
    motion = sim_motion(sim, panda)
    box = sim.pose("box")[0]
    over = np.array([box[0], box[1] + 0.04, 0.02])  # a finger 4 cm off the centre, over the box
    motion.open_gripper(0.08)
    motion.move_to(over + [0.0, 0.0, 0.13], 0.0)  # closing along x: the fingers +-4 cm in x
    motion.move_to(over + [0.04, 0.0, 0.13], 0.0)  # the left finger right over the box
    short = motion.descend(over + [0.04, 0.0, 0.0], 0.0, 0.08)
    tcp = panda.tcp_pose()
    top = sim.aabb("box")[1][2]
    assert 0.02 < short < 0.06
    assert tcp[2, 3] == pytest.approx(top + FINGERTIP_BELOW_TCP, abs=0.006)  # on the top
    assert np.hypot(*(tcp[:2, 3] - (over[:2] + [0.04, 0.0]))) < 0.006
    assert tcp[2, 2] < -0.99  # still pointing down
    assert sim.closest_distance(panda.name, "box") < 0.002
    free = np.array([box[0], box[1] - 0.15, 0.02])
    motion.move_to(free + [0.0, 0.0, 0.13], 0.0)
    assert motion.descend(free, 0.0, 0.08) == 0.0
    assert np.linalg.norm(panda.tcp_pose()[:3, 3] - free) < 0.002


def test_a_descent_that_cannot_be_planned_is_tried_with_the_wrist_turned_by_pi() -> None:
    """Close in front of the base the straight descent's IK can jump between arm branches
    (planned before the hand moves): the same grasp with the yaw turned by pi is tried
    from the pre-grasp, and the trial goes on with that yaw; when that fails as well, the
    outcome is unreachable and the detail names both tries."""
    world = FakeWorld()
    tried: list[float] = []

    def descend(p: np.ndarray, yaw: float, speed: float) -> float:
        tried.append(yaw)
        if len(tried) == 1:
            raise Unreachable("IK along the line jumps 0.25 rad between waypoints")
        world.calls.append("descend")
        world.advance(1.0, np.asarray(p, float))
        return 0.0

    motion = dataclasses.replace(world.motion(), descend=descend)
    res = pick_and_handover(POSE, motion, world.sense())
    assert res.outcome == "handed_over", res.detail
    assert tried == [pytest.approx(POSE.yaw), pytest.approx(POSE.yaw - np.pi)]
    assert res.yaw == pytest.approx(POSE.yaw - np.pi)
    first = world.calls.index("move_to")
    assert world.calls[first + 1:first + 3] == ["move_to", "descend"]  # back up, turned

    def never(p: np.ndarray, yaw: float, speed: float) -> float:
        raise Unreachable(f"no line at yaw {yaw:.2f}")

    world = FakeWorld()
    res = pick_and_handover(POSE, dataclasses.replace(world.motion(), descend=never),
                            world.sense())
    assert res.outcome == "unreachable" and "close" not in world.calls
    assert res.detail == "no line at yaw 0.30; turned by pi: no line at yaw -2.84"


def test_a_stopped_descent_is_said_with_the_outcome() -> None:
    world = FakeWorld(contact_from=np.inf)
    motion = dataclasses.replace(world.motion(), descend=lambda p, yaw, speed: 0.031)
    res = pick_and_handover(POSE, motion, world.sense())
    assert res.outcome == "grasp_failed"
    assert res.detail.startswith("the descent stopped 31 mm short (a finger landed on "
                                 "something); no contact on both fingers")
    assert "line" not in world.calls[:world.calls.index("close")]  # descend, not move_line


def test_grasp_out_of_reach_is_unreachable(box_world: tuple[Sim, Panda, ReceiverZone]) -> None:
    sim, panda, zone = box_world
    pose = GraspPose((1.2, 0.3, 0.02), 0.0, 0.05, 0.03)
    res = pick_and_handover(pose, sim_motion(sim, panda), sim_sense(sim, panda, "box", zone))
    assert res.outcome == "unreachable" and "no IK solution" in res.detail


# ---------------------------------------------------------------- the demo's choice
def test_choice_prefers_a_clear_ranked_grasp_then_a_nudge_then_the_first() -> None:
    from demo.session import choose_grasp

    heights, blocked = blocked_bar()
    depth = depth_of(heights)
    clear_low = Grasp(160.0, 120.0, 0.0, 20.0, 10.0, 0.5)  # on the bar, away from the block
    choice = choose_grasp([blocked, clear_low], depth, CAM, nudge_top=3)
    assert (choice.index, choice.nudge, choice.executed) == (1, None, clear_low)
    choice = choose_grasp([blocked], depth, CAM, nudge_top=3)
    assert choice.index == 0 and choice.nudge is not None and choice.pose.clear
    assert choice.executed != blocked and choice.executed.score == blocked.score
    nothing = choose_grasp([blocked], depth, CAM, nudge_top=0)
    assert nothing.index == 0 and nothing.nudge is None and not nothing.pose.clear


def test_choice_lifts_a_long_flat_bar_nearer_its_middle_among_grasps_scored_as_well() -> None:
    """A 6 mm bar, 200 px long: the network's first grasp is across one end, one scored
    0.004 lower across the middle of its grasps; the middle one runs (a wrench lifted by
    its head swings out of the pads). Not when the middle one scores 0.05 lower, nor when
    the grasps have no scores, nor for grasps that all lie near the middle."""
    from demo.session import BALANCE_GAIN, choose_grasp

    depth = depth_of(block(flat(), 60, 260, 144, 156, 0.006))

    def across(x: float, score: float | None) -> Grasp:
        return Grasp(x, 150.0, 90.0, 20.0, 10.0, score)

    ranked = [across(70.0, 0.999), across(160.0, 0.995), across(250.0, 0.99)]
    assert all(grasp_to_pose(g, depth, CAM).clear for g in ranked)
    ends = np.linalg.norm(np.subtract(grasp_to_pose(ranked[0], depth, CAM).position[:2],
                                      grasp_to_pose(ranked[1], depth, CAM).position[:2]))
    assert ends > BALANCE_GAIN
    choice = choose_grasp(ranked, depth, CAM)
    assert (choice.index, choice.executed, choice.nudge) == (1, ranked[1], None)
    assert choice.passed_over == 0
    assert choice.pose == grasp_to_pose(ranked[1], depth, CAM)
    lower = [ranked[0], across(160.0, 0.95), ranked[2]]
    kept = choose_grasp(lower, depth, CAM)
    assert (kept.index, kept.passed_over) == (0, None)
    assert choose_grasp([across(g.x, None) for g in ranked], depth, CAM).index == 0
    close = [across(150.0, 0.999), across(160.0, 0.999), across(170.0, 0.998)]
    assert choose_grasp(close, depth, CAM).index == 0


def test_choice_keeps_a_grasp_stopped_by_the_support_that_still_holds() -> None:
    """A 1 cm bar on a 2 cm slab: the fingers stop on the slab, short of the intended
    depth (not clear), but 8 mm below the bar's top: executed as it is, not nudged
    (a nudge off the slab's edge would close the fingers on the slab)."""
    from demo.session import choose_grasp
    from robots.grasp_pose import MIN_GRIP

    heights = block(flat(), 100, 220, 100, 200, 0.02)  # the support
    heights = block(heights, 154, 166, 110, 190, 0.03)  # the target on it
    g = Grasp(160.0, 150.0, 0.0, 20.0, 10.0)
    pose = grasp_to_pose(g, depth_of(heights), CAM)
    assert not pose.clear and pose.grip == pytest.approx(0.03 - 0.02 - TIP_CLEARANCE, abs=1e-6)
    assert pose.grip >= MIN_GRIP
    choice = choose_grasp([g], depth_of(heights), CAM, nudge_top=3)
    assert choice.index == 0 and choice.nudge is None and choice.executed == g


def test_choice_takes_a_nudge_that_still_holds_when_none_comes_down_clear() -> None:
    """A 3 cm block the grasp calls 14 px wide (it is 21: the fingers land on its top and
    would close on nothing) in a 6 cm rim beyond the fingers, under the hand whatever the
    nudge: the hand stops 6 mm above the intended depth, so no nudge is clear; the
    smallest widened one still holds the block and runs, not the first as it is."""
    from demo.session import choose_grasp

    heights = block(flat(), 95, 226, 85, 216, 0.060)  # the rim ...
    heights = block(heights, 125, 196, 115, 186, 0.0)  # ... around a hole
    heights = block(heights, 150, 171, 140, 160, 0.03)  # the block in it
    g = Grasp(160.5, 150.0, 0.0, 14.0, 10.0, 0.9)
    first = grasp_to_pose(g, depth_of(heights), CAM)
    assert not first.clear and first.grip < MIN_GRIP
    assert nudge_to_clear(g, depth_of(heights), CAM) is None
    choice = choose_grasp([g], depth_of(heights), CAM, nudge_top=3)
    assert choice.nudge is not None and choice.nudge.widen > 0 and not choice.pose.clear
    assert choice.pose.position[2] == pytest.approx(0.060 - PALM_ABOVE_TCP, abs=1e-4)
    assert choice.pose.grip >= MIN_GRIP and choice.executed.score == g.score
    assert choose_grasp([g], depth_of(heights), CAM, nudge_top=0).nudge is None


# ---------------------------------------------------------------- letting go
def test_fingers_open_at_the_release_of_a_tape_grasped_across_its_ring() -> None:
    """single 15's tape (unseen, seed 242226), grasped across its ring of boxes where the
    network grasped it: pybullet kept contact points at the ring's seams that pushed each
    finger towards the other, the fingers could not open at any force and the tape stayed
    on them (dropped, "stayed on a finger"); the contacts found afresh at the release let
    the fingers open and the tape land in the receiver."""
    from demo.detectors import FixedDetector
    from demo.experiments import TrialSpec
    from demo.session import DemoSession

    spec = TrialSpec(text="Just the duct tape, please.", objects=("tape",), target="tape",
                     seed=242226, scene="single", unseen=True)
    grasp = Grasp(140.6846923828125, 163.2564239501953, -66.31578826904297,
                  18.10506820678711, 8.065564155578613, 0.99)
    with DemoSession(spec.scene_config(), spec.seed, report=None) as session:
        record = session.serve(spec.text, FixedDetector([grasp]), target="tape")
    assert record.extra["grasped_object"] == "tape"
    assert record.outcome == "handed_over", record.detail
