"""Registered objects: what each mesh object looks like from the demo's camera, where it
lies in a frame, and its verified grasps there.

A mesh object (``objects.meshes``) comes with its own geometry and texture, so the
robot can learn its looks before it is ever asked for it, the way model-based detectors
(the BOP challenge's "novel objects with a CAD model") render the model they are given.
``views`` renders the object alone on the table in every pose it comes to rest in (each
of its manifest's resting orientations, settled, and where it settles when dropped in
``DROPS`` random orientations), at 14 spots of the workspace (under the camera and out to
its corners) and eight yaws, and keeps for each view, of the object's largest connected part above
the table (what a frame's region of it is), a ``describe`` vector (``N_SHAPE`` shape
numbers: its height, the sides of the smallest rectangle round its upper points on the
table, in the world so that neither the perspective nor the yaw changes them, how much of
that rectangle its top faces fill, the share of it above half its height, the spread and
solidity of its top faces; then a hue / saturation / value histogram of its pixels) and
where it lay (its pose and ``OUTLINE`` points). Cached per prepared object.

``Registry.recognise`` finds the objects in a frame: the pixels above the table in
connected regions, and the pieces between steep height steps (two objects of different
heights touching), each described the same way and matched to the nearest view; a region
is a registered object when both its shape (``SHAPE_TOL``: the largest difference of the
logs of the sizes and of the fractions) and its colours (``COLOUR_TOL``: one minus the
histograms' Bhattacharyya coefficient) lie within the tolerances. Objects that touch
without a step between them make one region, which matches nothing: the registry then
says nothing about either. The matched view places the object (``_placed``: its outline
turned onto the region), and ``verified_grasps`` puts the object's verified labels
(``objects.labeller``) into the image in that pose; ``grasps_on`` gives antipodal
grasps from a region's own height map where there are none.

Written here: the detectors on PyPI that take a CAD model at run time (CNOS, SAM-6D,
FoundationPose) need CUDA and networks of their own, and a region of a depth image
with its colours is what this top-down camera sees of a whole object.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from objects.grasps import Grasp
from objects.meshes import MeshObject, cache_dir, rest_rotation
from objects.model import quat_mul, quat_z
from robots.camera import Camera, CameraConfig, Frame

VIEWS = 10  # how views are rendered and described: in the cache key
MIN_HEIGHT = 0.004  # [m] above the table: an object's pixel
MIN_PIXELS = 20  # smaller regions are noise
STEP = 0.012  # [m] a height step between neighbouring pixels: where two objects meet
# [m] from the point the camera looks down on, where views are rendered: under it, then
# out every 2.5 cm to 12.5 cm, then 16 and 23 cm (the workspace's corners), on rays of
# several directions: a tall object's side comes into view as it moves out
SPOTS = ((0.0, 0.0), (0.025, 0.0), (0.0, -0.05), (-0.075, 0.0), (0.0, 0.1), (0.088, 0.088),
         (-0.1, 0.12), (0.1, -0.12), (-0.1, -0.12), (0.1, 0.12),
         (-0.14, 0.18), (0.14, -0.18), (-0.14, -0.18), (0.14, 0.18))
YAWS = 8
MARGIN = 0.01  # [m] round an object's copies, beyond half its extents' diagonal
AWAY = 50.0  # [m] where copies that a frame does not show are put
DROPS = 4  # random orientations each object is dropped in, for the poses it settles in
SHAPE_TOL = 0.12
COLOUR_TOL = 0.08
HUES, SATS, VALS = 12, 3, 3
N_SHAPE = 7  # top, length, width (log), fill, upper fraction, top face spread (log), solidity
GRASPS_PER_REGION = 5
OUTLINE = 64  # points of a view kept to place the object by
TURN_STEP = 3  # [deg] turns tried beyond the long axes' own: all round, or where the
TURN_SEARCH = 24  # object is ELONGATED, this far either side of its long axis either way
ELONGATED = 1.25  # length over width
HEIGHT_TOL = 0.01  # [m] an outline point agrees with the frame this near its height
NEAR_PX = 3  # a placed label's centre is on the object when this near it
FINGER = 0.015  # [m] a fingertip along the closing direction: the room it needs


def describe(rgb: np.ndarray, heights: np.ndarray, mask: np.ndarray, config: CameraConfig
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The view vector of the pixels ``mask`` [H, W] (``N_SHAPE`` shape numbers, then the
    colour histogram, which sums to 1); where the object lies: the centre of its upper points
    (world x, y [m]) and the direction of their long axis (world yaw [rad], pointing to
    the side the points spread further, the handle of a mug); and ``OUTLINE`` of its
    points (world x, y, z [m]), spread over it."""
    camera = Camera(config)
    vs, us = np.nonzero(mask)
    z = heights[vs, us].astype(float)
    top = max(float(np.percentile(z, 98)), MIN_HEIGHT)
    xy = camera.pixel_to_world(us + 0.5, vs + 0.5, config.eye[2] - z)[:, :2]
    upper = z > 0.3 * top
    pts = xy[upper] if upper.sum() >= 10 else xy
    centred = pts - pts.mean(0)
    _, axes = np.linalg.eigh(centred.T @ centred / len(centred))
    along = centred @ axes
    ext = np.percentile(along, 99, axis=0) - np.percentile(along, 1, axis=0)
    # the sides of the smallest rectangle round them: whatever the yaw (a square's
    # principal axes are any two, and its extent along a diagonal one is 1.4 times the side)
    (_, _), sides, _ = cv2.minAreaRect((centred * 1000.0).astype(np.float32))
    length, width = (max(float(v) / 1000.0, 1e-3) for v in (max(sides), min(sides)))
    high = z > 0.7 * top  # the top faces: seen square on wherever the object lies
    area = float(np.sum(((config.eye[2] - z[high]) / config.fx) ** 2))
    fill = min(area / (length * width), 1.5)
    half = float(np.mean(z > 0.5 * top))
    face = np.zeros(mask.shape, np.uint8)  # the top faces' outline: its spread and solidity
    face[vs[high], us[high]] = 1
    spread_ = float(cv2.HuMoments(cv2.moments(face, binaryImage=True))[0, 0])
    hull = cv2.convexHull(np.stack([us[high], vs[high]], 1).astype(np.int32))
    solid = float(high.sum()) / max(float(cv2.contourArea(hull)), 1.0)
    hsv = cv2.cvtColor(rgb[vs, us][None].astype(np.uint8), cv2.COLOR_RGB2HSV)[0].astype(int)
    hb = np.minimum(hsv[:, 0] * HUES // 180, HUES - 1)
    sb = np.minimum(hsv[:, 1] * SATS // 256, SATS - 1)
    vb = np.minimum(hsv[:, 2] * VALS // 256, VALS - 1)
    grey = HUES * SATS * VALS + vb  # no hue where there is no saturation
    idx = np.where(sb == 0, grey, (hb * SATS + sb) * VALS + vb)
    hist = np.bincount(idx, minlength=HUES * SATS * VALS + VALS).astype(float)
    long_axis = axes[:, int(np.argmax(ext))]
    if np.mean((centred @ long_axis) ** 3) < 0:
        long_axis = -long_axis
    place = np.array([*pts.mean(0), np.arctan2(long_axis[1], long_axis[0])])
    pick = np.linspace(0, len(z) - 1, OUTLINE).astype(int)
    outline = np.column_stack([xy[pick], z[pick]])
    return np.concatenate([[np.log(top), np.log(length), np.log(width), fill, half,
                           np.log(max(spread_, 1e-3)), min(solid, 1.5)],
                           hist / hist.sum()]), place, outline


def distances(vec: np.ndarray, views: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(shape, colour) distances of one view vector to each row of ``views``."""
    shape = np.abs(views[:, :N_SHAPE] - vec[:N_SHAPE]).max(axis=1)
    colour = 1.0 - np.sqrt(views[:, N_SHAPE:] * vec[N_SHAPE:]).sum(axis=1)
    return shape, colour


def regions(heights: np.ndarray) -> list[np.ndarray]:
    """Candidate object regions (masks [H, W]) of the pixels above the table: each
    connected region, and where a region holds steps steeper than ``STEP`` (two objects
    of different heights touching), the pieces between them too. Regions under
    ``MIN_PIXELS`` are dropped."""
    fg = heights > MIN_HEIGHT
    out = _components(fg)
    gx = cv2.Sobel(heights, cv2.CV_32F, 1, 0, ksize=3) / 8
    gy = cv2.Sobel(heights, cv2.CV_32F, 0, 1, ksize=3) / 8
    steep = np.hypot(gx, gy) > STEP
    if (steep & fg).any():
        pieces = _components(fg & ~cv2.dilate(steep.astype(np.uint8), np.ones((3, 3))).astype(bool))
        whole = list(out)
        for piece in pieces:
            if not any(np.array_equal(piece, m) for m in whole):
                out.append(cv2.dilate(piece.astype(np.uint8), np.ones((5, 5))).astype(bool) & fg)
    return out


def _components(mask: np.ndarray) -> list[np.ndarray]:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8),
                                                           connectivity=8)
    return [labels == k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= MIN_PIXELS]


def _poses(obj: MeshObject, rng: np.random.Generator
           ) -> list[tuple[int, np.ndarray, float]]:
    """(prepared pose index, orientation, height of the body's origin) of every distinct
    pose the object comes to rest in: each prepared pose settled (first, so that a side
    it rests on keeps that pose's labels, verified top-down there), then the first one
    dropped in ``DROPS`` random orientations."""
    from objects.ground_truth import rotate
    from objects.scene import add_table, settle
    from robots.sim import Shape, Sim

    first = obj.poses[0]
    starts = [(k, (0.5, 0.0, 0.0005), (0.0, 0.0, 0.0, 1.0)) for k in range(len(obj.poses))] + [
        (0, (0.5, 0.0, 0.05 + max(first.extents)), tuple(_random_quat(rng)))
        for _ in range(DROPS)]
    found: list[tuple[int, np.ndarray, float]] = []
    ups: list[np.ndarray] = []
    with Sim() as sim:
        add_table(sim)
        for k, pos, quat in starts:
            pose = obj.poses[k]
            shape = Shape("file", (pose.volume,), rgba=obj.rgba,
                          files=(pose.visual, pose.collision), centroid=pose.centroid)
            sim.add_compound("object", (shape,), obj.mass, friction=obj.friction)
            sim.set_pose("object", pos, quat)
            settle(sim, ["object"], max_seconds=3.0)
            p, q = sim.pose("object")
            x, y, z, w = q  # the world's up in the source mesh's frame (each prepared pose
            # is the source turned by its rest): which side it lies on
            up = rest_rotation(pose.rest)[:3, :3].T @ rotate(np.array([-x, -y, -z, w]),
                                                             np.array([0.0, 0.0, 1.0]))
            if all(float(up @ u) < np.cos(np.radians(15.0)) for u in ups):
                ups.append(up)
                found.append((k, np.asarray(q, float), float(p[2])))
            sim.remove("object")
    return found


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _key(obj: MeshObject, config: CameraConfig) -> str:
    h = hashlib.sha256(json.dumps([VIEWS, obj.name, obj.rgba, obj.mass, obj.friction,
                                   [p.visual for p in obj.poses], repr(config)]).encode())
    return h.hexdigest()[:20]


def views(obj: MeshObject, config: CameraConfig | None = None, cache: Path | None = None,
          report: Callable[[str], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The view vectors [N, F] of ``obj`` and each view's pose [N, 11 + 3 OUTLINE]
    (prepared pose index, orientation x, y, z, w, body origin x, y, z, where ``describe``
    saw the object: centre x, y and long-axis yaw, then its outline points from the body
    origin); rendered once, then read from the cache (``report`` is told when it is
    rendered)."""
    from objects.scene import add_table
    from robots.sim import Shape, Sim

    config = config or CameraConfig()
    path = (cache or cache_dir()) / "views" / f"{_key(obj, config)}.npz"
    if path.is_file():
        with np.load(path) as f:
            return f["vectors"], f["poses"]
    if report:
        report(f"learning the looks of {obj.name}: its resting poses, then "
               f"{len(SPOTS) * YAWS} views of each")
    camera = Camera(config)
    rng = np.random.default_rng(0)
    rows, poses = [], []
    with Sim() as sim:
        add_table(sim)
        for k, quat, z in _poses(obj, rng):
            pose = obj.poses[k]
            shape = Shape("file", (pose.volume,), rgba=obj.rgba,
                          files=(pose.visual, pose.collision), centroid=pose.centroid)
            spots = [(config.target[0] + dx, config.target[1] + dy) for dx, dy in SPOTS]
            groups = _groups(spots, 0.5 * float(np.linalg.norm(pose.extents)) + MARGIN)
            copies = [f"object{c}" for c in range(max(len(g) for g in groups))]
            for name in copies:
                sim.add_compound(name, (shape,), 0.0)
            turned = [quat_mul(quat_z(2 * np.pi * j / YAWS), quat) for j in range(YAWS)]
            seen: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray] | None] = {}
            for j, q in enumerate(turned):
                todo = list(groups)
                while todo:
                    group = todo.pop(0)
                    for c, name in enumerate(copies):  # the group's spots, the rest away
                        at = spots[group[c]] if c < len(group) else (AWAY, AWAY)
                        sim.set_pose(name, (*at, z), q)
                    frame = camera.capture(sim)
                    heights = config.heights(frame.depth)
                    ids = [sim.body_id(name) for name in copies[:len(group)]]
                    for c, i in enumerate(group):
                        mine = frame.seg == ids[c]
                        others = np.isin(frame.seg, [b for b in ids if b != ids[c]])
                        if others.any() and (mine & cv2.dilate(others.astype(np.uint8),
                                                                np.ones((3, 3)))).any():
                            todo.append([i])  # touching in this frame: rendered alone
                            continue
                        # what a frame's region of it is: its largest connected part above
                        # the table (a sprayer's head, say, apart from its bottle from above)
                        parts = _components(mine & (heights > MIN_HEIGHT))
                        seen[i, j] = None
                        if parts:
                            mask = max(parts, key=np.count_nonzero)
                            seen[i, j] = describe(frame.rgb, heights, mask, config)
            for i, (x, y) in enumerate(spots):  # in the order of the spots, then yaws
                for j, q in enumerate(turned):
                    if seen[i, j] is not None:
                        vec, place, outline = seen[i, j]
                        rows.append(vec)
                        rel = outline - np.array([x, y, 0.0])
                        poses.append([k, *q, x, y, z, *place, *rel.ravel()])
            for name in copies:
                sim.remove(name)
    out = np.array(rows), np.array(poses, float)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        part = path.with_suffix(f".{os.getpid()}.part")
        with part.open("wb") as f:
            np.savez(f, vectors=out[0], poses=out[1])
        part.replace(path)  # whole or not there, for a reader in another process
    except OSError:
        pass  # an unwritable cache costs the rendering next time, nothing else
    return out


def _groups(spots: Sequence[tuple[float, float]], radius: float) -> list[list[int]]:
    """The spots (indices) in groups whose members lie more than twice ``radius`` [m]
    apart: an object's copies at the spots of one group rendered in one frame. A copy
    that touches another in the frame is rendered alone all the same (``views``)."""
    groups: list[list[int]] = []
    for i, (x, y) in enumerate(spots):
        for g in groups:
            if all(np.hypot(x - spots[o][0], y - spots[o][1]) > 2 * radius for o in g):
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


@dataclass(frozen=True)
class Region:
    """A region of a frame recognised as a registered object: its pixels, the object
    (``category`` "": a nameless one, never the answer), the match's distances and the
    pose the matched view puts it in (prepared pose index, position, quaternion;
    ``_placed``)."""

    mask: np.ndarray
    obj: MeshObject
    shape: float
    colour: float
    pose: tuple[int, np.ndarray, np.ndarray] | None = None

    @property
    def name(self) -> str:
        return self.obj.name

    @property
    def category(self) -> str:
        return self.obj.category


class Registry:
    """The registered mesh objects' views, and where they lie in a frame."""

    def __init__(self, objects: Sequence[MeshObject], config: CameraConfig | None = None,
                 cache: Path | None = None, report: Callable[[str], None] | None = None
                 ) -> None:
        """The views of ``objects`` (each rendered the first time, a few seconds, then
        read from the cache); ``report`` is told of each one rendered."""
        self.objects = list(objects)
        per = [views(o, config, cache, report) for o in self.objects]
        self.views = np.concatenate([v for v, _ in per]) if per else np.zeros((0, N_SHAPE + 1))
        self.poses = (np.concatenate([p for _, p in per]) if per else
                      np.zeros((0, 11 + 3 * OUTLINE)))
        self.owner = np.concatenate([np.full(len(v), i) for i, (v, _) in enumerate(per)]
                                    ) if per else np.zeros(0, int)

    def recognise(self, frame: Frame) -> list[Region]:
        """The regions of ``frame`` that are registered objects."""
        if not self.objects:
            return []
        heights = frame.config.heights(frame.depth)
        found: list[tuple[float, int, np.ndarray, Region]] = []  # score, view, place
        for mask in regions(heights):
            vec, place, _ = describe(frame.rgb, heights, mask, frame.config)
            shape, colour = distances(vec, self.views)
            ok = (shape <= SHAPE_TOL) & (colour <= COLOUR_TOL)
            if not ok.any():
                continue
            score = np.where(ok, shape / SHAPE_TOL + colour / COLOUR_TOL, np.inf)
            best = int(np.argmin(score))
            found.append((float(score[best]), best, place, Region(
                mask, self.objects[int(self.owner[best])], float(shape[best]),
                float(colour[best]))))
        out: list[Region] = []  # best matches first; a region overlapping a better one goes
        for _, best, place, region in sorted(found, key=lambda f: f[0]):
            if not any((region.mask & r.mask).any() for r in out):  # placed once kept
                out.append(replace(region, pose=_placed(self.poses[best], self.views[best],
                                                        place, region.mask, heights,
                                                        frame.config)))
        return out


def _elongation(vec: np.ndarray) -> float:
    """Length over width of a ``describe`` vector's object."""
    return float(np.exp(vec[1] - vec[2]))


def _placed(view: np.ndarray, view_vec: np.ndarray, place: np.ndarray, mask: np.ndarray,
            heights: np.ndarray, config: CameraConfig
            ) -> tuple[int, np.ndarray, np.ndarray] | None:
    """The pose that puts the object of ``view`` (its ``describe`` vector ``view_vec``)
    where the region ``mask`` is: its upper points' centre on the region's (``place``:
    centre x, y and long-axis yaw), turned by the angle between the two long axes and
    then, every ``TURN_STEP`` degrees, up to ``TURN_SEARCH`` more either way round where
    the object is ``ELONGATED``, all round where it is not (a square carton's axis says
    nothing); the turn under which most of the view's outline points fall on the region
    at their own height (within ``HEIGHT_TOL``) wins, the smallest first among equals."""
    k, quat, origin, seen = int(view[0]), view[1:5], view[5:8], view[8:11]
    outline = view[11:].reshape(-1, 3)
    camera = Camera(config)
    h, w = mask.shape
    best, best_hits = None, -1.0
    if _elongation(view_vec) >= ELONGATED:  # the long axis says where it points
        near = np.arange(0, TURN_SEARCH + 1, TURN_STEP)
        steps = sorted({*near, *-near, *(180 - near), *(near - 180)} - {-180}, key=abs)
    else:
        ring = np.arange(0, 180 + TURN_STEP, TURN_STEP)
        steps = sorted({*ring, *-ring} - {-180}, key=abs)
    for extra in np.radians(steps):
        turn = (place[2] - seen[2]) + extra
        rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
        pos = np.array([*(place[:2] + rot @ (origin[:2] - seen[:2])), origin[2]])
        pts = np.column_stack([pos[:2] + outline[:, :2] @ rot.T, outline[:, 2]])
        uv, _ = camera.world_to_pixel(pts)
        u, v = uv[:, 0].astype(int), uv[:, 1].astype(int)
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        u, v, z = u[inside], v[inside], pts[inside, 2]
        hits = float((mask[v, u] & (np.abs(heights[v, u] - z) < HEIGHT_TOL)).sum())
        if hits > best_hits:
            best, best_hits = (k, pos, np.array(quat_mul(quat_z(turn), quat))), hits
    return best


def verified_grasps(frame: Frame, region: Region) -> list[Grasp]:
    """The object's verified grasp labels (``objects.labeller``) in the image, in the pose
    ``region.pose`` found for it, where they land on the region (within ``NEAR_PX``) at
    the height the label expects with room for the fingers beside the object; the most
    of whose grasped rectangle is the region first (its ``score``), as the oracle ranks
    ground truth."""
    from objects.ground_truth import MAX_TILT_DEG, MIN_OWN_FRACTION, annotation_in_image
    from robots.grasp_pose import rectangle_mask

    if region.pose is None:
        return []
    config = frame.config
    camera = Camera(config)
    heights = config.heights(frame.depth)
    k, pos, quat = region.pose
    out = []
    for ann in region.obj.poses[k].grasps:
        g, centre, closing = annotation_in_image(camera, pos, quat, ann)
        if abs(closing[2]) > np.sin(np.radians(MAX_TILT_DEG)):
            continue  # not top-down in this pose
        if not (0 <= g.x < config.width and 0 <= g.y < config.height):
            continue
        near = (slice(max(int(g.y) - NEAR_PX, 0), int(g.y) + NEAR_PX + 1),
                slice(max(int(g.x) - NEAR_PX, 0), int(g.x) + NEAR_PX + 1))
        on = region.mask[near]  # a thin handle: the placement may miss it by a pixel
        if not on.any() or float(heights[near][on].max()) < centre[2] - 0.01:
            continue
        mpp = config.metres_per_pixel(centre[2])
        between = rectangle_mask(heights.shape, Grasp(g.x, g.y, g.theta,
                                                      max(ann.opening / mpp, 1.0), g.h))
        own = float(region.mask[between].mean()) if between.any() else 0.0
        # the label was verified on the object itself: only other objects are in the way
        if own >= MIN_OWN_FRACTION and _room(np.where(region.mask, 0.0, heights), g,
                                             ann.opening, float(centre[2]), mpp):
            out.append(Grasp(g.x, g.y, g.theta, g.w, g.h, score=own))
    return sorted(out, key=lambda g: -(g.score or 0.0))


def _room(heights: np.ndarray, g: Grasp, width: float, z: float, mpp: float) -> bool:
    """Whether nothing stands higher than ``z`` less 5 mm where the fingers of ``g`` come
    down, ``width`` [m] apart."""
    from objects.labeller import JAW
    from robots.grasp_pose import rectangle_mask

    t = np.radians(g.theta)
    axis = np.array([np.cos(t), np.sin(t)])
    for sign in (-1.0, 1.0):
        cx, cy = np.array([g.x, g.y]) + sign * (width / 2 + FINGER) / mpp * axis
        zone = rectangle_mask(heights.shape, Grasp(float(cx), float(cy), g.theta,
                                                   FINGER / mpp, JAW / mpp))
        if zone.any() and float(heights[zone].max()) > z - 0.005:
            return False
    return True


def grasps_on(frame: Frame, mask: np.ndarray, n: int = GRASPS_PER_REGION) -> list[Grasp]:
    """Up to ``n`` top-down grasps on the region ``mask`` from its height map: the
    labeller's antipodal candidates, spread out, where nothing else stands where the
    fingers come down; best antipodal score first."""
    from objects.ground_truth import FINGER_CLEARANCE
    from objects.labeller import JAW, candidates, spread

    config = frame.config
    heights = config.heights(frame.depth)
    camera = Camera(config)
    out = []
    for cand in spread(candidates(heights, mask, camera), 4 * n):
        mpp = config.metres_per_pixel(cand.z)
        g = Grasp(cand.u, cand.v, cand.theta, (cand.width + 2 * FINGER_CLEARANCE) / mpp,
                  JAW / mpp, score=cand.score)
        if _room(heights, g, cand.width, cand.z, mpp):
            out.append(g)
        if len(out) == n:
            break
    return out
