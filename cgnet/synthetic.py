"""Tiny synthetic scenes for tests and ``cgnet.train --tiny`` (numpy + OpenCV, no simulation).

Each scene: 2-3 coloured bars on a grey, noisy table, each with three grasps
across it (the jaws closing across the bar), and per bar one command naming
its colour plus one no-target command naming a colour that is absent. Items
follow the dataset contract (``cgnet.data.dataset.CommandGraspDataset``);
``write_synthetic_dataset`` writes them in the on-disk layout of
``cgnet.data.records`` so the dataset classes and the CLIs read them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from cgnet.data.records import VOCAB, image_path, mask_path, scene_id, write_index
from cgnet.vocab import Vocabulary
from objects.grasps import rect_corners, wrap_theta

COLOURS = {"red": (220, 40, 40), "green": (40, 180, 60), "blue": (40, 70, 220),
           "yellow": (230, 210, 40), "purple": (150, 60, 190), "orange": (240, 140, 30)}
TEMPLATE = "pass me the {} bar"


@dataclass(frozen=True)
class SyntheticScene:
    """RGB uint8 [S, S, 3], mask uint8 [S, S] (0 = table, i + 1 = bar i), grasps [N, 5]
    (x, y, theta, w, h) px, owner [N], the bars' colour names and one absent colour."""

    image: np.ndarray
    mask: np.ndarray
    grasps: np.ndarray
    owner: np.ndarray
    names: list[str]
    absent: str

    @property
    def texts(self) -> list[str]:
        """One command per bar, then the no-target command."""
        return [TEMPLATE.format(n) for n in [*self.names, self.absent]]

    @property
    def targets(self) -> list[int]:
        return [*range(len(self.names)), -1]


def synthetic_vocabulary() -> Vocabulary:
    """Every word the synthetic commands use."""
    return Vocabulary.from_texts(TEMPLATE.format(c) for c in COLOURS)


def draw_scene(rng: np.random.Generator, size: int = 128, n_objects: int = 2) -> SyntheticScene:
    """Bars of length 0.42 ``size`` and width 0.1 ``size`` at random separated places and
    angles; grasps at -0.3, 0, 0.3 of the length, w = 1.9 and h = 0.8 bar widths."""
    names = [str(n) for n in rng.choice(list(COLOURS), size=n_objects + 1, replace=False)]
    image = np.full((size, size, 3), 128.0) + rng.normal(0, 6, (size, size, 3))
    image = np.clip(image, 0, 255).astype(np.uint8)
    mask = np.zeros((size, size), np.uint8)
    length, thick = 0.42 * size, 0.1 * size
    centres: list[np.ndarray] = []
    grasps, owner = [], []
    for i, name in enumerate(names[:n_objects]):
        for _ in range(200):  # rejection sampling for separated bars
            c = rng.uniform(0.3 * size, 0.7 * size, 2) + rng.uniform(-0.15, 0.15, 2) * size
            if all(np.linalg.norm(c - o) > 0.45 * size for o in centres):
                break
        centres.append(c)
        phi = float(rng.uniform(-90, 90))
        poly = [np.round(rect_corners([c[0], c[1], phi, length, thick])).astype(np.int32)]
        cv2.fillPoly(image, poly, COLOURS[name], cv2.LINE_AA)
        cv2.fillPoly(mask, poly, i + 1)
        axis = np.array([np.cos(np.radians(phi)), np.sin(np.radians(phi))])
        for t in (-0.3, 0.0, 0.3):
            x, y = c + t * length * axis
            grasps.append([x, y, wrap_theta(phi + 90.0), 1.9 * thick, 0.8 * thick])
            owner.append(i)
    return SyntheticScene(image, mask, np.asarray(grasps, np.float64).reshape(-1, 5),
                          np.asarray(owner, np.int64), names[:n_objects], names[-1])


def scene_item(scene: SyntheticScene, vocab: Vocabulary, sid: str = "synthetic") -> dict:
    """The dataset item of a scene (``CommandGraspDataset``'s format, with its "mask") plus
    "category" [M]: each bar's colour index in ``COLOURS``."""
    ids, lengths = vocab.encode_batch(scene.texts)
    return {
        "image": torch.from_numpy(np.ascontiguousarray(scene.image.transpose(2, 0, 1))),
        "grasps": torch.from_numpy(scene.grasps.astype(np.float32)),
        "owner": torch.from_numpy(scene.owner),
        "commands": torch.from_numpy(ids),
        "lengths": torch.from_numpy(lengths),
        "target": torch.tensor(scene.targets, dtype=torch.int64),
        "texts": scene.texts,
        "scene_id": sid,
        "mask": torch.from_numpy(np.ascontiguousarray(scene.mask)),
        "category": torch.tensor([list(COLOURS).index(n) for n in scene.names]),
    }


def synthetic_scenes(n: int, seed: int = 0, size: int = 128, n_objects: int = 2) -> list[dict]:
    """``n`` scene items drawn from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    vocab = synthetic_vocabulary()
    return [scene_item(draw_scene(rng, size, n_objects), vocab, f"synthetic_{i:05d}")
            for i in range(n)]


def write_synthetic_dataset(root: str | Path, n_train: int, n_test: int, seed: int = 0,
                            size: int = 128, n_objects: int = 2) -> Path:
    """A dataset directory (index.jsonl, vocab.json, PNGs) of synthetic scenes."""
    root = Path(root)
    rng = np.random.default_rng(seed)
    records = []
    for split, n in (("train", n_train), ("test", n_test)):
        (root / split).mkdir(parents=True, exist_ok=True)
        for i in range(n):
            s = draw_scene(rng, size, n_objects)
            cv2.imwrite(str(root / image_path(split, i)), cv2.cvtColor(s.image,
                                                                       cv2.COLOR_RGB2BGR))
            cv2.imwrite(str(root / mask_path(split, i)), s.mask)
            samples = [{"text": t, "target": k, "category": f"{c} bar", "alias": f"{c} bar",
                        "template_id": "synthetic"}
                       for t, k, c in zip(s.texts, s.targets, [*s.names, s.absent],
                                          strict=True)]
            records.append({"scene_id": scene_id(split, i), "split": split, "index": i,
                            "image": image_path(split, i), "mask": mask_path(split, i),
                            "width": size, "height": size, "grasps": s.grasps.tolist(),
                            "objects": [{"name": f"bar_{k}", "category": f"{c} bar",
                                         "color": c} for k, c in enumerate(s.names)],
                            "owner": s.owner.tolist(), "samples": samples})
    write_index(root, records)
    (root / VOCAB).write_text(json.dumps(synthetic_vocabulary().to_dict()))
    return root
