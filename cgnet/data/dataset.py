"""Torch datasets over a generated command-grasp dataset (see ``records.py``).

``CommandGraspDataset`` gives one item per SCENE with all its commands, so one
backbone pass can serve every command of the image::

    {"image": uint8 [3, H, W], "grasps": float32 [N, 5] (x, y, theta, w, h) every visible
     GT grasp, "owner": int64 [N] object index of each grasp, "commands": int64 [C, L]
     token ids padded with 0, "lengths": int64 [C], "target": int64 [C] object index or
     -1 (no target), "texts": list[str], "scene_id": str}

(+ "mask": uint8 [H, W], 0 = background, i + 1 = object i, with
``return_mask=True``; with ``object_targets=True`` "grasps" and "owner" are the objects'
boxes, ``object_boxes``, an object-retrieval network's targets). Batches are lists of
items (``collate_scenes``).
Train items are augmented (``augment.py``) from ``[seed, epoch, index]``;
call ``set_epoch`` to draw new augmentations each epoch.

``CommandGraspSamples`` is the flat per-sample view for evaluation (never
augmented): one item per (scene, command) with the target's grasps, empty
for a no-target command.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from cgnet.commands import training_vocabulary
from cgnet.data.augment import AugmentConfig, augment
from cgnet.data.records import VOCAB, DataError, check_split, read_index
from cgnet.vocab import Vocabulary


def load_vocabulary(root: str | Path) -> Vocabulary:
    """The dataset's vocabulary (``vocab.json``), else the one built from the registry."""
    path = Path(root) / VOCAB
    if path.exists():
        return Vocabulary.from_dict(json.loads(path.read_text()))
    return training_vocabulary()


def read_image(path: Path) -> np.ndarray:
    """RGB uint8 [H, W, 3]."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DataError(f"cannot read image {path}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def read_mask(path: Path) -> np.ndarray:
    """uint8 [H, W]: 0 = background, i + 1 = object i."""
    mask = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if mask is None:
        raise DataError(f"cannot read mask {path}")
    return mask


def scene_grasps(record: dict) -> tuple[np.ndarray, np.ndarray]:
    """float64 grasps [N, 5] and int64 owners [N] of a scene record."""
    grasps = np.asarray(record["grasps"], np.float64).reshape(-1, 5)
    return grasps, np.asarray(record["owner"], np.int64).reshape(-1)


def _image_tensor(rgb: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1)))


class CommandGraspDataset(Dataset):
    """One item per scene of ``split`` in ``root`` (format in the module docstring).

    vocab: the token map (default: the dataset's ``vocab.json``); augment:
    whether to augment (default: for the train split only); max_len: longest
    command in tokens (longer ones are cut).
    """

    def __init__(self, root: str | Path, split: str = "train", vocab: Vocabulary | None = None,
                 augment: bool | None = None, seed: int = 0, max_len: int | None = None,
                 return_mask: bool = False, augment_config: AugmentConfig | None = None,
                 object_targets: bool = False) -> None:
        self.root = Path(root)
        self.split = check_split(split)
        self.records = read_index(self.root, split)
        self.vocab = vocab if vocab is not None else load_vocabulary(self.root)
        self.augment = (split == "train") if augment is None else augment
        self.augment_config = augment_config or AugmentConfig()
        self.seed = seed
        self.epoch = 0
        self.max_len = max_len
        self.return_mask = return_mask
        self.object_targets = object_targets

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, i: int) -> dict:
        r = self.records[i]
        image = read_image(self.root / r["image"])
        grasps, owner = scene_grasps(r)
        needs_mask = self.augment or self.return_mask or self.object_targets
        mask = read_mask(self.root / r["mask"]) if needs_mask else None
        if self.augment:
            rng = np.random.default_rng([self.seed, self.epoch, i])
            image, mask, grasps = augment(image, mask, grasps, rng, self.augment_config)
        if self.object_targets:  # the boxes of the objects as the (augmented) mask shows
            grasps, owner = object_boxes(mask)
        texts = [s["text"] for s in r["samples"]]
        ids, lengths = self.vocab.encode_batch(texts, self.max_len)
        item = {
            "image": _image_tensor(image),
            "grasps": torch.from_numpy(grasps.astype(np.float32)),
            "owner": torch.from_numpy(owner),
            "commands": torch.from_numpy(ids),
            "lengths": torch.from_numpy(lengths),
            "target": torch.tensor([s["target"] for s in r["samples"]], dtype=torch.int64),
            "texts": texts,
            "scene_id": r["scene_id"],
        }
        if self.return_mask:
            item["mask"] = torch.from_numpy(np.ascontiguousarray(mask))
        return item


MIN_OBJECT_PIXELS = 30  # an object seen by fewer pixels gets no box to retrieve


def object_boxes(mask: np.ndarray | torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """The axis-aligned boxes of the objects a segmentation [H, W] shows (0 = background,
    i + 1 = object i) as float32 rectangles [M, 5] (x_c, y_c, theta 0, w, h) [px], each
    over its object's pixels, and the object index [M] of each; objects seen by fewer
    than ``MIN_OBJECT_PIXELS`` pixels are left out."""
    mask = np.asarray(mask)
    boxes, owner = [], []
    for value in np.unique(mask):
        if value == 0:
            continue
        ys, xs = np.nonzero(mask == value)
        if xs.size < MIN_OBJECT_PIXELS:
            continue
        x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
        boxes.append([(x0 + x1) / 2, (y0 + y1) / 2, 0.0, x1 - x0, y1 - y0])
        owner.append(int(value) - 1)
    return (np.asarray(boxes, np.float32).reshape(-1, 5), np.asarray(owner, np.int64))


def with_object_targets(item: dict) -> dict:
    """A scene item (with "mask") whose "grasps" and "owner" are its objects' boxes
    (``object_boxes``): what an object-retrieval network (``box_task="retrieval"``) is
    trained and measured on (a dataset gives them with ``object_targets=True``; this is
    for items made otherwise, the synthetic ones)."""
    if "mask" not in item:
        raise DataError("object boxes need the scene's mask (return_mask=True)")
    boxes, owner = object_boxes(item["mask"].numpy())
    return {**item, "grasps": torch.from_numpy(boxes), "owner": torch.from_numpy(owner)}


def collate_scenes(batch: list[dict]) -> list[dict]:
    """A batch is the list of its scene items (images and grasp counts differ)."""
    return list(batch)


class CommandGraspSamples(Dataset):
    """One item per (scene, command) of ``split``, never augmented::

        {"image": uint8 [3, H, W], "text": str, "command": int64 [L], "target": int
         (object index or -1), "grasps": float32 [K, 5] the target's grasps ([0, 5] for
         no target), "category": the named category, "template_id": str, "scene_id": str}
    """

    def __init__(self, root: str | Path, split: str = "test",
                 vocab: Vocabulary | None = None) -> None:
        self.root = Path(root)
        self.records = read_index(self.root, check_split(split))
        self.vocab = vocab if vocab is not None else load_vocabulary(self.root)
        self.index = [(i, j) for i, r in enumerate(self.records) for j in range(len(r["samples"]))]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, k: int) -> dict:
        i, j = self.index[k]
        r = self.records[i]
        sample = r["samples"][j]
        grasps, owner = scene_grasps(r)
        target = int(sample["target"])
        own = grasps[owner == target] if target >= 0 else np.zeros((0, 5))
        return {
            "image": _image_tensor(read_image(self.root / r["image"])),
            "text": sample["text"],
            "command": torch.tensor(self.vocab.encode(sample["text"]), dtype=torch.int64),
            "target": target,
            "grasps": torch.from_numpy(own.astype(np.float32)),
            "category": sample["category"],
            "template_id": sample["template_id"],
            "scene_id": r["scene_id"],
        }
