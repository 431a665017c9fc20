"""Parametric instances in the other ways such objects lie: a can on its side, a bottle
or a box standing on end, a cup on its side.

Each category's generator builds one resting pose (``objects.model``: the can stands,
the bottle lies), so a network trained on those alone misses a can lying down or a
carton standing up. ``posed`` turns an instance's primitives into another resting
orientation, stands it on z = 0 again and labels it with grasps the Panda verified
(``objects.labeller``; the hand annotations were made for the generator's pose).
``POSES`` lists the orientations per category (roll, pitch, yaw in degrees).
The data generator's ``--pose-share`` puts such instances in training scenes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from objects.labeller import label
from objects.model import Body, ObjectInstance, quat_matrix
from robots.sim import Shape

POSES: dict[str, tuple[tuple[str, tuple[float, float, float]], ...]] = {
    "cans": (("lying", (90.0, 0.0, 0.0)),),
    "bottle": (("standing", (0.0, -90.0, 0.0)), ("standing", (0.0, 90.0, 0.0))),
    "box": (("on end", (90.0, 0.0, 0.0)), ("on end", (0.0, 90.0, 0.0))),
    "cup": (("lying", (90.0, 0.0, 0.0)),),
}
LABEL_TRIALS = 6  # verified candidates per posed instance (a scene's worth of time)


def _quat(rest: tuple[float, float, float]) -> np.ndarray:
    """Quaternion (x, y, z, w) of roll, pitch, yaw [deg] (about x, then y, then z)."""
    r, p, y = (np.radians(a) / 2 for a in rest)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def _lowest(shape: Shape, R: np.ndarray) -> float:
    """The lowest z of a primitive after its frame is turned by ``R`` (in the body frame)."""
    Rs = R @ quat_matrix(shape.quat)
    centre = R @ np.asarray(shape.pos, float)
    if shape.kind == "box":
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return float((centre + (corners * shape.size) @ Rs.T)[:, 2].min())
    if shape.kind == "sphere":
        return float(centre[2] - shape.size[0])
    if shape.kind in ("cylinder", "capsule"):
        r, length = shape.size
        axis = Rs[:, 2] * length / 2
        rim = r * np.sqrt(max(0.0, 1.0 - (Rs[2, 2]) ** 2)) if shape.kind == "cylinder" else r
        return float(min(centre[2] + axis[2], centre[2] - axis[2]) - rim)
    if shape.kind == "mesh" and shape.mesh is not None:
        return float((centre + np.asarray(shape.mesh[0]) @ Rs.T)[:, 2].min())
    return float(centre[2])


def turn(body: Body, rest: tuple[float, float, float]) -> Body:
    """``body``'s shapes turned by ``rest`` and lifted to stand on z = 0, without grasps."""
    q = _quat(rest)
    R = quat_matrix(q)
    low = min(_lowest(s, R) for s in body.shapes)
    shapes = tuple(replace(s, pos=tuple(float(v) for v in R @ np.asarray(s.pos) -
                                        np.array([0.0, 0.0, low])),
                           quat=tuple(float(v) for v in _mul(q, np.asarray(s.quat))))
                   for s in body.shapes)
    return replace(body, shapes=shapes, grasps=())


@dataclass(frozen=True)
class PosedObject:
    """A parametric instance in another resting pose with its verified grasps; it goes
    on the table as a mesh object does (``SceneConfig.meshes``)."""

    name: str  # "cans lying"
    category: str
    posed: ObjectInstance

    def instance(self, rng: np.random.Generator) -> ObjectInstance:
        return self.posed


def posed(instance: ObjectInstance, rng: np.random.Generator) -> PosedObject | None:
    """``instance`` in one of its category's other poses (drawn by ``rng``), labelled; None
    when the category has none, or the Panda held none of the tried grasps."""
    options = POSES.get(instance.category, ())
    if not options:
        return None
    what, rest = options[int(rng.integers(len(options)))]
    body = turn(instance.body, rest)
    labels = label(body.shapes, body.mass, body.friction, max_trials=LABEL_TRIALS)
    if not labels.grasps:
        return None
    body = replace(body, grasps=labels.grasps)
    params = {**instance.params, "rest": float(options.index((what, rest)))}
    return PosedObject(f"{instance.category} {what}", instance.category,
                       replace(instance, body=body, params=params))
