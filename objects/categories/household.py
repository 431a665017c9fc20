"""23 of the 31 VMRD categories: the household objects (the other 8 are in ``paper_objects``).

Each ``_make_<name>(sampler) -> Body`` builds one instance from primitives and
faceted meshes, sized like the real thing [m, kg] and detailed so that it is
recognisable from the top-down camera (about 1.7 mm per pixel). Every body is
put in its resting pose by ``_rest``: lowest point on z = 0 and the footprint's
bounding box centred on the origin, with x along the long axis. Round things
that lie on their side (bottle, pen, umbrella, rolled paper, shuttlecock) are
faceted prisms that lie on a facet, so they do not roll; and every mesh that
would touch the table has a thin box "keel" under it that the body rests on
(``_keel``), because box-on-box contacts settle exactly and a convex hull's do
not. Decorations on top of a cylinder sit at least 0.5 mm above its top face:
TinyRenderer draws cylinder caps slightly domed. Parts that carry the body or are
grasped come before decorations in ``Body.shapes`` (a simulator that merges
primitives into pybullet compounds of at most 16 may drop the rest).

Grasp annotations are top-down antipodal grasps where a person labelling VMRD
would put them: across handles, bodies and rims, never wider than the Panda's
usable opening. ``opening`` is the part's width between the contacts; a part
thinner than ``MIN_OPENING`` (a mug wall, a headband, a spectacle temple)
gets that much, the fingers straddling it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from objects.model import (
    ALONG_Y,
    Body,
    Category,
    GraspAnnotation,
    Sampler,
    box,
    quat_matrix,
    quat_mul,
    quat_y,
    register,
    rod,
    variant,
)
from robots.sim import Shape

Rgba = tuple[float, float, float, float]

MIN_OPENING = 0.012  # [m] opening annotated on parts thinner than this (fingers straddle them)
KEEL_DROP = 0.0012  # [m] a keel reaches this far below its mesh (more than a hull's margin)

BLACK: Rgba = (0.07, 0.07, 0.08, 1.0)
DARK: Rgba = (0.2, 0.2, 0.22, 1.0)
GREY: Rgba = (0.5, 0.5, 0.52, 1.0)
WHITE: Rgba = (0.95, 0.95, 0.93, 1.0)
SILVER: Rgba = (0.8, 0.81, 0.83, 1.0)
GOLD: Rgba = (0.86, 0.7, 0.28, 1.0)
RED: Rgba = (0.85, 0.1, 0.1, 1.0)
ORANGE: Rgba = (0.98, 0.6, 0.1, 1.0)
SCREEN: Rgba = (0.04, 0.05, 0.09, 1.0)


# ---------------------------------------------------------------- small helpers
def _shade(c: Rgba, f: float) -> Rgba:
    """``c`` darkened (f < 1) or lightened towards white (f > 1)."""
    if f <= 1.0:
        return (c[0] * f, c[1] * f, c[2] * f, c[3])
    t = min(f - 1.0, 1.0)
    return (c[0] + (1 - c[0]) * t, c[1] + (1 - c[1]) * t, c[2] + (1 - c[2]) * t, c[3])



def _grasp(x: float, y: float, z: float, yaw: float, width: float, part: str,
           jaw: float = 0.02, margin: float = 0.0) -> GraspAnnotation:
    """A grasp closing along ``yaw`` across a part ``width`` wide (at least ``MIN_OPENING``)."""
    opening = max(width + margin, MIN_OPENING)
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2  # the jaws are symmetric
    return GraspAnnotation((float(x), float(y), float(z)), float(yaw), float(opening),
                           float(jaw), part)


def _disk(r: float, h: float, x: float, y: float, z0: float, rgba: Rgba) -> Shape:
    """An upright cylinder of radius ``r`` and height ``h`` standing on z = ``z0``."""
    return Shape("cylinder", (r, h), (x, y, z0 + h / 2), (0.0, 0.0, 0.0, 1.0), rgba)


def _keel(x0: float, x1: float, half_w: float, rgba: Rgba, z_mesh: float = 0.0,
          y: float = 0.0) -> Shape:
    """A thin box under the bottom (at ``z_mesh``) of a mesh, reaching ``KEEL_DROP``
    below it: the body rests on a primitive (box-on-box contacts are exact, a convex
    hull's are not), hidden from above by the mesh 1.2 mm up."""
    return box(((x1 - x0) / 2, half_w, (KEEL_DROP + 0.0008) / 2),
               ((x0 + x1) / 2, y, z_mesh + (0.0008 - KEEL_DROP) / 2), rgba)




def _bounds(s: Shape) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (lo, hi) of a shape in the body frame."""
    R = quat_matrix(s.quat)
    p = np.asarray(s.pos, float)
    if s.kind == "mesh":
        v = np.asarray(s.mesh[0], float) @ R.T + p
        return v.min(axis=0), v.max(axis=0)
    if s.kind == "box":
        half = np.abs(R) @ np.asarray(s.size, float)
    elif s.kind == "sphere":
        half = np.full(3, s.size[0])
    else:  # cylinder or capsule, axis = local z
        r, length = s.size
        a = np.abs(R[:, 2])
        side = r * np.ones(3) if s.kind == "capsule" else r * np.sqrt(np.clip(1 - a**2, 0, 1))
        half = a * length / 2 + side
    return p - half, p + half


def _rest(shapes: Sequence[Shape], grasps: Sequence[GraspAnnotation], mass: float,
          friction: float = 0.9) -> Body:
    """The body moved so that its lowest point is on z = 0 and its footprint is centred."""
    lo = np.min([_bounds(s)[0] for s in shapes], axis=0)
    hi = np.max([_bounds(s)[1] for s in shapes], axis=0)
    d = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])

    def moved(p: Sequence[float]) -> tuple[float, float, float]:
        return tuple(float(v) for v in np.asarray(p, float) + d)

    return Body(
        shapes=tuple(dataclasses.replace(s, pos=moved(s.pos)) for s in shapes),
        grasps=tuple(dataclasses.replace(g, center=moved(g.center)) for g in grasps),
        mass=float(mass),
        friction=friction,
    )


def _rotated(shapes: Sequence[Shape], q: Sequence[float]) -> list[Shape]:
    """Shapes turned by quaternion ``q`` about the body origin. Meshes get the turn in
    their vertices (an unrotated mesh keeps a tight axis-aligned bounding box)."""
    R = quat_matrix(q)
    out = []
    for s in shapes:
        if s.kind == "mesh":
            v = np.asarray(s.mesh[0], float) @ (R @ quat_matrix(s.quat)).T + R @ np.asarray(s.pos)
            faces = np.asarray(s.mesh[1]).reshape(-1, 3)
            out.append(_mesh(v, [tuple(f) for f in faces], s.rgba))
        else:
            out.append(dataclasses.replace(s, pos=tuple(float(x) for x in R @ np.asarray(s.pos)),
                                           quat=quat_mul(q, s.quat)))
    return out


# ---------------------------------------------------------------- meshes
def _mesh(verts: np.ndarray, faces: Sequence[tuple[int, int, int]], rgba: Rgba) -> Shape:
    """A mesh shape placed at its bounding-box centre (so its link's mass sits there)."""
    v = np.asarray(verts, float)
    centre = (v.min(axis=0) + v.max(axis=0)) / 2
    local = tuple(tuple(float(c) for c in p) for p in v - centre)
    half = tuple(float(h) for h in (v.max(axis=0) - v.min(axis=0)) / 2)
    idx = tuple(int(i) for f in faces for i in f)
    return Shape("mesh", half, tuple(float(c) for c in centre), (0.0, 0.0, 0.0, 1.0), rgba,
                 mesh=(local, idx))


def _loft(rings: Sequence[np.ndarray], rgba: Rgba) -> Shape:
    """A closed solid through rings of n points each, every ring counter-clockwise about
    the direction the rings advance in; the first and last rings are capped."""
    n = len(rings[0])
    verts = np.concatenate([np.asarray(r, float) for r in rings])
    faces: list[tuple[int, int, int]] = []
    for i in range(len(rings) - 1):
        for k in range(n):
            a, b = i * n + k, i * n + (k + 1) % n
            c, d = (i + 1) * n + (k + 1) % n, (i + 1) * n + k
            faces += [(a, b, c), (a, c, d)]
    last = (len(rings) - 1) * n
    for k in range(1, n - 1):
        faces += [(0, k + 1, k), (last, last + k, last + k + 1)]
    return _mesh(verts, faces, rgba)


def _facet_angles(n: int) -> np.ndarray:
    """Vertex angles of an n-gon with one edge flat at the bottom (angle 0 = +y or +x)."""
    return -np.pi / 2 + np.pi / n + 2 * np.pi * np.arange(n) / n


def _ngon_width(r: float, n: int) -> float:
    """Horizontal width of an n-gon of circumradius ``r`` resting on an edge."""
    return float(2 * r * np.max(np.abs(np.cos(_facet_angles(n)))))


def _lathe_x(profile: Sequence[tuple[float, float]], n: int, z_axis: float, rgba: Rgba,
             y: float = 0.0) -> Shape:
    """An n-faceted solid of revolution about the line (y, z_axis) along x, one facet
    at the bottom; ``profile`` = (x, radius) with x increasing."""
    ang = _facet_angles(n)
    rings = [np.stack([np.full(n, x), y + r * np.cos(ang), z_axis + r * np.sin(ang)], axis=1)
             for x, r in profile]
    return _loft(rings, rgba)


def _lathe_z(profile: Sequence[tuple[float, float]], n: int, rgba: Rgba,
             x: float = 0.0, y: float = 0.0) -> Shape:
    """An n-faceted upright solid of revolution; ``profile`` = (z, radius), z increasing."""
    ang = 2 * np.pi * np.arange(n) / n
    rings = [np.stack([x + r * np.cos(ang), y + r * np.sin(ang), np.full(n, z)], axis=1)
             for z, r in profile]
    return _loft(rings, rgba)


def _extrude(poly: Sequence[tuple[float, float]], z0: float, z1: float, rgba: Rgba) -> Shape:
    """A convex polygon (x, y), counter-clockwise from above, extruded from z0 to z1."""
    p = np.asarray(poly, float)
    rings = [np.column_stack([p, np.full(len(p), z)]) for z in (z0, z1)]
    return _loft(rings, rgba)


def _ellipse(cx: float, cy: float, a: float, b: float, n: int = 24) -> list[tuple[float, float]]:
    t = 2 * np.pi * np.arange(n) / n
    return [(cx + a * np.cos(u), cy + b * np.sin(u)) for u in t]


def _rounded_rect(x0: float, x1: float, half_w: float, chamfer: float) -> list[tuple[float, float]]:
    """An octagon: the rectangle [x0, x1] x [-half_w, half_w] with its corners cut."""
    c = chamfer
    return [(x0 + c, -half_w), (x1 - c, -half_w), (x1, -half_w + c), (x1, half_w - c),
            (x1 - c, half_w), (x0 + c, half_w), (x0, half_w - c), (x0, -half_w + c)]


def _polyline(points: Sequence[tuple[float, float]], width: float, height: float, z0: float,
              rgba: Rgba) -> list[Shape]:
    """Flat bars ``width`` wide along a polyline in the xy plane, standing on z = z0."""
    out = []
    for (x0, y0), (x1, y1) in zip(points[:-1], points[1:], strict=True):
        seg = float(np.hypot(x1 - x0, y1 - y0))
        yaw = float(np.arctan2(y1 - y0, x1 - x0))
        out.append(box((seg / 2 + width * 0.3, width / 2, height / 2),
                       ((x0 + x1) / 2, (y0 + y1) / 2, z0 + height / 2), rgba, yaw))
    return out


# ---------------------------------------------------------------- categories
def _make_box(s: Sampler) -> Body:
    L = s.uniform("length", 0.075, 0.12)
    W = s.uniform("width", 0.04, 0.065)
    H = s.uniform("height", 0.03, 0.07)
    c = s.color()
    shapes = [
        box((L / 2, W / 2, H / 2), (0, 0, H / 2), c),
        box((L / 2, 0.0012, 0.0004), (0, 0, H + 0.0004), _shade(c, 0.55)),  # flap seam
        box((0.15 * L, 0.2 * W, 0.0004), (0.22 * L, 0.22 * W, H + 0.0004), WHITE),  # label
    ]
    for i in range(4):  # a barcode on the label
        shapes.append(box((0.0012, 0.13 * W, 0.0005),
                          (0.14 * L + i * 0.045 * L, 0.22 * W, H + 0.0006), BLACK))
    grasps = [_grasp(x * L, 0, H / 2, np.pi / 2, W, "body") for x in (-0.3, 0.0, 0.3)]
    return _rest(shapes, grasps, s.uniform("mass", 0.06, 0.25))


def _make_notebook(s: Sampler) -> Body:
    L = s.uniform("length", 0.09, 0.135)
    W = s.uniform("width", 0.055, 0.068)
    T = s.uniform("thickness", 0.009, 0.018)
    c = s.color()
    cover = 0.0012
    shapes = [
        box((L / 2 - 0.0015, W / 2 - 0.0015, T / 2 - cover), (0, 0, T / 2), WHITE),  # pages
        box((L / 2, W / 2, cover / 2), (0, 0, cover / 2), c),
        box((L / 2, W / 2, cover / 2), (0, 0, T - cover / 2), c),
        box((0.16 * L, 0.3 * W, 0.0003), (-0.05 * L, 0, T + 0.0003), WHITE),  # title label
    ]
    if variant(s, "binding") == 0:  # wire spiral along the top edge
        n = int(W / 0.0055)
        for i in range(n):
            y = -W / 2 + 0.003 + i * (W - 0.006) / max(n - 1, 1)
            shapes.append(box((0.004, 0.0008, T / 2 + 0.0008), (L / 2 - 0.003, y, T / 2 + 0.0008),
                              SILVER))
    else:  # elastic closure band
        shapes.append(box((L / 2 + 0.0005, 0.0035, T / 2 + 0.0006),
                          (0, -0.32 * W, T / 2 + 0.0006), BLACK))
    grasps = [_grasp(x * L, 0, T / 2, np.pi / 2, W, "cover") for x in (-0.3, 0.05, 0.3)]
    return _rest(shapes, grasps, 650.0 * L * W * T)


def _make_stapler(s: Sampler) -> Body:
    L = s.uniform("length", 0.12, 0.17)
    W = s.uniform("width", 0.03, 0.042)
    H = s.uniform("height", 0.035, 0.05)
    c = s.color()
    base_h, arm_z = 0.007, 0.017
    arm_w = 0.37 * W  # half width: the black base shows on both sides
    x_front = L / 2 - 0.014 - arm_w  # where the arm's rounded nose starts
    shapes = [
        box((L / 2 - W / 2, W / 2, base_h / 2), (-W / 2, 0, base_h / 2), BLACK),
        _disk(W / 2, base_h, L / 2 - W, 0, 0, BLACK),  # rounded base front
        box((0.004, 0.3 * W, 0.0006), (L / 2 - W / 2 - 0.004, 0, base_h + 0.0006), SILVER),  # anvil
        box((0.42 * L, 0.32 * W, (arm_z - base_h) / 2), (-0.05 * L, 0, (arm_z + base_h) / 2),
            GREY),  # magazine
        rod("cylinder", 0.007, 0.0, (-L / 2 + 0.008, -0.42 * W, 0.012), (-L / 2 + 0.008, 0.42 * W),
            DARK),  # hinge
        box(((x_front + L / 2) / 2, arm_w, (H - arm_z) / 2),
            ((x_front - L / 2) / 2, 0, (H + arm_z) / 2), c),
        _disk(arm_w, H - arm_z, x_front, 0, arm_z, c),
        box((0.06 * L, 0.2 * W, 0.0005), (-0.15 * L, 0, H + 0.0005), _shade(c, 0.6)),  # grip
        box((0.1 * L, 0.8 * arm_w, 0.0006), (x_front - 0.1 * L, 0, H + 0.0006), SILVER),  # head
    ]
    grasps = [_grasp(x * L, 0, H / 2, np.pi / 2, W, "body") for x in (-0.3, -0.05, 0.2)]
    return _rest(shapes, grasps, s.uniform("mass", 0.15, 0.3))


def _make_mobile_phone(s: Sampler) -> Body:
    L = s.uniform("length", 0.12, 0.16)
    W = s.uniform("width", 0.058, 0.07)
    T = s.uniform("thickness", 0.007, 0.01)
    bezel = s.uniform("bezel", 0.0025, 0.005)
    c = s.color()
    shapes = [box((L / 2, W / 2, T / 2), (0, 0, T / 2), c)]
    if variant(s, "style") == 0:  # full screen with a camera dot
        shapes += [
            box((L / 2 - bezel, W / 2 - bezel, 0.0003), (0, 0, T + 0.0003), SCREEN),
            _disk(0.002, 0.0004, L / 2 - bezel - 0.005, 0, T + 0.0004, BLACK),
        ]
    else:  # classic: speaker slot and home button
        shapes += [
            box((L / 2 - 0.013, W / 2 - bezel, 0.0003), (0, 0, T + 0.0003), SCREEN),
            box((0.0012, 0.008, 0.0003), (L / 2 - 0.0065, 0, T + 0.0003), DARK),
            _disk(0.0045, 0.0004, -L / 2 + 0.0065, 0, T, _shade(c, 0.7)),
        ]
    grasps = [_grasp(x * L, 0, T / 2, np.pi / 2, W, "body") for x in (-0.3, 0.0, 0.3)]
    return _rest(shapes, grasps, s.uniform("mass", 0.13, 0.2))


def _make_bottle(s: Sampler) -> Body:
    R = s.uniform("radius", 0.025, 0.034)
    Lb = s.uniform("body_length", 0.12, 0.17)
    rn = s.uniform("neck_radius", 0.011, 0.0135)
    c = s.color()
    label_rgb = (WHITE, RED, (0.15, 0.35, 0.8, 1.0), (0.95, 0.8, 0.15, 1.0))
    label = label_rgb[s.choice("label_color", 4)]
    cap = (WHITE, (0.1, 0.3, 0.75, 1.0), RED, (0.15, 0.55, 0.2, 1.0))[s.choice("cap_color", 4)]
    n = 16
    z_axis = R * np.cos(np.pi / n)
    x0, x_sh = -Lb / 2, Lb / 2
    x_neck = x_sh + 0.9 * (R - rn) + 0.01
    profile = [(x0, 0.85 * R), (x0 + 0.006, R), (x_sh, R), (x_sh + 0.01, 0.93 * R),
               (x_neck, rn), (x_neck + 0.012, rn)]
    cap_len = 0.016
    shapes = [
        _keel(x0 + 0.006, x_sh, 0.6 * R, c, z_axis - 1.006 * z_axis),
        _lathe_x(profile, n, z_axis, c),
        _lathe_x([(x0 + 0.25 * Lb, R * 1.006), (x0 + 0.7 * Lb, R * 1.006)], n, z_axis, label),
        rod("cylinder", rn + 0.0016, 0.0, (x_neck + 0.01, 0, z_axis),
            (x_neck + 0.01 + cap_len, 0), cap),
    ]
    wb = _ngon_width(R, n)
    grasps = [
        _grasp(x0 + 0.12 * Lb, 0, z_axis, np.pi / 2, wb, "body"),
        _grasp(x0 + 0.5 * Lb, 0, z_axis, np.pi / 2, wb, "body"),
        _grasp(x0 + 0.85 * Lb, 0, z_axis, np.pi / 2, wb, "body"),
        _grasp(x_neck + 0.004, 0, z_axis, np.pi / 2, 2 * rn, "neck", jaw=0.012),
        _grasp(x_neck + 0.01 + cap_len / 2, 0, z_axis, np.pi / 2, 2 * rn + 0.0032, "cap",
               jaw=0.014),
    ]
    volume = np.pi * R**2 * Lb
    mass = min(0.48, 0.02 + 1000.0 * volume * s.uniform("fill", 0.3, 0.9))
    return _rest(shapes, grasps, mass)


def _make_pen(s: Sampler) -> Body:
    L = s.uniform("length", 0.13, 0.15)
    r = s.uniform("radius", 0.0045, 0.006)  # hexagonal barrel, circumradius
    c = s.color()
    a = r * np.cos(np.pi / 6)  # apothem: axis height of a hexagon lying on a face
    x0, x1 = -L / 2, L / 2
    shapes = [_keel(x0 + 0.008, x1 - 0.008, 0.6 * r, c)]
    if variant(s, "style") == 0:  # capped stick pen: clear barrel, coloured cap and plug
        rc = 1.2 * r
        ac = rc * np.cos(np.pi / 6)
        cap_x = x1 - 0.05
        shapes += [
            _lathe_x([(x0 + 0.004, r), (cap_x, r)], 6, a, (0.86, 0.88, 0.9, 1.0)),
            _lathe_x([(x0, 0.8 * r), (x0 + 0.006, 0.8 * r)], 6, 0.8 * a, c),  # end plug
            _lathe_x([(cap_x, rc), (x1 - 0.004, rc), (x1, 0.7 * rc)], 6, ac, c),  # cap
            box((0.02, 0.0014, 0.0006), (cap_x + 0.022, 0, 2 * ac + 0.0006), c),  # clip
        ]
    else:  # click pen: coloured barrel, metal tip, clip and button
        shapes += [
            _lathe_x([(x0 + 0.008, r), (x1 - 0.02, r), (x1 - 0.008, 0.8 * r)], 6, a, c),
            _lathe_x([(x1 - 0.008, 0.55 * r), (x1, 0.15 * r)], 6, 0.55 * a, SILVER),  # tip
            _lathe_x([(x0, 0.7 * r), (x0 + 0.008, 0.7 * r)], 6, 0.7 * a, SILVER),  # button
            box((0.018, 0.0013, 0.0006), (x0 + 0.028, 0, 2 * a + 0.0006), SILVER),  # clip
            _lathe_x([(x1 - 0.045, r * 1.03), (x1 - 0.022, r * 1.03)], 6, a * 1.03, BLACK),  # grip
        ]
    w = _ngon_width(r, 6)
    grasps = [_grasp(x * L, 0, a, np.pi / 2, w, "barrel", jaw=0.015)
              for x in (-0.3, -0.1, 0.1, 0.3)]
    return _rest(shapes, grasps, s.uniform("mass", 0.006, 0.015))


def _make_mouse(s: Sampler) -> Body:
    L = s.uniform("length", 0.095, 0.12)
    W = s.uniform("width", 0.055, 0.066)
    H = s.uniform("height", 0.032, 0.042)
    c = s.color()
    af, ab, b = 0.45 * L, 0.55 * L, W / 2
    n, m = 28, 9
    rings = []
    for j in range(m + 1):
        e = 0.5 * np.pi * min(j / m, 0.97)
        t = 2 * np.pi * np.arange(n) / n
        ax = np.where(np.cos(t) >= 0, af, ab)
        rings.append(np.stack([ax * np.cos(e) * np.cos(t), b * np.cos(e) * np.sin(t),
                               np.full(n, H * np.sin(e))], axis=1))
    shapes = [_keel(-0.35 * L, 0.3 * L, 0.35 * W, c), _loft(rings, c)]

    def top(x: float) -> float:
        return H * float(np.sqrt(max(1 - (x / af) ** 2, 0.0)))

    xw = 0.2 * af
    shapes.append(Shape("cylinder", (0.0055, 0.006), (xw, 0, top(xw) - 0.0035), ALONG_Y, DARK))
    xs = np.linspace(xw + 0.009, 0.93 * af, 5)  # the gap between the two buttons
    for xa, xb in zip(xs[:-1], xs[1:], strict=True):
        pitch = float(np.arctan2(top(xa) - top(xb), xb - xa))
        seg = float(np.hypot(xb - xa, top(xa) - top(xb)))
        shapes.append(Shape("box", (seg / 2, 0.0006, 0.0008),
                            ((xa + xb) / 2, 0, (top(xa) + top(xb)) / 2), quat_y(pitch), DARK))

    def width(x: float) -> float:
        a = af if x >= 0 else ab
        return 2 * b * float(np.sqrt(1 - (x / a) ** 2))

    grasps = [_grasp(x * L, 0, 0.4 * H, np.pi / 2, width(x * L), "body")
              for x in (-0.25, -0.05, 0.18)]
    return _rest(shapes, grasps, s.uniform("mass", 0.06, 0.12))


def _make_umbrella(s: Sampler) -> Body:
    Lc = s.uniform("canopy_length", 0.14, 0.19)
    Rc = s.uniform("canopy_radius", 0.02, 0.027)
    Lg = s.uniform("grip_length", 0.055, 0.07)
    rh = s.uniform("grip_radius", 0.01, 0.0125)
    Rh = s.uniform("hook_radius", 0.022, 0.028)
    c = s.color()
    grip = (BLACK, (0.42, 0.25, 0.12, 1.0))[variant(s, "grip")]
    n = 8
    za = Rc * np.cos(np.pi / n)
    xc0 = 0.0  # canopy from x = 0 (handle side) to Lc (tip side)
    profile = [(xc0, 0.5 * Rc), (xc0 + 0.012, Rc), (0.55 * Lc, Rc), (Lc - 0.02, 0.7 * Rc),
               (Lc, 0.3 * Rc)]
    xg1 = -0.014  # grip's canopy end (a short bare shaft in between)
    xg0 = xg1 - Lg
    zh = rh - KEEL_DROP  # the handle rests on the table beside the canopy's keel
    shapes = [
        _keel(xc0 + 0.012, Lc - 0.02, 0.6 * Rc, c),
        _lathe_x(profile, n, za, c),
        _lathe_x([(0.45 * Lc, 1.05 * Rc), (0.45 * Lc + 0.012, 1.05 * Rc)], n, 1.05 * za,
                 _shade(c, 0.6)),  # strap
        _disk(0.004, 0.0015, 0.45 * Lc + 0.006, 0, 2 * 1.05 * za - 0.001, SILVER),  # snap
        rod("cylinder", 0.003, 0.0, (Lc - 0.002, 0, za), (Lc + 0.016, 0), SILVER),  # ferrule
        rod("cylinder", 0.0045, 0.0, (xg1 - 0.002, 0, 0.0045), (xc0 + 0.004, 0), SILVER),
        rod("cylinder", rh, 0.0, (xg0, 0, zh), (xg1, 0), grip),
    ]
    arc = np.linspace(-np.pi / 2, -1.5 * np.pi, 7)
    pts = [(xg0 + Rh * np.cos(t), Rh + Rh * np.sin(t)) for t in arc]
    pts.append((pts[-1][0] + 0.008, pts[-1][1]))  # short straight end of the J
    for (xa, ya), (xb, yb) in zip(pts[:-1], pts[1:], strict=True):
        shapes.append(rod("capsule", rh * 0.9, 0.0, (xa, ya, zh - 0.1 * rh), (xb, yb), grip))
    wc = _ngon_width(Rc, n)
    grasps = [
        _grasp(0.2 * Lc, 0, za, np.pi / 2, wc, "canopy"),
        _grasp(0.62 * Lc, 0, za, np.pi / 2, wc, "canopy"),
        _grasp(0.3 * Lc, 0, za, np.pi / 2, wc, "canopy"),
        _grasp(xg1 - 0.3 * Lg, 0, zh, np.pi / 2, 2 * rh, "handle"),
        _grasp(xg1 - 0.7 * Lg, 0, zh, np.pi / 2, 2 * rh, "handle"),
        _grasp(xg0 - Rh, Rh, zh, 0.0, 1.8 * rh, "hook", jaw=0.015),
    ]
    return _rest(shapes, grasps, s.uniform("mass", 0.25, 0.4))


def _make_remote_controller(s: Sampler) -> Body:
    L = s.uniform("length", 0.14, 0.2)
    W = s.uniform("width", 0.038, 0.055)
    T = s.uniform("thickness", 0.016, 0.024)
    c = s.color()
    key = _shade(c, 1.45) if sum(c[:3]) < 1.5 else _shade(c, 0.55)
    shapes = [
        box((L / 2, W / 2, T / 2), (0, 0, T / 2), c),
        _disk(0.0042, 0.0012, 0.42 * L, -0.25 * W, T, RED),  # power
        _disk(0.3 * W, 0.0008, 0.2 * L, 0, T, key),  # d-pad ring
        _disk(0.12 * W, 0.0016, 0.2 * L, 0, T, _shade(key, 0.7)),  # OK button
    ]
    for row in range(4):
        for col in (-1, 0, 1):
            shapes.append(box((0.0035, 0.0045, 0.0007),
                              (-0.02 * L - row * 0.014, col * 0.28 * W, T + 0.0007), key))
    for side in (-1, 1):  # volume / channel rockers
        shapes.append(box((0.009, 0.0035, 0.0008), (0.05 * L, side * 0.3 * W, T + 0.0008), key))
    grasps = [_grasp(x * L, 0, T / 2, np.pi / 2, W, "body") for x in (-0.35, -0.1, 0.15, 0.38)]
    return _rest(shapes, grasps, s.uniform("mass", 0.08, 0.15))


def _make_cans(s: Sampler) -> Body:
    r = s.uniform("radius", 0.026, 0.0335)
    h = s.uniform("height", 0.09, 0.125)
    c = s.color()
    n = 32
    if variant(s, "style") == 0:  # drink can: tapered neck, pull tab
        rl = 0.8 * r
        shapes = [
            _disk(r, h - 0.013, 0, 0, 0, c),
            _lathe_z([(h - 0.013, r), (h - 0.003, rl)], n, c),
            _lathe_z([(h - 0.003, rl), (h, rl)], n, SILVER),
            _lathe_z([(h, rl - 0.0025), (h + 0.0005, rl - 0.0025)], n, _shade(SILVER, 0.85)),
            box((0.0065, 0.0045, 0.0004), (0.3 * rl, 0, h + 0.0009), WHITE),  # tab
            box((0.0025, 0.002, 0.0004), (0.3 * rl + 0.0025, 0, h + 0.001), DARK),  # its hole
            box((0.0055, 0.0042, 0.0003), (-0.42 * rl, 0, h + 0.0008), GREY),  # mouth
        ]
    else:  # food tin: straight wall, rimmed lid with rings
        shapes = [
            _disk(r, h - 0.003, 0, 0, 0, c),
            _lathe_z([(h - 0.003, r), (h, 0.97 * r)], n, c),
            _lathe_z([(h - 0.001, 0.96 * r), (h + 0.0015, 0.96 * r)], n, SILVER),
            _lathe_z([(h + 0.0015, 0.8 * r), (h + 0.002, 0.8 * r)], n, _shade(SILVER, 0.75)),
            _lathe_z([(h + 0.002, 0.55 * r), (h + 0.0025, 0.55 * r)], n, SILVER),
        ]
    grasps = [_grasp(0, 0, h / 2, yaw, 2 * r, "body", jaw=0.025)
              for yaw in (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4)]
    mass = min(0.45, 0.015 + 0.85 * 1000.0 * np.pi * r**2 * h)
    return _rest(shapes, grasps, mass)


def _make_knife(s: Sampler) -> Body:
    Lh = s.uniform("handle_length", 0.08, 0.11)
    Wh = s.uniform("handle_width", 0.016, 0.022)
    Th = s.uniform("handle_thickness", 0.012, 0.017)
    Lb = s.uniform("blade_length", 0.08, 0.13)
    Wb = s.uniform("blade_width", 0.016, 0.028)
    c = s.color()
    tb = 0.0032
    spine = Wh / 2 - 0.001
    edge = spine - Wb
    blade = [(0.006, edge), (0.65 * Lb, edge), (0.88 * Lb, edge + 0.4 * Wb),
             (Lb, spine - 0.15 * Wb), (0.006, spine)]
    shapes = [
        box((Lh / 2, Wh / 2, Th / 2), (-Lh / 2, 0, Th / 2), c),
        box((0.004, 0.46 * Wh, 0.42 * Th), (0.004, 0, 0.42 * Th), SILVER),  # bolster
        _extrude(blade, KEEL_DROP, tb, SILVER),  # clear of the table: it rests on the handle
        box((0.45 * Lb, 0.0012, 0.0002), (0.006 + 0.4 * Lb, edge + 0.0016, tb + 0.0002),
            _shade(SILVER, 1.3)),  # ground edge
    ]
    for x in (0.2, 0.5, 0.8):
        shapes.append(_disk(0.0022, 0.0006, -x * Lh, 0, Th, SILVER))  # rivets
    grasps = [_grasp(-x * Lh, 0, Th / 2, np.pi / 2, Wh, "handle") for x in (0.25, 0.5, 0.75)]
    return _rest(shapes, grasps, s.uniform("mass", 0.05, 0.12))


def _make_cup(s: Sampler) -> Body:
    R = s.uniform("radius", 0.036, 0.044)
    H = s.uniform("height", 0.08, 0.1)
    t = s.uniform("wall", 0.005, 0.0075)
    reach = s.uniform("handle_reach", 0.02, 0.027)
    th = s.uniform("handle_thickness", 0.01, 0.014)
    c = s.color()
    n = 12  # wall segments: with the handle 15 parts, all within pybullet's 16 per compound
    rm = R - t / 2
    shapes = []
    for k in range(n):
        phi = 2 * np.pi * k / n
        shapes.append(box((t / 2, R * np.tan(np.pi / n) + 0.0004, H / 2),
                          (rm * np.cos(phi), rm * np.sin(phi), H / 2), c, phi))
    zt, zb, bar = H - 0.014, 0.018, 0.008  # handle: top and bottom stubs and an outer bar
    xo = R + reach
    shapes += [
        box(((xo - R) / 2 + 0.002, th / 2, 0.005), ((xo + R) / 2 - 0.002, 0, zt), c),
        box(((xo - R) / 2 + 0.002, th / 2, 0.005), ((xo + R) / 2 - 0.002, 0, zb), c),
        box((bar / 2, th / 2, (zt - zb) / 2 + 0.005), (xo - bar / 2, 0, (zt + zb) / 2), c),
        _disk(R - t + 0.0005, 0.008, 0, 0, 0, _shade(c, 0.45)),  # bottom, seen inside
    ]
    grasps = [_grasp(rm * np.cos(p), rm * np.sin(p), H - 0.025, p, t, "rim", jaw=0.015,
                     margin=0.01) for p in np.array([3, 5, 7, 9]) * np.pi / 6]
    grasps += [
        _grasp(xo - bar / 2, 0, (zt + zb) / 2, np.pi / 2, th, "handle", jaw=0.012),
        _grasp((xo + R) / 2, 0, zt, np.pi / 2, th, "handle", jaw=0.015),
    ]
    return _rest(shapes, grasps, s.uniform("mass", 0.22, 0.35))


def _make_charger(s: Sampler) -> Body:
    Lc = s.uniform("length", 0.04, 0.06)
    Wc = s.uniform("width", 0.035, 0.05)
    Hc = s.uniform("height", 0.022, 0.03)
    cable = s.uniform("cable_length", 0.04, 0.07)
    c = s.color()
    xf, xb = Lc / 2, -Lc / 2
    shapes = [box((Lc / 2, Wc / 2, Hc / 2), (0, 0, Hc / 2), c)]
    if variant(s, "plug") == 0:  # flat blades (the charger lies with them horizontal)
        for y in (-0.0063, 0.0063):
            shapes.append(box((0.0085, 0.0032, 0.0008), (xf + 0.0075, y, Hc / 2), SILVER))
    else:  # round pins
        for y in (-0.0095, 0.0095):
            shapes.append(rod("cylinder", 0.002, 0.0, (xf - 0.001, y, Hc / 2), (xf + 0.018, y),
                              SILVER))
    xr = xb - 0.012
    xp = xr - cable
    shapes += [
        box((0.007, 0.003, 0.0005), (0, 0, Hc + 0.0005), _shade(c, 0.75)),  # logo
        rod("cylinder", 0.0035, 0.0, (xb + 0.001, 0, 0.0035), (xr, 0), c),  # strain relief
        rod("cylinder", 0.0018, 0.0, (xr, 0, 0.0018), (xp, 0), c),  # cable
        box((0.01, 0.006, 0.0035), (xp - 0.01, 0, 0.0035), c),  # USB plug
        box((0.004, 0.0042, 0.002), (xp - 0.024, 0, 0.0035), SILVER),
    ]
    grasps = [_grasp(x * Lc, 0, Hc / 2, np.pi / 2, Wc, "body") for x in (-0.25, 0.0, 0.25)]
    grasps.append(_grasp(xp - 0.01, 0, 0.0035, np.pi / 2, 0.012, "plug", jaw=0.014))
    return _rest(shapes, grasps, s.uniform("mass", 0.04, 0.09))


def _make_badminton(s: Sampler) -> Body:
    rc = s.uniform("cork_radius", 0.0125, 0.0135)
    Ls = s.uniform("skirt_length", 0.06, 0.07)
    R2 = s.uniform("skirt_radius", 0.029, 0.034)
    c = s.color()
    band = ((0.1, 0.25, 0.7, 1.0), RED)[variant(s, "band")]
    n = 16
    xs0 = 0.025  # cork from x = 0 to xs0, then the feather skirt along +x
    r1 = 0.95 * rc

    def radius(x: float) -> float:
        return r1 + (R2 - r1) * (x - xs0) / Ls

    axis = [
        Shape("sphere", (rc,), (rc, 0, 0), (0, 0, 0, 1), WHITE),
        rod("cylinder", rc, 0.0, (rc, 0, 0), (xs0, 0), WHITE),
        rod("cylinder", rc * 1.02, 0.0, (xs0 - 0.006, 0, 0), (xs0, 0), band),
        _lathe_x([(xs0, r1), (xs0 + Ls, R2)], n, 0.0, c),
    ]
    for xa in (xs0 + 0.012, xs0 + 0.026):  # thread bands holding the feathers
        axis.append(_lathe_x([(xa, radius(xa) * 1.02), (xa + 0.003, radius(xa + 0.003) * 1.02)],
                             n, 0.0, band))

    def lowest(shape: Shape, pitch: float) -> float:
        return float(_bounds(_rotated([shape], quat_y(-pitch))[0])[0][2])

    lo, hi = 0.0, 0.6  # raise the skirt end until cork and rim touch the table together
    for _ in range(40):
        mid = (lo + hi) / 2
        if lowest(axis[0], mid) < lowest(axis[3], mid) - KEEL_DROP:
            hi = mid
        else:
            lo = mid
    q = quat_y(-(lo + hi) / 2)
    R = quat_matrix(q)
    rim = R @ np.array([xs0 + Ls - 0.0015, 0.0, -R2 * np.cos(np.pi / n)])
    shapes = [_keel(rim[0] - 0.008, rim[0], 0.0012, c, float(rim[2])), *_rotated(axis, q)]

    def on_axis(x: float) -> tuple[float, float, float]:
        p = R @ np.array([x, 0.0, 0.0])
        return float(p[0]), float(p[1]), float(p[2])

    grasps = [
        _grasp(*on_axis(0.6 * xs0), np.pi / 2, 2 * rc, "cork", jaw=0.012),
        _grasp(*on_axis(xs0 + 0.3 * Ls), np.pi / 2, _ngon_width(radius(xs0 + 0.3 * Ls), n),
               "skirt", jaw=0.015),
        _grasp(*on_axis(xs0 + 0.7 * Ls), np.pi / 2, _ngon_width(radius(xs0 + 0.7 * Ls), n),
               "skirt", jaw=0.015),
    ]
    return _rest(shapes, grasps, s.uniform("mass", 0.0048, 0.0055))


def _make_wallet(s: Sampler) -> Body:
    L = s.uniform("length", 0.095, 0.12)
    W = s.uniform("width", 0.058, 0.07)
    T = s.uniform("thickness", 0.012, 0.02)
    c = s.color()
    thread = (0.9, 0.82, 0.62, 1.0)
    yf = -W / 2 + T / 2  # the fold along the -y edge
    shapes = [
        box((L / 2, (W / 2 - yf) / 2, T / 2), (0, (W / 2 + yf) / 2, T / 2), c),
        rod("cylinder", T / 2, 0.0, (-L / 2, yf, T / 2), (L / 2, yf), c),
    ]
    inset, z = 0.0045, T + 0.0003
    shapes += [
        box((L / 2 - inset, 0.0007, 0.0003), (0, W / 2 - inset, z), thread),
        box((L / 2 - inset, 0.0007, 0.0003), (0, -W / 2 + inset, z), thread),
        box((0.0007, W / 2 - inset, 0.0003), (L / 2 - inset, 0, z), thread),
        box((0.0007, W / 2 - inset, 0.0003), (-L / 2 + inset, 0, z), thread),
    ]
    if variant(s, "style") == 0:  # embossed logo plate
        shapes.append(box((0.009, 0.006, 0.0004), (0.2 * L, -0.15 * W, T + 0.0004), GOLD))
    else:  # snap strap over the short edge
        shapes += [
            box((0.013, 0.009, 0.001), (L / 2 - 0.012, 0, T + 0.001), _shade(c, 0.7)),
            _disk(0.0045, 0.0012, L / 2 - 0.016, 0, T + 0.001, SILVER),
        ]
    grasps = [_grasp(x * L, 0, T / 2, np.pi / 2, W, "body") for x in (-0.3, 0.0, 0.3)]
    return _rest(shapes, grasps, s.uniform("mass", 0.06, 0.15), friction=1.0)


def _make_glasses(s: Sampler) -> Body:
    lw = s.uniform("lens_width", 0.045, 0.055)
    lh = s.uniform("lens_height", 0.03, 0.042)
    bridge = s.uniform("bridge", 0.014, 0.02)
    Lt = s.uniform("temple_length", 0.125, 0.14)
    c = s.color()
    lens = ((0.72, 0.8, 0.86, 1.0), (0.12, 0.13, 0.16, 1.0))[s.choice("lens", 2)]
    st, tz = 0.0035, 0.004  # frame stroke width and thickness
    shapes = []
    xh = bridge / 2 + lw + st  # hinge x
    yh = 0.3 * lh
    for side in (-1, 1):
        cx = side * (bridge / 2 + lw / 2)
        ring = _ellipse(cx, 0, lw / 2 + st / 2, lh / 2 + st / 2, 14)
        shapes += _polyline([*ring, ring[0]], st, tz, 0, c)
        shapes.append(_extrude(_ellipse(cx, 0, lw / 2 + 0.0005, lh / 2 + 0.0005), KEEL_DROP,
                               tz - 0.0006, lens))
        shapes += _polyline([(side * (xh - st), yh), (side * (xh + 0.004), yh)], st, tz, 0, c)
    shapes += _polyline([(-bridge / 2 - st, 0.25 * lh), (bridge / 2 + st, 0.25 * lh)],
                        0.003, tz, 0, c)
    grasps = [_grasp(side * (bridge / 2 + lw / 2), 0, tz / 2, np.pi / 2, lh + 2 * st, "rim",
                     jaw=0.015) for side in (-1, 1)]
    grasps.append(_grasp(0, 0.25 * lh, tz / 2, np.pi / 2, 0.003, "bridge", jaw=0.01))
    if variant(s, "pose") == 0:  # temples folded over the lenses (lying lenses down)
        for side in (-1, 1):
            start = (side * (xh + 0.002), yh)
            bend = (side * (xh - 0.85 * Lt), yh - 0.3 * lh)
            tip = (side * (xh - Lt), yh - 0.55 * lh)
            shapes += _polyline([start, bend, tip], 0.003, tz, tz, c)
    else:  # temples open, lying flat
        for side in (-1, 1):
            start = (side * (xh + 0.004), yh)
            bend = (side * (xh + 0.01), yh + 0.85 * Lt)
            tip = (side * (xh + 0.004), yh + Lt)
            shapes += _polyline([start, bend, tip], 0.003, tz, 0, c)
            mid = ((start[0] + bend[0]) / 2, (start[1] + bend[1]) / 2)
            yaw = float(np.arctan2(bend[1] - start[1], bend[0] - start[0])) + np.pi / 2
            grasps.append(_grasp(mid[0], mid[1], tz / 2, yaw, 0.003, "temple", jaw=0.015))
    return _rest(shapes, grasps, s.uniform("mass", 0.022, 0.04))


def _make_headset(s: Sampler) -> Body:
    R = s.uniform("band_radius", 0.06, 0.075)
    rc = s.uniform("cup_radius", 0.026, 0.034)
    hc = s.uniform("cup_height", 0.026, 0.036)
    c = s.color()
    bt, bh = 0.008, 0.022  # band: radial thickness, height (the strip stands on its edge)
    yc = -0.4 * rc
    shapes = []
    for side in (-1, 1):
        shapes += [_disk(0.93 * rc, 0.009, side * R, yc, 0, DARK),  # cushion
                   _disk(rc, hc - 0.009, side * R, yc, 0.009, c)]  # shell
    arc = np.linspace(0.03, np.pi - 0.03, 13)
    shapes += _polyline([(R * np.cos(t), R * np.sin(t)) for t in arc], bt, bh, 0, c)
    pad = np.linspace(0.3 * np.pi, 0.7 * np.pi, 5)
    rp = R - bt / 2 - 0.003
    shapes += _polyline([(rp * np.cos(t), rp * np.sin(t)) for t in pad], 0.006, 0.8 * bh, 0,
                        DARK)
    for side in (-1, 1):
        shapes += [
            _disk(0.55 * rc, 0.0012, side * R, yc, hc, _shade(c, 0.6)),  # cap plate
            box((0.006, 0.004, 0.004), (side * R, 0.25 * rc, bh - 0.004), SILVER),  # slider
        ]
    grasps = [_grasp(R * np.cos(t), R * np.sin(t), bh / 2, t, bt, "headband")
              for t in (0.25 * np.pi, 0.5 * np.pi, 0.75 * np.pi)]
    grasps += [_grasp(side * R, yc, hc / 2, 0.0, 2 * rc, "ear cup", jaw=0.025) for side in (-1, 1)]
    return _rest(shapes, grasps, s.uniform("mass", 0.15, 0.3))


def _make_toothbrush(s: Sampler) -> Body:
    L = s.uniform("length", 0.165, 0.19)
    Wh = s.uniform("handle_width", 0.012, 0.016)
    Th = s.uniform("handle_thickness", 0.009, 0.013)
    c = s.color()
    grip = (WHITE, (0.3, 0.75, 0.9, 1.0), (0.2, 0.2, 0.2, 1.0))[variant(s, "grip", 3)]
    xn, xh0 = 0.68 * L, 0.72 * L  # neck end of the handle, start of the head
    handle = [(0, -0.38 * Wh), (0.02, -Wh / 2), (0.5 * L, -0.45 * Wh), (xn, -0.22 * Wh),
              (xn + 0.02, -0.18 * Wh), (xn + 0.02, 0.18 * Wh), (xn, 0.22 * Wh),
              (0.5 * L, 0.45 * Wh), (0.02, Wh / 2), (0, 0.38 * Wh)]
    hw, ht = 0.5 * Wh + 0.0005, 0.55 * Th
    shapes = [
        _keel(0.02, 0.5 * L, 0.4 * Wh, c),
        _keel(xh0 + 0.004, L - 0.004, 0.75 * hw, c),
        _extrude(handle, 0, Th, c),
        _extrude(_rounded_rect(xh0, L, hw, 0.004), 0, ht, c),
        box((0.11 * L, 0.28 * Wh, 0.0008), (0.22 * L, 0, Th + 0.0008), grip),
        _extrude(_rounded_rect(xh0 + 0.003, L - 0.003, hw - 0.0015, 0.003), ht, ht + 0.011,
                 WHITE),  # bristles
        box((0.0035, hw - 0.0022, 0.0006), (xh0 + 0.008, 0, ht + 0.0112),
            (0.2, 0.45, 0.9, 1.0)),
        box((0.0035, hw - 0.0022, 0.0006), (L - 0.008, 0, ht + 0.0112), (0.2, 0.45, 0.9, 1.0)),
    ]
    grasps = [_grasp(x * L, 0, Th / 2, np.pi / 2, w, "handle", jaw=0.015)
              for x, w in ((0.15, Wh), (0.35, 0.95 * Wh), (0.55, 0.78 * Wh))]
    grasps.append(_grasp((xh0 + L) / 2, 0, (ht + 0.011) / 2, np.pi / 2, 2 * hw, "head",
                         jaw=0.018))
    return _rest(shapes, grasps, s.uniform("mass", 0.014, 0.025))


def _make_card(s: Sampler) -> Body:
    L = s.uniform("length", 0.083, 0.089)
    W = s.uniform("width", 0.051, 0.056)
    T = s.uniform("thickness", 0.003, 0.005)
    c = s.color()
    z = T + 0.0003
    shapes = [box((L / 2, W / 2, T / 2), (0, 0, T / 2), c)]
    if variant(s, "kind") == 0:  # bank card: chip, number, two-circle logo
        shapes += [
            box((0.0058, 0.0045, 0.0003), (-0.28 * L, 0.08 * W, z), GOLD),
            _disk(0.0065, 0.0005, 0.28 * L, -0.28 * W, T, RED),
            _disk(0.0065, 0.0007, 0.37 * L, -0.28 * W, T, ORANGE),
        ]
        for i in range(4):
            shapes.append(box((0.0075, 0.0012, 0.0003), (-0.3 * L + i * 0.2 * L, -0.1 * W, z),
                              _shade(c, 1.6)))
    else:  # business card: logo square and text lines
        shapes.append(box((0.006, 0.006, 0.0003), (-0.32 * L, 0.22 * W, z), _shade(c, 0.4)))
        for i, half in enumerate((0.02, 0.014, 0.016)):
            shapes.append(box((half, 0.0011, 0.0003), (0.12 * L, 0.22 * W - i * 0.009, z),
                              _shade(c, 0.35)))
    grasps = [_grasp(x * L, 0, T / 2, np.pi / 2, W, "card", jaw=0.015) for x in (-0.3, 0.0, 0.3)]
    return _rest(shapes, grasps, s.uniform("mass", 0.005, 0.012))


def _make_paper(s: Sampler) -> Body:
    c = s.color()
    ink = (0.35, 0.35, 0.4, 1.0)
    if variant(s, "form") == 0:
        return _crumpled_paper(s, c)
    Lr = s.uniform("roll_length", 0.15, 0.21)
    rr = s.uniform("roll_radius", 0.01, 0.017)
    n = 12
    za = rr * np.cos(np.pi / n)
    shapes = [_keel(-Lr / 2 + 0.005, Lr / 2 - 0.005, 0.6 * rr, c),
              _lathe_x([(-Lr / 2, rr), (Lr / 2, rr)], n, za, c),
              box((Lr / 2, 0.0005, 0.0003), (0, 0.55 * rr, za + 0.85 * rr), _shade(c, 0.8))]
    for i, (x0, x1) in enumerate(((-0.4, 0.3), (-0.35, 0.42), (-0.42, 0.1))):
        y = (i - 1) * 0.3 * rr
        shapes.append(box(((x1 - x0) * Lr / 2, 0.0005, 0.0003),
                          ((x0 + x1) * Lr / 2, y, za + rr * np.cos(np.pi / n) + 0.0003), ink))
    w = _ngon_width(rr, n)
    grasps = [_grasp(x * Lr, 0, za, np.pi / 2, w, "roll") for x in (-0.3, 0.0, 0.3)]
    return _rest(shapes, grasps, s.uniform("mass", 0.008, 0.016))


def _crumpled_paper(s: Sampler, c: Rgba) -> Body:
    r = s.uniform("ball_radius", 0.024, 0.03)
    verts, faces = _icosphere(2)
    bumps = s.rng.uniform(0.86, 1.08, size=len(verts))
    v = verts * (r * bumps)[:, None]
    v[:, 2] = np.maximum(v[:, 2], -0.7 * r)  # squashed flat where it rests
    shapes = [_keel(-0.45 * r, 0.45 * r, 0.45 * r, c, -0.7 * r), _mesh(v, faces, c)]
    zc = (v[:, 2].max() + v[:, 2].min()) / 2
    grasps = []
    for yaw in (0.0, np.pi / 3, 2 * np.pi / 3):
        d = np.array([np.cos(yaw), np.sin(yaw)])
        proj = v[:, :2] @ d
        grasps.append(_grasp(0, 0, zc, yaw, float(proj.max() - proj.min()), "ball", jaw=0.02))
    return _rest(shapes, grasps, s.uniform("mass", 0.004, 0.006), friction=1.0)


def _icosphere(subdivisions: int) -> tuple[np.ndarray, list[tuple[int, int, int]]]:
    """Unit icosphere vertices [N, 3] and outward (counter-clockwise) faces."""
    p = (1 + 5**0.5) / 2
    verts = [(-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0), (0, -1, p), (0, 1, p),
             (0, -1, -p), (0, 1, -p), (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = [np.array(x, float) / np.linalg.norm(x) for x in verts]

    def middle(cache: dict[tuple[int, int], int], a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in cache:
            m = v[a] + v[b]
            v.append(m / np.linalg.norm(m))
            cache[key] = len(v) - 1
        return cache[key]

    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}
        new = []
        for a, b, c in faces:
            ab, bc, ca = middle(cache, a, b), middle(cache, b, c), middle(cache, c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(v), faces


def _make_towel(s: Sampler) -> Body:
    L = s.uniform("length", 0.12, 0.17)
    W = s.uniform("width", 0.055, 0.07)
    T = s.uniform("thickness", 0.012, 0.022)
    c = s.color()
    border = (WHITE, _shade(c, 0.6))[variant(s, "border")]
    yf = W / 2 - T / 2  # the folded edge along +y
    shapes = [
        box((L / 2, (yf + W / 2) / 2, T / 2), ((yf - W / 2) / 2, 0, T / 2), c),
        rod("cylinder", T / 2, 0.0, (-L / 2, yf, T / 2), (L / 2, yf), c),
        box((L / 2 - 0.004, W / 2 - 0.004, 0.0007), (0.004, -0.001, T + 0.0007), _shade(c, 1.12)),
    ]
    for x in (-0.36 * L, 0.36 * L):  # woven border bands
        shapes.append(box((0.005, W / 2, 0.001), (x, 0, T + 0.001), border))
    grasps = [_grasp(x * L, 0, T / 2, np.pi / 2, W, "folded towel", jaw=0.025)
              for x in (-0.3, 0.0, 0.3)]
    return _rest(shapes, grasps, s.uniform("mass", 0.05, 0.12), friction=1.0)


def _make_shaver(s: Sampler) -> Body:
    L = s.uniform("length", 0.1, 0.13)
    W = s.uniform("width", 0.035, 0.045)
    H = s.uniform("height", 0.026, 0.034)
    Wh = s.uniform("head_width", 0.048, 0.06)
    c = s.color()
    body = [(-L / 2, -0.32 * W), (-L / 2 + 0.012, -W / 2), (L / 2, -0.47 * W),
            (L / 2, 0.47 * W), (-L / 2 + 0.012, W / 2), (-L / 2, 0.32 * W)]
    shapes = [
        _keel(-L / 2 + 0.012, L / 2 - 0.002, 0.42 * W, c),
        _extrude(body, 0, H, c),
        _disk(0.005, 0.001, 0.05 * L, 0, H, SILVER),  # power button
        box((0.3 * L, 0.0015, 0.0004), (-0.22 * L, 0, H + 0.0004), _shade(c, 0.6)),  # trim
    ]
    Hh = 1.1 * H
    if variant(s, "head") == 0:  # foil head: silver bars across
        Dh = 0.03
        xc = L / 2 + Dh / 2 - 0.004
        shapes += [_keel(xc - Dh / 2 + 0.004, xc + Dh / 2 - 0.004, Wh / 2 - 0.006, BLACK),
                   _extrude(_rounded_rect(xc - Dh / 2, xc + Dh / 2, Wh / 2, 0.006), 0,
                            Hh - 0.005, BLACK)]
        for dx in (-0.0085, 0.0, 0.0085):
            shapes.append(rod("cylinder", 0.004, 0.0, (xc + dx, -Wh / 2 + 0.004, Hh - 0.004),
                              (xc + dx, Wh / 2 - 0.004), SILVER))
        head_w = Wh
    else:  # rotary head: three cutters in a triangle
        rh = Wh / 2
        xc = L / 2 + rh - 0.01
        shapes.append(_disk(rh, Hh - 0.003 + KEEL_DROP, xc, 0, -KEEL_DROP, BLACK))
        rr = 0.43 * rh
        for ang in (0.0, 2 * np.pi / 3, 4 * np.pi / 3):
            x, y = xc + 0.52 * rh * np.cos(ang), 0.52 * rh * np.sin(ang)
            shapes += [_disk(rr, 0.003, x, y, Hh - 0.003, SILVER),
                       _disk(0.35 * rr, 0.0006, x, y, Hh, GREY)]
        head_w = Wh
    grasps = [_grasp(x * L, 0, H / 2, np.pi / 2, W, "body") for x in (-0.3, 0.0, 0.25)]
    grasps.append(_grasp(xc, 0, Hh / 2, np.pi / 2, head_w, "head", jaw=0.018))
    return _rest(shapes, grasps, s.uniform("mass", 0.12, 0.2))


def _make_watch(s: Sampler) -> Body:
    rc = s.uniform("case_radius", 0.017, 0.022)
    hc = s.uniform("case_height", 0.009, 0.013)
    sw = s.uniform("strap_width", 0.016, 0.022)
    ls = s.uniform("strap_length", 0.07, 0.09)
    c = s.color()
    case = (SILVER, GOLD, DARK)[s.choice("case", 3)]
    dial = (WHITE, (0.1, 0.12, 0.25, 1.0))[s.choice("dial", 2)]
    hand = BLACK if dial == WHITE else WHITE
    ts = 0.004
    x0 = 0.6 * rc
    shapes = []
    if variant(s, "shape") == 0:
        shapes += [_disk(rc, hc, 0, 0, 0, case), _disk(0.82 * rc, 0.0008, 0, 0, hc, dial)]
    else:
        shapes += [box((rc, 0.9 * rc, hc / 2), (0, 0, hc / 2), case),
                   box((0.82 * rc, 0.74 * rc, 0.0004), (0, 0, hc + 0.0004), dial)]
    zh = hc + 0.0012
    for ang, frac in ((s.rng.uniform(0, 2 * np.pi), 0.45), (s.rng.uniform(0, 2 * np.pi), 0.7)):
        length = frac * rc
        shapes.append(box((length / 2, 0.0008, 0.0003),
                          (length / 2 * np.cos(ang), length / 2 * np.sin(ang), zh), hand, ang))
    for k in range(4):  # 12, 3, 6, 9 markers
        ang = k * np.pi / 2
        shapes.append(box((0.0025, 0.0009, 0.0003),
                          (0.66 * rc * np.cos(ang), 0.66 * rc * np.sin(ang), zh), hand, ang))
    shapes.append(Shape("cylinder", (0.0022, 0.004), (0, -rc - 0.0015, hc / 2), ALONG_Y, case))
    strap_shade = _shade(c, 0.7)
    for side in (-1, 1):
        shapes.append(box((ls / 2, sw / 2, ts / 2), (side * (x0 + ls / 2), 0, ts / 2), c))
    xe = x0 + ls  # buckle at the +x strap's end, holes in the -x strap
    shapes += [
        box((0.0012, sw / 2 + 0.002, 0.0015), (xe + 0.0012, 0, 0.0015), case),
        box((0.006, 0.0012, 0.0015), (xe - 0.005, sw / 2 + 0.001, 0.0015), case),
        box((0.006, 0.0012, 0.0015), (xe - 0.005, -sw / 2 - 0.001, 0.0015), case),
        box((0.0035, sw / 2 + 0.0008, ts / 2 + 0.0008), (xe - 0.016, 0, ts / 2 + 0.0008),
            strap_shade),
    ]
    for i in range(5):
        shapes.append(_disk(0.0011, 0.0004, -(x0 + 0.45 * ls + i * 0.007), 0, ts, BLACK))
    grasps = [_grasp(0, 0, hc / 2, np.pi / 2, 2 * rc + 0.003, "case", jaw=0.018)]
    grasps += [_grasp(side * (x0 + 0.45 * ls), 0, ts / 2, np.pi / 2, sw, "strap", jaw=0.02)
               for side in (-1, 1)]
    return _rest(shapes, grasps, s.uniform("mass", 0.04, 0.14))


# ---------------------------------------------------------------- registry
register(Category(
    "box", ("box", "carton", "small box", "cardboard box", "package"),
    (("brown", (0.72, 0.55, 0.36)), ("white", (0.92, 0.92, 0.9)), ("red", (0.8, 0.15, 0.12)),
     ("blue", (0.2, 0.35, 0.75)), ("green", (0.25, 0.6, 0.3)), ("yellow", (0.95, 0.8, 0.2))),
    _make_box, "a closed carton with a flap seam and a barcode label on top",
))
register(Category(
    "notebook", ("notebook", "notepad", "exercise book", "jotter", "pocket notebook"),
    (("black", (0.1, 0.1, 0.12)), ("red", (0.78, 0.12, 0.15)), ("blue", (0.15, 0.3, 0.7)),
     ("green", (0.2, 0.55, 0.3)), ("orange", (0.95, 0.5, 0.1)), ("purple", (0.5, 0.25, 0.6))),
    _make_notebook, "a pocket notebook with a title label and a wire spiral or an elastic band",
))
register(Category(
    "stapler", ("stapler", "office stapler", "desk stapler"),
    (("black", (0.12, 0.12, 0.13)), ("red", (0.8, 0.1, 0.1)), ("blue", (0.15, 0.3, 0.75)),
     ("grey", (0.55, 0.56, 0.58)), ("green", (0.2, 0.6, 0.3)), ("white", (0.9, 0.9, 0.9))),
    _make_stapler, "a coloured top arm with a rounded nose over a black base and hinge",
))
register(Category(
    "mobile phone", ("mobile phone", "phone", "cell phone", "smartphone", "cellphone",
                     "mobile", "telephone"),
    (("black", (0.12, 0.12, 0.13)), ("white", (0.92, 0.92, 0.92)), ("silver", (0.75, 0.76, 0.78)),
     ("gold", (0.85, 0.72, 0.5)), ("blue", (0.2, 0.35, 0.65)), ("red", (0.75, 0.12, 0.15))),
    _make_mobile_phone, "a thin slab with a dark screen, a camera dot or a speaker and home key",
))
register(Category(
    "bottle", ("bottle", "water bottle", "plastic bottle", "drink bottle"),
    (("clear", (0.72, 0.85, 0.93)), ("green", (0.3, 0.65, 0.4)), ("blue", (0.25, 0.45, 0.85)),
     ("brown", (0.55, 0.35, 0.2)), ("white", (0.9, 0.9, 0.9)), ("pink", (0.95, 0.6, 0.7))),
    _make_bottle, "a bottle lying on its side: faceted body, shoulder, neck, label band and cap",
))
register(Category(
    "pen", ("pen", "ballpoint pen", "ballpoint", "biro", "ink pen"),
    (("blue", (0.1, 0.25, 0.8)), ("black", (0.1, 0.1, 0.1)), ("red", (0.85, 0.1, 0.1)),
     ("green", (0.1, 0.6, 0.25)), ("silver", (0.72, 0.73, 0.75)), ("purple", (0.5, 0.2, 0.6))),
    _make_pen, "a hexagonal barrel with a cap and clip, or a click pen with a metal tip and clip",
))
register(Category(
    "mouse", ("mouse", "computer mouse", "wireless mouse"),
    (("black", (0.1, 0.1, 0.11)), ("white", (0.92, 0.92, 0.92)), ("grey", (0.55, 0.56, 0.58)),
     ("silver", (0.75, 0.76, 0.78)), ("blue", (0.2, 0.35, 0.7)), ("pink", (0.95, 0.6, 0.7))),
    _make_mouse, "an egg-shaped dome with a scroll wheel and the gap between two buttons",
))
register(Category(
    "umbrella", ("umbrella", "folded umbrella", "brolly"),
    (("black", (0.1, 0.1, 0.12)), ("navy", (0.12, 0.15, 0.4)), ("red", (0.8, 0.12, 0.12)),
     ("green", (0.15, 0.45, 0.25)), ("purple", (0.45, 0.2, 0.55)), ("yellow", (0.95, 0.8, 0.15))),
    _make_umbrella, "a folded umbrella lying down: pleated canopy with strap, ferrule, J hook",
))
register(Category(
    "remote controller", ("remote controller", "remote", "remote control", "tv remote",
                          "controller", "clicker"),
    (("black", (0.1, 0.1, 0.11)), ("white", (0.9, 0.9, 0.9)), ("grey", (0.4, 0.41, 0.43)),
     ("silver", (0.72, 0.73, 0.75)), ("dark blue", (0.12, 0.16, 0.35)), ("red", (0.6, 0.1, 0.1))),
    _make_remote_controller, "a long bar with a red power key, a d-pad and a grid of keys",
))
register(Category(
    "cans", ("cans", "can", "tin", "soda can", "tin can", "soda", "drink can"),
    (("red", (0.8, 0.1, 0.12)), ("blue", (0.15, 0.3, 0.75)), ("green", (0.15, 0.6, 0.25)),
     ("yellow", (0.95, 0.8, 0.15)), ("black", (0.1, 0.1, 0.1)), ("orange", (0.95, 0.5, 0.1))),
    _make_cans, "a standing drink can with a tapered silver lid and tab, or a rimmed food tin",
))
register(Category(
    "knife", ("knife", "kitchen knife", "paring knife", "table knife"),
    (("black", (0.1, 0.1, 0.1)), ("wood", (0.55, 0.35, 0.18)), ("red", (0.75, 0.1, 0.1)),
     ("blue", (0.15, 0.3, 0.65)), ("white", (0.9, 0.9, 0.88)), ("green", (0.2, 0.5, 0.25))),
    _make_knife, "a steel blade with a pointed tip and bolster, and a riveted handle",
))
register(Category(
    "cup", ("cup", "mug", "coffee mug", "coffee cup", "tea cup", "teacup"),
    (("white", (0.93, 0.93, 0.9)), ("red", (0.8, 0.12, 0.12)), ("blue", (0.15, 0.35, 0.75)),
     ("yellow", (0.95, 0.8, 0.2)), ("green", (0.2, 0.6, 0.3)), ("black", (0.12, 0.12, 0.13))),
    _make_cup, "a standing mug: ring wall around a dark bottom, and a handle",
))
register(Category(
    "charger", ("charger", "power adapter", "phone charger", "adapter", "wall charger",
                "charging plug"),
    (("white", (0.93, 0.93, 0.92)), ("black", (0.1, 0.1, 0.11)), ("grey", (0.55, 0.56, 0.58)),
     ("dark grey", (0.3, 0.3, 0.32)), ("blue", (0.2, 0.35, 0.7)), ("pink", (0.95, 0.65, 0.75))),
    _make_charger, "a plug block with two prongs or pins and a cable ending in a USB plug",
))
register(Category(
    "badminton", ("badminton", "shuttlecock", "birdie", "badminton shuttle", "shuttle"),
    (("white", (0.96, 0.96, 0.94)), ("yellow", (0.95, 0.88, 0.3)),
     ("cream", (0.93, 0.9, 0.8)), ("light green", (0.7, 0.9, 0.5)),
     ("orange", (0.98, 0.65, 0.3)), ("pale blue", (0.7, 0.85, 1.0))),
    _make_badminton, "a shuttlecock on its side: round cork and a banded conical skirt",
))
register(Category(
    "wallet", ("wallet", "purse", "billfold", "card wallet"),
    (("brown", (0.45, 0.28, 0.15)), ("black", (0.1, 0.09, 0.09)), ("tan", (0.75, 0.55, 0.35)),
     ("dark red", (0.5, 0.1, 0.12)), ("navy", (0.12, 0.15, 0.35)), ("grey", (0.45, 0.45, 0.47))),
    _make_wallet, "a folded leather wallet with stitching and a logo plate or a snap strap",
))
register(Category(
    "glasses", ("glasses", "spectacles", "eyeglasses", "sunglasses", "eye glasses"),
    (("black", (0.1, 0.1, 0.1)), ("tortoise", (0.45, 0.25, 0.1)), ("gold", (0.85, 0.7, 0.3)),
     ("red", (0.75, 0.12, 0.15)), ("silver", (0.75, 0.76, 0.78)), ("blue", (0.15, 0.3, 0.7))),
    _make_glasses, "two lens rims and a bridge, temples folded over the lenses or open flat",
))
register(Category(
    "headset", ("headset", "headphones", "headphone", "over-ear headphones"),
    (("black", (0.1, 0.1, 0.11)), ("white", (0.92, 0.92, 0.92)), ("red", (0.78, 0.12, 0.12)),
     ("blue", (0.15, 0.3, 0.7)), ("silver", (0.7, 0.71, 0.73)), ("pink", (0.95, 0.6, 0.72))),
    _make_headset, "headphones lying flat: padded headband arc and two round ear cups",
))
register(Category(
    "toothbrush", ("toothbrush", "tooth brush"),
    (("blue", (0.15, 0.4, 0.85)), ("green", (0.2, 0.7, 0.35)), ("red", (0.85, 0.15, 0.2)),
     ("purple", (0.55, 0.3, 0.75)), ("orange", (0.98, 0.55, 0.15)), ("pink", (0.95, 0.55, 0.7))),
    _make_toothbrush, "a tapered handle with a grip pad and a head with a white bristle block",
))
register(Category(
    "card", ("card", "bank card", "credit card", "business card", "debit card", "id card"),
    (("blue", (0.15, 0.3, 0.75)), ("white", (0.93, 0.93, 0.92)), ("black", (0.12, 0.12, 0.13)),
     ("green", (0.2, 0.6, 0.35)), ("silver", (0.74, 0.75, 0.77)), ("red", (0.75, 0.12, 0.15))),
    _make_card, "a 4 mm card: a bank card with chip and logo, or a business card with text",
))
register(Category(
    "paper", ("paper", "sheet of paper", "paper sheet", "piece of paper", "paper ball",
              "crumpled paper", "rolled paper"),
    (("white", (0.96, 0.96, 0.94)), ("yellow", (0.98, 0.93, 0.6)),
     ("light blue", (0.75, 0.87, 1.0)), ("pink", (1.0, 0.78, 0.85)),
     ("cream", (0.95, 0.92, 0.82)), ("light green", (0.8, 0.95, 0.75))),
    _make_paper, "a sheet crumpled into a ball, or rolled into a tube with printed lines",
))
register(Category(
    "towel", ("towel", "cloth", "hand towel", "face towel", "washcloth"),
    (("white", (0.94, 0.94, 0.92)), ("blue", (0.3, 0.5, 0.85)), ("pink", (0.95, 0.6, 0.7)),
     ("green", (0.4, 0.7, 0.45)), ("yellow", (0.95, 0.85, 0.4)), ("grey", (0.6, 0.6, 0.62))),
    _make_towel, "a hand towel folded to a strip: rounded fold and woven border bands",
))
register(Category(
    "shaver", ("shaver", "razor", "electric shaver", "electric razor"),
    (("black", (0.1, 0.1, 0.11)), ("silver", (0.72, 0.73, 0.75)), ("blue", (0.15, 0.3, 0.65)),
     ("white", (0.92, 0.92, 0.92)), ("grey", (0.35, 0.36, 0.38)), ("red", (0.7, 0.12, 0.12))),
    _make_shaver, "an electric shaver on its back: body with a button, a foil or rotary head",
))
register(Category(
    "watch", ("watch", "wristwatch", "wrist watch"),
    (("black", (0.1, 0.1, 0.1)), ("brown", (0.45, 0.28, 0.15)), ("tan", (0.75, 0.55, 0.35)),
     ("navy", (0.12, 0.15, 0.4)), ("red", (0.7, 0.12, 0.12)), ("olive", (0.4, 0.42, 0.2))),
    _make_watch, "a watch lying open: round or square case with dial and hands, strap and buckle",
))
