"""Ground-truth image grasps: each object's annotations projected for its settled pose.

A grasp is kept only when it can be seen and executed from above:
- the closing direction is horizontal (within ``MAX_TILT_DEG``: a grasp on a
  tipped part is not a top-down grasp; a rolled or flipped object whose
  annotation stays horizontal keeps it) and the centre lies within the
  object's height;
- the grasped region (``opening`` x ``jaw`` around the centre) is mostly this
  object's pixels in the segmentation, with little of any other object on it
  (it is not covered; a support seen beside a thin object is not on it);
- the two finger zones beside it are free of other objects at or above the
  grasp height (depth), so the open fingers can descend there. What the
  object rests on (the table, or an object under it: a support) is not in
  the way below the grasp centre: the fingertips stop above whatever is
  under them (``robots.grasp_pose.grasp_to_pose``), so a support blocks a
  finger zone only where it rises above the grasp centre;
- the rectangle lies inside the image.

Image grasp width ``w`` = the object's width at the grasp + ``FINGER_CLEARANCE``
on each side (the rectangle spans where the open fingers go, as VMRD labels
do); ``h`` = the jaw extent.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import cv2
import numpy as np

from objects.grasps import Grasp, rect_corners
from objects.model import GraspAnnotation
from objects.scene import TABLE_NAME, Scene
from robots.camera import Camera, Frame
from robots.sim import Sim

MAX_TILT_DEG = 25.0
FINGER_CLEARANCE = 0.01  # [m] each side, added to the object width for the image w
FINGER_DEPTH = 0.012  # [m] finger pad thickness along the closing direction
MIN_OWN_FRACTION = 0.4  # of the grasped region's pixels that must be the object
MAX_OTHER_FRACTION = 0.1  # of the grasped region's pixels that may be another object
MAX_BLOCKED_FRACTION = 0.05  # of a finger zone that may be occupied above the grasp height
BLOCK_BELOW_CENTER = 0.01  # [m] another object's surface this far below the grasp centre blocks
SUPPORT_CONTACT_FRACTION = 0.3  # a contact in the lowest 30% of the object's height: a support


@dataclass(frozen=True)
class ProjectedGrasp:
    """An annotation seen in the image, with the checks' outcome."""

    grasp: Grasp
    world_center: np.ndarray  # [3] m
    world_yaw: float  # [rad] closing direction
    own_fraction: float
    other_fraction: float
    blocked_fraction: float
    upright: bool
    in_image: bool

    @property
    def visible(self) -> bool:
        return (self.upright and self.in_image and self.own_fraction >= MIN_OWN_FRACTION
                and self.other_fraction <= MAX_OTHER_FRACTION
                and self.blocked_fraction <= MAX_BLOCKED_FRACTION)


def rotate(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` turned by the unit quaternion ``quat`` (x, y, z, w)."""
    x, y, z, w = quat
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _rect_mask(shape: tuple[int, int], rect: np.ndarray) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    cv2.fillConvexPoly(mask, np.round(rect_corners(rect) * 16).astype(np.int32), 1,
                       lineType=cv2.LINE_8, shift=4)
    return mask.astype(bool)


def annotation_in_image(camera: Camera, pos: np.ndarray, quat: np.ndarray,
                        ann: GraspAnnotation) -> tuple[Grasp, np.ndarray, np.ndarray]:
    """The image grasp of an object-frame annotation on the object at ``pos``, ``quat``
    (w: the opening and ``FINGER_CLEARANCE`` each side), its centre [m] and closing
    direction in the world."""
    center = pos + rotate(quat, np.asarray(ann.center, float))
    closing = rotate(quat, np.array([np.cos(ann.yaw), np.sin(ann.yaw), 0.0]))
    (u, v), _ = camera.world_to_pixel(center)
    mpp = camera.config.metres_per_pixel(center[2])
    theta = camera.world_yaw_to_image_theta(float(np.arctan2(closing[1], closing[0])))
    return (Grasp(float(u), float(v), theta, float((ann.opening + 2 * FINGER_CLEARANCE) / mpp),
                  float(ann.jaw / mpp)), center, closing)


def project_annotation(camera: Camera, frame: Frame, body_id: int, table_id: int,
                       pos: np.ndarray, quat: np.ndarray, top_z: float,
                       ann: GraspAnnotation, supports: Collection[int] = ()
                       ) -> ProjectedGrasp:
    """Project one object-frame annotation into the image and run the visibility checks.

    ``body_id`` is the object's and ``table_id`` the table's body id in ``frame.seg``;
    ``pos``, ``quat`` the object's pose and ``top_z`` [m] its highest point;
    ``supports`` the body ids of the objects it rests on (see ``supports_of``).
    """
    c = camera.config
    grasp, center, closing = annotation_in_image(camera, pos, quat, ann)
    upright = bool(abs(closing[2]) < np.sin(np.radians(MAX_TILT_DEG)) and 0.0 <= center[2] <= top_z)
    yaw = float(np.arctan2(closing[1], closing[0]))
    u, v, theta, h_px = grasp.x, grasp.y, grasp.theta, grasp.h
    mpp = c.metres_per_pixel(center[2])
    corners = rect_corners(grasp.as_array())
    in_image = bool(np.all(corners >= 0) and np.all(corners[:, 0] < c.width)
                    and np.all(corners[:, 1] < c.height))
    shape = (c.height, c.width)
    region = _rect_mask(shape, np.array([u, v, theta, max(ann.opening / mpp, 1.0), h_px]))
    n_region = max(int(region.sum()), 1)
    seg = frame.seg
    grasp_depth = float(c.eye[2] - center[2])  # optical depth of the grasp height
    # a support's pixels below the grasp centre are like the table's: not in the way
    low_support = np.isin(seg, np.asarray(list(supports), int)) & (frame.depth >= grasp_depth)
    foreign = (seg >= 0) & (seg != table_id) & (seg != body_id) & ~low_support
    own = float((seg[region] == body_id).sum()) / n_region
    other = float((region & foreign).sum()) / n_region
    # finger zones: beside the region along the closing direction
    t = np.radians(theta)
    axis = np.array([np.cos(t), np.sin(t)])
    off = (ann.opening / 2 + FINGER_DEPTH / 2) / mpp
    blocked = 0.0
    for sign in (-1.0, 1.0):
        cx, cy = np.array([u, v]) + sign * off * axis
        zone = _rect_mask(shape, np.array([cx, cy, theta, max(FINGER_DEPTH / mpp, 1.0), h_px]))
        n_zone = max(int(zone.sum()), 1)
        occupied = zone & foreign & (frame.depth < grasp_depth + BLOCK_BELOW_CENTER)
        blocked = max(blocked, float(occupied.sum()) / n_zone)
    return ProjectedGrasp(grasp, center, yaw, own, other, blocked, upright, in_image)


def supports_of(sim: Sim, name: str) -> frozenset[int]:
    """Body ids of the objects (not the table) that body ``name`` rests on: those it
    touches in the lowest ``SUPPORT_CONTACT_FRACTION`` of its height. One lying on
    top of it, or leaning on its side, is not a support."""
    lo, hi = sim.aabb(name)
    below = lo[2] + SUPPORT_CONTACT_FRACTION * (hi[2] - lo[2])
    out = set()
    for other in sim.names:
        if other in (name, TABLE_NAME):
            continue
        if any(c.position[2] <= below for c in sim.contacts(name, other)):
            out.add(sim.body_id(other))
    return frozenset(out)


def project_object(sim: Sim, camera: Camera, frame: Frame, name: str,
                   annotations: tuple[GraspAnnotation, ...]) -> list[ProjectedGrasp]:
    pos, quat = sim.pose(name)
    bid, table = sim.body_id(name), sim.body_id(TABLE_NAME)
    top = float(sim.aabb(name)[1][2])
    supports = supports_of(sim, name)
    return [project_annotation(camera, frame, bid, table, pos, quat, top, a, supports)
            for a in annotations]


def visible_grasps(sim: Sim, camera: Camera, frame: Frame, scene: Scene) -> dict[str, list[Grasp]]:
    """Body name -> the object's visible, executable grasps, best first.

    A grasp's ``score`` is the share of its grasped region that shows the
    object (1 = fully visible); the order is by that score, then clearance.
    """
    out: dict[str, list[Grasp]] = {}
    for obj in scene.objects:
        projected = project_object(sim, camera, frame, obj.name, obj.instance.body.grasps)
        keep = [p for p in projected if p.visible]
        keep.sort(key=lambda p: (-p.own_fraction, p.blocked_fraction, p.other_fraction))
        out[obj.name] = [
            Grasp(p.grasp.x, p.grasp.y, p.grasp.theta, p.grasp.w, p.grasp.h,
                  round(p.own_fraction, 4))
            for p in keep
        ]
    return out
