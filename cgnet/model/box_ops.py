"""Pure helpers on boxes and grasps (torch, no state); torchvision's kernels when importable.

Boxes are ``Tensor[N, 4]`` as (x1, y1, x2, y2) [px], axis aligned. Grasps are
``Tensor[N, 5]`` as (x, y, theta, w, h) [px, px, deg, px, px] (docs/design.md).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor

try:  # optional: the same results, faster
    from torchvision.ops import nms as _tv_nms
except ImportError:  # pragma: no cover - depends on the environment
    _tv_nms = None

BBOX_XFORM_CLIP = math.log(1000.0 / 16)  # largest log-scale a decoded box may take


def box_area(boxes: Tensor) -> Tensor:
    """Areas [N] of boxes [N, 4]."""
    return (boxes[:, 2] - boxes[:, 0]).clamp(min=0) * (boxes[:, 3] - boxes[:, 1]).clamp(min=0)


def box_iou(a: Tensor, b: Tensor) -> Tensor:
    """IoU matrix [N, M] of boxes a [N, 4] and b [M, 4]."""
    lt = torch.max(a[:, None, :2], b[None, :, :2])
    rb = torch.min(a[:, None, 2:], b[None, :, 2:])
    inter = (rb - lt).clamp(min=0).prod(dim=2)
    union = box_area(a)[:, None] + box_area(b)[None, :] - inter
    return inter / union.clamp(min=1e-9)


def nms(boxes: Tensor, scores: Tensor, iou_threshold: float,
        max_keep: int | None = None) -> Tensor:
    """Greedy NMS: indices [K] (int64) of the kept boxes [N, 4], by decreasing score [N];
    at most ``max_keep`` of them (the same first ``max_keep`` as without the cap)."""
    if boxes.numel() == 0:
        return torch.zeros(0, dtype=torch.int64, device=boxes.device)
    if _tv_nms is not None:
        return _tv_nms(boxes.float(), scores.float(), iou_threshold)[:max_keep]
    order = torch.argsort(scores, descending=True)
    keep = _np_nms(boxes[order].detach().cpu().numpy().astype(np.float32), iou_threshold,
                   len(order) if max_keep is None else max_keep)
    return order[torch.as_tensor(keep, dtype=torch.int64, device=boxes.device)]


def _np_nms(b: np.ndarray, threshold: float, max_keep: int, block: int = 128) -> list[int]:
    """Greedy NMS of boxes [N, 4] sorted best first, in numpy (single-threaded: no thread
    pool on a busy CPU), stopping after ``max_keep`` boxes. The overlaps are computed
    ``block`` rows at a time against every later box (one array operation per block
    instead of one per kept box: 1,000 RPN boxes in about 1.5 ms instead of 5), and only
    as far as the boxes that are needed."""
    x1, y1, x2, y2 = (np.ascontiguousarray(c) for c in b.T)
    area = (x2 - x1).clip(min=0) * (y2 - y1).clip(min=0)
    n = len(b)
    removed = np.zeros(n, dtype=bool)
    keep: list[int] = []
    if max_keep < 1:
        return keep
    for s in range(0, n, block):
        e = min(n, s + block)
        iw = (np.minimum(x2[s:e, None], x2[None, s:])
              - np.maximum(x1[s:e, None], x1[None, s:])).clip(min=0)
        ih = (np.minimum(y2[s:e, None], y2[None, s:])
              - np.maximum(y1[s:e, None], y1[None, s:])).clip(min=0)
        inter = iw * ih
        over = inter > threshold * (area[s:e, None] + area[None, s:] - inter)
        later = removed[s:]  # a view: suppressing in it suppresses in ``removed``
        for r in range(e - s):
            if later[r]:
                continue
            keep.append(s + r)
            if len(keep) >= max_keep:
                return keep
            np.logical_or(later, over[r], out=later)
    return keep


def clip_boxes(boxes: Tensor, size: tuple[int, int]) -> Tensor:
    """Boxes [N, 4] clipped to an image of ``size`` = (height, width)."""
    h, w = size
    x = boxes[:, 0::2].clamp(0, w)
    y = boxes[:, 1::2].clamp(0, h)
    return torch.stack([x[:, 0], y[:, 0], x[:, 1], y[:, 1]], dim=1)


def remove_small_boxes(boxes: Tensor, min_size: float) -> Tensor:
    """Indices [K] of boxes [N, 4] whose both sides are >= ``min_size``."""
    ws, hs = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
    return torch.where((ws >= min_size) & (hs >= min_size))[0]


def grasp_bounds(grasps: Tensor) -> Tensor:
    """Axis-aligned bounds [N, 4] of rotated grasp rectangles [N, 5] (x, y, theta, w, h)."""
    t = torch.deg2rad(grasps[:, 2])
    c, s = torch.cos(t).abs(), torch.sin(t).abs()
    w, h = grasps[:, 3], grasps[:, 4]
    half_x = 0.5 * (w * c + h * s)
    half_y = 0.5 * (w * s + h * c)
    x, y = grasps[:, 0], grasps[:, 1]
    return torch.stack([x - half_x, y - half_y, x + half_x, y + half_y], dim=1)


def _centres(boxes: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    return boxes[:, 0] + 0.5 * w, boxes[:, 1] + 0.5 * h, w, h


class BoxCoder:
    """Faster R-CNN box deltas (dx, dy, dw, dh) of boxes [N, 4] against references [N, 4]."""

    def __init__(self, weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)) -> None:
        self.weights = weights

    def encode(self, boxes: Tensor, refs: Tensor) -> Tensor:
        """Deltas [N, 4] that turn ``refs`` into ``boxes``."""
        wx, wy, ww, wh = self.weights
        rx, ry, rw, rh = _centres(refs)
        bx, by, bw, bh = _centres(boxes)
        return torch.stack([wx * (bx - rx) / rw, wy * (by - ry) / rh,
                            ww * torch.log(bw / rw), wh * torch.log(bh / rh)], dim=1)

    def decode(self, deltas: Tensor, refs: Tensor) -> Tensor:
        """Boxes [N, 4] from deltas [N, 4] applied to ``refs`` [N, 4]."""
        x, y, w, h = _decode_centres(deltas, refs, self.weights)
        return torch.stack([x - 0.5 * w, y - 0.5 * h, x + 0.5 * w, y + 0.5 * h], dim=1)


class GraspCoder:
    """Deltas of a grasp's (x, y, w, h) against a proposal box; theta is not coded.

    The location branch regresses, per orientation class, where the grasp centre
    lies in the proposal and its opening ``w`` and jaw extent ``h`` relative to the
    proposal's width and height: (dx, dy, dw, dh) = (wx (x - cx) / pw,
    wy (y - cy) / ph, ww log(w / pw), wh log(h / ph)).
    """

    def __init__(self, weights: tuple[float, float, float, float] = (10.0, 10.0, 5.0, 5.0)) -> None:
        self.weights = weights

    def encode(self, grasps: Tensor, refs: Tensor) -> Tensor:
        """Deltas [N, 4] of grasps [N, 5] (x, y, theta, w, h) against boxes [N, 4]."""
        wx, wy, ww, wh = self.weights
        rx, ry, rw, rh = _centres(refs)
        return torch.stack([wx * (grasps[:, 0] - rx) / rw, wy * (grasps[:, 1] - ry) / rh,
                            ww * torch.log(grasps[:, 3] / rw),
                            wh * torch.log(grasps[:, 4] / rh)], dim=1)

    def decode(self, deltas: Tensor, refs: Tensor, theta: Tensor) -> Tensor:
        """Grasps [N, 5] from deltas [N, 4] on boxes [N, 4] with angles ``theta`` [N] [deg]."""
        x, y, w, h = _decode_centres(deltas, refs, self.weights)
        return torch.stack([x, y, theta.to(x.dtype), w, h], dim=1)


def _decode_centres(deltas: Tensor, refs: Tensor,
                    weights: tuple[float, float, float, float]) -> tuple[Tensor, ...]:
    wx, wy, ww, wh = weights
    rx, ry, rw, rh = _centres(refs)
    dw = (deltas[:, 2] / ww).clamp(max=BBOX_XFORM_CLIP)
    dh = (deltas[:, 3] / wh).clamp(max=BBOX_XFORM_CLIP)
    return (rx + deltas[:, 0] / wx * rw, ry + deltas[:, 1] / wy * rh,
            rw * torch.exp(dw), rh * torch.exp(dh))
