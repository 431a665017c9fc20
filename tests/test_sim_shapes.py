"""Shapes that are only seen or only felt: collision and looks may differ within a body."""

from __future__ import annotations

import numpy as np
import pytest

from objects.model import sample_instance
from robots.camera import Camera
from robots.sim import SHAPES_PER_ARRAY, Shape, Sim, SimError

SEEN = Shape("box", (0.02, 0.02, 0.01), (0.0, -0.05, 0.01), collide=False)
FELT = Shape("box", (0.02, 0.02, 0.01), (0.0, 0.05, 0.01), visible=False)
BOTH = Shape("box", (0.02, 0.02, 0.01), (0.0, 0.0, 0.01))


def touches(sim: Sim, bid: int, xy: tuple[float, float]) -> bool:
    """Whether a 5 mm ball 1 mm above the part's top face at ``xy`` is within 2 mm of it."""
    ball = sim.client.createCollisionShape(sim.client.GEOM_SPHERE, radius=0.005)
    probe = sim.client.createMultiBody(0.0, ball, -1, [xy[0], xy[1], 0.026])
    near = sim.client.getClosestPoints(probe, bid, 0.002)
    sim.client.removeBody(probe)
    return len(near) > 0


def test_seen_shapes_render_and_felt_shapes_collide(sim: Sim, camera: Camera):
    bid = sim.add_compound("part", [SEEN, FELT, BOTH], mass=0.0, pos=(0.5, 0.0, 0.0))
    assert touches(sim, bid, (0.5, 0.0))  # seen and felt
    assert touches(sim, bid, (0.5, 0.05))  # felt only
    assert not touches(sim, bid, (0.5, -0.05))  # seen only: nothing to touch
    frame = camera.capture(sim)
    for y, seen in ((0.0, True), (0.05, False), (-0.05, True)):
        (u, v), _ = camera.world_to_pixel(np.array([0.5, y, 0.02]))
        assert (frame.seg[int(v), int(u)] == bid) == seen, y


def test_mass_goes_to_the_shapes_that_collide(sim: Sim):
    seen = [Shape("box", (0.01, 0.01, 0.01), (0.0, 0.0, 0.05 + 0.02 * k), collide=False)
            for k in range(SHAPES_PER_ARRAY + 4)]  # more than one array of looks
    bid = sim.add_compound("part", [FELT, BOTH, *seen], mass=0.2, pos=(0.5, 0.0, 0.0))
    masses = [sim.client.getDynamicsInfo(bid, link)[0]
              for link in range(-1, sim.client.getNumJoints(bid))]
    assert sim.client.getNumJoints(bid) == 1  # the second array of looks: a massless link
    assert masses[0] == pytest.approx(0.2) and masses[1] == 0.0
    sim.add_box("table", (0.3, 0.3, 0.02), (0.5, 0.0, -0.02))
    sim.step(240)
    pos, _ = sim.pose("part")
    assert np.all(np.isfinite(pos)) and abs(pos[2]) < 0.002  # rests on its felt boxes


def test_a_body_needs_something_to_collide(sim: Sim):
    with pytest.raises(SimError, match="collide, be visible or both"):
        sim.add_compound("x", [Shape("box", (0.01,) * 3, collide=False, visible=False)], 0.1)
    with pytest.raises(SimError, match="visual-only"):
        sim.add_compound("x", [SEEN], 0.1)
    mesh = Shape("mesh", (), mesh=(((0, 0, 0), (0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01)),
                                   (0, 1, 2, 0, 1, 3)), collide=False)
    with pytest.raises(SimError, match="mesh"):
        sim.add_compound("x", [BOTH, mesh], 0.1)


def test_tape_feels_one_solid_wall_and_looks_like_tape_on_a_core():
    body = sample_instance("tape", np.random.default_rng(0), "unseen").body
    felt = [s for s in body.shapes if s.collide]
    seen = [s for s in body.shapes if s.visible]
    assert len(felt) == 16 and not any(s.visible for s in felt)
    assert len(seen) == 32 and not any(s.collide for s in seen)
    r_in = min(np.hypot(*s.pos[:2]) - s.size[0] for s in seen)
    r_out = max(np.hypot(*s.pos[:2]) + s.size[0] for s in seen)
    for s in felt:  # each felt segment spans the whole wall: no thin box to squeeze
        r = np.hypot(*s.pos[:2])
        assert r - s.size[0] == pytest.approx(r_in) and r + s.size[0] == pytest.approx(r_out)


def test_forget_contacts_drops_the_cached_points_and_the_bodies_still_collide(sim: Sim):
    sim.add_box("floor", (0.2, 0.2, 0.01), (0.0, 0.0, -0.01))
    sim.add_box("cube", (0.02, 0.02, 0.02), (0.0, 0.0, 0.0199), mass=0.1)
    sim.step(60)
    assert sim.contacts("cube", "floor")
    sim.forget_contacts("cube", [-1])
    assert not sim.contacts("cube", "floor")  # the cached points are gone...
    sim.step(240)
    assert sim.contacts("cube", "floor")  # ... and found again: the cube still rests on it
    assert sim.pose("cube")[0][2] == pytest.approx(0.02, abs=0.002)


def test_a_sleeping_body_wakes_when_something_hits_it(sim: Sim):
    """An object allowed to sleep rests untouched, and a falling box still knocks it
    aside (a sleeping body is skipped by the solver, not frozen)."""
    sim.load_urdf("plane", "plane.urdf")
    box = [Shape("box", (0.03, 0.03, 0.03))]
    sim.add_compound("rest", box, 0.2, pos=(0.5, 0.0, 0.03))
    sim.allow_sleep("rest")
    sim.step(3 * 240)  # well past Bullet's 2 s before a still body sleeps
    before = sim.pose("rest")[0]
    sim.step(240)
    assert np.allclose(sim.pose("rest")[0], before, atol=1e-6)  # at rest on the plane
    hit = sim.add_compound("hit", [Shape("box", (0.02, 0.02, 0.02))], 1.0,
                           pos=(0.4, 0.0, 0.02))
    sim.client.resetBaseVelocity(hit, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])  # slides into it
    sim.step(240)
    after = sim.pose("rest")[0]
    assert np.linalg.norm(after - before) > 0.005
