"""Looks from outside the categories' palettes: textures and colours for training variety.

A category's generator draws its colours from its own palette, so a network trained
on those alone ties the category to them and misses the same shape printed,
photographed or painted otherwise (a soda can, a cereal box). ``random_look`` draws
what a body may look like instead, ``paint`` gives it that look in the simulation
(``robots.sim.Sim.paint``: only the look changes):

- a procedural texture (stripes, checks, blotches, a gradient, or a printed label:
  bands, a logo disc and random words in random colours);
- a crop of a photograph or texture that installs with the project's packages
  (matplotlib's and pybullet_data's images; ``PHOTOS``), turned in hue;
- one colour drawn uniformly in hue, saturation and value;
- or the body as its generator made it.

Photos are split like instances: ``split="train"`` draws from ``PHOTOS["train"]``,
``"test"`` from ``PHOTOS["test"]``, so a held-out texture is never trained on.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cv2
import matplotlib
import numpy as np
import pybullet_data

from robots.sim import Sim

SIZE = 128  # [px] texture side
LOOK_P = {"procedural": 0.3, "photo": 0.15, "colour": 0.35, "own": 0.2}
_MPL = Path(matplotlib.get_data_path()) / "sample_data"
_PB = Path(pybullet_data.getDataPath())
PHOTOS = {
    "train": (_MPL / "Minduka_Present_Blue_Pack.png", _MPL / "logo2.png", _PB / "tex256.png",
              _PB / "duckCM.png", _PB / "uvmap.png", _PB / "jenga/jenga.png",
              _PB / "table/table.png", _PB / "tray/tray.jpg", _PB / "laikago/laikago_tex.jpg"),
    "test": (_MPL / "grace_hopper.jpg", _PB / "domino/domino.jpg",
             _PB / "checker_grid.jpg", _PB / "quadruped/t-motor.jpg"),
}
LETTERS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"


def _colour(rng: np.random.Generator) -> tuple[int, int, int]:
    """An RGB colour uniform in hue, saturation and value (value at least 0.15)."""
    hsv = np.uint8([[[rng.integers(0, 180), rng.integers(0, 256), rng.integers(40, 256)]]])
    return tuple(int(v) for v in cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0])


def procedural(rng: np.random.Generator) -> np.ndarray:
    """A procedural texture, RGB uint8 [SIZE, SIZE, 3]."""
    kind = int(rng.integers(5))
    a, b = np.array(_colour(rng), np.float32), np.array(_colour(rng), np.float32)
    yy, xx = np.mgrid[0:SIZE, 0:SIZE].astype(np.float32) / SIZE
    if kind == 0:  # stripes
        angle = rng.uniform(0, np.pi)
        freq = rng.uniform(2, 12)
        t = (np.sin(2 * np.pi * freq * (xx * np.cos(angle) + yy * np.sin(angle))) > 0)
        img = np.where(t[..., None], a, b)
    elif kind == 1:  # checks
        n = int(rng.integers(2, 10))
        t = ((xx * n).astype(int) + (yy * n).astype(int)) % 2 == 0
        img = np.where(t[..., None], a, b)
    elif kind == 2:  # blotches
        noise = rng.random((SIZE // 8, SIZE // 8)).astype(np.float32)
        t = cv2.resize(noise, (SIZE, SIZE), interpolation=cv2.INTER_CUBIC)[..., None]
        img = a * t + b * (1 - t)
    elif kind == 3:  # gradient
        angle = rng.uniform(0, 2 * np.pi)
        t = np.clip((xx - 0.5) * np.cos(angle) + (yy - 0.5) * np.sin(angle) + 0.5, 0, 1)[..., None]
        img = a * t + b * (1 - t)
    else:
        return label(rng)
    return np.clip(img, 0, 255).astype(np.uint8)


def label(rng: np.random.Generator) -> np.ndarray:
    """A printed label: a background, bands, a disc and two or three random words."""
    img = np.full((SIZE, SIZE, 3), _colour(rng), np.uint8)
    for _ in range(int(rng.integers(0, 3))):
        y0 = int(rng.integers(0, SIZE - 10))
        cv2.rectangle(img, (0, y0), (SIZE - 1, y0 + int(rng.integers(6, 30))), _colour(rng), -1)
    if rng.random() < 0.5:
        centre = (int(rng.integers(20, SIZE - 20)), int(rng.integers(20, SIZE - 20)))
        cv2.circle(img, centre, int(rng.integers(8, 30)), _colour(rng), -1)
    for _ in range(int(rng.integers(2, 4))):
        word = "".join(LETTERS[int(i)] for i in rng.integers(len(LETTERS), size=rng.integers(3, 8)))
        org = (int(rng.integers(0, SIZE // 3)), int(rng.integers(18, SIZE - 4)))
        cv2.putText(img, word, org, int(rng.choice([0, 1, 2, 3, 4])), rng.uniform(0.4, 1.1),
                    _colour(rng), int(rng.integers(1, 3)))
    return img


@lru_cache(maxsize=32)
def _photo(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise FileNotFoundError(f"texture {path} could not be read")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def photo(rng: np.random.Generator, split: str = "train") -> np.ndarray:
    """A random crop of one of the split's photos, turned in hue, [SIZE, SIZE, 3]."""
    paths = [p for p in PHOTOS[split] if p.is_file()]
    if not paths:
        return procedural(rng)
    img = _photo(paths[int(rng.integers(len(paths)))])
    h, w = img.shape[:2]
    side = int(rng.uniform(0.3, 1.0) * min(h, w))
    y, x = int(rng.integers(0, h - side + 1)), int(rng.integers(0, w - side + 1))
    crop = cv2.resize(img[y:y + side, x:x + side], (SIZE, SIZE), interpolation=cv2.INTER_AREA)
    hsv = cv2.cvtColor(crop, cv2.COLOR_RGB2HSV)
    hsv[..., 0] = (hsv[..., 0].astype(int) + int(rng.integers(0, 180))) % 180
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


def random_look(rng: np.random.Generator, split: str = "train"
                ) -> tuple[str, np.ndarray | None, tuple[float, float, float, float] | None]:
    """What a body looks like: (kind, texture or None, rgba or None); kind "own" leaves
    it as its generator made it."""
    kinds = list(LOOK_P)
    kind = kinds[int(rng.choice(len(kinds), p=list(LOOK_P.values())))]
    if kind == "own":
        return kind, None, None
    if kind == "colour":
        return kind, None, (*(c / 255 for c in _colour(rng)), 1.0)
    texture = procedural(rng) if kind == "procedural" else photo(rng, split)
    tint = 1.0 - rng.uniform(0.0, 0.3, size=3)  # white, or nearly: the texture shows
    return kind, texture, (*(float(t) for t in tint), 1.0)


def random_light(rng: np.random.Generator) -> tuple[float, float, float]:
    """A direction towards the light, within about 50 degrees of straight above."""
    tilt, turn = rng.uniform(0.0, np.radians(50)), rng.uniform(-np.pi, np.pi)
    return (float(np.sin(tilt) * np.cos(turn)), float(np.sin(tilt) * np.sin(turn)),
            float(np.cos(tilt)))


def paint(sim: Sim, name: str, rng: np.random.Generator, split: str = "train") -> str:
    """Give body ``name`` a random look (``random_look``); the kind it got."""
    kind, texture, rgba = random_look(rng, split)
    if kind != "own":
        sim.paint(name, texture, rgba)
    return kind
