"""Objects from mesh files (objects.meshes), their automatic grasp labels (objects.labeller)
and their place in scenes, trials, the demo and the data generator."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from objects.meshes import MeshError, load_dir, read_manifest
from objects.scene import SceneConfig, build_scene
from robots.sim import Shape, Sim

DATA = Path(__file__).parent / "data" / "objects"


def _manifest(tmp_path: Path, text: str) -> Path:
    shutil.copytree(DATA, tmp_path / "objs")
    (tmp_path / "objs" / "objects.toml").write_text(text)
    return tmp_path / "objs"


# ---------------------------------------------------------------- loading
def test_a_mesh_a_urdf_and_a_nameless_shape_load_with_verified_grasps(objects: dict) -> None:
    box, can, blob = objects["juice_box"], objects["spray_can"], objects["blob"]
    assert (box.category, can.category, blob.category) == ("box", "cans", "")
    assert len(box.poses[0].grasps) >= 2 and len(can.poses[0].grasps) >= 2
    assert can.mass == pytest.approx(0.2)  # from the URDF's inertial
    np.testing.assert_allclose(box.poses[0].extents, (0.044, 0.028, 0.09), atol=1e-3)  # mm -> m
    for obj in objects.values():
        for name in (obj.poses[0].visual, obj.poses[0].collision):
            assert Path(name).is_file()


def test_prepared_objects_come_from_the_cache_the_second_time(objects: dict, cache: Path) -> None:
    stamp = {p: p.stat().st_mtime_ns for p in cache.rglob("pose.json")}
    again = {o.name: o for o in load_dir(DATA, cache, report=None)}
    assert again == objects
    assert {p: p.stat().st_mtime_ns for p in cache.rglob("pose.json")} == stamp


def test_mesh_objects_settle_render_and_show_their_grasps(objects: dict) -> None:
    from objects.ground_truth import visible_grasps
    from robots.camera import Camera

    config = SceneConfig("clutter", n_objects=4, meshes=tuple(objects.values()))
    with Sim() as sim:
        scene = build_scene(sim, np.random.default_rng(2), config)
        frame = Camera().capture(sim)
        gt = visible_grasps(sim, Camera(), frame, scene)
        for o in scene.objects:
            assert (frame.seg == sim.body_id(o.name)).sum() > 50, o.name
        meshes = {o.mesh: o.name for o in scene.objects if o.mesh}
        assert set(meshes) == {"juice_box", "spray_can", "blob"}
        assert gt[meshes["juice_box"]] and gt[meshes["spray_can"]]


def test_scenes_with_mesh_objects_are_the_same_for_the_same_seed(objects: dict) -> None:
    config = SceneConfig("multi", target="box", meshes=(objects["juice_box"], objects["blob"]))
    poses = []
    for _ in range(2):
        with Sim() as sim:
            scene = build_scene(sim, np.random.default_rng(7), config)
            poses.append([(o.name, *np.round(sim.pose(o.name)[0], 6)) for o in scene.objects])
    assert poses[0] == poses[1]
    assert scene.target is not None and scene.target.mesh == "juice_box"


def test_the_oracle_hands_over_a_mesh_and_a_urdf_object(objects: dict) -> None:
    from demo.oracle import run_trial

    for name, target in (("juice_box", "box"), ("spray_can", "cans")):
        record = run_trial(target, scene="single", seed=0, report=None,
                           meshes=(objects[name],))
        assert record.outcome == "handed_over", (name, record.detail)
        assert record.meshes == (name,)


# ---------------------------------------------------------------- the labeller
def test_the_labeller_grasps_a_box_across_its_short_sides_only() -> None:
    from objects.labeller import label

    long_box = Shape("box", (0.06, 0.025, 0.03), (0.0, 0.0, 0.03), rgba=(0.8, 0.3, 0.2, 1.0))
    labels = label([long_box], mass=0.2)
    assert len(labels.grasps) >= 2
    for g in labels.grasps:  # closing along y (5 cm), never along x (12 cm > the hand)
        assert abs(np.cos(g.yaw)) < np.cos(np.radians(60)), np.degrees(g.yaw)
        assert g.opening == pytest.approx(0.05, abs=0.006)


# ---------------------------------------------------------------- manifest errors
@pytest.mark.parametrize("text, message", [
    ('[[object]]\nmesh = "nowhere.obj"\nmass = 0.1\n', "does not exist"),
    ('[[object]]\ncategory = "spaceship"\nmesh = "blob/blob.obj"\nmass = 0.1\n',
     "unknown object category"),
    ('[[object]]\nmesh = "blob/blob.obj"\nmass = 0.1\nscale = 0\n', "scale must be positive"),
    ('[[object]]\nmesh = "blob/blob.obj"\nmass = -1\n', "mass must be positive"),
    ('[[object]]\nmesh = "blob/blob.obj"\nmass = 0.1\ncolour = [1, 0, 0]\n', "unknown key"),
    ('[[object]]\nmesh = "blob/blob.obj"\nurdf = "spray_can/can.urdf"\n', "give one of"),
    ('[[object]]\nmesh = "blob/blob.obj"\nmass = 0.1\n[[object]]\nmesh = "blob/blob.obj"\n'
     'mass = 0.1\n', "used twice"),
    ('[[object]]\nmesh = "blob/blob.obj"\nmass = 0.1\nrest = [0, 0, 0]\n', "rest must be"),
    ("[[object]\n", "not valid TOML"),
    ('[[object]]\nmesh = "pkg:no_such_package_here/x.obj"\nmass = 0.1\n', "not installed"),
])
def test_manifest_errors_are_clear_messages(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(MeshError, match=message):
        read_manifest(_manifest(tmp_path, text))


def test_a_mesh_without_a_mass_weighs_what_its_bounding_box_holds() -> None:
    from objects.meshes import BOX_DENSITY, box_mass

    # the juice box's mesh is in millimetres: 44 x 28 x 90 mm at scale 0.001
    mass = box_mass(DATA / "juice_box" / "textured.obj", (0.001,) * 3)
    assert mass == pytest.approx(BOX_DENSITY * 0.044 * 0.028 * 0.09, rel=0.05)
    assert box_mass(DATA / "juice_box" / "textured.obj", (1.0,) * 3) == 1.0  # capped


def test_an_object_without_a_mass_gets_it_once_and_keeps_it_in_the_cache(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import objects.meshes as meshes

    d = _manifest(tmp_path, '[[object]]\nmesh = "blob/blob.obj"\ncolor = [0.5, 0.5, 0.5]\n')
    (blob,) = load_dir(d, tmp_path / "cache", report=None)
    assert blob.mass == pytest.approx(meshes.box_mass(d / "blob" / "blob.obj", (1.0,) * 3))
    monkeypatch.setattr(meshes, "box_mass", lambda *a: pytest.fail("the mesh read again"))
    (again,) = load_dir(d, tmp_path / "cache", report=None)
    assert again.mass == blob.mass


def _gso_layout(root: Path) -> Path:
    """The juice box laid out as Google Scanned Objects ship theirs: meshes/model.obj whose
    material maps ../materials/textures/texture.png."""
    (root / "meshes").mkdir(parents=True)
    (root / "materials" / "textures").mkdir(parents=True)
    obj = (DATA / "juice_box" / "textured.obj").read_text()
    (root / "meshes" / "model.obj").write_text(obj.replace("textured.mtl", "model.mtl"))
    (root / "meshes" / "model.mtl").write_text(
        "newmtl label\nKd 1 1 1\nmap_Kd ../materials/textures/texture.png\n")
    shutil.copy(DATA / "juice_box" / "texture.png", root / "materials" / "textures")
    return root / "meshes" / "model.obj"


def test_a_texture_outside_the_meshs_directory_is_read(tmp_path: Path) -> None:
    from objects.meshes import _load_mesh, materials

    mesh = _gso_layout(tmp_path / "juice")
    assert [m.name for m in materials(mesh)] == ["model.mtl", "texture.png"]
    assert _load_mesh(mesh, None).visual.material.image is not None  # not a white box


def test_a_material_whose_image_is_gone_is_a_clear_message(tmp_path: Path) -> None:
    _gso_layout(tmp_path / "objs" / "juice")
    (tmp_path / "objs" / "juice" / "materials" / "textures" / "texture.png").unlink()
    (tmp_path / "objs" / "objects.toml").write_text(
        '[[object]]\ncategory = "box"\nmesh = "juice/meshes/model.obj"\nscale = 0.001\n')
    with pytest.raises(MeshError, match="texture.png, which is not there"):
        load_dir(tmp_path / "objs", tmp_path / "cache", report=None)


_VISUAL = '<visual><geometry><mesh filename="{}"/></geometry></visual>'


@pytest.mark.parametrize(("links", "message"), [
    ('<link name="a">{v}</link><link name="b">{v}</link>', "only a URDF of one link"),
    ('<link name="a">{v}{v}</link>', "2 visual elements"),
    ('<link name="a"><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>',
     "no visual mesh"),
    ('<link name="a">' + _VISUAL.format("package://x/can.stl") + '</link>', "package://"),
])
def test_urdf_errors_are_clear_messages(tmp_path: Path, links: str, message: str) -> None:
    d = _manifest(tmp_path, '[[object]]\nurdf = "spray_can/x.urdf"\nmass = 0.1\n')
    (d / "spray_can" / "x.urdf").write_text(
        f'<robot name="x">{links.format(v=_VISUAL.format("can.stl"))}</robot>')
    with pytest.raises(MeshError, match=message):
        load_dir(d, tmp_path / "cache", report=None)


def test_a_directory_without_a_manifest_says_how_to_write_one(tmp_path: Path) -> None:
    with pytest.raises(MeshError, match="objects.toml"):
        read_manifest(tmp_path)


def test_a_wrong_scale_is_caught_before_any_labelling(tmp_path: Path) -> None:
    d = _manifest(tmp_path, '[[object]]\ncategory = "box"\nmesh = "juice_box/textured.obj"\n'
                            'mass = 0.2\n')  # millimetres read as metres
    with pytest.raises(MeshError, match="is the scale right"):
        load_dir(d, tmp_path / "cache", report=None)


def test_a_file_without_triangles_and_one_that_will_not_decompose(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    d = _manifest(tmp_path, '[[object]]\nmesh = "points.obj"\nmass = 0.1\n')
    (d / "points.obj").write_text("v 0 0 0\nv 0.05 0 0\nv 0 0.05 0.05\n")
    with pytest.raises(MeshError, match="no triangles|could not be read"):
        load_dir(d, tmp_path / "cache", report=None)
    import objects.meshes as meshes

    d = _manifest(tmp_path / "b", '[[object]]\nmesh = "blob/blob.obj"\nmass = 0.1\n')
    monkeypatch.setattr(meshes, "convex_decomposition", lambda src, dst: 0)
    with pytest.raises(MeshError, match="could not decompose"):
        load_dir(d, tmp_path / "cache", report=None)


def test_an_unwritable_cache_is_a_clear_message(tmp_path: Path) -> None:
    blocked = tmp_path / "file"
    blocked.write_text("not a directory")
    d = _manifest(tmp_path, '[[object]]\nmesh = "blob/blob.obj"\nmass = 0.1\n')
    with pytest.raises(MeshError, match="not writable"):
        load_dir(d, blocked, report=None)


# ---------------------------------------------------------------- where they are used
def test_trial_specs_name_mesh_objects_of_the_batch(objects: dict) -> None:
    from demo.experiments import SpecError, spec_from_dict

    spec = spec_from_dict({"text": "pass me the box", "meshes": ["juice_box"], "scene": "multi"},
                          meshes=objects)
    assert spec.scene_config().meshes == (objects["juice_box"],)
    assert spec.to_dict()["meshes"] == ["juice_box"]
    with pytest.raises(SpecError, match="unknown mesh object"):
        spec_from_dict({"text": "pass me the box", "meshes": ["teapot"]}, meshes=objects)
    with pytest.raises(SpecError, match="--object-dir"):
        spec_from_dict({"text": "pass me the box", "meshes": ["juice_box"]})


def test_demo_run_hands_over_a_users_mesh_object(tmp_path: Path, objects: dict,
                                                 cache: Path, monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture) -> None:
    from demo import run

    monkeypatch.setenv("CGNET_CACHE", str(cache))  # the objects prepared above
    out = tmp_path / "record.json"
    code = run.main(["--object-dir", str(DATA), "--text", "pass me the box", "--scene",
                     "single", "--oracle", "--json", str(out)])
    record = json.loads(out.read_text())
    assert code == 0 and record["outcome"] == "handed_over"
    assert record["meshes"] == ["juice_box"]
    assert "box (juice_box)" in capsys.readouterr().out


def test_a_bad_object_dir_is_refused_before_any_work(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    from demo import run

    with pytest.raises(SystemExit) as e:
        run.parse_args(["--object-dir", str(tmp_path), "--text", "pass me the box"])
    assert e.value.code == 2
    assert "objects.toml" in capsys.readouterr().err


def test_generated_scenes_hold_mesh_objects(tmp_path: Path, objects: dict) -> None:
    from cgnet.data.generate import generate

    meshes = [objects["blob"], objects["juice_box"]]
    generate(tmp_path / "d", 4, split="train", progress=False, meshes=meshes, mesh_share=1.0,
             seed=5)
    records = [json.loads(line) for line in (tmp_path / "d" / "journal.jsonl").open()]
    on_table = [o for r in records for o in r["objects"]]
    assert any(o.get("mesh") for o in on_table)
    for r in records:  # nameless shapes: never asked for
        nameless = [i for i, o in enumerate(r["objects"]) if not o["category"]]
        assert not [s for s in r["samples"] if s["target"] in nameless]
    meta = json.loads((tmp_path / "d" / "meta.json").read_text())
    assert meta["mesh_share"] == 1.0 and meta["meshes"] == ["blob", "juice_box"]


def test_the_novel_objects_benchmark_scores_every_setting(
        objects: dict, cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from benchmarks.novel_objects import robot, run

    monkeypatch.setenv("CGNET_CACHE", str(cache))  # the registered objects' views go here
    unannounced = run([objects["juice_box"]], [objects["blob"]], ["shipped"], range(1),
                      threads=1, register=False)["shipped"]
    assert set(unannounced["top_on_object"]) == {"alone", "clutter", "own"}
    assert unannounced["absent_trials"] == 1
    assert unannounced["per_object"]["juice_box"]["alone"] in ("0/1", "1/1")
    registered = run([objects["juice_box"]], [objects["blob"]], ["shipped"], range(1),
                     threads=1)["shipped"]  # registered: found, and nothing absent answered
    assert registered["per_object"]["juice_box"]["alone"] == "1/1"
    assert registered["per_object"]["juice_box"]["clutter"] == "1/1"
    assert registered["nameless_answered"] == 0
    trials = robot([objects["juice_box"]], [objects["blob"]], range(1), threads=1)
    assert set(trials["per_object"]["juice_box"]) == {"alone", "clutter"}


def test_the_novel_objects_benchmarks_on_top_scenes_put_the_mesh_on_another_object(
        objects: dict) -> None:
    from benchmarks.novel_objects import scenes

    jobs = [j for j in scenes([objects["juice_box"]], [objects["blob"]], range(2), on_top=True)
            if j[2] in ("on_top", "own_on_top")]
    assert [j[2] for j in jobs] == ["on_top", "own_on_top"] * 2
    for _, seed, setting, config in jobs:
        with Sim() as sim:
            scene = build_scene(sim, np.random.default_rng(seed), config)
            (box,) = [o for o in scene.objects if o.category == "box"]
            assert (box.mesh == "juice_box") == (setting == "on_top")
            below = [o for o in scene.objects if o is not box and sim.contacts(box.name, o.name)]
            assert below, f"{setting} seed {seed}: the box touches no other object"


def test_the_novel_objects_benchmark_leaves_out_an_object_the_hand_cannot_hold(
        objects: dict, cache: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture) -> None:
    from benchmarks.novel_objects import main

    monkeypatch.setenv("CGNET_CACHE", str(cache))
    box = DATA / "juice_box" / "textured.obj"
    (tmp_path / "objects.toml").write_text(
        f'[[object]]\nname = "juice_box"\ncategory = "box"\nmesh = "{box}"\n'
        'scale = 0.001\nmass = 0.25\n\n'  # as tests/data has it, and three times as large:
        f'[[object]]\nname = "crate"\ncategory = "box"\nmesh = "{box}"\n'
        'scale = 0.003\nmass = 0.5\n')
    assert main(["--objects-dir", str(tmp_path), "--seeds", "1", "--oracle-seeds", "0",
                 "--registered", "yes", "--threads", "1", "--json",
                 str(tmp_path / "out.json")]) == 0
    figures = json.loads((tmp_path / "out.json").read_text())
    assert figures["objects"] == ["juice_box"]
    assert "held it by fewer than" in figures["skipped"]["crate"]
    assert figures["cgnet"]["shipped"]["per_object"]["juice_box"]["alone"] == "1/1"
    assert "skipped:" in capsys.readouterr().err


def test_the_gallery_draws_a_mesh_object_with_its_labels(objects: dict) -> None:
    from objects.gallery import TILE, category_tile
    from robots.camera import Camera

    tile, n = category_tile("juice_box", 0, "train", Camera(), (objects["juice_box"],))
    assert n >= 2 and tile.shape[1] == TILE


def test_the_labeller_benchmark_compares_labels_and_runs_the_oracle_on_either() -> None:
    from benchmarks.labeller import agreement, oracle_trial
    from objects.labeller import label
    from objects.model import GraspAnnotation

    a = GraspAnnotation((0.0, 0.0, 0.02), 0.0, 0.04)
    near = GraspAnnotation((0.01, 0.0, 0.02), np.radians(10), 0.04)
    far = GraspAnnotation((0.05, 0.0, 0.02), 0.0, 0.04)
    assert agreement([a, far], [near]) == (0.5, 1.0)
    ok, inst = oracle_trial("box", 0)
    labels = label(inst.body.shapes, inst.body.mass, inst.body.friction, max_trials=4)
    assert ok and labels.grasps
    assert oracle_trial("box", 0, labels.grasps)[0]


def test_demo_run_puts_the_listed_objects_and_the_users_meshes_on_the_table(
        objects: dict) -> None:
    from demo import run

    args = run.parse_args(["--text", "pass me the box", "--objects", "apple,tape"])
    config = run.scene_config(args, ["box"], list(objects.values()))
    assert config.n_objects == 5  # apple, tape and the three mesh objects (one is the box)
    assert {m.name for m in config.meshes} == {"juice_box", "spray_can", "blob"}
    args = run.parse_args(["--text", "pass me the box"])
    assert run.scene_config(args, ["box"], [objects["blob"]]).n_objects == 6
