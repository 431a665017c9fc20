"""From a 5D image grasp to a top-down gripper pose in the world, read from the depth image.

``grasp_to_pose`` (``grasp_poses`` for many, the heights found once): an image grasp
``(x, y, theta, w, h)`` [px, px, deg, px, px] plus the depth image -> a top-down
``GraspPose`` (TCP position [m], closing yaw [rad], opening [m]) in the world frame.
This module owns that geometry and the depth and support reasoning under it: the
object's top, what each open fingertip comes down on (``finger_footprints``), what
stands under the hand, and a lower layer the object lies on that the closing fingers
would meet first (``closing_profile``, ``lower_layer``); ``GraspPose.clear`` says
whether the fingers reach the intended depth, ``GraspPose.grip`` how far below the top
they reach. Rectangle helpers (``rectangle_mask``) read a rotated grasp rectangle's pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from robots.camera import Camera
from robots.panda import FINGERTIP_BELOW_TCP, MAX_OPENING, PALM_ABOVE_TCP, RobotError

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

MIN_GRIP = 0.005  # [m] a blocked grasp whose fingertips still reach this far below the top runs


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
