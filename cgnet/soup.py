"""Average the weights of several fine-tunes of one network: a "model soup".

    python -m cgnet.soup --checkpoint A.pt --checkpoint B.pt [...] --out SOUP.pt

Wortsman et al. 2022 ("Model soups: averaging weights of multiple fine-tuned models
improves accuracy without increasing inference time") average, parameter by parameter,
models fine-tuned from the same start; the average runs at the speed of one of them.
Here every ingredient must share the first one's config and vocabulary (the same network
and command ids: fine-tunes of one checkpoint do); a checkpoint of another network or
vocabulary is refused. Floating-point tensors (weights and the batch-norm running
statistics) are averaged with equal weights; integer ones (batch-norm step counters)
are taken from the first ingredient. The soup is written in float16, as the shipped
weights are, with the ingredients' paths in its ``train`` record.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import torch

from cgnet.checkpoint import CheckpointError, load_checkpoint, read_checkpoint, save_checkpoint
from cgnet.model import CGNetConfig, ConfigError


def soup_state(payloads: Sequence[dict], names: Sequence[str]) -> dict[str, torch.Tensor]:
    """The uniform average of the ``model`` state dicts of ``payloads`` (raw checkpoint
    dicts of one config and vocabulary; ``names`` for the errors)."""
    if len(payloads) < 2:
        raise CheckpointError(f"a soup needs at least 2 checkpoints, got {len(payloads)}")
    first = payloads[0]
    for p, name in zip(payloads[1:], names[1:], strict=True):
        # configs as the network reads them: a file written before a field existed
        # carries its default
        for what, same in (("network config", _config(p) == _config(first)),
                           ("vocabulary", p["vocab"] == first["vocab"])):
            if not same:
                raise CheckpointError(f"{name} has another {what} than {names[0]}; a soup "
                                      "averages fine-tunes of one network")
        if p["model"].keys() != first["model"].keys():
            raise CheckpointError(f"{name} holds other tensors than {names[0]}")
    state = {}
    for key, ref in first["model"].items():
        if not ref.is_floating_point():
            state[key] = ref.clone()
            continue
        total = torch.zeros(ref.shape, dtype=torch.float64)
        for p in payloads:
            total += p["model"][key].double()
        state[key] = (total / len(payloads)).float()
    return state


def _config(payload: dict) -> CGNetConfig:
    try:
        return CGNetConfig.from_dict(payload["config"])
    except (ConfigError, TypeError) as e:
        raise CheckpointError(f"a checkpoint's config: {e}") from e


def make_soup(checkpoints: Sequence[str | Path], out: str | Path) -> Path:
    """Write the soup of ``checkpoints`` to ``out``; see the module docstring."""
    names = [str(c) for c in checkpoints]
    payloads = [read_checkpoint(c) for c in checkpoints]
    state = soup_state(payloads, names)
    base = load_checkpoint(checkpoints[0])  # the first one's network, the averaged weights
    base.model.load_state_dict(state)
    return save_checkpoint(out, base.model, base.vocab, half=True,
                           train={"soup": names})


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m cgnet.soup", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", action="append", required=True, metavar="CKPT",
                   help="an ingredient (give 2 or more; the first one's config is kept)")
    p.add_argument("--out", required=True, help="the soup's checkpoint")
    args = p.parse_args(argv)
    try:
        path = make_soup(args.checkpoint, args.out)
    except CheckpointError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps({"out": str(path), "ingredients": args.checkpoint}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
