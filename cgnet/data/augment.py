"""Training augmentation of a scene: flips, 90-degree turns, zoom, small shifts, colour jitter.

Pure numpy + OpenCV. The geometric steps move the image, its object mask and
its grasps together: grasp centres go through the same pixel map as the
image (continuous coordinates, pixel (i, j) covers [i, i+1) x [j, j+1)),
``theta`` turns with the image and is wrapped to [-90, 90), ``w`` and ``h``
stay (the optional zoom scales them too). Zoom and shifts are limited so every
grasp centre stays inside the image, so no grasp is lost. Colour jitter (and
the optional per-object hue turn) touches the image only.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class AugmentConfig:
    """Probabilities and ranges: flips each with ``flip_p``; a turn by k * 90 degrees with
    k uniform in 0..3 when ``rotate``; a shift of up to ``max_shift`` [px] per axis;
    brightness, contrast and saturation factors in 1 +- the given amount; ``object_hue``:
    the chance that each object's pixels (by the mask) get their hue turned by a random
    amount, so that colour alone cannot name an object (0 = off, the default); ``scale``:
    a zoom about the image centre by a factor uniform in 1 +- ``scale`` (capped so every
    grasp centre stays in view), so that size alone cannot name an object and instances
    between the train sizes are seen (0 = off, the default); ``object_tone``: each
    object's saturation and value scaled by its own factors in 1 +- ``object_tone``, so
    that pale, dark and greyish looks of the unseen colours are seen (0 = off, the
    default); ``support``: the chance that each object gets a flat support drawn under
    it (``lay_on_supports``), so that an object seen on another one's surface is not
    taken for part of it (0 = off, the default)."""

    flip_p: float = 0.5
    rotate: bool = True
    max_shift: int = 16
    brightness: float = 0.15
    contrast: float = 0.15
    saturation: float = 0.15
    object_hue: float = 0.0
    scale: float = 0.0
    object_tone: float = 0.0
    support: float = 0.0


def transform_grasps(grasps: np.ndarray, affine: np.ndarray) -> np.ndarray:
    """Grasps [N, 5] (x, y, theta, w, h) under the pixel map ``affine`` [2, 3] (a rotation,
    reflection and/or translation): centres mapped, theta turned and wrapped."""
    g = np.asarray(grasps, np.float64).reshape(-1, 5).copy()
    if not len(g):
        return g
    lin, t = affine[:, :2], affine[:, 2]
    g[:, :2] = g[:, :2] @ lin.T + t
    rad = np.radians(g[:, 2])
    d = np.stack([np.cos(rad), np.sin(rad)], axis=1) @ lin.T
    g[:, 2] = (np.degrees(np.arctan2(d[:, 1], d[:, 0])) + 90.0) % 180.0 - 90.0
    return g


def flip_horizontal(image: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray]:
    """Mirror left-right: x -> W - x. Returns image, mask and the [2, 3] pixel map."""
    w = image.shape[1]
    return image[:, ::-1], mask[:, ::-1], np.array([[-1.0, 0.0, w], [0.0, 1.0, 0.0]])


def flip_vertical(image: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """Mirror top-bottom: y -> H - y."""
    h = image.shape[0]
    return image[::-1], mask[::-1], np.array([[1.0, 0.0, 0.0], [0.0, -1.0, h]])


def rotate90(image: np.ndarray, mask: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
    """Turn by k quarter turns as ``np.rot90`` (counter-clockwise on screen):
    one turn maps (x, y) -> (y, W - x)."""
    affine = np.eye(3)
    for _ in range(k % 4):
        w = image.shape[1]
        affine = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, w], [0.0, 0.0, 1.0]]) @ affine
        image, mask = np.rot90(image), np.rot90(mask)
    return image, mask, affine[:2]


def _then(step: np.ndarray, affine: np.ndarray) -> np.ndarray:
    """The 3 x 3 map of ``affine`` [3, 3] followed by ``step`` [2, 3]."""
    return np.vstack([step, [0.0, 0.0, 1.0]]) @ affine


def shift(image: np.ndarray, mask: np.ndarray, dx: int, dy: int) -> tuple[np.ndarray,
                                                                          np.ndarray, np.ndarray]:
    """Translate by whole pixels (x -> x + dx, y -> y + dy), edges replicated."""
    h, w = mask.shape
    m = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]])
    warp = dict(flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    return (cv2.warpAffine(np.ascontiguousarray(image), m, (w, h), **warp),
            cv2.warpAffine(np.ascontiguousarray(mask), m, (w, h), **warp), m)


def zoom(image: np.ndarray, mask: np.ndarray, factor: float) -> tuple[np.ndarray, np.ndarray,
                                                                      np.ndarray]:
    """Scale by ``factor`` about the image centre (bilinear image with its edges
    replicated, nearest mask with background beyond them). Returns image, mask and the
    [2, 3] pixel map; grasp sizes scale by ``factor`` as well (``transform_grasps``
    moves only centres and angles)."""
    h, w = mask.shape
    # OpenCV indexes pixel centres (i at i + 0.5 here): the same zoom about index (W-1)/2
    m = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), 0.0, factor)
    return (cv2.warpAffine(np.ascontiguousarray(image), m, (w, h), flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REPLICATE),
            cv2.warpAffine(np.ascontiguousarray(mask), m, (w, h), flags=cv2.INTER_NEAREST,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0),
            cv2.getRotationMatrix2D((w / 2.0, h / 2.0), 0.0, factor))


def _draw_zoom(rng: np.random.Generator, centres: np.ndarray, shape: tuple[int, int],
               amount: float) -> float:
    """A zoom factor uniform in 1 +- ``amount``, lowered if needed so that every centre
    [N, 2] stays inside the image of ``shape`` (H, W)."""
    factor = float(rng.uniform(1.0 - amount, 1.0 + amount))
    if factor <= 1.0 or not len(centres):
        return factor
    h, w = shape
    half = np.array([w / 2.0, h / 2.0])
    reach = np.abs(centres - half).max(axis=0)  # farthest centre from the middle, per axis
    with np.errstate(divide="ignore"):
        cap = np.min(np.where(reach > 0, (half - 1e-3) / reach, np.inf))
    return float(min(factor, max(1.0, cap)))


def _draw_shift(rng: np.random.Generator, centres: np.ndarray, size: int, limit: int) -> int:
    """A whole-pixel shift in [-limit, limit] that keeps every centre inside [0, size)."""
    lo, hi = (centres.min(), centres.max()) if len(centres) else (size / 2, size / 2)
    a = max(-limit, int(np.ceil(-lo)))
    b = min(limit, int(np.floor(size - 1e-3 - hi)))
    return int(rng.integers(a, b + 1)) if a <= b else 0


def jitter_colour(image: np.ndarray, rng: np.random.Generator,
                  config: AugmentConfig) -> np.ndarray:
    """Brightness, contrast and saturation jitter of an RGB uint8 image."""
    img = image.astype(np.float32)
    img *= rng.uniform(1 - config.brightness, 1 + config.brightness)
    mean = img.mean()
    img = (img - mean) * rng.uniform(1 - config.contrast, 1 + config.contrast) + mean
    gray = img @ np.array([0.299, 0.587, 0.114], np.float32)
    img = gray[..., None] + (img - gray[..., None]) * rng.uniform(1 - config.saturation,
                                                                  1 + config.saturation)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def turn_object_hues(image: np.ndarray, mask: np.ndarray, rng: np.random.Generator,
                     p: float) -> np.ndarray:
    """Each object of ``mask`` (ids 1..) with probability ``p`` gets its pixels' hue turned
    by a uniform random angle; the table and the other objects keep theirs."""
    ids = [int(i) for i in np.unique(mask) if i > 0]
    turns = {i: int(rng.integers(1, 180)) for i in ids if rng.random() < p}  # OpenCV: 0-179
    if not turns:
        return image
    hsv = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV)
    hue = hsv[..., 0].astype(np.int32)
    for i, turn in turns.items():
        sel = mask == i
        hue[sel] = (hue[sel] + turn) % 180
    hsv[..., 0] = hue.astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


def scale_object_tones(image: np.ndarray, mask: np.ndarray, rng: np.random.Generator,
                       amount: float) -> np.ndarray:
    """Each object of ``mask`` (ids 1..) gets its pixels' HSV saturation and value scaled by
    two factors uniform in 1 +- ``amount`` (clipped to 0-255); the table keeps its own."""
    ids = [int(i) for i in np.unique(mask) if i > 0]
    if not ids or amount <= 0:
        return image
    factors = {i: rng.uniform(1.0 - amount, 1.0 + amount, size=2) for i in ids}
    hsv = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV).astype(np.float32)
    for i, (sat, val) in factors.items():
        sel = mask == i
        hsv[sel, 1] *= sat
        hsv[sel, 2] *= val
    hsv = np.clip(np.round(hsv), 0, 255).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


SUPPORT_GROW = (1.4, 2.2)  # the support's sides: the object's rotated box times this
SUPPORT_MARGIN = 12  # [px] at least this much support around the object


def lay_on_supports(image: np.ndarray, mask: np.ndarray, rng: np.random.Generator,
                    p: float) -> np.ndarray:
    """Each object of ``mask`` (ids 1..) with probability ``p`` gets a flat support drawn
    under it: a rectangle around its pixels (their rotated bounding box, each side grown
    by a factor in ``SUPPORT_GROW`` and by at least ``SUPPORT_MARGIN`` px), turned by up to
    +-20 degrees more, of one random colour with a darker rim (its side walls), painted on
    table pixels only (mask 0) so that no object is hidden. The mask and the grasps stay:
    the support is no object of the scene (no command names it), just what the object
    lies on, as in the stacked scenes where the network takes a target lying on another
    object for part of it. Why hand-written: it needs the scene's own object mask."""
    ids = [int(i) for i in np.unique(mask) if i > 0]
    if not ids or p <= 0:
        return image
    out = image.copy()
    table = mask == 0
    for i in ids:
        if rng.random() >= p:
            continue
        ys, xs = np.nonzero(mask == i)
        if len(xs) < 3:
            continue
        (cx, cy), (w, h), angle = cv2.minAreaRect(np.stack([xs, ys], 1).astype(np.float32))
        grow = rng.uniform(*SUPPORT_GROW, size=2)
        size = (max(w * grow[0], w + 2 * SUPPORT_MARGIN), max(h * grow[1], h + 2 * SUPPORT_MARGIN))
        centre = (cx + rng.uniform(-0.15, 0.15) * size[0], cy + rng.uniform(-0.15, 0.15) * size[1])
        box = cv2.boxPoints((centre, size, angle + rng.uniform(-20.0, 20.0)))
        hsv = np.array([[[rng.integers(0, 180), rng.integers(0, 220), rng.integers(50, 245)]]],
                       np.uint8)
        colour = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(np.float64)
        area = np.zeros(mask.shape, np.uint8)
        cv2.fillConvexPoly(area, np.round(box).astype(np.int32), 1)
        rim = area - cv2.erode(area, np.ones((3, 3), np.uint8), iterations=2)
        fill = (area > 0) & table
        out[fill] = np.round(colour * rng.uniform(0.9, 1.0)).astype(out.dtype)
        out[(rim > 0) & table] = np.round(colour * 0.6).astype(out.dtype)
    return out


def augment(image: np.ndarray, mask: np.ndarray, grasps: np.ndarray, rng: np.random.Generator,
            config: AugmentConfig | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random augmentation of (RGB [H, W, 3], mask [H, W], grasps [N, 5]).

    Returns the new image and mask (contiguous) and grasps; the random draws
    come from ``rng`` in a fixed order, so a seeded generator repeats them.
    """
    config = config or AugmentConfig()
    affine = np.eye(3)
    if rng.random() < config.flip_p:
        image, mask, step = flip_horizontal(image, mask)
        affine = _then(step, affine)
    if rng.random() < config.flip_p:
        image, mask, step = flip_vertical(image, mask)
        affine = _then(step, affine)
    image, mask, step = rotate90(image, mask, int(rng.integers(4)) if config.rotate else 0)
    affine = _then(step, affine)
    g = transform_grasps(grasps, affine[:2])
    if config.scale > 0:
        factor = _draw_zoom(rng, g[:, :2], mask.shape, config.scale)
        image, mask, step = zoom(image, mask, factor)
        g = transform_grasps(g, step)
        g[:, 3:5] *= factor
    if config.max_shift > 0:
        h, w = mask.shape
        dx = _draw_shift(rng, g[:, 0], w, config.max_shift)
        dy = _draw_shift(rng, g[:, 1], h, config.max_shift)
        image, mask, step = shift(image, mask, dx, dy)
        g = transform_grasps(g, step)
    if config.support > 0:
        image = lay_on_supports(image, mask, rng, config.support)
    if config.object_hue > 0:
        image = turn_object_hues(image, mask, rng, config.object_hue)
    if config.object_tone > 0:
        image = scale_object_tones(image, mask, rng, config.object_tone)
    image = jitter_colour(image, rng, config)
    return np.ascontiguousarray(image), np.ascontiguousarray(mask), g
