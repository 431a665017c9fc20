"""The paper's 8 physical-test objects as parametric generators.

Apple, banana, wrist developer, tape, toothpaste, wrench, pliers and
screwdriver (CGNet's single-object experiment). Each ``build`` draws its
dimensions from the sampler, lays the object in its stable pose and labels
4-6 antipodal top-down grasps across its graspable parts, as a VMRD annotator
would: across handles, shafts, bodies and ring walls, never wider than
``MAX_OPENING``.

Object frame (objects.model): z up, lowest point on z = 0, x along the long
axis, origin at the centre of the footprint (``_body`` recentres). Rings (tape,
a ring spanner, a spring coil) are built from box segments, because pybullet
turns a mesh into its convex hull for collision and the hole would fill.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from objects.model import (
    ALONG_X,
    Body,
    Category,
    GraspAnnotation,
    Sampler,
    box,
    quat_matrix,
    quat_mul,
    quat_y,
    quat_z,
    register,
    rod,
    variant,
)
from robots.sim import Shape

RGBA = tuple[float, float, float, float]

# Secondary colours, fixed per category (the palette colours the main part).
STEEL: RGBA = (0.52, 0.54, 0.58, 1.0)
DARK_STEEL: RGBA = (0.36, 0.37, 0.40, 1.0)
STEM_BROWN: RGBA = (0.36, 0.24, 0.12, 1.0)
TIP_BROWN: RGBA = (0.28, 0.20, 0.10, 1.0)
CARDBOARD: RGBA = (0.62, 0.47, 0.30, 1.0)
CAP_WHITE: RGBA = (0.97, 0.97, 0.95, 1.0)
BLACK_PLASTIC: RGBA = (0.12, 0.12, 0.13, 1.0)

# [m] Shapes that only show are raised this much, so that a few chosen supports
# carry the object: every contact point with the table costs solver time, and
# from above half a millimetre does not show.
LIFT = 0.0005


# ---------------------------------------------------------------- helpers
def _shade(rgba: RGBA, factor: float) -> RGBA:
    """``rgba`` with its rgb scaled by ``factor`` (darker below 1)."""
    r, g, b, a = rgba
    return (min(1.0, r * factor), min(1.0, g * factor), min(1.0, b * factor), a)



def _lifted(shapes: Sequence[Shape], dz: float = LIFT) -> list[Shape]:
    """``shapes`` raised by ``dz`` (off the table: not supports)."""
    return [dataclasses.replace(s, pos=(s.pos[0], s.pos[1], s.pos[2] + dz)) for s in shapes]


def _quat_x(angle: float) -> tuple[float, float, float, float]:
    return (float(np.sin(angle / 2)), 0.0, 0.0, float(np.cos(angle / 2)))



def _grasp(x: float, y: float, z: float, yaw: float, opening: float, jaw: float,
           part: str) -> GraspAnnotation:
    """A grasp closing along ``yaw`` (wrapped to [-pi/2, pi/2): the jaws are symmetric)."""
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2
    return GraspAnnotation((float(x), float(y), float(z)), float(yaw), float(opening),
                           float(jaw), part)


def _across(x: float, y: float, z: float, axis_yaw: float, width: float, jaw: float,
            part: str) -> GraspAnnotation:
    """A grasp closing across a part whose long axis points along ``axis_yaw``."""
    return _grasp(x, y, z, axis_yaw + np.pi / 2, width, jaw, part)


def _ring(center: Sequence[float], r_in: float, r_out: float, height: float, rgba: RGBA,
          n: int = 16, z0: float = 0.0, start: float = 0.0,
          sweep: float = 2 * np.pi) -> list[Shape]:
    """A flat ring (or an arc of ``sweep`` from angle ``start``) of ``n`` boxes whose
    outer corners meet: a hollow ring that collision keeps hollow."""
    step = sweep / n
    half_wall, half_t = (r_out - r_in) / 2, r_out * np.tan(step / 2)
    r_mid = (r_in + r_out) / 2
    cx, cy = center
    return [
        box((half_wall, half_t, height / 2),
            (cx + r_mid * np.cos(a), cy + r_mid * np.sin(a), z0 + height / 2), rgba, yaw=a)
        for a in start + step * (np.arange(n) + 0.5)
    ]


def _hex_rod(x0: float, x1: float, apothem: float, z_axis: float, rgba: RGBA) -> list[Shape]:
    """A hexagonal prism along x from ``x0`` to ``x1``, a flat face down (three boxes
    turned by 60 degrees about x): a handle that lies still instead of rolling."""
    half = ((x1 - x0) / 2, apothem / np.sqrt(3.0), apothem)
    pos = ((x0 + x1) / 2, 0.0, z_axis)
    return [Shape("box", tuple(float(v) for v in half), pos, _quat_x(a), rgba)
            for a in (0.0, np.pi / 3, 2 * np.pi / 3)]


def _grip(start: np.ndarray, yaw: float, length: float, radius: float,
          rgba: RGBA) -> list[Shape]:
    """A handle lying on the table from ``start`` along ``yaw``: a cylinder with a
    rounded far end, ``length`` long in all."""
    d = np.array([np.cos(yaw), np.sin(yaw)])
    end = start + (length - radius) * d
    return [rod("cylinder", radius, 0.0, (*start, radius), end, rgba),
            Shape("sphere", (radius,), (*end, radius), rgba=rgba)]



def shape_half_extents(s: Shape) -> np.ndarray:
    """Half extents [3] of a primitive's axis-aligned bounds in the body frame [m]."""
    R = quat_matrix(s.quat)
    if s.kind == "box":
        return np.abs(R) @ np.asarray(s.size)
    if s.kind == "sphere":
        return np.full(3, s.size[0])
    if s.kind in ("cylinder", "capsule"):
        axis, (r, length) = R[:, 2], s.size
        if s.kind == "capsule":
            return np.abs(axis) * length / 2 + r
        return np.abs(axis) * length / 2 + r * np.sqrt(np.clip(1.0 - axis**2, 0.0, 1.0))
    raise ValueError(f"no bounds for shape kind {s.kind!r}; use box, sphere, cylinder, capsule")


def body_bounds(shapes: Sequence[Shape]) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (min [3], max [3]) of primitives in the body frame [m]."""
    lo = np.min([np.asarray(s.pos) - shape_half_extents(s) for s in shapes], axis=0)
    hi = np.max([np.asarray(s.pos) + shape_half_extents(s) for s in shapes], axis=0)
    return lo, hi


def _body(shapes: Sequence[Shape], grasps: Sequence[GraspAnnotation], mass: float,
          friction: float = 0.9) -> Body:
    """A Body with shapes and grasps moved so the footprint's centre is the origin."""
    lo, hi = body_bounds(shapes)
    dx, dy = -(lo[:2] + hi[:2]) / 2
    moved = tuple(
        dataclasses.replace(s, pos=(s.pos[0] + dx, s.pos[1] + dy, s.pos[2])) for s in shapes
    )
    labels = tuple(
        dataclasses.replace(g, center=(g.center[0] + dx, g.center[1] + dy, g.center[2]))
        for g in grasps
    )
    return Body(moved, labels, float(mass), friction)


# ---------------------------------------------------------------- apple
def build_apple(s: Sampler) -> Body:
    """A sphere on a small flat foot (so it stays put), a darker dimple on top and a
    tilted brown stem; grasped across the body at four yaws."""
    color = s.color()
    r = s.uniform("radius", 0.030, 0.034)
    stem_len = s.uniform("stem_length", 0.010, 0.016)
    azimuth = s.uniform("stem_azimuth", -np.pi, np.pi)
    foot_h, lift = 0.006, 0.002
    zc = r + lift
    top = zc + r
    tilt = 0.45
    axis = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)])
    stem_pos = np.array([0.0, 0.0, top - 0.004]) + axis * stem_len / 2
    shapes = [
        Shape("cylinder", (0.45 * r, foot_h), (0.0, 0.0, foot_h / 2), rgba=_shade(color, 0.85)),
        Shape("sphere", (r,), (0.0, 0.0, zc), rgba=color),
        Shape("sphere", (0.32 * r,), (0.0, 0.0, top - 0.29 * r), rgba=_shade(color, 0.7)),
        Shape("cylinder", (0.0022, stem_len), tuple(stem_pos),
              quat_mul(quat_z(azimuth), quat_y(tilt)), STEM_BROWN),
    ]
    grasps = [_grasp(0.0, 0.0, zc, yaw, 2 * r, 0.02, "body")
              for yaw in np.arange(4) * np.pi / 4]
    return _body(shapes, grasps, mass=800.0 * 4.0 / 3.0 * np.pi * r**3)


# ---------------------------------------------------------------- banana
def build_banana(s: Sampler) -> Body:
    """A tapered chain of cylinders joined by spheres along an arc in the table plane,
    darkening towards the ends, a stem neck at one end and a brown tip at the other;
    grasped across the body at three places and across the neck."""
    color = s.color()
    length = s.uniform("length", 0.16, 0.21)  # along the arc, without the neck [m]
    bend = s.uniform("bend_radius", 0.12, 0.18)
    r_max = s.uniform("radius", 0.016, 0.019)
    neck_len = s.uniform("neck_length", 0.018, 0.028)
    n = 12
    phi = length / bend

    def point(t: float) -> np.ndarray:
        a = -phi / 2 + phi * t
        return np.array([bend * np.sin(a), bend * (np.cos(a) - 1.0)])

    def heading(t: float) -> float:
        return phi / 2 - phi * t

    def radius(t: float) -> float:
        return r_max * (1.0 - 0.55 * abs(2 * t - 1.0) ** 2.5)

    def skin(t: float) -> RGBA:
        return _shade(color, 1.0 - 0.3 * abs(2 * t - 1.0) ** 3)

    shapes, grasps = [], []
    for i in range(n + 1):  # joints: spheres as thick as the thicker neighbour
        t = i / n
        r = max(radius(max(t - 0.5 / n, 0.0)), radius(min(t + 0.5 / n, 1.0)))
        joint = Shape("sphere", (r,), (*point(t), r), rgba=skin(t))
        shapes += [joint] if i in (1, n // 2, n - 1) else _lifted([joint])  # three supports
    for i in range(n):
        tm = (i + 0.5) / n
        r = radius(tm)
        shapes += _lifted([rod("cylinder", r, 0.0, (*point(i / n), r), point((i + 1) / n),
                               skin(tm))])
        if i in (2, n // 2, n - 3):
            grasps.append(_across(*point(tm), r, heading(tm), 2 * r, 0.02, "body"))
    r_end = shapes[n].size[0]
    r_neck = 0.36 * r_max
    end, h = point(1.0), heading(1.0)
    along = np.array([np.cos(h), np.sin(h)])
    shapes.append(rod("cylinder", r_neck, 0.0, (*end, r_end), end + neck_len * along,
                      _shade(color, 0.55)))
    shapes.append(Shape("cylinder", (1.1 * r_neck, 0.004), (*(end + neck_len * along), r_end),
                        quat_mul(quat_z(h), ALONG_X), TIP_BROWN))
    grasps.append(_across(*(end + 0.6 * neck_len * along), r_end, h, 2 * r_neck, 0.012, "neck"))
    r0 = shapes[0].size[0]
    h0 = heading(0.0)
    tip = point(0.0) - 0.8 * r0 * np.array([np.cos(h0), np.sin(h0)])
    shapes.append(Shape("sphere", (0.4 * r0,), (*tip, r0), rgba=TIP_BROWN))
    return _body(shapes, grasps, mass=950.0 * 0.8 * np.pi * r_max**2 * length)


# ---------------------------------------------------------------- wrist developer
def build_wrist_developer(s: Sampler) -> Body:
    """A hand gripper lying flat: a steel torsion coil (seen from above, a ring) whose
    two legs run tangentially into two handles spread in a V; grasped across each
    handle at two places."""
    color = s.color()
    handle_len = s.uniform("handle_length", 0.090, 0.115)
    handle_r = s.uniform("handle_radius", 0.011, 0.015)
    half_angle = s.uniform("half_angle", 0.16, 0.24)
    coil_r = s.uniform("coil_radius", 0.009, 0.012)
    wire_r = s.uniform("wire_radius", 0.0017, 0.0023)
    leg_len = s.uniform("leg_length", 0.025, 0.035)
    turns = 3
    coil_h = turns * 2 * wire_r
    shapes = _ring((0.0, 0.0), coil_r - wire_r, coil_r + wire_r, coil_h, STEEL, n=12, z0=LIFT)
    grasps = []
    for side in (1.0, -1.0):
        yaw = side * half_angle
        d = np.array([np.cos(yaw), np.sin(yaw)])
        start = side * coil_r * np.array([-np.sin(yaw), np.cos(yaw)])  # tangent point
        leg_end = start + leg_len * d
        shapes.append(rod("capsule", wire_r, 0.0, (*start, coil_h - wire_r), leg_end, STEEL))
        shapes += _grip(leg_end, yaw, handle_len, handle_r, color)
        for f in (0.35, 0.75):
            c = leg_end + f * handle_len * d
            grasps.append(_across(*c, handle_r, yaw, 2 * handle_r, 0.02, "handle"))
    volume = 2 * np.pi * handle_r**2 * handle_len
    return _body(shapes, grasps, mass=0.05 + 600.0 * volume)


# ---------------------------------------------------------------- tape
def build_tape(s: Sampler) -> Body:
    """A roll of tape lying flat: a ring of tape around a thin cardboard core, both
    built from box segments so the hole stays a hole; grasped across the wall at
    four places (closing radially, one finger in the hole)."""
    color = s.color()
    r_in = s.uniform("inner_radius", 0.020, 0.036)
    core = s.uniform("core_thickness", 0.0025, 0.004)
    wall = s.uniform("tape_thickness", 0.007, 0.018)
    height = s.uniform("height", 0.013, 0.048)
    r_core, r_out = r_in + core, r_in + core + wall
    n = 16

    def supported(ring: list[Shape]) -> list[Shape]:  # 4 segments on the table, 12 lifted
        return [seg if k % 4 == 0 else _lifted([seg])[0] for k, seg in enumerate(ring)]

    # Seen: the tape around a thin cardboard core. Felt: one solid wall from the hole to
    # the rim, so a fingertip in the hole presses a thick box, not the 2.5-4 mm core
    # (thin boxes squeezed at grip force give contact normals that hold a finger shut).
    look = supported(_ring((0.0, 0.0), r_core, r_out, height, color, n=n))
    look += _ring((0.0, 0.0), r_in, r_core + 0.0005, height, CARDBOARD, n=n, z0=LIFT)
    shapes = [dataclasses.replace(seg, collide=False) for seg in look]
    shapes += [dataclasses.replace(seg, visible=False)
               for seg in supported(_ring((0.0, 0.0), r_in, r_out, height, color, n=n))]
    r_mid = (r_in + r_out) / 2
    grasps = [
        _grasp(r_mid * np.cos(a), r_mid * np.sin(a), height / 2, a, r_out - r_in,
               min(0.02, 1.6 * r_out * np.tan(np.pi / n)), "wall")
        for a in (np.arange(4) * np.pi / 2 + np.pi / n)
    ]
    volume = np.pi * (r_out**2 - r_in**2) * height
    return _body(shapes, grasps, mass=1000.0 * volume)


# ---------------------------------------------------------------- toothpaste
def build_toothpaste(s: Sampler) -> Body:
    """A flat tube lying on its side: box segments widening and flattening from the
    shoulder to the crimped end, a nozzle and a screw or flip-top cap; grasped across
    the body at three places and across the cap."""
    color = s.color()
    body_len = s.uniform("body_length", 0.12, 0.16)
    w_shoulder = s.uniform("shoulder_width", 0.032, 0.038)
    w_crimp = s.uniform("crimp_width", 0.045, 0.055)
    t_max = s.uniform("thickness", 0.024, 0.030)
    cap_kind = variant(s, "cap", 2)  # 0 screw cap, 1 flip-top
    crimp_len, t_crimp = 0.012, 0.003
    n = 6
    tube_len = body_len - crimp_len
    shapes, grasps = [], []
    for i in range(n):
        u = (i + 0.5) / n
        w = w_shoulder + (w_crimp - w_shoulder) * u
        t = t_crimp + (t_max - t_crimp) * (1.0 - u) ** 0.8
        x = (i + 0.5) * tube_len / n
        seg = box((tube_len / n / 2 + 0.0005, w / 2, t / 2), (x, 0.0, t / 2), color)
        shapes += [seg] if i in (0, n - 2) else _lifted([seg])  # two supports
        if i in (0, 2, 3):
            grasps.append(_across(x, 0.0, t / 2, 0.0, w, 0.02, "body"))
    shapes += _lifted([box((crimp_len / 2, w_crimp / 2, t_crimp / 2),
                           (tube_len + crimp_len / 2, 0.0, t_crimp / 2), _shade(color, 0.75))])
    z_axis = shapes[0].size[2]
    nozzle_r, nozzle_len = 0.0065, 0.006
    shapes.append(Shape("cylinder", (nozzle_r, nozzle_len + 0.002), (-nozzle_len / 2, 0.0, z_axis),
                        ALONG_X, CAP_WHITE))
    if cap_kind == 0:
        cap_r = s.uniform("cap_radius", 0.0095, 0.0115)
        cap_len = s.uniform("cap_length", 0.015, 0.020)
        z_cap = max(z_axis, cap_r + LIFT)
        x_cap = -nozzle_len - cap_len / 2
        shapes.append(Shape("cylinder", (cap_r, cap_len), (x_cap, 0.0, z_cap), ALONG_X, CAP_WHITE))
        cap_w = 2 * cap_r
    else:
        cap_w = s.uniform("cap_width", 0.030, 0.036)
        cap_len = s.uniform("cap_length", 0.014, 0.018)
        cap_t = min(2 * z_axis, 0.02)
        z_cap = cap_t / 2 + LIFT
        x_cap = -nozzle_len - cap_len / 2
        shapes.append(box((cap_len / 2, cap_w / 2, cap_t / 2), (x_cap, 0.0, z_cap), CAP_WHITE))
    grasps.append(_across(x_cap, 0.0, z_cap, 0.0, cap_w, min(0.015, cap_len), "cap"))
    volume = 0.6 * body_len * (w_shoulder + w_crimp) / 2 * t_max
    return _body(shapes, grasps, mass=0.02 + 1100.0 * volume)


# ---------------------------------------------------------------- wrench
def _open_end(end: np.ndarray, direction: float, gap: float,
              thick: float) -> tuple[list[Shape], GraspAnnotation]:
    """An open-end head: a C of steel around a nut ``gap`` across, its mouth facing
    ``direction``, on a neck (a support) from the shaft end ``end``; and the grasp
    across the back of the C (the nut's place is a hole, so no grasp is centred there)."""
    r_in, r_out = gap / 2, 1.22 * gap
    r_mid = (r_in + r_out) / 2
    u = np.array([np.cos(direction), np.sin(direction)])
    reach = r_out + 0.25 * gap  # shaft end to nut centre
    nut = end + reach * u
    mouth = np.radians(115.0)
    shapes = _ring(nut, r_in, r_out, thick, STEEL, n=10, z0=LIFT, start=direction + mouth / 2,
                   sweep=2 * np.pi - mouth)
    neck_len = reach - r_mid
    shapes.append(box((neck_len / 2, 0.55 * gap, thick / 2), (*(end + neck_len / 2 * u), thick / 2),
                      STEEL, yaw=direction))
    grasp = _across(*(nut - r_mid * u), thick / 2, direction, 2 * np.sqrt(r_out**2 - r_mid**2),
                    0.01, "head")
    return shapes, grasp


def build_wrench(s: Sampler) -> Body:
    """A flat steel spanner: a shaft with a coloured grip, an open-end head (a C,
    turned 15 degrees) at +x and either another open end or a ring end at -x;
    grasped across the grip at three places and across each open end's back."""
    color = s.color()
    length = s.uniform("length", 0.12, 0.20)
    gap = length * s.uniform("gap_ratio", 0.065, 0.080)
    thick = s.uniform("thickness", 0.004, 0.0055)
    ring_end = variant(s, "ends", 2) == 1  # 0 double open-end, 1 combination
    shaft_w = 0.9 * gap
    shaft_len = length - 2 * 2.6 * gap
    head_t = thick + 0.0012
    shapes = _lifted([box((shaft_len / 2, shaft_w / 2, thick / 2), (0.0, 0.0, thick / 2), STEEL)])
    grip_len, grip_w, grip_t = 0.55 * shaft_len, shaft_w + 0.003, thick + 0.003
    shapes.append(box((grip_len / 2, grip_w / 2, grip_t / 2), (0.0, 0.0, grip_t / 2), color))
    grasps = [_across(x, 0.0, grip_t / 2, 0.0, grip_w, 0.02, "handle")
              for x in (-0.3 * grip_len, 0.0, 0.3 * grip_len)]
    heads = [(np.array([shaft_len / 2, 0.0]), np.radians(15.0), gap)]
    if ring_end:
        r_in, r_out = 0.62 * gap, 1.2 * gap
        center = (-shaft_len / 2 - 0.8 * r_out, 0.0)
        shapes += _ring(center, r_in, r_out, head_t, STEEL, n=12, z0=LIFT)
        shapes.append(box((0.4 * gap, 0.6 * gap, head_t / 2),
                          (-shaft_len / 2 + 0.1 * gap, 0.0, head_t / 2), STEEL))
    else:
        heads.append((np.array([-shaft_len / 2, 0.0]), np.pi + np.radians(15.0), 0.9 * gap))
    for end, direction, g in heads:
        head, grasp = _open_end(end, direction, g, head_t)
        shapes += head
        grasps.append(grasp)
    volume = length * shaft_w * thick * 1.4
    return _body(shapes, grasps, mass=7800.0 * volume)


# ---------------------------------------------------------------- pliers
def build_pliers(s: Sampler) -> Body:
    """Pliers lying flat: steel jaws (combination or needle-nose) tapering to +x, a
    joint plate with its rivet, and two coloured handle grips spread in a narrow V;
    grasped across both grips together twice (the gap between them is narrower than
    a Panda finger, so one grip alone cannot be taken from above), across the joint
    and across the jaws."""
    color = s.color()
    needle = variant(s, "jaws", 2) == 1
    thick = s.uniform("thickness", 0.009, 0.012)
    joint_len = s.uniform("joint_length", 0.022, 0.028)
    joint_w = s.uniform("joint_width", 0.020, 0.026)
    grip_len = s.uniform("grip_length", 0.080, 0.105)
    grip_r = s.uniform("grip_radius", 0.007, 0.009)
    half_angle = s.uniform("half_angle", 0.10, 0.17)
    if needle:
        jaw_len = s.uniform("jaw_length", 0.050, 0.065)
        w_base, w_tip = 0.7 * joint_w, 0.2 * joint_w
    else:
        jaw_len = s.uniform("jaw_length", 0.032, 0.042)
        w_base, w_tip = 0.9 * joint_w, 0.55 * joint_w
    z = thick / 2
    shapes = [box((joint_len / 2, joint_w / 2, z), (0.0, 0.0, z), STEEL)]
    rivet_h = thick + 0.0015
    shapes += _lifted([Shape("cylinder", (0.0055, rivet_h), (0.0, 0.0, rivet_h / 2),
                             rgba=DARK_STEEL)])
    n = 4
    seg = jaw_len / n
    grasps = [_across(joint_len / 4, 0.0, z, 0.0, joint_w, 0.012, "joint")]
    for i in range(n):
        w = w_base + (w_tip - w_base) * (i + 0.5) / n
        x = joint_len / 2 + (i + 0.5) * seg
        shapes += _lifted([box((seg / 2 + 0.0005, w / 2, z), (x, 0.0, z), STEEL)])
        if i == 1:
            grasps.append(_across(x, 0.0, z, 0.0, w, 0.012, "jaws"))
    stub_len = 0.015
    grip_points = []
    for side in (1.0, -1.0):
        yaw = np.pi - side * half_angle  # pointing back (-x), spreading to +-y
        d = np.array([np.cos(yaw), np.sin(yaw)])
        root = np.array([-joint_len / 2 + 0.003, side * joint_w / 4])
        stub_end = root + stub_len * d
        shapes += _lifted([rod("cylinder", 0.0045, 0.0, (*root, 0.0045), stub_end, STEEL)])
        shapes += _grip(stub_end, yaw, grip_len, grip_r, color)
        grip_points.append([stub_end + f * grip_len * d for f in (0.35, 0.75)])
    for left, right in zip(*grip_points, strict=True):  # both grips at once, closing along y
        c = (left + right) / 2
        span = abs(left[1] - right[1]) + 2 * grip_r
        grasps.append(_across(c[0], 0.0, grip_r, np.pi, span, 0.02, "handles"))
    steel = joint_len * joint_w * thick + jaw_len * (w_base + w_tip) / 2 * thick
    grips = 2 * np.pi * grip_r**2 * grip_len  # steel handles in plastic sleeves
    return _body(shapes, grasps, mass=7800.0 * 0.8 * steel + 2500.0 * grips)


# ---------------------------------------------------------------- screwdriver
def build_screwdriver(s: Sampler) -> Body:
    """A screwdriver lying on a flat of its hexagonal handle (so it does not roll): a
    coloured handle, a dark tapered front, a ferrule, a thin steel shaft and a flat or
    Phillips tip; grasped across the handle twice and across the shaft twice."""
    color = s.color()
    handle_len = s.uniform("handle_length", 0.080, 0.110)
    apothem = s.uniform("handle_radius", 0.010, 0.0145)
    shaft_len = s.uniform("shaft_length", 0.060, 0.125)
    shaft_r = s.uniform("shaft_radius", 0.0025, 0.004)
    flat_tip = variant(s, "tip", 2) == 0
    z_axis = apothem
    back_len = 0.8 * handle_len
    x_front = handle_len  # the handle runs from x = 0 to x = handle_len
    shapes = _hex_rod(0.0, back_len, apothem, z_axis, color)
    shapes += _hex_rod(back_len - 0.001, x_front, 0.8 * apothem, z_axis, BLACK_PLASTIC)
    ferrule = 0.008
    shapes.append(Shape("cylinder", (0.42 * apothem, ferrule + 0.002),
                        (x_front + ferrule / 2, 0.0, z_axis), ALONG_X, DARK_STEEL))
    x_shaft0 = x_front + ferrule
    shapes.append(Shape("cylinder", (shaft_r, shaft_len), (x_shaft0 + shaft_len / 2, 0.0, z_axis),
                        ALONG_X, STEEL))
    x_tip = x_shaft0 + shaft_len
    if flat_tip:
        shapes.append(box((0.005, 1.4 * shaft_r, 0.35 * shaft_r), (x_tip, 0.0, z_axis), STEEL))
    else:
        shapes.append(Shape("cylinder", (0.7 * shaft_r, 0.008), (x_tip + 0.002, 0.0, z_axis),
                            ALONG_X, STEEL))
    handle_w = 4.0 * apothem / np.sqrt(3.0)  # across the corners, at the axis height
    grasps = [_across(f * back_len, 0.0, z_axis, 0.0, handle_w, 0.02, "handle")
              for f in (0.3, 0.7)]
    grasps += [_across(x_shaft0 + f * shaft_len, 0.0, z_axis, 0.0, 2 * shaft_r, 0.012, "shaft")
               for f in (0.4, 0.75)]
    handle_vol = 2 * np.sqrt(3.0) * apothem**2 * handle_len
    return _body(shapes, grasps, mass=1100.0 * handle_vol + 7800.0 * np.pi * shaft_r**2 * shaft_len)


# ---------------------------------------------------------------- registry
# the paper's single-object experiment's objects, in its order (demo.experiments)
TEST_OBJECTS = ("apple", "banana", "wrist developer", "tape", "toothpaste", "wrench", "pliers",
                "screwdriver")
register(Category(
    "apple", ("apple",),
    (("red", (0.78, 0.09, 0.08)), ("dark red", (0.52, 0.06, 0.09)),
     ("green", (0.48, 0.76, 0.22)), ("yellow", (0.92, 0.80, 0.26))),
    build_apple, "a round apple with a stem"))
register(Category(
    "banana", ("banana",),
    (("yellow", (0.96, 0.84, 0.20)), ("green", (0.62, 0.76, 0.24)),
     ("golden", (0.95, 0.70, 0.14)), ("pale yellow", (0.95, 0.90, 0.48))),
    build_banana, "a curved banana"))
register(Category(
    "wrist developer", ("wrist developer", "hand gripper", "hand grip", "grip strengthener",
                        "wrist exerciser", "hand exerciser", "grip trainer"),
    (("black", (0.13, 0.13, 0.14)), ("red", (0.80, 0.12, 0.12)),
     ("blue", (0.15, 0.35, 0.80)), ("orange", (0.95, 0.50, 0.10)),
     ("green", (0.20, 0.62, 0.28)), ("purple", (0.50, 0.25, 0.65))),
    build_wrist_developer, "a spring hand gripper with two handles"))
register(Category(
    "tape", ("tape", "roll of tape", "tape roll", "adhesive tape", "masking tape", "duct tape",
             "sticky tape"),
    (("beige", (0.90, 0.82, 0.62)), ("blue", (0.20, 0.45, 0.85)),
     ("black", (0.11, 0.11, 0.12)), ("red", (0.80, 0.15, 0.15)),
     ("silver", (0.62, 0.64, 0.67)), ("yellow", (0.95, 0.85, 0.20))),
    build_tape, "a roll of adhesive tape"))
register(Category(
    "toothpaste", ("toothpaste", "toothpaste tube", "tube of toothpaste"),
    (("red", (0.82, 0.12, 0.12)), ("blue", (0.15, 0.35, 0.80)),
     ("green", (0.20, 0.62, 0.30)), ("teal", (0.10, 0.62, 0.62)),
     ("orange", (0.95, 0.50, 0.12))),
    build_toothpaste, "a tube of toothpaste with a cap"))
register(Category(
    "wrench", ("wrench", "spanner", "open-end wrench", "combination wrench"),
    (("red", (0.78, 0.12, 0.12)), ("blue", (0.15, 0.35, 0.80)),
     ("black", (0.13, 0.13, 0.14)), ("orange", (0.95, 0.50, 0.10)),
     ("yellow", (0.93, 0.80, 0.15)), ("green", (0.20, 0.60, 0.28))),
    build_wrench, "a steel spanner with a coloured grip"))
register(Category(
    "pliers", ("pliers", "pair of pliers"),
    (("red", (0.80, 0.12, 0.12)), ("blue", (0.15, 0.35, 0.80)),
     ("yellow", (0.93, 0.80, 0.15)), ("orange", (0.95, 0.50, 0.10)),
     ("black", (0.13, 0.13, 0.14)), ("green", (0.20, 0.60, 0.28))),
    build_pliers, "a pair of pliers with coloured grips"))
register(Category(
    "screwdriver", ("screwdriver", "screw driver"),
    (("red", (0.80, 0.12, 0.12)), ("yellow", (0.95, 0.80, 0.15)),
     ("blue", (0.15, 0.35, 0.80)), ("orange", (0.95, 0.50, 0.10)),
     ("green", (0.20, 0.60, 0.28)), ("black", (0.15, 0.15, 0.16))),
    build_screwdriver, "a screwdriver with a coloured handle"))
