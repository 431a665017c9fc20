"""Which ROIs CGNet should answer with: the paper's rejection rule against alternatives.

    python -m benchmarks.acceptance [--checkpoint CKPT] --data DIR [--data DIR ...]

The paper keeps a command's candidate ROI when its best orientation probability
p(k*) beats max(p(BG), p(NT)). A round target (an apple) spreads its mass over
several orientation classes, so none of them may beat NT although the ROI's
on-target probability (the sum of the 19, which ranks the kept grasps:
``CGNetConfig.box_score``) is high. Each rule in ``RULES`` is scored from one
network pass per scene on the test split of each ``--data`` set: R@1 (the
top-ranked kept grasp passes the paper's test) over all have-target samples, the
on-top and the partly covered targets, and the no-target success (no ROI kept).
The top grasp of a rule is its highest on-target ROI among those it keeps (NMS
never removes the best one), decoded as the network does. ``--test-flips``
scores the rules on the class probabilities averaged over the views
(``CGNetConfig.test_flips``). Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import Tensor
from tqdm import tqdm

from cgnet.checkpoint import DEFAULT_WEIGHTS, CheckpointError, load_checkpoint
from cgnet.model import CGNet
from cgnet.model.config import BG_CLASS, N_ORIENT, NT_CLASS, ConfigError
from cgnet.model.grasp_head import class_theta, reject
from cgnet.test_options import add_test_options, apply_test_options, test_settings
from objects.grasps import is_correct

if TYPE_CHECKING:
    from cgnet.data.dataset import CommandGraspDataset

# rule(class probabilities [K, 21] of one command) -> ROIs kept [K]
Rule = Callable[[Tensor], Tensor]


def _mass(probs: Tensor) -> Tensor:
    return probs[:, :N_ORIENT].sum(dim=1)


def _paper(probs: Tensor) -> Tensor:
    return ~reject(probs)  # the network's own rule


def _mass_above(t: float) -> Rule:
    return lambda probs: _mass(probs) > t


def _paper_or_mass(t: float) -> Rule:
    return lambda probs: _paper(probs) | (_mass(probs) > t)


def _mass_times(r: float) -> Rule:
    return lambda probs: _mass(probs) > r * torch.maximum(probs[:, BG_CLASS],
                                                          probs[:, NT_CLASS])


RULES: dict[str, Rule] = {
    "paper: p(k*) > max(BG, NT)": _paper,
    "mass > max(BG, NT)": _mass_times(1.0),
    "mass > 1.5 max(BG, NT)": _mass_times(1.5),
    "mass > 2 max(BG, NT)": _mass_times(2.0),
    **{f"mass > {t}": _mass_above(t) for t in (0.5, 0.6, 0.7, 0.8)},
    **{f"paper or mass > {t}": _paper_or_mass(t) for t in (0.6, 0.7)},
}


def top1_per_rule(probs: Tensor, deltas: Tensor, props: Tensor, model: CGNet,
                  rules: Sequence[Rule]) -> Tensor:
    """[len(rules), 6] (x, y, theta, w, h, mass) network px: per rule the kept ROI with the
    highest on-target mass, decoded in its best orientation class; a NaN row where the
    rule keeps none. ``probs`` [K, 21] of one command, ``deltas`` [K, 19, 4], ``props``
    [K, 4]."""
    k = probs[:, :N_ORIENT].argmax(dim=1)
    mass = _mass(probs)
    rows = []
    for rule in rules:
        kept = rule(probs)
        if not bool(kept.any()):
            rows.append(torch.full((6,), float("nan")))
            continue
        i = int(torch.where(kept, mass, torch.full_like(mass, -1.0)).argmax())
        g = model.grasp_head.coder.decode(deltas[i, k[i]][None], props[i][None],
                                          class_theta(k[i][None]))
        rows.append(torch.cat([g[0], mass[i][None]]))
    return torch.stack(rows)


def score_rules(model: CGNet, data: CommandGraspDataset, rules: dict[str, Rule]
                ) -> dict[str, dict]:
    """R@1 (all, on top, covered; percent), no-target success and the sample counts per
    rule on the test scenes ``data``."""
    from cgnet.evaluate import predict_scenes, scene_placements

    names = list(rules)
    head = model.grasp_head
    head._select = lambda probs, deltas, props: top1_per_rule(  # one row per rule
        probs, deltas, props, model, [rules[n] for n in names])
    try:
        with torch.no_grad():
            records = predict_scenes(model, tqdm((data[i] for i in range(len(data))),
                                                 total=len(data), desc="scenes",
                                                 file=sys.stderr))
    finally:
        del head._select  # back to the class's method
    placed = scene_placements(data.records)
    out = {}
    for j, name in enumerate(names):
        hits: dict[str, list[bool]] = {"all": [], "on_top": [], "covered": [], "no_target": []}
        for r in records:
            row = r["pred"][j]
            kept = not np.isnan(row[0])
            if r["target"] < 0:
                hits["no_target"].append(not kept)
                continue
            ok = kept and is_correct(row[:5], r["gt"])
            hits["all"].append(ok)
            where = placed[r["scene_id"]][r["command"]]
            if where in ("on_top", "covered"):
                hits[where].append(ok)
        out[name] = {("R@1 " + k if k != "no_target" else "no-target success"):
                     round(100.0 * float(np.mean(v)), 1) if v else None
                     for k, v in hits.items()}
        out[name]["n"] = {k: len(v) for k, v in hits.items()}
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", type=Path, default=None,
                   help=f"CGNet weights (default: the shipped {DEFAULT_WEIGHTS.name})")
    p.add_argument("--data", type=Path, action="append", required=True,
                   help="dataset directory (its test split); given twice or more, each")
    p.add_argument("--threads", type=int, default=1)
    add_test_options(p, accept_mass=False)  # the rules replace the acceptance setting
    args = p.parse_args(argv)
    from cgnet.data.dataset import CommandGraspDataset
    from cgnet.data.records import DataError

    torch.set_num_threads(args.threads)
    try:
        ckpt = load_checkpoint(args.checkpoint or DEFAULT_WEIGHTS)
        sets = [CommandGraspDataset(d, "test", vocab=ckpt.vocab, augment=False)
                for d in args.data]
        apply_test_options(ckpt.model, **test_settings(args))
    except (CheckpointError, DataError, ConfigError) as e:
        print(f"benchmarks.acceptance: {e}", file=sys.stderr)
        return 2
    result = {"checkpoint": str(args.checkpoint or DEFAULT_WEIGHTS),
              "test_flips": list(ckpt.model.config.test_flips),
              "sets": {str(d): score_rules(ckpt.model.eval(), s, RULES)
                       for d, s in zip(args.data, sets, strict=True)}}
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
