"""Save and load CGNet checkpoints: weights + config + vocabulary in one file.

A checkpoint is a plain dict that ``torch.load(weights_only=True)`` reads
(nothing is unpickled but tensors and plain Python values)::

    {"format": "cgnet", "version": 2,
     "config": CGNetConfig.to_dict(), "settings": InferenceSettings.to_dict(),
     "vocab": Vocabulary.to_dict(),
     "model": state dict (float16 when saved with half=True, loaded back as float32),
     "train": {...},  # only in a training checkpoint: step, optimizer, rng states, run args
     "categories": [...],  # the category head's classes in order (absent in older files)
     "int8": {conv: [4 numbers]}  # calibrated int8 ranges (cgnet.model.int8), if shipped so
    }

``load_model()`` with no path loads the shipped weights
``cgnet/weights/cgnet_small.pt``. A version-1 file (test-time settings inside the config)
is read as well: ``split_settings`` moves them out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from cgnet.model import CGNet, CGNetConfig, ConfigError
from cgnet.model.int8 import CalibrationError
from cgnet.settings import InferenceSettings, SettingsError
from cgnet.vocab import Vocabulary, VocabularyError

FORMAT = "cgnet"
VERSION = 2
# version 1 kept the test-time settings in the config: config key -> settings key
V1_SETTINGS = {"test_flips": "test_flips", "box_accept_mass": "accept_mass",
               "box_score": "score"}
# version-1 config keys of test-time checks that were never shipped (off in every file
# shipped; docs/decisions.md): read where off, refused where on
V1_REMOVED = ("cmd_category", "box_category_agree", "box_probe_margin")
DEFAULT_WEIGHTS = Path(__file__).with_name("weights") / "cgnet_small.pt"


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, unreadable or lacks what a model needs."""


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint: the model (eval mode), its vocabulary, the training state
    (``{}`` for a weights-only file) and the category head's class names (() where the
    file does not say)."""

    model: CGNet
    vocab: Vocabulary
    train: dict
    categories: tuple[str, ...] = ()


def save_checkpoint(path: str | Path, model: CGNet, vocab: Vocabulary, half: bool = False,
                    train: dict | None = None, categories: Sequence[str] = ()) -> Path:
    """Write ``model`` (its config and weights) and ``vocab`` to ``path`` (atomically).
    ``half`` stores floating-point weights as float16 (half the size); ``train`` is an
    optional training state of plain values and tensors; ``categories`` the names of the
    category head's classes, in order."""
    if len(vocab) != model.vocab_size:
        raise CheckpointError(f"vocabulary of {len(vocab)} ids for a model built for "
                              f"{model.vocab_size}")
    state = {k: (v.half() if half and v.is_floating_point() else v).detach().cpu().clone()
             for k, v in model.state_dict().items()}
    payload = {"format": FORMAT, "version": VERSION, "config": model.config.to_dict(),
               "settings": model.settings.to_dict(), "vocab": vocab.to_dict(),
               "model": state}
    if train is not None:
        payload["train"] = train
    if categories:
        if len(categories) != model.config.box_category_classes:
            raise CheckpointError(f"{len(categories)} category names for a category head of "
                                  f"{model.config.box_category_classes} classes")
        payload["categories"] = list(categories)
    if model.int8_ranges is not None:
        payload["int8"] = model.int8_ranges
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def read_checkpoint(path: str | Path) -> dict:
    """The raw checkpoint dict, checked for format, config and vocabulary."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a torn file, a pickle that weights_only refuses, not torch
        # torch's own message advises weights_only=False, which would run whatever the
        # file holds: say what the file is instead
        unsafe = "weights only" in str(e).lower() or "weights_only" in str(e)
        why = ("it holds Python objects besides tensors and plain values, and those are "
               "never unpickled: they could run code" if unsafe else
               e.strerror or str(e) if isinstance(e, OSError) else
               "the file is empty" if path.stat().st_size == 0 else
               "it is not a file torch.save wrote, or it is torn")
        raise CheckpointError(f"cannot read checkpoint {path}: it is not a CGNet checkpoint "
                              f"or cannot be read safely ({why}); give a file written by "
                              "cgnet.checkpoint.save_checkpoint (python -m cgnet.train "
                              "writes RUN/model.pt)") from e
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a CGNet checkpoint (no format={FORMAT!r}); "
                              "write one with cgnet.checkpoint.save_checkpoint")
    for key, what in (("config", "network config"), ("vocab", "vocabulary"),
                      ("model", "weights")):
        if not isinstance(payload.get(key), dict):
            raise CheckpointError(f"checkpoint {path} has no {what} ({key!r}); a CGNet "
                                  "checkpoint carries config, vocab and model")
    return payload


def split_settings(payload: dict) -> tuple[dict, dict]:
    """(config dict, settings dict) of a checkpoint dict of either version."""
    config = dict(payload["config"])
    if payload.get("version", 1) >= 2:
        return config, dict(payload.get("settings", {}))
    settings = {new: config.pop(old) for old, new in V1_SETTINGS.items() if old in config}
    for key in V1_REMOVED:
        if config.pop(key, None):
            raise CheckpointError(f"this checkpoint uses {key!r}, a test-time check that "
                                  "was removed (docs/decisions.md); rewrite it without")
    return config, settings


def load_weights(model: CGNet, payload: dict, misfit: str) -> None:
    """Load a checkpoint dict's weights into ``model`` as float32 (the shipped file is
    float16); a state dict that does not fit is a ``CheckpointError`` starting ``misfit``."""
    state = {k: v.float() if v.is_floating_point() else v for k, v in payload["model"].items()}
    try:
        model.load_state_dict(state)
    except RuntimeError as e:
        raise CheckpointError(f"{misfit}: {e}") from e


def load_checkpoint(path: str | Path, device: str | torch.device = "cpu") -> Checkpoint:
    """Build the model the checkpoint describes and load its weights (float32, eval)."""
    payload = read_checkpoint(path)
    try:
        config_dict, settings_dict = split_settings(payload)
        config = CGNetConfig.from_dict(config_dict)
        settings = InferenceSettings.from_dict(settings_dict)
        vocab = Vocabulary.from_dict(payload["vocab"])
    except (ConfigError, SettingsError, VocabularyError, TypeError) as e:
        raise CheckpointError(f"checkpoint {path}: {e}") from e
    ranges = payload.get("int8")
    try:
        model = CGNet(config, len(vocab), settings, int8_ranges=ranges)
    except (SettingsError, CalibrationError) as e:
        raise CheckpointError(f"checkpoint {path}: {e}") from e
    load_weights(model, payload, f"checkpoint {path} does not fit its config")
    return Checkpoint(model.to(device).eval(), vocab, payload.get("train", {}),
                      tuple(payload.get("categories", ())))


def load_model(path: str | Path | None = None,
               device: str | torch.device = "cpu") -> tuple[CGNet, Vocabulary]:
    """(model in eval mode, vocabulary) from ``path``, by default the shipped weights; a
    baseline's network (``check_cgnet``) is a ``CheckpointError``."""
    if path is None:
        path = DEFAULT_WEIGHTS
        if not path.is_file():
            raise CheckpointError(f"the shipped weights {path} are missing; restore them with "
                                  "git checkout cgnet/weights, rebuild them with make "
                                  "weights, or pass a checkpoint of your own")
    ckpt = load_checkpoint(path, device)
    check_cgnet(ckpt.model, path)
    return ckpt.model, ckpt.vocab


def check_cgnet(model: CGNet, path: str | Path) -> None:
    """Raise ``CheckpointError`` unless ``model`` is CGNet itself (``box_task="command"``),
    not one of the baselines' networks (``cgnet.baselines``)."""
    task = model.config.box_task
    if task != "command":
        raise CheckpointError(f"{path} is the baselines' {task} network, not CGNet's grasp "
                              "detector; the baselines run in python -m cgnet.evaluate --table "
                              "and demo.trials --detector ret-gr|obj-gr")
