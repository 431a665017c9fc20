"""Fit CGNet's command-category layer and switch on the category agreement check.

    python -m cgnet.agree --checkpoint IN.pt --out OUT.pt [--agree 0.3] [--steps 300]
                          [--seed 0] [--json FILE]

The network already names the object category of every ROI (the auxiliary ROI head,
``CGNetConfig.box_category_classes``). This adds the other side, not in the paper: a
linear layer on y_cmd that names the category the command asks for
(``CGNetConfig.cmd_category``), fitted on the command encoder's own features of every
train template filled with every alias of every category (the encoder and everything
else frozen: the weights of ``IN`` are kept as they are). The test templates are held
out and their accuracy reported. ``OUT`` is ``IN`` plus the layer, with
``box_category_agree`` = ``--agree``: at test a candidate grasp is kept only where the
probability that its ROI is of the commanded category is above it (docs/cgnet_network.md
"Session 20"). ``--agree none`` writes the layer with the check off.

The categories are the object registry's, sorted, the order the training data gives the
ROI head (``cgnet.train``: the sorted categories of the train scenes, all of them).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import torch
from torch.nn import functional

from cgnet.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from cgnet.commands import registry_aliases, templates
from cgnet.model import CGNet
from cgnet.model.config import ConfigError, parse_category_agree
from cgnet.vocab import Vocabulary

DEFAULT_AGREE = "0.3"


def category_commands(split: str) -> tuple[list[str], list[int]]:
    """Every template of ``split`` filled with every alias: (texts, category index in the
    sorted registry categories)."""
    aliases = registry_aliases()
    names = sorted(aliases)
    texts, labels = [], []
    for t in templates(split):
        for k, name in enumerate(names):
            for alias in aliases[name]:
                texts.append(t.fill(alias))
                labels.append(k)
    return texts, labels


@torch.no_grad()
def command_features(model: CGNet, vocab: Vocabulary, texts: list[str]) -> torch.Tensor:
    """y_cmd [N, 512] of ``texts`` (eval mode: no word dropout)."""
    model.eval()
    ids, lengths = vocab.encode_batch(texts)
    return model.command_encoder(torch.from_numpy(ids), torch.from_numpy(lengths))


def fit(model: CGNet, vocab: Vocabulary, steps: int = 300, lr: float = 0.01,
        seed: int = 0) -> dict:
    """Fit ``model.grasp_head.command_category`` (built by ``with_layer``) on the train
    templates; returns {"train_accuracy", "test_accuracy", "train_commands",
    "test_commands", "final_loss"}."""
    layer = model.grasp_head.command_category
    if layer is None:
        raise ConfigError("the model has no command-category layer (cmd_category)")
    torch.manual_seed(seed)
    texts, labels = category_commands("train")
    x, y = command_features(model, vocab, texts), torch.tensor(labels)
    test_texts, test_labels = category_commands("test")
    x_test, y_test = command_features(model, vocab, test_texts), torch.tensor(test_labels)
    opt = torch.optim.Adam(layer.parameters(), lr=lr)
    loss = torch.zeros(())
    for _ in range(steps):
        opt.zero_grad()
        loss = functional.cross_entropy(layer(x), y)
        loss.backward()
        opt.step()
    with torch.no_grad():
        train_acc = float((layer(x).argmax(1) == y).float().mean())
        test_acc = float((layer(x_test).argmax(1) == y_test).float().mean())
    return {"train_accuracy": train_acc, "test_accuracy": test_acc,
            "train_commands": len(texts), "test_commands": len(test_texts),
            "final_loss": float(loss.detach())}


def with_layer(model: CGNet, agree: float | None) -> CGNet:
    """A copy of ``model`` with a fresh command-category layer and ``box_category_agree``
    = ``agree``; every other weight is ``model``'s."""
    n = model.config.box_category_classes
    if n != len(registry_aliases()):
        raise ConfigError(f"the ROI category head names {n} categories, the registry "
                          f"{len(registry_aliases())}: train with the auxiliary category "
                          "loss on data of every registry category first")
    config = dataclasses.replace(model.config, cmd_category=True, box_category_agree=agree)
    new = CGNet(config, model.vocab_size)
    missing, unexpected = new.load_state_dict(model.state_dict(), strict=False)
    if unexpected or any(not k.startswith("grasp_head.command_category.") for k in missing):
        raise CheckpointError(f"weights do not carry over: missing {missing}, "
                              f"unexpected {unexpected}")
    return new


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", type=Path, required=True, help="CGNet weights to extend")
    p.add_argument("--out", type=Path, required=True, help="weights file to write")
    p.add_argument("--agree", default=DEFAULT_AGREE, metavar="A",
                   help=f"box_category_agree written into the config, in (0, 1) or 'none' "
                        f"(default {DEFAULT_AGREE})")
    p.add_argument("--steps", type=int, default=300, help="full-batch Adam steps")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = p.parse_args(argv)
    try:
        agree = parse_category_agree(args.agree)
        source = load_checkpoint(args.checkpoint)
        model = with_layer(source.model, agree)
        figures = fit(model, source.vocab, args.steps, seed=args.seed)
        save_checkpoint(args.out, model, source.vocab, half=True)
    except (CheckpointError, ConfigError) as e:
        print(f"cgnet.agree: {e}", file=sys.stderr)
        return 2
    out = {"checkpoint": str(args.checkpoint), "out": str(args.out), "agree": agree,
           **figures}
    text = json.dumps(out, indent=1)
    if args.json is not None:
        args.json.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
