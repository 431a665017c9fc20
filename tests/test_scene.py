import numpy as np
import pytest

from objects.ground_truth import visible_grasps
from objects.model import ObjectError, categories
from objects.scene import (
    TABLE_CENTER,
    TABLE_HALF,
    SceneConfig,
    SceneError,
    build_scene,
    check_layout,
)
from robots.camera import Camera
from robots.sim import Sim

ALL = sorted(categories())


def test_all_31_vmrd_categories_registered():
    assert len(ALL) == 31


@pytest.mark.parametrize("name", ALL)
def test_category_alone_settles_with_visible_grasps(name: str, camera: Camera):
    with Sim() as sim:
        scene = build_scene(sim, np.random.default_rng(7), SceneConfig("single", target=name,
                                                                       split="unseen"))
        assert check_layout(sim, scene.config, scene.objects) is None
        frame = camera.capture(sim)
        gts = visible_grasps(sim, camera, frame, scene)
        assert len(gts[scene.target.name]) >= 2, f"{name}: {len(gts[scene.target.name])} grasps"


def _poses(seed: int, config: SceneConfig) -> list[np.ndarray]:
    with Sim() as sim:
        scene = build_scene(sim, np.random.default_rng(seed), config)
        return [np.concatenate(sim.pose(o.name)) for o in scene.objects]


def test_same_seed_same_scene_different_seed_differs():
    config = SceneConfig("clutter", n_objects=5)
    a, b, c = _poses(3, config), _poses(3, config), _poses(4, config)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert len(a) != len(c) or not all(np.allclose(x, y) for x, y in zip(a, c, strict=True))


def test_clutter_of_eight_settles_on_the_table():
    with Sim() as sim:
        scene = build_scene(sim, np.random.default_rng(11), SceneConfig("clutter", n_objects=8))
        assert len(scene.objects) == 8
        for o in scene.objects:
            lo, hi = sim.aabb(o.name)
            assert lo[2] > -0.01
            for axis in (0, 1):
                assert TABLE_CENTER[axis] - TABLE_HALF[axis] < lo[axis]
                assert hi[axis] < TABLE_CENTER[axis] + TABLE_HALF[axis]
            lin, ang = sim.velocity(o.name)
            assert np.linalg.norm(lin) < 0.01 and np.linalg.norm(ang) < 0.1


@pytest.mark.parametrize("arrangement", ["on_top", "covered"])
def test_stacked_arrangements(arrangement: str):
    with Sim() as sim:
        config = SceneConfig("multi", target="pliers", arrangement=arrangement)
        scene = build_scene(sim, np.random.default_rng(5), config)
        assert len(scene.objects) == 5 and scene.target is not None
        lower, upper = scene.objects[0], scene.objects[1]
        assert sim.contacts(upper.name, lower.name)
        target_is_upper = arrangement == "on_top"
        assert (upper if target_is_upper else lower).category == "pliers"


def test_bad_configs_are_clear_errors():
    with pytest.raises(SceneError, match="unknown scene kind"):
        SceneConfig("crowd")
    with pytest.raises(ObjectError, match="unknown object category"):
        SceneConfig("single", target="spaceship")
    with pytest.raises(SceneError, match="needs a target"):
        SceneConfig("multi", arrangement="covered")
    with pytest.raises(SceneError, match="one object"):
        SceneConfig("single", objects=("apple", "banana"))


def test_accept_resamples_refused_layouts():
    seen = []

    def accept(scene):
        seen.append(scene.attempts)
        return "try again" if len(seen) < 3 else None

    with Sim() as sim:
        scene = build_scene(sim, np.random.default_rng(0), SceneConfig("single", target="apple"),
                            accept=accept)
        assert scene.attempts == 3 and seen == [1, 2, 3]
        assert len([n for n in sim.names if n.startswith("obj")]) == 1  # refused ones removed
    with Sim() as sim, pytest.raises(SceneError, match="never"):
        build_scene(sim, np.random.default_rng(0), SceneConfig("single", target="apple"),
                    max_attempts=2, accept=lambda scene: "never")


def test_demo_scenes_keep_a_covered_target_graspable():
    from demo.session import DemoSession

    # the first covered `multi` trial: before the check, its apple showed no visible grasp
    config = SceneConfig("multi", objects=("apple", "mobile phone", "cup", "bottle",
                                           "screwdriver"), target="apple", split="unseen",
                         arrangement="covered")
    with DemoSession(config, seed=100901, report=None) as session:
        target = session.scene.target
        gts = session.ground_truth(session.capture())
        assert gts[target.name], "the covered apple shows a visible grasp"
