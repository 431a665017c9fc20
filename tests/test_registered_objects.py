"""Registered objects (objects.views): their looks learned from their meshes, found in
frames among the project's own objects, and CGNet's ``registered`` stage."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from objects.scene import SceneConfig, build_scene
from robots.camera import Camera
from robots.sim import Sim

DATA = Path(__file__).parent / "data" / "objects"


@pytest.fixture(scope="module")
def registry(objects: dict, cache: Path):
    from objects.views import Registry

    return Registry(list(objects.values()), cache=cache)


def _found(sim: Sim, frame, regions) -> dict[str, str]:
    """Scene body (the most pixels of each region) -> the registered object it was taken for."""
    out = {}
    for r in regions:
        ids, counts = np.unique(frame.seg[r.mask], return_counts=True)
        out[sim.name_of(int(ids[counts.argmax()]))] = r.name
    return out


def test_views_are_rendered_once_then_read_from_the_cache(objects: dict, registry,
                                                          cache: Path) -> None:
    from objects.views import Registry

    files = sorted((cache / "views").glob("*.npz"))
    assert len(files) == len(objects)
    stamps = [f.stat().st_mtime_ns for f in files]
    again = Registry(list(objects.values()), cache=cache)
    np.testing.assert_array_equal(again.views, registry.views)
    np.testing.assert_array_equal(again.poses, registry.poses)
    assert [f.stat().st_mtime_ns for f in files] == stamps


def test_registered_objects_are_found_and_the_projects_own_are_not(objects: dict,
                                                                   registry) -> None:
    """Scenes of the three test objects among parametric ones: no parametric object is
    ever taken for a registered one, and each registered one is found by its name
    wherever it stands apart."""
    found_right = 0
    for seed in range(4):
        config = SceneConfig("clutter", n_objects=6, meshes=tuple(objects.values()),
                             split="unseen")
        with Sim() as sim:
            scene = build_scene(sim, np.random.default_rng(seed), config)
            frame = Camera().capture(sim)
            found = _found(sim, frame, registry.recognise(frame))
            for o in scene.objects:
                if not o.mesh:
                    assert o.name not in found, (seed, o.category, found.get(o.name))
                elif o.name in found:
                    assert found[o.name] == o.mesh, (seed, o.mesh, found[o.name])
                    found_right += 1
    assert found_right >= 9  # of 12: objects that touch another make one region


def test_a_found_object_is_placed_and_its_verified_and_height_map_grasps_hand_it_over(
        objects: dict, registry) -> None:
    from demo.oracle import run_trial
    from objects.views import grasps_on, verified_grasps

    with Sim() as sim:
        config = SceneConfig("single", meshes=(objects["juice_box"],))
        scene = build_scene(sim, np.random.default_rng(0), config)
        frame = Camera().capture(sim)
        (region,) = registry.recognise(frame)
        labelled = verified_grasps(frame, region)
        shaped = grasps_on(frame, region.mask)
        true_pos, _ = sim.pose(scene.objects[0].name)
        seg = frame.seg == sim.body_id(scene.objects[0].name)
    assert region.name == "juice_box" and region.category == "box"
    _, pos, _ = region.pose
    assert np.linalg.norm(pos[:2] - true_pos[:2]) < 0.01
    assert len(labelled) >= 2 and len(shaped) >= 2
    for g in labelled + shaped:
        assert seg[int(g.y), int(g.x)]
    for grasp in (labelled[0], shaped[0]):
        record = run_trial("box", scene="single", seed=0, report=None,
                           meshes=(objects["juice_box"],), grasp=grasp)
        assert record.outcome == "handed_over", record.detail


def test_cgnets_registered_stage_finds_the_object_and_never_answers_a_nameless_one(
        objects: dict, registry) -> None:
    from demo.detectors import CGNET_STAGES, CGNetDetector
    from demo.session import DemoSession

    detector = CGNetDetector(threads=1)
    detector.registry = registry  # as register() builds it, from this module's cache
    config = SceneConfig("clutter", n_objects=5, meshes=(objects["juice_box"], objects["blob"]),
                         split="unseen")
    with DemoSession(config, 3, report=None) as session:
        frame = session.capture()
        names = {o.name: o for o in session.scene.objects}
        box = next(n for n, o in names.items() if o.mesh == "juice_box")
        blob = next(n for n, o in names.items() if o.mesh == "blob")
        detection = detector.detect(frame, "pass me the box", session)
        assert [s.name for s in detection.stages] == list(CGNET_STAGES)
        assert session.body_under(frame, detection.grasps[0]) == box
        assert detection.fields["registered"]["found"] == "juice_box"
        assert detection.fields["registered"]["labelled"] >= 1  # its verified labels first
        present = {o.category for o in names.values()}
        for category in ("pliers", "wrench", "banana", "mouse", "towel"):
            if category in present:
                continue
            for g in detector.detect(frame, f"pass me the {category}", session).grasps:
                assert session.body_under(frame, g) not in (blob, box), category
        record = session.serve("pass me the box", detector, target="box")
    assert record.outcome == "handed_over", record.detail
    assert record.extra["registered"]["found"] == "juice_box"


def test_without_registered_objects_the_stage_does_not_run(objects: dict) -> None:
    from demo.detectors import CGNetDetector

    detector = CGNetDetector(threads=1)
    detector.register([])
    assert detector.registry is None and detector.settings["registered_objects"] == []
    with Sim() as sim:
        build_scene(sim, np.random.default_rng(0), SceneConfig("single", target="box"))
        frame = Camera().capture(sim)
    assert "registered" not in [s.name for s in detector.detect(frame, "pass me the box").stages]


def test_demo_run_registers_the_users_objects_and_hands_one_over(
        tmp_path: Path, cache: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture) -> None:
    import json

    from demo import run

    monkeypatch.setenv("CGNET_CACHE", str(cache))  # prepared and rendered above
    out = tmp_path / "record.json"
    code = run.main(["--object-dir", str(DATA), "--text", "pass me the box", "--scene",
                     "single", "--json", str(out)])
    record = json.loads(out.read_text())
    assert code == 0 and record["outcome"] == "handed_over", record.get("detail")
    assert record["registered"]["found"] == "juice_box"
    assert "registered objects: found 'juice_box'" in capsys.readouterr().out


def test_a_batch_registers_its_mesh_objects(objects: dict, cache: Path, tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    from demo.trials import RunOptions, make_detector

    monkeypatch.setenv("CGNET_CACHE", str(cache))
    detector = make_detector(RunOptions(out=tmp_path, threads=1,
                                        registered=tuple(objects.values())))
    assert detector.settings["registered_objects"] == ["juice_box", "spray_can", "blob"]
    assert make_detector(RunOptions(out=tmp_path, threads=1)).settings[
        "registered_objects"] == []

