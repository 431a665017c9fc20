"""The registered objects' views (objects.views) cover how a mesh object can look: each of
its declared resting orientations, and a silhouette that falls into two regions. Apart
from tests/test_registered_objects.py so that the two run side by side."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from objects.scene import SceneConfig, build_scene
from robots.camera import Camera
from robots.sim import Sim

DATA = Path(__file__).parent / "data" / "objects"


def test_an_object_is_found_in_each_of_its_resting_orientations(cache: Path,
                                                                tmp_path: Path) -> None:
    """The juice box declared lying on its long side and standing (which no random drop
    settles in): its views hold both, so it is found (its centre placed within 1 cm)
    whichever one a scene draws."""
    from objects.ground_truth import rotate
    from objects.meshes import load_dir
    from objects.views import Registry

    box = DATA / "juice_box" / "textured.obj"
    (tmp_path / "objects.toml").write_text(
        f'[[object]]\nname = "juice_box"\ncategory = "box"\nmesh = "{box}"\n'
        'scale = 0.001\nmass = 0.25\nrest = [[90, 0, 0], [0, 0, 0]]\n')
    (obj,) = load_dir(tmp_path, cache, report=None)
    registry = Registry([obj], cache=cache)
    rests = set()
    for seed in range(6):
        with Sim() as sim:
            scene = build_scene(sim, np.random.default_rng(seed),
                                SceneConfig("single", meshes=(obj,)))
            frame = Camera().capture(sim)
            pos, quat = sim.pose(scene.objects[0].name)
            (region,) = registry.recognise(frame)
        k = int(scene.objects[0].instance.params["rest"])
        rests.add(k)
        centre = np.asarray(pos) + rotate(np.asarray(quat), np.asarray(obj.poses[k].centroid))
        j, pos, quat = region.pose  # the same point of the mesh in the pose it was taken for
        placed = pos + rotate(quat, np.asarray(obj.poses[j].centroid))
        assert region.name == "juice_box", seed
        assert np.linalg.norm(placed - centre) < 0.01, (seed, k, j)
    assert rests == {0, 1}


def test_an_object_seen_as_two_regions_is_found_by_its_larger_part(cache: Path,
                                                                   tmp_path: Path) -> None:
    """Two blocks joined at the table by a bar lower than an object's pixel (as a sprayer's
    head and its bottle are two regions seen from above): the views describe the larger
    block, as a frame's regions do, so it is found."""
    import trimesh

    from objects.meshes import load_dir
    from objects.views import Registry

    parts = [trimesh.creation.box((0.04, 0.04, 0.035)), trimesh.creation.box((0.03, 0.03, 0.02)),
             trimesh.creation.box((0.03, 0.01, 0.002))]
    for part, x, z in zip(parts, (-0.035, 0.03, 0.0), (0.0175, 0.01, 0.001), strict=True):
        part.apply_translation((x, 0.0, z))
    trimesh.util.concatenate(parts).export(tmp_path / "pair.obj")
    (tmp_path / "objects.toml").write_text(
        '[[object]]\nname = "pair"\ncategory = "box"\nmesh = "pair.obj"\n'
        'color = [0.2, 0.5, 0.8]\nmass = 0.2\n')
    (obj,) = load_dir(tmp_path, cache, report=None)
    registry = Registry([obj], cache=cache)
    for seed in range(3):
        with Sim() as sim:
            build_scene(sim, np.random.default_rng(seed), SceneConfig("single", meshes=(obj,)))
            frame = Camera().capture(sim)
        found = registry.recognise(frame)
        assert [r.name for r in found] == ["pair"], seed


def test_views_rendered_together_are_those_rendered_alone(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Copies of an object at several spots share a frame (where they cannot touch): the
    views are the same, to the bit, as those of one copy a frame."""
    import objects.views as views_module
    from objects.meshes import load_dir

    (tmp_path / "objects.toml").write_text(
        f'[[object]]\nname = "blob"\nmesh = "{DATA / "blob" / "blob.obj"}"\n'
        'color = [0.55, 0.5, 0.45]\nmass = 0.1\n')
    (obj,) = load_dir(tmp_path, tmp_path / "cache", report=None)
    monkeypatch.setattr(views_module, "YAWS", 3)  # fewer views: the same comparison
    together = views_module.views(obj, cache=tmp_path / "together")
    radius = 0.5 * float(np.linalg.norm(obj.poses[0].extents)) + views_module.MARGIN
    assert len(views_module._groups(views_module.SPOTS, radius)) < len(views_module.SPOTS) / 2
    monkeypatch.setattr(views_module, "_groups", lambda spots, radius: [[i] for i in
                                                                        range(len(spots))])
    alone = views_module.views(obj, cache=tmp_path / "alone")
    assert together[0].shape == alone[0].shape and len(alone[0]) > 0
    np.testing.assert_array_equal(together[0], alone[0])
    np.testing.assert_array_equal(together[1], alone[1])
