"""The 23 household categories: they build, their grasps lie on them, they rest still."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from objects.categories import household  # noqa: F401 - registers the categories
from objects.model import MAX_OPENING, SPLITS, categories, get_category, quat_z
from robots.sim import Sim

NAMES = (
    "box", "notebook", "stapler", "mobile phone", "bottle", "pen", "mouse", "umbrella",
    "remote controller", "cans", "knife", "cup", "charger", "badminton", "wallet", "glasses",
    "headset", "toothbrush", "card", "paper", "towel", "shaver", "watch",
)
BUILD_CASES = list(itertools.product(NAMES, SPLITS, range(4)))
CASES = list(itertools.product(NAMES, SPLITS, (0,)))  # the ones dropped on the table
SPACING = 0.4  # [m] between the bodies on the shared table
SETTLE_STEPS = 480  # 2 s


def _key(name: str, split: str, seed: int) -> str:
    return f"{name}/{split}/{seed}"


def _rotation(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


@pytest.fixture(scope="module")
def table():
    """Every case dropped 2 mm above one big table, far apart, and stepped for 2 s.

    Yields the sim and, per case key, (instance, spawn xy, spawn yaw).
    """
    with Sim() as sim:
        side = SPACING * 10
        sim.add_box("table", (side, side, 0.02), (side - SPACING, side - SPACING, -0.02))
        placed = {}
        for i, (name, split, seed) in enumerate(CASES):
            inst = get_category(name).sample(np.random.default_rng(seed), split)
            xy = ((i % 10) * SPACING, (i // 10) * SPACING)
            yaw = 0.7 * i
            sim.add_compound(_key(name, split, seed), inst.body.shapes, inst.body.mass,
                             pos=(*xy, 0.002), quat=quat_z(yaw), friction=inst.body.friction)
            placed[_key(name, split, seed)] = (inst, xy, yaw)
        sim.step(SETTLE_STEPS)
        yield sim, placed


def test_all_household_categories_registered():
    cats = categories()
    assert set(NAMES) <= set(cats)


@pytest.mark.parametrize("name", NAMES)
def test_names_and_palette(name):
    cat = get_category(name)
    assert cat.aliases[0] == name
    assert len(cat.palette) >= 4
    assert len({c for c, _ in cat.palette}) == len(cat.palette)
    assert cat.description
    for alias in cat.aliases:
        assert get_category(alias).name == name


def test_aliases_unique_across_all_categories():
    seen: dict[str, str] = {}
    for cat in categories().values():
        for alias in cat.aliases:
            assert alias not in seen, f"{alias!r} names both {seen[alias]} and {cat.name}"
            seen[alias] = cat.name


@pytest.mark.parametrize("name", NAMES)
def test_splits_use_disjoint_colours(name):
    cat = get_category(name)
    train = {cat.sample(np.random.default_rng(i), "train").color for i in range(6)}
    unseen = {cat.sample(np.random.default_rng(i), "unseen").color for i in range(6)}
    assert train and unseen and not train & unseen


@pytest.mark.parametrize(("name", "split", "seed"), BUILD_CASES)
def test_build(name, split, seed):
    inst = get_category(name).sample(np.random.default_rng(seed), split)
    body = inst.body
    assert inst.split == split and inst.color
    assert 0 < body.mass <= 0.5
    assert 0.7 <= body.friction <= 1.0
    assert 3 <= len(body.grasps) <= 8
    for g in body.grasps:
        assert 0 < g.opening <= MAX_OPENING
        assert 0.005 <= g.jaw <= 0.03
        assert -np.pi / 2 <= g.yaw < np.pi / 2
        assert g.center[2] > 0 and g.part


@pytest.mark.parametrize(("name", "split", "seed"), CASES)
def test_settles_at_rest_in_its_pose(table, name, split, seed):
    sim, placed = table
    key = _key(name, split, seed)
    _, xy, _ = placed[key]
    lin, ang = sim.velocity(key)
    pos, quat = sim.pose(key)
    assert np.linalg.norm(lin) < 0.005 and np.linalg.norm(ang) < 0.05, "still moving"
    assert _rotation(quat)[2, 2] > np.cos(np.radians(2.0)), "tipped over"
    assert np.hypot(pos[0] - xy[0], pos[1] - xy[1]) < 0.005, "slid or rolled away"
    assert abs(pos[2]) < 0.003, "lowest point not on z = 0"


@pytest.mark.parametrize(("name", "split", "seed"), CASES)
def test_grasps_lie_over_the_object(table, name, split, seed):
    sim, placed = table
    key = _key(name, split, seed)
    inst = placed[key][0]
    pos, quat = sim.pose(key)
    R = _rotation(quat)
    top = sim.aabb(key)[1][2]
    centres = [pos + R @ np.asarray(g.center) for g in inst.body.grasps]
    hits = sim.client.rayTestBatch([[c[0], c[1], top + 0.05] for c in centres],
                                   [[c[0], c[1], -0.01] for c in centres])
    for g, c, hit in zip(inst.body.grasps, centres, hits, strict=True):
        assert hit[0] == sim.body_id(key), f"{g.part} grasp at {np.round(c, 3)} misses the body"
        assert 0.0 < c[2] <= top, f"{g.part} grasp height {c[2]:.3f} outside the body"
