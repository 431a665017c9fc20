import numpy as np

from objects.ground_truth import project_annotation, project_object, supports_of
from objects.model import Body, GraspAnnotation, box
from objects.scene import add_table
from robots.camera import Camera

BAR = Body(
    shapes=(box((0.08, 0.012, 0.012), (0.0, 0.0, 0.012), (0.8, 0.1, 0.1, 1.0)),),
    grasps=(
        GraspAnnotation((-0.06, 0.0, 0.012), np.pi / 2, 0.024, 0.02),
        GraspAnnotation((0.06, 0.0, 0.012), np.pi / 2, 0.024, 0.02),
    ),
    mass=0.1,
)


def _bar_scene(sim, cover: bool):
    add_table(sim)
    sim.add_compound("bar", BAR.shapes, BAR.mass, pos=(0.5, 0.0, 0.0))
    if cover:  # a slab resting over the bar's +x end
        sim.add_box("slab", (0.03, 0.04, 0.004), (0.56, 0.0, 0.028), mass=0.0)


def test_uncovered_grasps_are_visible(sim, camera: Camera):
    _bar_scene(sim, cover=False)
    frame = camera.capture(sim)
    proj = project_object(sim, camera, frame, "bar", BAR.grasps)
    assert [p.visible for p in proj] == [True, True]
    for p in proj:  # the rectangle sits on the bar, across it
        u, v = int(p.grasp.x), int(p.grasp.y)
        assert frame.seg[v, u] == sim.body_id("bar")
        (bu, bv), _ = camera.world_to_pixel(np.array([0.5, 0.0, 0.012]))
        axis = np.array([np.cos(np.radians(p.grasp.theta)), np.sin(np.radians(p.grasp.theta))])
        along_bar = np.array([p.grasp.x - bu, p.grasp.y - bv])
        assert abs(axis @ along_bar) / np.linalg.norm(along_bar) < 0.05  # closing across the bar


def test_grasp_on_a_covered_part_is_dropped(sim, camera: Camera):
    _bar_scene(sim, cover=True)
    frame = camera.capture(sim)
    proj = project_object(sim, camera, frame, "bar", BAR.grasps)
    assert proj[0].visible
    assert not proj[1].visible and proj[1].other_fraction > 0.5


def test_grasp_blocked_beside_by_a_taller_object_is_dropped(sim, camera: Camera):
    add_table(sim)
    sim.add_compound("bar", BAR.shapes, BAR.mass, pos=(0.5, 0.0, 0.0))
    # a tall block right beside the -x grasp, where a finger must go down
    sim.add_box("block", (0.01, 0.01, 0.03), (0.44, 0.032, 0.03), mass=0.0)
    frame = camera.capture(sim)
    proj = project_object(sim, camera, frame, "bar", BAR.grasps)
    assert not proj[0].visible and proj[0].blocked_fraction > 0.05
    assert proj[1].visible


def test_tipped_grasp_is_dropped(sim, camera: Camera):
    add_table(sim)
    # the bar stood on its end: closing directions are no longer horizontal for one axis
    q = (0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4))
    sim.add_compound("bar", BAR.shapes, BAR.mass, pos=(0.5, 0.0, 0.08), quat=q)
    frame = camera.capture(sim)
    tipped = GraspAnnotation((0.0, 0.0, 0.012), 0.0, 0.024, 0.02)  # along x -> now vertical
    (p,) = project_object(sim, camera, frame, "bar", (tipped,))
    assert not p.upright and not p.visible


THIN = Body(  # a 1 cm thin bar: on a support, its grasp centre is 5 mm above the support's top
    shapes=(box((0.08, 0.012, 0.005), (0.0, 0.0, 0.005), (0.8, 0.1, 0.1, 1.0)),),
    grasps=(
        GraspAnnotation((-0.06, 0.0, 0.005), np.pi / 2, 0.024, 0.02),
        GraspAnnotation((0.06, 0.0, 0.005), np.pi / 2, 0.024, 0.02),
    ),
    mass=0.1,
)
BOOK_RGBA = (0.2, 0.4, 0.7, 1.0)


def _thin_bar_on(sim, support_shapes) -> None:
    add_table(sim)
    sim.add_compound("book", support_shapes, 0.0, pos=(0.5, 0.0, 0.0))
    sim.add_compound("bar", THIN.shapes, THIN.mass, pos=(0.5, 0.0, 0.0101))
    sim.step(60)  # settled: resting on the book


def test_an_object_resting_on_another_keeps_its_grasps(sim, camera: Camera):
    _thin_bar_on(sim, (box((0.12, 0.07, 0.005), (0.0, 0.0, 0.005), BOOK_RGBA),))
    assert supports_of(sim, "bar") == {sim.body_id("book")}
    assert supports_of(sim, "book") == frozenset()  # the bar lies on it, not under it
    frame = camera.capture(sim)
    proj = project_object(sim, camera, frame, "bar", THIN.grasps)
    assert [p.visible for p in proj] == [True, True]
    # counted like any other object, the book under the fingers would block them
    pos, quat = sim.pose("bar")
    top = float(sim.aabb("bar")[1][2])
    as_obstacle = [project_annotation(camera, frame, sim.body_id("bar"), sim.body_id("table"),
                                      pos, quat, top, a) for a in THIN.grasps]
    assert not any(p.visible for p in as_obstacle)


def test_a_support_rising_beside_the_fingers_still_blocks(sim, camera: Camera):
    # the book has a post right beside the -x grasp, taller than the bar
    _thin_bar_on(sim, (box((0.12, 0.07, 0.005), (0.0, 0.0, 0.005), BOOK_RGBA),
                       box((0.01, 0.01, 0.02), (-0.06, 0.03, 0.02), BOOK_RGBA)))
    assert supports_of(sim, "bar") == {sim.body_id("book")}
    frame = camera.capture(sim)
    proj = project_object(sim, camera, frame, "bar", THIN.grasps)
    assert not proj[0].visible and proj[0].blocked_fraction > 0.05
    assert proj[1].visible
