"""The on-disk layout of a command-grasp dataset and its index (no simulation here).

A dataset directory holds::

    meta.json           seed, format version, scene counts, camera, code fingerprint
    vocab.json          the training vocabulary (``Vocabulary.to_dict()``)
    index.jsonl         one scene per line, sorted by (split, index)
    journal.jsonl       the same records in the order they were finished (resume)
    train/00012.png     the RGB image of scene 12 of the train split
    train/00012_mask.png  its segmentation: 0 = table/background, i + 1 = object i
    train/00012_height.png  its height map: uint16, height above the table in
                        ``HEIGHT_UNIT`` m per count (``read_heights``)

A scene record (one JSON line)::

    {"scene_id": "train_00012", "split": "train", "index": 12, "seed": [seed, split_id, 12],
     "attempt": 0, "image": "train/00012.png", "mask": "train/00012_mask.png",
     "heights": "train/00012_height.png" (scenes generated before it: absent),
     "width": 320, "height": 320, "arrangement": "scatter" | "on_top" | "covered",
     "arrangement_target": the object on top / partly covered, or -1 (scatter),
     "objects": [{"name": body name, "category": ..., "color": ..., "pixels": seen pixels,
                  "annotations": grasps annotated, "under": another object rests on it}],
     "grasps": [[x, y, theta, w, h], ...],     # every visible GT grasp, pixels / degrees
     "owner": [object index per grasp],
     "samples": [{"text": ..., "target": object index or -1 (no target),
                  "category": named category, "alias": ..., "template_id": ...}]}

``seed`` is the entropy of the scene's generator:
``numpy.random.default_rng(seed + [attempt] if attempt else seed)``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np

FORMAT_VERSION = 1
SPLITS = ("train", "test")
SPLIT_IDS = {"train": 0, "test": 1}
STACKED = ("on_top", "covered")  # the "arrangement" values with an "arrangement_target"
INDEX = "index.jsonl"
JOURNAL = "journal.jsonl"
META = "meta.json"
VOCAB = "vocab.json"
HEIGHT_UNIT = 1e-4  # [m] per count of a height-map PNG (uint16: up to 6.5 m)


class DataError(ValueError):
    """A dataset directory that is missing, inconsistent or asked for an unknown split."""


def check_split(split: str) -> str:
    if split not in SPLITS:
        raise DataError(f"unknown split {split!r}; use one of {SPLITS}")
    return split


def scene_id(split: str, index: int) -> str:
    return f"{split}_{index:05d}"


def image_path(split: str, index: int) -> str:
    """Image path relative to the dataset root."""
    return f"{split}/{index:05d}.png"


def mask_path(split: str, index: int) -> str:
    return f"{split}/{index:05d}_mask.png"


def height_path(split: str, index: int) -> str:
    return f"{split}/{index:05d}_height.png"


def encode_heights(heights: np.ndarray) -> np.ndarray:
    """Heights [m] as the uint16 counts of a height-map PNG (below the table: 0)."""
    counts = np.round(np.asarray(heights, np.float64) / HEIGHT_UNIT)
    return np.clip(counts, 0, np.iinfo(np.uint16).max).astype(np.uint16)


def read_heights(path: str | Path) -> np.ndarray:
    """A height-map PNG as heights [m], float32 [H, W]."""
    counts = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if counts is None or counts.dtype != np.uint16 or counts.ndim != 2:
        raise DataError(f"{path}: not a 16-bit one-channel height map")
    return (counts.astype(np.float32) * np.float32(HEIGHT_UNIT)).astype(np.float32)


def dumps(record: dict) -> str:
    """One canonical JSON line (sorted keys, no spaces) so equal records give equal bytes."""
    return json.dumps(record, sort_keys=True, separators=(",", ":"))


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file, so a reader never sees half."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def read_jsonl(path: Path) -> Iterator[dict]:
    """Complete JSON lines of ``path``; a torn last line (an interrupted write) is skipped."""
    if not path.exists():
        return
    with path.open() as f:
        for line in f:
            if not line.endswith("\n"):
                return
            try:
                yield json.loads(line)
            except json.JSONDecodeError:
                continue


def sort_key(record: dict) -> tuple[int, int]:
    return SPLIT_IDS[record["split"]], int(record["index"])


def write_index(root: Path, records: Iterable[dict]) -> None:
    """``index.jsonl`` of ``records`` (one per scene id, the last wins), sorted."""
    by_id = {r["scene_id"]: r for r in records}
    lines = "".join(dumps(r) + "\n" for r in sorted(by_id.values(), key=sort_key))
    write_atomic(root / INDEX, lines.encode())


def read_index(root: str | Path, split: str | None = None) -> list[dict]:
    """The scene records of ``root/index.jsonl`` (of one split, or all)."""
    path = Path(root) / INDEX
    if not path.exists():
        raise DataError(f"{path} not found; make it with"
                        f" python -m cgnet.data.generate --out {root}")
    if split is not None:
        check_split(split)
    return [r for r in read_jsonl(path) if split is None or r["split"] == split]


def read_meta(root: str | Path) -> dict:
    path = Path(root) / META
    return json.loads(path.read_text()) if path.exists() else {}
