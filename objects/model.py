"""Object categories: parametric generators of shapes and grasp annotations.

A category is a ``build(sampler) -> Body`` function plus its names. The
sampler draws every shape parameter and colour from the instance split:
``split="train"`` and ``split="unseen"`` use disjoint bands of each
parameter's range and disjoint halves of the colour palette, so an unseen
instance is never a training instance ("unseen instances of known
categories", as in the paper).

Object frame: z up with the object resting in its stable pose on z = 0
(its lowest point at z = 0 or above), x along its long axis where it has one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from robots.sim import Shape

SPLITS = ("train", "unseen")
N_BANDS = 5  # each parameter range is cut in 5 bands: train 0, 2, 4; unseen 1, 3
MAX_OPENING = 0.07  # [m] a grasp annotation may ask the Panda to open at most this wide


class ObjectError(ValueError):
    """Unknown category, bad split or an invalid category definition."""


@dataclass(frozen=True)
class GraspAnnotation:
    """An antipodal top-down grasp in the object frame.

    center [m] between the jaws (z at the height the fingertips should reach);
    yaw [rad] of the closing direction in the object's xy plane; opening [m]
    the object's width between the contact points; jaw [m] extent of the
    graspable region along the jaws.
    """

    center: tuple[float, float, float]
    yaw: float
    opening: float
    jaw: float = 0.02
    part: str = ""


@dataclass(frozen=True)
class Body:
    """What a category's ``build`` returns: the geometry and physics of one instance."""

    shapes: tuple[Shape, ...]
    grasps: tuple[GraspAnnotation, ...]
    mass: float  # [kg]
    friction: float = 0.9


@dataclass(frozen=True)
class ObjectInstance:
    """One sampled object: its category, split, parameters, colour and body."""

    category: str
    split: str
    params: dict[str, float]
    color: str
    body: Body
    bands: dict[str, int] = field(default_factory=dict)  # band / variant index per parameter
    mesh: str = ""  # the mesh object's name (``objects.meshes``); "" for a parametric one


@dataclass(frozen=True)
class Category:
    name: str
    aliases: tuple[str, ...]  # names people use, the category name first
    palette: tuple[tuple[str, tuple[float, float, float]], ...]  # (colour name, rgb)
    build: Callable[[Sampler], Body] = field(repr=False)
    description: str = ""

    def sample(self, rng: np.random.Generator, split: str = "train") -> ObjectInstance:
        s = Sampler(rng, split, self.palette)
        body = self.build(s)
        validate_body(self.name, body)
        return ObjectInstance(self.name, split, dict(s.params), s.color_name, body, dict(s.bands))


class Sampler:
    """Draws an instance's parameters from its split's bands."""

    def __init__(self, rng: np.random.Generator, split: str,
                 palette: Sequence[tuple[str, tuple[float, float, float]]]) -> None:
        if split not in SPLITS:
            raise ObjectError(f"unknown split {split!r}; use one of {SPLITS}")
        if len(palette) < 2:
            raise ObjectError("a palette needs at least 2 colours (one per split)")
        self.rng = rng
        self.split = split
        self.params: dict[str, float] = {}
        self.bands: dict[str, int] = {}
        self._palette = palette
        self.color_name = ""
        self._rgb: tuple[float, float, float] | None = None

    def uniform(self, name: str, lo: float, hi: float) -> float:
        """A value of [lo, hi] from this split's bands, recorded as ``params[name]``."""
        bands = range(0, N_BANDS, 2) if self.split == "train" else range(1, N_BANDS, 2)
        band = int(self.rng.choice(list(bands)))
        width = (hi - lo) / N_BANDS
        v = lo + width * (band + self.rng.uniform(0.0, 1.0))
        self.params[name] = float(v)
        self.bands[name] = band
        return float(v)

    def choice(self, name: str, n: int) -> int:
        """A variant index of ``n``: train takes even indices, unseen odd ones (n >= 2)."""
        idx = [i for i in range(n) if i % 2 == (0 if self.split == "train" else 1)]
        k = int(self.rng.choice(idx))
        self.params[name] = float(k)
        self.bands[name] = k
        return k

    def color(self, alpha: float = 1.0) -> tuple[float, float, float, float]:
        """The instance's main colour (train: even palette entries, unseen: odd), jittered."""
        if self._rgb is None:
            k = self.choice("color", len(self._palette))
            self.color_name, rgb = self._palette[k]
            jitter = self.rng.uniform(-0.03, 0.03, size=3)
            self._rgb = tuple(float(v) for v in np.clip(np.asarray(rgb) + jitter, 0.0, 1.0))
        return (*self._rgb, alpha)


def validate_body(name: str, body: Body) -> None:
    if not body.shapes:
        raise ObjectError(f"{name}: no shapes")
    if len(body.grasps) < 2:
        raise ObjectError(f"{name}: needs at least 2 grasp annotations, has {len(body.grasps)}")
    for g in body.grasps:
        if not 0.0 < g.opening <= MAX_OPENING:
            raise ObjectError(f"{name}: grasp opening {g.opening:.3f} m outside (0, {MAX_OPENING}]")
    if body.mass <= 0:
        raise ObjectError(f"{name}: mass must be positive")


# ---------------------------------------------------------------- shape helpers
def quat_z(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` [rad] about z."""
    return (0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2)))


def quat_mul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product a * b of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_y(pitch: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``pitch`` [rad] about y."""
    return (0.0, float(np.sin(pitch / 2)), 0.0, float(np.cos(pitch / 2)))


def quat_matrix(q: Sequence[float]) -> np.ndarray:
    """3x3 rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def variant(s: Sampler, name: str, n: int = 2) -> int:
    """One of ``n`` shape variants open to both splits (the split lies in the parameters
    and colours, not the topology; split parity is in the raw choice)."""
    return s.choice(name, 2 * n) // 2


# A cylinder's axis is its local z; these lay it along x or y.
ALONG_X = (0.0, float(np.sin(np.pi / 4)), 0.0, float(np.cos(np.pi / 4)))
ALONG_Y = (float(-np.sin(np.pi / 4)), 0.0, 0.0, float(np.cos(np.pi / 4)))


def rod(kind: str, radius: float, length: float, start: Sequence[float], end_xy: Sequence[float],
        rgba: tuple[float, float, float, float]) -> Shape:
    """A horizontal cylinder or capsule from ``start`` (x, y, z) to ``end_xy`` (x, y) at the
    same height; ``length`` is ignored for a cylinder (taken from the points) except as
    a minimum. For a capsule the caps extend beyond the points by ``radius``."""
    x0, y0, z = start
    x1, y1 = end_xy
    seg = float(np.hypot(x1 - x0, y1 - y0))
    yaw = float(np.arctan2(y1 - y0, x1 - x0))
    q = quat_mul(quat_z(yaw), ALONG_X)
    return Shape(kind, (radius, max(seg, length)), ((x0 + x1) / 2, (y0 + y1) / 2, z), q, rgba)


def box(half: Sequence[float], pos: Sequence[float], rgba: tuple[float, float, float, float],
        yaw: float = 0.0) -> Shape:
    size = tuple(float(v) for v in half)
    return Shape("box", size, tuple(float(v) for v in pos), quat_z(yaw), rgba)


# ---------------------------------------------------------------- registry
_REGISTRY: dict[str, Category] = {}


def register(category: Category) -> Category:
    if category.name in _REGISTRY:
        raise ObjectError(f"category {category.name!r} registered twice")
    if not category.aliases or category.aliases[0] != category.name:
        raise ObjectError(f"{category.name}: aliases must start with the category name")
    _REGISTRY[category.name] = category
    return category


def categories() -> dict[str, Category]:
    """All registered categories by name (importing the definitions on first use)."""
    from objects import categories as _defs  # noqa: F401 - registers on import

    return dict(_REGISTRY)


def get_category(name: str) -> Category:
    cats = categories()
    key = name.strip().lower()
    if key in cats:
        return cats[key]
    for cat in cats.values():
        if key in cat.aliases:
            return cat
    raise ObjectError(f"unknown object category {name!r}; known: {', '.join(sorted(cats))}")


def sample_instance(name: str, rng: np.random.Generator, split: str = "train") -> ObjectInstance:
    return get_category(name).sample(rng, split)
