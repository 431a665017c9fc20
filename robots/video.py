"""MP4 recording of the simulation from a fixed side view, one frame every few steps.

    with VideoRecorder(sim, "out/trial.mp4"):
        ...  # anything that calls sim.step()

The recorder hooks ``Sim.step`` (``Sim.add_step_hook``) and renders with the
same headless TinyRenderer as the top-down camera, so it works in DIRECT mode
and records what happened in simulated time (``fps`` frames per simulated
second), whatever the wall clock did. Frames are written by OpenCV's
VideoWriter (``mp4v``, shipped in opencv-python-headless); a writer that cannot
open is a ``VideoError``, not a silent empty file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from robots.camera import perspective
from robots.sim import TIMESTEP, Sim


class VideoError(RuntimeError):
    """The video could not be written (codec, path)."""


@dataclass(frozen=True)
class VideoConfig:
    """Side view of the table, the arm and the handover pose; frames per simulated second."""

    width: int = 480
    height: int = 360
    fps: int = 30
    eye: tuple[float, float, float] = (1.45, -0.95, 0.95)
    target: tuple[float, float, float] = (0.35, -0.2, 0.2)
    fov_deg: float = 50.0
    near: float = 0.05
    far: float = 5.0

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16 or self.width % 2 or self.height % 2:
            raise ValueError(f"video size must be even and >= 16 px, got "
                             f"{self.width}x{self.height}")
        if not 1 <= self.fps <= round(1.0 / TIMESTEP):
            raise ValueError(f"fps must be in [1, {round(1.0 / TIMESTEP)}], got {self.fps}")


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """4x4 OpenGL world-to-eye matrix looking from ``eye`` at ``target`` (world z up)."""
    eye, target, up = np.asarray(eye, float), np.asarray(target, float), np.array([0, 0, 1.0])
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9:
        raise ValueError("the view direction is parallel to 'up'")
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    V = np.eye(4)
    V[0, :3], V[1, :3], V[2, :3] = s, u, -f
    V[:3, 3] = -V[:3, :3] @ eye
    return V


class VideoRecorder:
    """Writes an MP4 of ``sim`` while it is open (a context manager)."""

    def __init__(self, sim: Sim, path: str | Path, config: VideoConfig | None = None) -> None:
        self.sim, self.path = sim, Path(path)
        self.config = c = config or VideoConfig()
        self.every = max(1, round(1.0 / (c.fps * TIMESTEP)))  # steps per frame
        self._view = look_at(np.array(c.eye), np.array(c.target))
        self._proj = perspective(c.fov_deg, c.width / c.height, c.near, c.far)
        self._writer: cv2.VideoWriter | None = None
        self._count = 0
        self.frames = 0

    def __enter__(self) -> VideoRecorder:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def open(self) -> None:
        c = self.config
        self.path.parent.mkdir(parents=True, exist_ok=True)
        writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), float(c.fps),
                                 (c.width, c.height))
        if not writer.isOpened():
            raise VideoError(f"cannot write an MP4 video to {self.path} (OpenCV's mp4v "
                             "writer did not open)")
        self._writer = writer
        self.frame()
        self.sim.add_step_hook(self._on_step)

    def _on_step(self) -> None:
        self._count += 1
        if self._count % self.every == 0:
            self.frame()

    def frame(self) -> None:
        """Render and write one frame now."""
        if self._writer is None:
            raise VideoError("the recorder is not open")
        c = self.config
        rgb, _, _ = self.sim.render(c.width, c.height, self._view, self._proj)
        self._writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        """Stop recording and finish the file (idempotent)."""
        self.sim.remove_step_hook(self._on_step)
        if self._writer is not None:
            self._writer.release()
            self._writer = None


def read_frames(path: str | Path) -> list[np.ndarray]:
    """The frames of a video as RGB uint8 [H, W, 3] (for tests and pictures)."""
    cap = cv2.VideoCapture(str(path))
    frames = []
    try:
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    finally:
        cap.release()
    return frames


def contact_sheet(frames: list[np.ndarray], n: int = 6, columns: int = 3) -> np.ndarray:
    """``n`` evenly spaced frames (first and last included) tiled ``columns`` wide, RGB."""
    if not frames:
        raise VideoError("no frames to tile")
    n = max(1, min(n, len(frames)))
    picks = [frames[round(i * (len(frames) - 1) / max(1, n - 1))] for i in range(n)]
    h, w = picks[0].shape[:2]
    rows = -(-n // columns)
    sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
    for i, f in enumerate(picks):
        r, c = divmod(i, columns)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = f
    return sheet
