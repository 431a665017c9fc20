"""Save and load CGNet checkpoints: weights + config + vocabulary in one file.

A checkpoint is a plain dict that ``torch.load(weights_only=True)`` reads
(nothing is unpickled but tensors and plain Python values)::

    {"format": "cgnet", "version": 1,
     "config": CGNetConfig.to_dict(), "vocab": Vocabulary.to_dict(),
     "model": state dict (float16 when saved with half=True, loaded back as float32),
     "train": {...}  # only in a training checkpoint: step, optimizer, rng states, run args
    }

``load_model()`` with no path loads the shipped weights
``cgnet/weights/cgnet_small.pt``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from cgnet.commands import probe_commands
from cgnet.model import CGNet, CGNetConfig, ConfigError
from cgnet.vocab import Vocabulary, VocabularyError

FORMAT = "cgnet"
VERSION = 1
DEFAULT_WEIGHTS = Path(__file__).with_name("weights") / "cgnet_small.pt"


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, unreadable or lacks what a model needs."""


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint: the model (eval mode), its vocabulary, and the training state
    (``{}`` for a weights-only file)."""

    model: CGNet
    vocab: Vocabulary
    train: dict


def save_checkpoint(path: str | Path, model: CGNet, vocab: Vocabulary, half: bool = False,
                    train: dict | None = None) -> Path:
    """Write ``model`` (its config and weights) and ``vocab`` to ``path`` (atomically).
    ``half`` stores floating-point weights as float16 (half the size); ``train`` is an
    optional training state of plain values and tensors."""
    if len(vocab) != model.vocab_size:
        raise CheckpointError(f"vocabulary of {len(vocab)} ids for a model built for "
                              f"{model.vocab_size}")
    state = {k: (v.half() if half and v.is_floating_point() else v).detach().cpu().clone()
             for k, v in model.state_dict().items()}
    payload = {"format": FORMAT, "version": VERSION, "config": model.config.to_dict(),
               "vocab": vocab.to_dict(), "model": state}
    if train is not None:
        payload["train"] = train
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
        raise CheckpointError(f"cannot read checkpoint {path}: {e}") from e
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a CGNet checkpoint (no format={FORMAT!r}); "
                              "write one with cgnet.checkpoint.save_checkpoint")
    for key, what in (("config", "network config"), ("vocab", "vocabulary"),
                      ("model", "weights")):
        if not isinstance(payload.get(key), dict):
            raise CheckpointError(f"checkpoint {path} has no {what} ({key!r}); a CGNet "
                                  "checkpoint carries config, vocab and model")
    return payload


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
        config = CGNetConfig.from_dict(payload["config"])
        vocab = Vocabulary.from_dict(payload["vocab"])
    except (ConfigError, VocabularyError, TypeError) as e:
        raise CheckpointError(f"checkpoint {path}: {e}") from e
    model = CGNet(config, len(vocab))
    load_weights(model, payload, f"checkpoint {path} does not fit its config")
    # the probes of box_probe_margin, tokenised only when the check is first used
    model.set_probe_source(lambda: vocab.encode_batch(probe_commands()))
    return Checkpoint(model.to(device).eval(), vocab, payload.get("train", {}))


def load_model(path: str | Path | None = None,
               device: str | torch.device = "cpu") -> tuple[CGNet, Vocabulary]:
    """(model in eval mode, vocabulary) from ``path``, by default the shipped weights."""
    if path is None:
        path = DEFAULT_WEIGHTS
        if not path.is_file():
            raise CheckpointError(f"the shipped weights {path} are missing; train some with "
                                  "python -m cgnet.train --data DIR --out RUN and pass "
                                  "RUN/model.pt")
    ckpt = load_checkpoint(path, device)
    return ckpt.model, ckpt.vocab
