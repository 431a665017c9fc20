"""The paper's 8 test objects (objects.categories.paper_objects): frame, grasps, physics."""

from __future__ import annotations

import numpy as np
import pytest

from objects.categories.paper_objects import body_bounds, shape_half_extents
from objects.model import MAX_OPENING, ObjectInstance, get_category, quat_z
from robots.sim import Shape, Sim

NAMES = ("apple", "banana", "wrist developer", "tape", "toothpaste", "wrench", "pliers",
         "screwdriver")
SPLITS = ("train", "unseen")
SPAWN = np.array([0.5, 0.0, 0.002])  # [m] just above the table top at z = 0
SPAWN_YAW = 0.7  # [rad]


def _instance(name: str, split: str, seed: int = 0) -> ObjectInstance:
    return get_category(name).sample(np.random.default_rng(seed), split)


def _rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("name", NAMES)
def test_names_and_palette(name: str) -> None:
    cat = get_category(name)
    assert cat.aliases[0] == name
    assert all(get_category(alias) is cat for alias in cat.aliases)
    assert len(cat.palette) >= 4  # at least 2 colours per split


@pytest.mark.parametrize("split", SPLITS)
@pytest.mark.parametrize("name", NAMES)
def test_body_frame_and_annotations(name: str, split: str) -> None:
    for seed in range(4):
        inst = _instance(name, split, seed)
        assert inst.params == _instance(name, split, seed).params  # seeded
        body = inst.body
        lo, hi = body_bounds(body.shapes)
        assert lo[2] == pytest.approx(0.0, abs=1e-9), "lowest point must rest on z = 0"
        assert np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9), "origin off the footprint centre"
        assert hi[0] - lo[0] >= hi[1] - lo[1] - 1e-9, "x must run along the long axis"
        assert 0.03 < body.mass < 0.4
        assert 0.8 <= body.friction <= 1.0
        assert 3 <= len(body.grasps) <= 8
        for g in body.grasps:
            assert 0.0 < g.opening <= MAX_OPENING
            assert 0.005 <= g.jaw <= 0.03
            assert 0.0 < g.center[2] < hi[2]
            assert -np.pi / 2 <= g.yaw < np.pi / 2


@pytest.mark.parametrize("split", SPLITS)
@pytest.mark.parametrize("name", NAMES)
def test_grasps_lie_on_object_and_it_settles(name: str, split: str) -> None:
    body = _instance(name, split).body
    with Sim() as sim:
        sim.add_box("table", (0.4, 0.4, 0.02), (0.5, 0.0, -0.02))
        obj = sim.add_compound("obj", body.shapes, body.mass, pos=SPAWN, quat=quat_z(SPAWN_YAW),
                               friction=body.friction)
        sim.client.performCollisionDetection()  # puts the new body in the broadphase for rays
        centres = [SPAWN + _rot_z(SPAWN_YAW) @ np.asarray(g.center) for g in body.grasps]
        hits = sim.client.rayTestBatch([[c[0], c[1], 0.3] for c in centres],
                                       [[c[0], c[1], -0.01] for c in centres])
        for g, c, hit in zip(body.grasps, centres, hits, strict=True):
            if g.part == "handles":  # across two parts (pliers' grips): both under the jaws
                yaw = SPAWN_YAW + g.yaw
                side = np.array([np.cos(yaw), np.sin(yaw), 0.0]) * 0.35 * g.opening
                ends = sim.client.rayTestBatch([[*(c + s * side)[:2], 0.3] for s in (-1, 1)],
                                               [[*(c + s * side)[:2], -0.01] for s in (-1, 1)])
                assert [e[0] for e in ends] == [obj, obj], f"{g.part} grasp misses a part"
                assert all(e[3][2] >= c[2] - 1e-3 for e in ends)
                continue
            assert hit[0] == obj, f"{g.part} grasp at {g.center} is off the object"
            assert hit[3][2] >= c[2] - 1e-3, f"{g.part} grasp at {g.center} is above the object"
        pos0, quat0 = sim.pose("obj")
        sim.step(480)
        lin, ang = sim.velocity("obj")
        pos1, quat1 = sim.pose("obj")
    assert np.linalg.norm(lin) < 0.005 and np.linalg.norm(ang) < 0.05, "not at rest after 2 s"
    assert np.linalg.norm(pos1[:2] - pos0[:2]) < 0.005, "slid or rolled away"
    turned = 2 * np.degrees(np.arccos(min(1.0, abs(float(np.dot(quat0, quat1))))))
    assert turned < 3.0, "tipped over or spun"


def test_half_extents_of_rotated_primitives() -> None:
    along_x = (0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4))
    cyl = Shape("cylinder", (0.01, 0.1), quat=along_x)
    assert np.allclose(shape_half_extents(cyl), (0.05, 0.01, 0.01))
    cap = Shape("capsule", (0.01, 0.1), quat=along_x)
    assert np.allclose(shape_half_extents(cap), (0.06, 0.01, 0.01))
    square = Shape("box", (0.02, 0.01, 0.005), quat=quat_z(np.pi / 2))
    assert np.allclose(shape_half_extents(square), (0.01, 0.02, 0.005))


def test_half_extents_reject_meshes() -> None:
    mesh = Shape("mesh", (), mesh=(((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)), (0, 1, 2)))
    with pytest.raises(ValueError, match="mesh"):
        shape_half_extents(mesh)
