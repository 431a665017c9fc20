"""Test-time views of a frame (``InferenceSettings.test_flips``): how each one turns the image,
its pixels and its grasps' orientation classes.

Each view is one of the eight symmetries of a square (``FLIPS``): the two mirrors and the
half turn, which work on any frame, and the quarter turns and the two transposes, which
swap the frame's sides and so need a square one (the demo's camera frames are 320 x 320).
The training augmentation (``cgnet.data.augment``: flips and quarter turns) shows the
network all eight. A view is a pixel map (x, y) -> A (x, y) + t (``view_affine``, pixel
edges at 0 and W); a grasp's angle turns with A. The mirrors and the half turn map every
orientation class's centre onto another's (k <-> 18 - k, or itself); a quarter turn moves
an angle by 90 degrees, 9.5 classes of 180 / 19, so each class of the view lands half-way
between two of the frame's and gives each half its probability (``class_map``).
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from torch import Tensor

from cgnet.model.config import BG_CLASS, N_CLASSES, N_ORIENT, NT_CLASS
from cgnet.settings import FLIPS
from objects.grasps import BIN_DEG, class_theta

QUARTER = frozenset({"rot90", "rot270", "transpose", "antitranspose"})  # swap the sides


def view_affine(view: str, width: float, height: float) -> np.ndarray:
    """The pixel map [2, 3] of ``view`` on a ``width`` x ``height`` frame: a point (x, y)
    of the frame is at A (x, y) + t in the view (``rot90`` as ``np.rot90``: counter-
    clockwise on screen, (x, y) -> (y, W - x))."""
    w, h = float(width), float(height)
    maps = {
        "hflip": [[-1, 0, w], [0, 1, 0]],
        "vflip": [[1, 0, 0], [0, -1, h]],
        "rot180": [[-1, 0, w], [0, -1, h]],
        "rot90": [[0, 1, 0], [-1, 0, w]],
        "rot270": [[0, -1, h], [1, 0, 0]],
        "transpose": [[0, 1, 0], [1, 0, 0]],
        "antitranspose": [[0, -1, h], [-1, 0, w]],
    }
    if view not in maps:
        raise ValueError(f"unknown view {view!r}; views: {', '.join(FLIPS)}")
    return np.asarray(maps[view], dtype=np.float64)


def fits(view: str, width: int, height: int) -> bool:
    """Whether ``view`` can be taken of a ``width`` x ``height`` frame: the quarter turns
    and transposes swap its sides, so they need a square one."""
    return view not in QUARTER or width == height


def view_image(image: Tensor, view: str) -> Tensor:
    """``image`` [..., H, W] as ``view`` shows it (a square one for the quarter turns)."""
    if not fits(view, image.shape[-1], image.shape[-2]):
        raise ValueError(f"view {view!r} needs a square frame, got "
                         f"{image.shape[-1]} x {image.shape[-2]} px")
    ops = {
        "hflip": lambda x: x.flip(-1),
        "vflip": lambda x: x.flip(-2),
        "rot180": lambda x: x.flip(-2, -1),
        "rot90": lambda x: torch.rot90(x, 1, dims=(-2, -1)),
        "rot270": lambda x: torch.rot90(x, -1, dims=(-2, -1)),
        "transpose": lambda x: x.transpose(-2, -1),
        "antitranspose": lambda x: x.flip(-2, -1).transpose(-2, -1),
    }
    if view not in ops:
        raise ValueError(f"unknown view {view!r}; views: {', '.join(FLIPS)}")
    return ops[view](image)


def view_boxes(boxes: Tensor, view: str, width: float, height: float) -> Tensor:
    """Axis-aligned boxes [N, 4] (x1, y1, x2, y2) of a ``width`` x ``height`` frame in
    ``view``'s pixels (every view keeps a box axis-aligned)."""
    a = torch.as_tensor(view_affine(view, width, height), dtype=boxes.dtype,
                        device=boxes.device)
    corners = boxes.reshape(-1, 2, 2)  # (x1, y1), (x2, y2)
    mapped = corners @ a[:, :2].T + a[:, 2]
    return torch.cat([mapped.min(dim=1).values, mapped.max(dim=1).values], dim=1)


@functools.cache
def _class_map(view: str) -> np.ndarray:
    lin = view_affine(view, 1.0, 1.0)[:, :2]
    out = np.zeros((N_CLASSES, N_CLASSES))
    for k in range(N_ORIENT):
        rad = np.radians(class_theta(k))
        dx, dy = lin @ np.array([np.cos(rad), np.sin(rad)])
        phi = (np.degrees(np.arctan2(dy, dx)) + 90.0) % 180.0 - 90.0
        t = round((phi + 90.0) / BIN_DEG - 0.5, 6)  # the view's class index, fractional
        lo = int(np.floor(t))
        frac = t - lo
        out[lo % N_ORIENT, k] += 1.0 - frac
        if frac:
            out[(lo + 1) % N_ORIENT, k] += frac
    out[BG_CLASS, BG_CLASS] = out[NT_CLASS, NT_CLASS] = 1.0
    return out


def class_map(view: str) -> Tensor:
    """[21, 21]: the frame's class probabilities from a view's, ``p_frame = p_view @ M``.
    Each row sums to 1 (a view's probability is all given back); BG and NT stay."""
    if view not in FLIPS:
        raise ValueError(f"unknown view {view!r}; views: {', '.join(FLIPS)}")
    return torch.as_tensor(_class_map(view), dtype=torch.float32)
