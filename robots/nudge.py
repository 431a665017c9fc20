"""The nudge search: the smallest change of an image grasp whose fingers come down clear.

For a grasp whose fingertips would land on what lies beside the object (a cover, the
support it rests on, the object's own rim), ``nudge_to_clear`` tries ``NUDGES`` (the
centre shifted along the closing direction or slid along the jaws, the rectangle turned
or opened wider), smallest first (``Nudge.size``), and judges each by its pose
(``robots.grasp_pose``): clear, and still on the same top.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robots.camera import Camera
from robots.grasp_pose import (
    TABLE_Z,
    GraspPose,
    ImageGrasp,
    _heights,
    _pose,
    _Rect,
    grasp_to_pose,
)
from robots.panda import MAX_OPENING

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
