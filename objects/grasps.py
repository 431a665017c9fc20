"""The one image grasp type and its geometry (numpy + OpenCV, no pybullet).

A grasp is a rotated rectangle in pixels (docs/design.md): centre (x, y) with x
right and y down, ``theta`` [deg] in [-90, 90) = angle of the ``w`` axis
(the gripper's closing direction) from the image x axis, ``w`` the opening
and ``h`` the extent along the jaws. cgnet imports this module, so it must
stay free of pybullet.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

import cv2
import numpy as np

N_ORIENT = 19  # orientation classes over 180 degrees (CGNet)
BIN_DEG = 180.0 / N_ORIENT
IOU_THRESHOLD = 0.25  # paper's correctness test
ANGLE_THRESHOLD_DEG = 30.0


@dataclass(frozen=True)
class Grasp:
    """An image grasp ``(x, y, theta, w, h)`` [px, px, deg, px, px] with an optional score."""

    x: float
    y: float
    theta: float
    w: float
    h: float
    score: float | None = None

    def __post_init__(self) -> None:
        if not (self.w > 0 and self.h > 0):
            raise ValueError(f"grasp needs positive w and h, got w={self.w}, h={self.h}")
        object.__setattr__(self, "theta", wrap_theta(self.theta))

    def to_dict(self) -> dict[str, float | None]:
        return {k: (None if v is None else float(v)) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> Grasp:
        return cls(d["x"], d["y"], d["theta"], d["w"], d["h"], d.get("score"))

    def as_array(self) -> np.ndarray:
        """[5] as (x, y, theta, w, h)."""
        return np.array([self.x, self.y, self.theta, self.w, self.h], dtype=np.float64)

    def corners(self) -> np.ndarray:
        """[4, 2] rectangle corners in pixels (x, y), in order around the rectangle."""
        return rect_corners(self.as_array())

    def jaw_segments(self) -> np.ndarray:
        """[2, 2, 2]: the two jaw sides (each two points), the short sides across ``w``."""
        c = self.corners()
        return np.stack([c[[0, 3]], c[[1, 2]]])


def wrap_theta(theta_deg: float) -> float:
    """Wrap an undirected angle to [-90, 90) degrees."""
    return float((float(theta_deg) + 90.0) % 180.0 - 90.0)


def angle_diff(a_deg: float | np.ndarray, b_deg: float | np.ndarray) -> np.ndarray | float:
    """Smallest difference between two undirected angles, in [0, 90] degrees."""
    d = np.abs((np.asarray(a_deg, float) - np.asarray(b_deg, float)) % 180.0)
    out = np.minimum(d, 180.0 - d)
    return float(out) if out.ndim == 0 else out


def rect_corners(g: Sequence[float] | np.ndarray) -> np.ndarray:
    """Corners [4, 2] of ``(x, y, theta, w, h)``: w along (cos theta, sin theta) in image axes."""
    x, y, theta, w, h = (float(v) for v in g[:5])
    t = np.radians(theta)
    a = np.array([np.cos(t), np.sin(t)]) * w / 2.0  # along the opening
    b = np.array([-np.sin(t), np.cos(t)]) * h / 2.0  # along the jaws
    c = np.array([x, y])
    return np.stack([c - a - b, c + a - b, c + a + b, c - a + b])


def _cv_rect(g: Sequence[float] | np.ndarray) -> tuple:
    x, y, theta, w, h = (float(v) for v in g[:5])
    # OpenCV's RotatedRect angle turns the width side from the x axis towards y
    # (clockwise on screen, y down): the same as our theta.
    return ((x, y), (w, h), theta)


def rect_iou(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """Intersection over union of two rotated rectangles ``(x, y, theta, w, h)``."""
    ra, rb = _cv_rect(a), _cv_rect(b)
    area_a, area_b = ra[1][0] * ra[1][1], rb[1][0] * rb[1][1]
    kind, pts = cv2.rotatedRectangleIntersection(ra, rb)
    if kind == cv2.INTERSECT_NONE or pts is None or len(pts) < 3:
        return 0.0
    inter = _poly_area(pts)
    union = area_a + area_b - inter
    return float(inter / union) if union > 0 else 0.0


def _poly_area(pts: np.ndarray) -> float:
    hull = cv2.convexHull(np.asarray(pts, np.float32).reshape(-1, 1, 2))
    return float(cv2.contourArea(hull))


def is_correct(pred: Sequence[float] | np.ndarray, gts: Iterable[Sequence[float] | np.ndarray],
               iou_threshold: float = IOU_THRESHOLD,
               angle_threshold: float = ANGLE_THRESHOLD_DEG) -> bool:
    """The paper's test: IoU > 0.25 and angle difference < 30 deg with some GT grasp."""
    for gt in gts:
        if angle_diff(pred[2], gt[2]) < angle_threshold and rect_iou(pred, gt) > iou_threshold:
            return True
    return False


def orientation_class(theta_deg: float | np.ndarray) -> np.ndarray | int:
    """Class k in [0, 19) whose bin [-90 + k*180/19, -90 + (k+1)*180/19) holds theta."""
    t = (np.asarray(theta_deg, float) + 90.0) % 180.0
    k = np.clip(np.floor(t / BIN_DEG).astype(np.int64), 0, N_ORIENT - 1)
    return int(k) if k.ndim == 0 else k


def class_theta(k: int | np.ndarray) -> np.ndarray | float:
    """Centre angle [deg] of orientation class k."""
    t = -90.0 + (np.asarray(k, float) + 0.5) * BIN_DEG
    return float(t) if t.ndim == 0 else t


def grasps_to_array(grasps: Sequence[Grasp]) -> np.ndarray:
    """[N, 5] float array of ``(x, y, theta, w, h)``."""
    if not grasps:
        return np.zeros((0, 5))
    return np.stack([g.as_array() for g in grasps])


def draw_grasps(image: np.ndarray, grasps: Sequence[Grasp | np.ndarray],
                color: tuple[int, int, int] = (0, 200, 0), thickness: int = 1,
                highlight: int | None = None) -> np.ndarray:
    """A copy of an RGB image with grasps drawn: jaws thick (the plates), opening thin.

    ``highlight`` is the index of a grasp drawn larger in red (the chosen one).
    """
    out = np.ascontiguousarray(image.copy())
    for i, g in enumerate(grasps):
        arr = g.as_array() if isinstance(g, Grasp) else np.asarray(g, float)
        c = rect_corners(arr)
        col, th = ((255, 0, 0), thickness + 1) if i == highlight else (color, thickness)
        pts = np.round(c).astype(np.int32)
        cv2.line(out, tuple(pts[0]), tuple(pts[1]), (90, 90, 255), th, cv2.LINE_AA)
        cv2.line(out, tuple(pts[2]), tuple(pts[3]), (90, 90, 255), th, cv2.LINE_AA)
        cv2.line(out, tuple(pts[1]), tuple(pts[2]), col, th + 1, cv2.LINE_AA)
        cv2.line(out, tuple(pts[3]), tuple(pts[0]), col, th + 1, cv2.LINE_AA)
    return out
