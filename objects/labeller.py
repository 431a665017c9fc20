"""Grasp labels for any object, automatically: candidates from what the camera sees,
each one tried by the simulated Panda.

Candidates (``candidates``): the object alone on the table, seen by the demo's
top-down camera. For each of ``N_ANGLES`` closing directions and centres on a grid
over the object's pixels, the line the jaws close along, at the grasp height
(``GRASP_DEPTH`` below the top under the centre, at most half-way down): the run
of the object's pixels at or above that height through the centre, its two ends
the contacts. A candidate is kept when the run is no wider than the hand opens
(``MAX_WIDTH``), the runs ``JAW/2`` to either side agree with it (the pads bear on
faces, not on a corner), and the outline's normals at both ends lie within
``FRICTION_CONE_DEG`` of the closing direction (antipodal, as Dex-Net and
Jacquard sample them). Candidates are spread out (farthest first) and
``MAX_TRIALS`` of them tried; where fewer than ``MIN_GRASPS`` of those held (a mug whose
handle is its only grip), up to ``MORE_TRIALS`` more, until ``MIN_GRASPS`` have.

Verification (``verify``): each candidate becomes an object-frame annotation and
is executed exactly as the oracle executes a ground-truth grasp: projected into
the image (``objects.ground_truth``), turned into a gripper pose from the depth
(``robots.grasp_pose``), picked and lifted 10 cm by the Panda
(``robots.grasping.pick_and_lift``); it is kept when the object came up with both
fingers on it. Written here rather than taken from a library: the grasp planners
on PyPI (Dex-Net's gqcnn, GraspNet's baselines) need their own trained networks
or CUDA, and what matters is this robot's own hand in this simulation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from objects.ground_truth import project_annotation, rotate
from objects.meshes import MIN_GRASPS
from objects.model import MAX_OPENING, GraspAnnotation, quat_z
from objects.scene import TABLE_NAME, add_table, settle
from robots.camera import Camera
from robots.grasp_pose import grasp_to_pose
from robots.grasping import PickConfig, ReceiverZone, pick_and_lift
from robots.panda import HOME, Panda
from robots.sim import Shape, Sim
from robots.sim_adapters import sim_motion, sim_sense

N_ANGLES = 12  # closing directions, 15 degrees apart
GRID_STEP_PX = 3  # candidate centres (about 5 mm at the table)
GRASP_DEPTH = 0.02  # [m] contacts below the top under the centre...
MIN_CONTACT_Z = 0.003  # [m] ... and at least this high
JAW = 0.02  # [m] the grasped extent along the jaws (``GraspAnnotation.jaw``)
MAX_WIDTH = MAX_OPENING - 0.005  # [m] widest run the open hand goes round with room
MIN_WIDTH = 0.004  # [m]
RUN_AGREEMENT = 0.008  # [m] the runs beside the centre line may differ this much
FRICTION_CONE_DEG = 25.0  # outline normal to closing direction, at both contacts
MAX_TRIALS = 16  # candidates tried in the simulation per resting pose...
MORE_TRIALS = 48  # ... and where fewer than MIN_GRASPS held, up to this many more
SPREAD_PX = 6.0  # candidates closer than this (and SPREAD_DEG) count as one
SPREAD_DEG = 20.0
PLACE_AT = (0.5, 0.0)  # [m] the object's spot on the table while it is labelled
LIFT = PickConfig(min_lift=0.1)


@dataclass(frozen=True)
class Candidate:
    """A top-down grasp in the image: centre (u, v) [px], closing angle theta [deg],
    width [m] between the contacts, contact height z [m], antipodal score (the worse
    contact's cosine between normal and closing direction)."""

    u: float
    v: float
    theta: float
    width: float
    z: float
    score: float


@dataclass(frozen=True)
class Labels:
    """What labelling one resting pose gave: the verified annotations (object frame),
    how many candidates there were and how many were tried."""

    grasps: tuple[GraspAnnotation, ...]
    candidates: int
    tried: int


def _run(inside: np.ndarray, centre: int) -> tuple[int, int] | None:
    """The ends (first index outside on each side) of the run of True through
    ``centre``; None when the run touches either end of the line (wider than it)."""
    if not inside[centre]:
        return None
    out = np.flatnonzero(~inside)
    lo, hi = out[out < centre], out[out > centre]
    if not len(lo) or not len(hi):
        return None
    return int(lo[-1]), int(hi[0])


def candidates(heights: np.ndarray, mask: np.ndarray, camera: Camera) -> list[Candidate]:
    """Antipodal top-down candidates on the object whose pixels are ``mask`` [H, W],
    from the height map ``heights`` [H, W] (m above the table), best first."""
    if not mask.any():
        return []
    c = camera.config
    vs, us = np.nonzero(mask)
    top_all = float(np.percentile(heights[mask], 99))
    mpp = c.metres_per_pixel(top_all / 2)
    half = int(np.ceil(MAX_WIDTH / mpp / 2)) + 4
    t = np.arange(-half, half + 1, dtype=float)
    side = JAW / 2 / mpp
    blur = {}
    out: list[Candidate] = []
    grid = [(u, v) for u, v in zip(us, vs, strict=True)
            if u % GRID_STEP_PX == 0 and v % GRID_STEP_PX == 0]
    h, w = mask.shape

    def sample(img: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        xi = np.clip(np.round(px).astype(int), 0, w - 1)
        yi = np.clip(np.round(py).astype(int), 0, h - 1)
        return img[yi, xi]

    for k in range(N_ANGLES):
        theta = 180.0 * k / N_ANGLES
        d = np.array([np.cos(np.radians(theta)), np.sin(np.radians(theta))])
        n = np.array([-d[1], d[0]])
        for u, v in grid:
            top = float(heights[v, u])
            z = max(top - min(GRASP_DEPTH, top / 2), MIN_CONTACT_Z)
            if z not in blur:  # the outline at this height, smoothed for its normals
                level = ((heights >= z) & mask).astype(np.float32)
                level = cv2.GaussianBlur(level, (5, 5), 1.0)
                blur[z] = (level, cv2.Sobel(level, cv2.CV_32F, 1, 0, ksize=3),
                           cv2.Sobel(level, cv2.CV_32F, 0, 1, ksize=3))
            runs = []
            for off in (0.0, -side, side):
                px, py = u + t * d[0] + off * n[0], v + t * d[1] + off * n[1]
                inside = (sample(heights, px, py) >= z) & sample(mask, px, py)
                runs.append(_run(inside, half))
            if any(r is None for r in runs):
                continue
            widths = [(r[1] - r[0] - 1) * mpp for r in runs]  # type: ignore[index]
            if not MIN_WIDTH <= widths[0] <= MAX_WIDTH or max(widths) > MAX_WIDTH:
                continue
            if max(widths) - min(widths) > RUN_AGREEMENT:
                continue
            lo, hi = runs[0]  # type: ignore[misc]
            _, gx, gy = blur[z]
            cosines = []
            for end, sign in ((lo + 1, -1.0), (hi - 1, 1.0)):
                ex, ey = u + t[end] * d[0], v + t[end] * d[1]
                g = -np.array([sample(gx, ex, ey), sample(gy, ex, ey)], float)
                norm = float(np.linalg.norm(g))
                cosines.append(0.0 if norm < 1e-6 else float(sign * (g @ d) / norm))
            score = min(cosines)
            if score < np.cos(np.radians(FRICTION_CONE_DEG)):
                continue
            mid = (t[lo] + t[hi]) / 2  # the run's middle: the jaws close symmetrically
            out.append(Candidate(float(u + mid * d[0]), float(v + mid * d[1]), theta,
                                 float(widths[0]), float(z), score))
    out.sort(key=lambda cand: -cand.score)
    return out


def spread(cands: Sequence[Candidate], n: int) -> list[Candidate]:
    """Up to ``n`` candidates far apart: the best first, then each time the one farthest
    (in centre and angle) from those chosen; near-duplicates are never both chosen."""
    if not cands:
        return []
    xy = np.array([[c.u, c.v] for c in cands])
    ang = np.array([c.theta for c in cands])
    chosen = [0]
    dist = np.full(len(cands), np.inf)
    while len(chosen) < n:
        last = chosen[-1]
        dth = np.abs(((ang - ang[last]) + 90.0) % 180.0 - 90.0)
        d = np.hypot(*(xy - xy[last]).T) / SPREAD_PX + dth / SPREAD_DEG
        dist = np.minimum(dist, d)
        k = int(np.argmax(dist))
        if dist[k] < 1.0:
            break
        chosen.append(k)
    return [cands[i] for i in chosen]


def _inverse(pos: np.ndarray, quat: np.ndarray, point: np.ndarray) -> np.ndarray:
    """``point`` (world) in the frame at ``pos``, ``quat``."""
    x, y, z, w = quat
    return rotate(np.array([-x, -y, -z, w]), np.asarray(point, float) - pos)


def to_annotation(cand: Candidate, camera: Camera, pos: np.ndarray, quat: np.ndarray
                  ) -> GraspAnnotation:
    """The candidate in the frame of the object lying at ``pos``, ``quat``."""
    centre = camera.pixel_to_plane(cand.u, cand.v, cand.z)
    yaw = camera.image_theta_to_world_yaw(cand.theta)
    closing = _inverse(pos, quat, pos + np.array([np.cos(yaw), np.sin(yaw), 0.0]))
    local = _inverse(pos, quat, centre)
    return GraspAnnotation(tuple(float(x) for x in local),
                           float(np.arctan2(closing[1], closing[0])),
                           float(min(cand.width, MAX_OPENING)), JAW, part="auto")


class Bench:
    """The labelling world: the table, the Panda and one object (``shapes``) lying at
    ``PLACE_AT``, put back where it settled before every trial."""

    def __init__(self, shapes: Sequence[Shape], mass: float, friction: float,
                 camera: Camera | None = None) -> None:
        self.sim = Sim()
        self.camera = camera or Camera()
        add_table(self.sim)
        self.panda = Panda(self.sim)
        self.sim.add_compound("object", shapes, mass, pos=(*PLACE_AT, 0.003), quat=quat_z(0.0),
                              friction=friction)
        settle(self.sim, ["object"])
        self.pos, self.quat = self.sim.pose("object")
        self.receiver = ReceiverZone()

    def close(self) -> None:
        self.panda.close()
        self.sim.close()

    def __enter__(self) -> Bench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def reset(self) -> None:
        self.panda.reset(HOME, MAX_OPENING)
        self.sim.set_pose("object", self.pos, self.quat)

    def look(self) -> tuple[np.ndarray, np.ndarray]:
        """The heights [m] the camera sees and the object's pixels."""
        frame = self.camera.capture(self.sim)
        return self.camera.config.heights(frame.depth), frame.seg == self.sim.body_id("object")

    def verify(self, ann: GraspAnnotation) -> bool:
        """Execute ``ann`` as the oracle would; True when the Panda lifted the object."""
        self.reset()
        frame = self.camera.capture(self.sim)
        top = float(self.sim.aabb("object")[1][2])
        seen = project_annotation(self.camera, frame, self.sim.body_id("object"),
                                  self.sim.body_id(TABLE_NAME), self.pos, self.quat, top, ann)
        if not seen.visible:
            return False
        pose = grasp_to_pose(seen.grasp, frame.depth, self.camera)
        motion = sim_motion(self.sim, self.panda)
        result = pick_and_lift(pose, motion, sim_sense(self.sim, self.panda, "object",
                                                       self.receiver), LIFT)
        return result.outcome == "lifted"


def label(shapes: Sequence[Shape], mass: float, friction: float = 0.9,
          max_trials: int = MAX_TRIALS, more_trials: int = MORE_TRIALS) -> Labels:
    """Verified top-down grasps of the object made of ``shapes`` (its body frame: resting
    on z = 0), in that frame: ``max_trials`` candidates spread out, then (while fewer than
    ``MIN_GRASPS`` held) up to ``more_trials`` more, the next farthest from those tried."""
    with Bench(shapes, mass, friction) as bench:
        heights, mask = bench.look()
        cands = candidates(heights, mask, bench.camera)
        order = spread(cands, max_trials + more_trials)
        kept, tried = [], 0
        for cand in order:
            if tried >= max_trials and len(kept) >= MIN_GRASPS:
                break
            tried += 1
            ann = to_annotation(cand, bench.camera, bench.pos, bench.quat)
            if bench.verify(ann):
                kept.append(ann)
    return Labels(tuple(kept), len(cands), tried)
