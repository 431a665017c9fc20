"""The top-down camera over the workspace in front of the Panda.

Image convention (docs/design.md): pixels (u, v) with u = x to the right and v = y
down, continuous coordinates where pixel (i, j) covers [i, i+1) x [j, j+1).
The camera looks straight down; the top of the image points away from the
robot (world +x) and the image's right is world -y, so the robot stands at
the bottom of the picture.

Intrinsics and pose are data (``CameraConfig``); the pinhole model here and
the OpenGL matrices given to the renderer are derived from the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robots.sim import Sim

# Columns: camera x (image right), y (image down), z (optical axis) in world.
_WORLD_R_CAM = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]).T


@dataclass(frozen=True)
class CameraConfig:
    """A downward pinhole camera.

    target: the world point under the image centre [m]; height: camera
    height above it [m]; fov_deg: vertical (= horizontal, square pixels)
    field of view [deg]; near/far: clipping planes [m].
    """

    width: int = 320
    height: int = 320
    fov_deg: float = 40.0
    target: tuple[float, float, float] = (0.5, 0.0, 0.0)
    distance: float = 0.75
    near: float = 0.05
    far: float = 2.0

    @property
    def fy(self) -> float:
        return 0.5 * self.height / np.tan(np.radians(self.fov_deg) / 2.0)

    @property
    def fx(self) -> float:
        return self.fy  # square pixels

    @property
    def cx(self) -> float:
        return 0.5 * self.width

    @property
    def cy(self) -> float:
        return 0.5 * self.height

    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsics matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def eye(self) -> np.ndarray:
        """Camera centre in the world [m]."""
        return np.asarray(self.target, dtype=float) + np.array([0.0, 0.0, self.distance])

    @property
    def world_R_cam(self) -> np.ndarray:
        return _WORLD_R_CAM

    def metres_per_pixel(self, z: float = 0.0) -> float:
        """Pixel size on a horizontal plane at world height ``z`` [m/px]."""
        return (self.eye[2] - z) / self.fx

    def heights(self, depth: np.ndarray) -> np.ndarray:
        """Height [m] above the world plane z = 0 of every pixel of a depth image [H, W]
        (the camera looks straight down: depth along the axis is eye height - z)."""
        return (self.eye[2] - np.asarray(depth, np.float64)).astype(np.float32)


@dataclass(frozen=True)
class Frame:
    """One capture: RGB uint8 [H, W, 3], depth [H, W] in metres along the optical
    axis, segmentation [H, W] of pybullet body ids (-1 = background)."""

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray
    config: CameraConfig = field(repr=False)


def perspective(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """4x4 OpenGL projection matrix (vertical field of view ``fov_deg``, width / height)."""
    f = 1.0 / np.tan(np.radians(fov_deg) / 2.0)
    return np.array([[f / aspect, 0.0, 0.0, 0.0], [0.0, f, 0.0, 0.0],
                     [0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)],
                     [0.0, 0.0, -1.0, 0.0]])


class Camera:
    """Renders top-down frames and maps pixels to world points and back."""

    def __init__(self, config: CameraConfig | None = None) -> None:
        self.config = config or CameraConfig()

    # ------------------------------------------------------------ matrices
    def view_matrix(self) -> np.ndarray:
        """4x4 OpenGL world-to-eye matrix (eye x right, y up, z backwards)."""
        gl_R_cam = np.diag([1.0, -1.0, -1.0])
        R = gl_R_cam @ _WORLD_R_CAM.T  # world -> gl eye
        V = np.eye(4)
        V[:3, :3] = R
        V[:3, 3] = -R @ self.config.eye
        return V

    def projection_matrix(self) -> np.ndarray:
        c = self.config
        return perspective(c.fov_deg, c.width / c.height, c.near, c.far)

    # ------------------------------------------------------------ capture
    def capture(self, sim: Sim) -> Frame:
        c = self.config
        rgb, zbuf, seg = sim.render(c.width, c.height, self.view_matrix(), self.projection_matrix())
        depth = c.far * c.near / (c.far - (c.far - c.near) * zbuf.astype(np.float64))
        return Frame(rgb=rgb, depth=depth.astype(np.float32), seg=seg, config=c)

    # ------------------------------------------------------------ geometry
    def pixel_to_world(self, u: float | np.ndarray, v: float | np.ndarray,
                       depth: float | np.ndarray) -> np.ndarray:
        """World point(s) [m] of pixel(s) (u, v) seen at ``depth`` [m] along the axis.

        Returns [..., 3].
        """
        c = self.config
        u, v, d = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float),
                                      np.asarray(depth, float))
        p_cam = np.stack([(u - c.cx) / c.fx * d, (v - c.cy) / c.fy * d, d], axis=-1)
        return p_cam @ _WORLD_R_CAM.T + c.eye

    def pixel_to_plane(self, u: float | np.ndarray, v: float | np.ndarray,
                       z: float = 0.0) -> np.ndarray:
        """World point(s) where the ray of pixel (u, v) meets the plane at height ``z``."""
        return self.pixel_to_world(u, v, self.config.eye[2] - z)

    def world_to_pixel(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (u, v) and depth [m] of world point(s) [..., 3]."""
        c = self.config
        p_cam = (np.asarray(points, float) - c.eye) @ _WORLD_R_CAM
        d = p_cam[..., 2]
        uv = np.stack([c.fx * p_cam[..., 0] / d + c.cx, c.fy * p_cam[..., 1] / d + c.cy], axis=-1)
        return uv, d

    def world_yaw_to_image_theta(self, yaw: float) -> float:
        """Image angle [deg] in [-90, 90) of a horizontal world direction at ``yaw`` [rad].

        Image x = world -y and image y = world -x, so a world direction
        (cos yaw, sin yaw) appears as (-sin yaw, -cos yaw) in the image.
        """
        d = np.array([np.cos(yaw), np.sin(yaw), 0.0]) @ _WORLD_R_CAM
        return wrap_theta(np.degrees(np.arctan2(d[1], d[0])))

    def image_theta_to_world_yaw(self, theta_deg: float) -> float:
        """World yaw [rad] of the horizontal direction drawn at image angle ``theta``."""
        t = np.radians(theta_deg)
        d = _WORLD_R_CAM @ np.array([np.cos(t), np.sin(t), 0.0])
        return float(np.arctan2(d[1], d[0]))


def wrap_theta(theta_deg: float) -> float:
    """Wrap an undirected line angle to [-90, 90) degrees."""
    return float((theta_deg + 90.0) % 180.0 - 90.0)
