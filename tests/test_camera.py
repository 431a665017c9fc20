import numpy as np
import pytest

from robots.camera import Camera, CameraConfig
from robots.sim import Shape


def test_pixel_world_pixel_round_trip(camera: Camera):
    rng = np.random.default_rng(1)
    uv = rng.uniform(0, 320, size=(200, 2))
    world = camera.pixel_to_plane(uv[:, 0], uv[:, 1], z=0.0)
    back, _ = camera.world_to_pixel(world)
    assert np.abs(back - uv).max() < 1.0
    assert np.allclose(world[:, 2], 0.0)


def test_world_pixel_world_round_trip_on_table(camera: Camera):
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(0.3, 0.7, 200), rng.uniform(-0.2, 0.2, 200), np.zeros(200)])
    uv, depth = camera.world_to_pixel(pts)
    back = camera.pixel_to_world(uv[:, 0], uv[:, 1], depth)
    assert np.abs(back - pts).max() < 0.002


def test_render_matches_projection(sim, camera: Camera):
    sim.add_box("table", (0.4, 0.4, 0.02), (0.5, 0.0, -0.02))
    sim.add_compound("marker", [Shape("box", (0.01, 0.01, 0.0005))], mass=0.0,
                     pos=(0.62, 0.09, 0.0005))
    frame = camera.capture(sim)
    ys, xs = np.nonzero(frame.seg == sim.body_id("marker"))
    (u, v), d = camera.world_to_pixel(np.array([0.62, 0.09, 0.001]))
    assert abs(xs.mean() + 0.5 - u) < 1.0 and abs(ys.mean() + 0.5 - v) < 1.0
    assert frame.depth[int(v), int(u)] == pytest.approx(d, abs=0.003)
    assert frame.depth[2, 2] == pytest.approx(camera.config.distance, abs=0.003)  # table
    assert frame.rgb.shape == (320, 320, 3) and frame.rgb.dtype == np.uint8


def test_image_orientation_convention(camera: Camera):
    # the robot (world -x) is at the bottom of the image; world -y is to the right
    (u0, v0), _ = camera.world_to_pixel(np.array([0.5, 0.0, 0.0]))
    (u1, v1), _ = camera.world_to_pixel(np.array([0.4, 0.0, 0.0]))
    (u2, v2), _ = camera.world_to_pixel(np.array([0.5, -0.1, 0.0]))
    assert v1 > v0 and u2 > u0
    for yaw in np.linspace(-3, 3, 13):
        theta = camera.world_yaw_to_image_theta(yaw)
        back = camera.image_theta_to_world_yaw(theta)
        assert np.isclose(np.sin(2 * (back - yaw)), 0.0, atol=1e-9)  # equal mod pi


def test_intrinsics_are_data():
    c = CameraConfig(width=640, height=480, fov_deg=50.0)
    assert c.K[0, 2] == 320 and c.K[1, 2] == 240 and c.fx == c.fy


def test_connecting_prints_nothing_on_stdout(capfd):
    from robots.sim import Sim

    print("before")
    with Sim():
        pass
    assert capfd.readouterr().out == "before\n"
