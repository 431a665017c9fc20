"""From a 5D image grasp to a handover: the gripper pose, the pick, the handover.

1. ``grasp_to_pose``: an image grasp ``(x, y, theta, w, h)`` [px, px, deg, px, px]
   plus the depth image -> a top-down ``GraspPose`` (TCP position [m], closing
   yaw [rad], opening [m]) in the world frame.
2. ``pick_and_handover``: the primitive. Pre-grasp above, straight descent (it
   stops where a fingertip lands on something), close, straight lift, hold 3 s,
   move to the ``HandoverPose``, hold, release over the ``ReceiverZone``. It
   moves the robot only through the ``Motion`` functions and judges each stage
   only through the ``Sense`` functions it is given, so it runs against fakes in
   tests; ``sim_motion`` and ``sim_sense`` build both for the simulated Panda.

Stages are read from the simulation, never from the plan: grasped = both
fingers touch the object; execution = the object rose >= 0.1 m and is still
held (both fingers) 3 s of simulated time later (the paper's "picked up and
held for 3 seconds"); handover = still held at the handover pose, then after
release it lies inside the receiver zone. "The object" is the one the grasp
was for, or, when after the lift neither finger touches it, the one both touch
(``SimSense``: the record then names the object really picked).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from robots.camera import Camera
from robots.panda import (
    FINGERTIP_BELOW_TCP,
    HOME,
    MAX_OPENING,
    PALM_ABOVE_TCP,
    Panda,
    RobotError,
    Unreachable,
    wrap_angle,
)
from robots.sim import TIMESTEP, Shape, Sim
from robots.trajectory import (
    PANDA_LIMITS,
    JointLimits,
    JointTrajectory,
    TrajectoryError,
    cartesian_line,
    execute,
    point_to_point,
)

OUTCOMES = ("handed_over", "unreachable", "grasp_failed", "dropped")

# Grasp pose from the depth image
TOP_PERCENTILE = 80.0  # of heights in the grasp rectangle: the object's top
FINGER_PERCENTILE = 95.0  # of heights under a fingertip's footprint: what it comes down on
FINGER_THICKNESS = 0.015  # [m] a Panda fingertip along the closing direction...
FINGER_WIDTH = 0.018  # [m] ... and along the jaws
GRASP_DEPTH = 0.025  # [m] TCP below the object's top (fingers centred on its upper part)
TIP_CLEARANCE = 0.001  # [m] fingertips above the table / whatever is under the jaws
PALM_CLEARANCE = 0.005  # [m] palm above the object's top
OPENING_MARGIN = 0.01  # [m] added to the image opening (which holds finger room already)
MIN_OPENING = 0.01  # [m]
TABLE_Z = 0.0  # [m] the table top
# The hand above the fingers: the panda_hand link's bounding box, pointing down, reaches
# 0.108 and 0.104 m either way along the closing direction and 0.036 m either way across
# it from the TCP (tests/test_grasping.py); whatever stands higher than the palm
# (``PALM_ABOVE_TCP``) under that footprint stops the descent before the fingers reach
# their depth (a few mm less is pushed aside: the bounds reach 4 mm lower than the palm).
HAND_LENGTH = 0.215  # [m] along the closing direction
HAND_WIDTH = 0.075  # [m] across it
HAND_PERCENTILE = 99.0  # of heights under the hand: what it comes down on (not a stem)
# A lower layer in the fingers' way: closing from where they come down, a fingertip meets
# first whatever stands above it; when that is a flat run (within LAYER_TOLERANCE, at
# least LAYER_RUN long) with a rise of at least LAYER_STEP above it further in (past
# smaller steps: buttons on a remote), it is the top of what the object lies on (a box,
# a towel, a phone narrower than the opening), and the fingers are raised above it, as
# above the table. The run may start up to LAYER_EDGE in from the first pixel met (the
# layer's rounded or bevelled edge), and that pixel may be right at the open fingertip's
# inner face when the fingertip itself comes down beside the layer.
LAYER_TOLERANCE = 0.001  # [m]
LAYER_RUN = 0.005  # [m]
LAYER_STEP = 0.003  # [m]
LAYER_EDGE = 0.005  # [m]

# The descent stops where the TCP falls this far behind the commanded line: a fingertip
# landed on something (a sliver of a rim the depth image did not show). Pushing on, the
# wrist (12 N m) gives way and the hand is shoved centimetres sideways, tilted, with 50-80
# N on the fingertip, and the lift's IK then jumps; a real Panda stops on the contact.
DESCENT_LAG = 0.005  # [m]


class ImageGrasp(Protocol):
    """What ``grasp_to_pose`` reads of a grasp (``objects.grasps.Grasp`` has it)."""

    x: float  # [px] centre, right
    y: float  # [px] centre, down
    theta: float  # [deg] of the w axis (closing direction) from image x
    w: float  # [px] opening
    h: float  # [px] jaw extent


@dataclass(frozen=True)
class GraspPose:
    """A top-down grasp in the world: TCP ``position`` [m] at grasp height, closing
    direction ``yaw`` [rad] (defined mod pi), ``opening`` [m] before closing, the
    object's ``top`` [m] seen under the grasp, and whether the fingers come down
    ``clear`` of anything that would stop them above the intended depth."""

    position: tuple[float, float, float]
    yaw: float
    opening: float
    top: float
    clear: bool = True  # the fingers' landing zones let them reach the intended depth

    @property
    def grip(self) -> float:
        """How far [m] the fingertips reach below the object's top (<= 0: above it, the
        fingers close on nothing)."""
        return self.top - (self.position[2] - FINGERTIP_BELOW_TCP)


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


# ---------------------------------------------------------------- grasp -> pose
def _rect_coords(shape: tuple[int, int], rect: ImageGrasp
                 ) -> tuple[slice, slice, np.ndarray, np.ndarray]:
    """The rows and columns of ``rect``'s bounding box in an image of ``shape`` and, over
    them, each pixel centre's coordinate [px] from the rectangle's centre along w (the
    closing direction) and whether it lies in the rotated rectangle."""
    t = np.radians(rect.theta)
    c, s = abs(np.cos(t)), abs(np.sin(t))
    ex, ey = (rect.w * c + rect.h * s) / 2, (rect.w * s + rect.h * c) / 2
    h, w = shape
    u0, u1 = max(int(np.floor(rect.x - ex)) - 1, 0), min(int(np.ceil(rect.x + ex)) + 1, w)
    v0, v1 = max(int(np.floor(rect.y - ey)) - 1, 0), min(int(np.ceil(rect.y + ey)) + 1, h)
    u1, v1 = max(u1, u0), max(v1, v0)  # an empty window when the box is off the image
    v, u = np.mgrid[v0:v1, u0:u1]
    du, dv = u + 0.5 - rect.x, v + 0.5 - rect.y
    a = du * np.cos(t) + dv * np.sin(t)  # along w (closing)
    b = -du * np.sin(t) + dv * np.cos(t)  # along h (jaws)
    return slice(v0, v1), slice(u0, u1), a, (np.abs(a) <= rect.w / 2) & (np.abs(b) <= rect.h / 2)


def _rect_window(shape: tuple[int, int], rect: ImageGrasp
                 ) -> tuple[slice, slice, np.ndarray]:
    """The rows and columns of ``rect``'s bounding box in an image of ``shape`` and, over
    them, which pixels' centres lie in the rotated rectangle."""
    rows, cols, _, inside = _rect_coords(shape, rect)
    return rows, cols, inside


def rectangle_mask(shape: tuple[int, int], rect: ImageGrasp) -> np.ndarray:
    """Pixels [H, W] (bool) whose centres lie in the rotated rectangle ``rect``."""
    rows, cols, inside = _rect_window(shape, rect)
    mask = np.zeros(shape, bool)
    mask[rows, cols] = inside
    return mask


@dataclass(frozen=True)
class _Rect:
    """A rotated image rectangle [px, px, deg, px, px], as a grasp has."""

    x: float
    y: float
    theta: float
    w: float
    h: float


def finger_footprints(grasp: ImageGrasp, opening: float, mpp: float) -> list[_Rect]:
    """Where the two open fingertips come down [px]: ``FINGER_THICKNESS`` x
    ``FINGER_WIDTH`` beside the ``opening`` [m] across the grasp centre (``mpp`` [m/px])."""
    t = np.radians(grasp.theta)
    off = (opening / 2 + FINGER_THICKNESS / 2) / mpp
    return [_Rect(grasp.x + s * off * np.cos(t), grasp.y + s * off * np.sin(t), grasp.theta,
                  FINGER_THICKNESS / mpp, FINGER_WIDTH / mpp) for s in (-1.0, 1.0)]


def _heights(depth: np.ndarray, camera: Camera) -> np.ndarray:
    """World height [m] of every pixel's centre [H, W]."""
    v, u = np.mgrid[0:depth.shape[0], 0:depth.shape[1]]
    return camera.pixel_to_world(u + 0.5, v + 0.5, depth)[..., 2]


def _values_in(heights: np.ndarray, rect: ImageGrasp) -> np.ndarray:
    """The heights of the pixels whose centres lie in ``rect`` (``rectangle_mask``'s
    pixels, read in the rectangle's bounding box rather than over the whole image)."""
    rows, cols, inside = _rect_window(heights.shape, rect)
    return heights[rows, cols][inside]


def grasp_to_pose(grasp: ImageGrasp, depth: np.ndarray, camera: Camera,
                  table_z: float = TABLE_Z) -> GraspPose:
    """The top-down gripper pose of an image grasp.

    Heights come from the depth image [m along the optical axis]: the
    object's top is the ``TOP_PERCENTILE`` of heights in the rectangle; the
    ``FINGER_PERCENTILE`` of heights under each open fingertip's footprint
    is what that finger comes down on. The TCP goes ``GRASP_DEPTH`` below the
    top (at most half-way down to what the object rests on: the table, or a
    ``lower_layer`` that the closing fingers would meet first), but keeps the
    fingertips above that and above what lies under them, the palm above the
    top, and the hand's footprint (``HAND_LENGTH`` x ``HAND_WIDTH``) above what
    stands under it; ``clear`` says whether the fingers reach the intended
    depth. (x, y) is
    where the ray through the grasp centre meets that height; yaw is the
    image angle in the world (mod pi); the opening is w at the intended grasp
    height plus ``OPENING_MARGIN``, within [0.01, 0.08] m.
    """
    return grasp_poses([grasp], depth, camera, table_z)[0]


def grasp_poses(grasps: Sequence[ImageGrasp], depth: np.ndarray, camera: Camera,
                table_z: float = TABLE_Z) -> list[GraspPose]:
    """``grasp_to_pose`` of each of ``grasps`` (the depth image's heights found once);
    ``RobotError`` when any grasp's centre lies outside the image."""
    h, w = depth.shape
    for g in grasps:
        if not (0 <= g.x < w and 0 <= g.y < h):
            raise RobotError(f"grasp centre ({g.x:.1f}, {g.y:.1f}) px outside the "
                             f"{w} x {h} image")
    heights = _heights(depth, camera)
    return [_pose(g, heights, camera, table_z) for g in grasps]


def _pose(grasp: ImageGrasp, heights: np.ndarray, camera: Camera, table_z: float
          ) -> GraspPose:
    """``grasp_to_pose`` on the pixels' world heights (the centre inside the image)."""
    region = _values_in(heights, grasp)
    if not region.size:  # a sub-pixel rectangle: its centre pixel
        region = heights[int(grasp.y), int(grasp.x)][None]
    top = max(float(np.percentile(region, TOP_PERCENTILE)), table_z)
    support = table_z
    for _ in range(3):  # each lower layer found raises the fingers; one more may show then
        wanted, mpp, opening = _wanted(grasp, top, support, camera)
        layer = lower_layer(heights, grasp, opening, mpp, wanted - FINGERTIP_BELOW_TCP)
        if layer is None or top - layer - TIP_CLEARANCE < MIN_GRIP:
            break
        support = layer
    else:  # the third layer found: the depth over it
        wanted, mpp, opening = _wanted(grasp, top, support, camera)
    under = [x for x in (_values_in(heights, f) for f in finger_footprints(grasp, opening, mpp))
             if x.size]
    # a footprint off the image counts as the table
    floor = max([table_z] + [float(np.percentile(x, FINGER_PERCENTILE)) for x in under])
    hand = _values_in(heights, _Rect(grasp.x, grasp.y, grasp.theta, HAND_LENGTH / mpp,
                                     HAND_WIDTH / mpp))
    hand_floor = float(np.percentile(hand, HAND_PERCENTILE)) if hand.size else table_z
    z = max(wanted, min(floor, top) + FINGERTIP_BELOW_TCP + TIP_CLEARANCE,
            hand_floor - PALM_ABOVE_TCP)
    x, y, _ = camera.pixel_to_plane(grasp.x, grasp.y, z)
    yaw = camera.image_theta_to_world_yaw(grasp.theta)
    return GraspPose((float(x), float(y), float(z)), yaw, opening, top, clear=bool(z <= wanted))


def _wanted(grasp: ImageGrasp, top: float, support: float, camera: Camera
            ) -> tuple[float, float, float]:
    """The intended TCP height [m] for an object whose top is ``top`` resting on
    ``support`` (the table or a lower layer), the pixel size there [m/px] and the opening."""
    lowest = support + FINGERTIP_BELOW_TCP + TIP_CLEARANCE
    # at most half-way down: a round body is held at or above its widest part, not cradled
    wanted = max(top - min(GRASP_DEPTH, (top - support) / 2), lowest,
                 top - PALM_ABOVE_TCP + PALM_CLEARANCE)
    mpp = camera.config.metres_per_pixel(wanted)
    opening = float(np.clip(grasp.w * mpp + OPENING_MARGIN, MIN_OPENING, MAX_OPENING))
    return wanted, mpp, opening


def closing_profile(heights: np.ndarray, grasp: ImageGrasp, opening: float, mpp: float
                    ) -> np.ndarray:
    """The highest point [m] under the jaws (``FINGER_WIDTH``) in each 1 px step along the
    closing direction, from one open fingertip's inner face to the other's (``opening``
    [m] apart): what the closing fingers sweep. NaN where the strip leaves the image."""
    n = max(int(np.ceil(opening / mpp)), 1)
    rows, cols, a, inside = _rect_coords(heights.shape, _Rect(grasp.x, grasp.y, grasp.theta,
                                                              n, FINGER_WIDTH / mpp))
    k = np.clip(np.floor(a[inside] + n / 2).astype(int), 0, n - 1)
    profile = np.full(n, -np.inf)
    np.maximum.at(profile, k, heights[rows, cols][inside])
    return np.where(np.isfinite(profile), profile, np.nan)


def lower_layer(heights: np.ndarray, grasp: ImageGrasp, opening: float, mpp: float,
                tips: float) -> float | None:
    """The top [m] of a lower layer that a fingertip closing at height ``tips`` meets before
    the object (see ``LAYER_TOLERANCE``), the higher of the two sides'; None when each
    finger first meets something that rises on towards the grasp centre, or comes down on
    it (what lies under an open fingertip, ``FINGER_PERCENTILE`` of its footprint, is
    ``grasp_to_pose``'s ``floor``)."""
    profile = closing_profile(heights, grasp, opening, mpp)
    half = len(profile) // 2
    feet = finger_footprints(grasp, opening, mpp)
    touched = tips + 0.001  # 1 mm above the fingertip
    edge = round(LAYER_EDGE / mpp)  # [px]
    found: list[float] = []
    # each side from its open finger inwards, beside what that fingertip comes down on
    for side, foot in ((profile[::-1][:half], feet[1]), (profile[:half], feet[0])):
        hit = np.flatnonzero(side > touched)
        if not hit.size:
            continue
        if hit[0] == 0:  # right at the inner face: does the fingertip come down on it?
            under = _values_in(heights, foot)
            if under.size and np.percentile(under, FINGER_PERCENTILE) > touched:
                continue  # ``floor``'s
        for start in range(hit[0], min(hit[0] + edge, len(side) - 1) + 1):
            first = side[start:]
            if not first[0] > touched:
                break
            flat = np.abs(first - first[0]) <= LAYER_TOLERANCE
            run = int(np.argmin(flat)) if not flat.all() else len(first)
            if (run < len(first) and run * mpp >= LAYER_RUN
                    and np.nanmax(first[run:]) >= first[0] + LAYER_STEP):
                found.append(float(np.median(first[:run])))  # its level, not an edge pixel
                break
    return max(found) if found else None


# Nudges tried when a grasp's fingers do not come down clear: the centre shifted along the
# closing direction or slid along the jaws [m], the rectangle turned [deg] or opened wider
# [m]; each is scored by its size in these steps, and the smallest clear one wins.
NUDGE_SHIFTS = (0.0, 0.005, -0.005, 0.01, -0.01, 0.015, -0.015)  # [m] along closing
NUDGE_SLIDES = (0.0, 0.005, -0.005, 0.01, -0.01)  # [m] along the jaws
NUDGE_TURNS = (0.0, 10.0, -10.0, 20.0, -20.0, 30.0, -30.0)  # [deg]
NUDGE_WIDENS = (0.0, 0.005, 0.01, 0.02)  # [m] of opening
NUDGE_STEP = 0.005  # [m] one step of shift, slide or widening ...
NUDGE_TURN_STEP = 10.0  # [deg] ... and of turn, in a nudge's size
NUDGE_TOP_TOLERANCE = 0.005  # [m] a nudged rectangle's top stays this close to the grasp's
MIN_GRIP = 0.005  # [m] a blocked grasp whose fingertips still reach this far below the top runs


@dataclass(frozen=True)
class Nudge:
    """A small change of an image grasp: ``shift`` of the centre along the closing
    direction and ``slide`` along the jaws [m, on the object's top], ``turn`` [deg] and
    ``widen`` (more opening) [m]."""

    shift: float = 0.0
    slide: float = 0.0
    turn: float = 0.0
    widen: float = 0.0

    @property
    def size(self) -> float:
        """How far the nudge moves the grasp, in steps (``NUDGE_STEP``, ``NUDGE_TURN_STEP``)."""
        return ((abs(self.shift) + abs(self.slide) + self.widen) / NUDGE_STEP
                + abs(self.turn) / NUDGE_TURN_STEP)

    def apply(self, grasp: ImageGrasp, mpp: float) -> _Rect:
        """The nudged rectangle (``mpp`` [m/px] on the object's top)."""
        t = np.radians(grasp.theta)
        du = (self.shift * np.cos(t) - self.slide * np.sin(t)) / mpp
        dv = (self.shift * np.sin(t) + self.slide * np.cos(t)) / mpp
        return _Rect(grasp.x + du, grasp.y + dv, grasp.theta + self.turn,
                     grasp.w + self.widen / mpp, grasp.h)


NUDGES = tuple(sorted((Nudge(a, b, c, d) for a in NUDGE_SHIFTS for b in NUDGE_SLIDES
                       for c in NUDGE_TURNS for d in NUDGE_WIDENS
                       if (a, b, c, d) != (0.0, 0.0, 0.0, 0.0)), key=lambda n: n.size))


def nudge_to_clear(grasp: ImageGrasp, depth: np.ndarray, camera: Camera,
                   table_z: float = TABLE_Z, nudges: Sequence[Nudge] = NUDGES,
                   min_grip: float | None = None) -> tuple[Nudge, _Rect, GraspPose] | None:
    """The smallest nudge of ``grasp`` whose fingers come down clear, on the same top.

    For a grasp whose fingertips would land on what lies beside the object (a
    cover, the support it rests on, the object's own rim when the predicted
    opening is short): ``nudges`` are tried smallest first (``Nudge.size``),
    and the first whose pose is ``clear``, whose centre stays in the image
    and whose rectangle's top is within ``NUDGE_TOP_TOLERANCE`` of the
    grasp's (still on the same object, not on the cover) is returned with
    its rectangle and pose; None when no nudge comes down clear. With ``min_grip``
    [m], when none comes down clear, the smallest whose fingertips still stop at least
    ``min_grip`` below the top (blocked, yet holding: its pose is not ``clear``) instead.
    """
    h, w = depth.shape
    heights = _heights(depth, camera)
    base = grasp_to_pose(grasp, depth, camera, table_z)
    mpp = camera.config.metres_per_pixel(base.top)
    holding: tuple[Nudge, _Rect, GraspPose] | None = None
    for nudge in nudges:
        if nudge.widen and base.opening >= MAX_OPENING:
            continue  # no wider than the gripper opens
        rect = nudge.apply(grasp, mpp)
        if not (0 <= rect.x < w and 0 <= rect.y < h):
            continue
        pose = _pose(rect, heights, camera, table_z)
        if abs(pose.top - base.top) > NUDGE_TOP_TOLERANCE:
            continue
        if pose.clear:
            return nudge, rect, pose
        if holding is None and min_grip is not None and pose.grip >= min_grip:
            holding = nudge, rect, pose
    return holding


# ---------------------------------------------------------------- the primitive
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

    blocked: str | None = None  # what the descent met, said with whatever comes of it

    def result(outcome: str, detail: str | None = None, yaw: float | None = None
               ) -> ExecutionResult:
        clock.lap("end")
        detail = "; ".join(d for d in (blocked, detail) if d) or None
        return ExecutionResult(outcome, stages, detail, yaw, clock.sim, clock.wall)

    grasp_at = np.asarray(pose.position, float)
    pre = grasp_at.copy()
    pre[2] = max(grasp_at[2] + config.pre_grasp_height, config.min_pre_grasp_z)
    lift = grasp_at.copy()
    lift[2] = max(grasp_at[2] + config.lift_height, config.carry_z)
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
        return result("unreachable", str(e))
    blocked = (f"the descent stopped {short * 1000:.0f} mm short (a finger landed on "
               f"something)" if short > 0.0 else None)
    start = _centre(sense)
    motion.close_gripper()
    stages["grasped"] = all(sense.finger_contacts())
    clock.lap("pick")
    try:
        _lift(motion, grasp_at, lift, yaw, config)
    except (Unreachable, TrajectoryError) as e:
        _retreat(motion)
        return result("unreachable", f"lift: {e}", yaw)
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
        return result("grasp_failed", what, yaw)
    motion.wait(config.hold_s)
    rise = float(_centre(sense)[2] - start[2])
    stages["held"] = bool(rise >= config.min_lift and all(sense.finger_contacts()))
    clock.lap("hold")
    if not stages["held"]:
        _retreat(motion)
        return result("dropped", f"lost during the {config.hold_s:.0f} s hold", yaw)
    try:
        hand_yaw = motion.best_yaw(handover.position, handover.yaw)
        motion.move_to(handover.position, hand_yaw)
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


# ---------------------------------------------------------------- the simulated robot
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

    def go_home() -> None:
        play(point_to_point(panda.q(), HOME, free, bounds))

    return Motion(move_to, move_line, open_gripper, close_gripper, wait, panda.best_yaw, go_home,
                  panda.slip_fingers, descend)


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
