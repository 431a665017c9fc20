"""Grow a trained small CGNet without changing what it computes, then train on from there.

Sessions 5-7 found the small network under-fitting the hard placements: on its own
training scenes the shipped weights find only 60 % of the on-top targets
(docs/cgnet_network.md). Training a larger network from scratch takes several
sessions on two cores; growing the trained one keeps everything it learned:

* **deeper**: ``blocks16`` residual blocks at stride 16 instead of the config's; each
  new block's last GroupNorm scale starts at zero, so the block passes its input on
  unchanged (its input is a ReLU output, so ``relu(0 + x) = x``) until training moves it;
* **wider ROI map**: ``map_channels`` (a multiple k of the current width, ``k >= 1``)
  instead of ``backbone_widths[4]``. Net2WiderNet (Chen, Goodfellow, Shlens 2016): every
  channel of the ROI map block is copied k times and the layers reading those channels
  split each weight among the copies. Copies are placed inside their original's
  GroupNorm group, so each group's mean and variance, and so every output, stay as they
  were. The split is random per weight (shares summing to one, spread ``noise``) so the
  copies get different gradients and drift apart;
* **finer ROI map**: ``roi_stride`` 8 adds the stride-8 branch of the small ROI head
  (``cgnet.model.backbone``) and pools the ROIs from the stride-16 map upsampled
  (``upsample2``). The branch's last conv starts at zero, so the network starts out
  pooling what it pooled at stride 16, except for ROIs shorter than one stride-16 cell
  (ROI align's minimum length of one cell is half as long at stride 8).

``python -m cgnet.grow --checkpoint RUN/last.pt --out GROWN.pt --blocks16 4
--map-channels 64`` writes a weights-only checkpoint; ``python -m cgnet.train --init
GROWN.pt`` trains it (the config comes from the checkpoint).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import torch
from torch import Tensor

from cgnet.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from cgnet.model import CGNet
from cgnet.model.backbone import norm_groups
from cgnet.model.config import ConfigError

MAP = "grasp_head.roi_features.map_block."
FC = "grasp_head.roi_features.fc.0."
STAGE16 = "backbone.stage16."


class GrowError(ValueError):
    """A growth that cannot keep the network's function (the message says why)."""


def copy_layout(channels: int, factor: int) -> tuple[Tensor, Tensor]:
    """(old channel, copy number) of each of the ``channels * factor`` new channels: each
    old GroupNorm group (``channels / groups`` channels) becomes one new group holding its
    channels ``factor`` times, so the new groups see the same statistics."""
    groups = norm_groups(channels)
    if norm_groups(channels * factor) != groups:
        raise GrowError(f"{channels} -> {channels * factor} channels changes the GroupNorm "
                        f"groups ({groups} -> {norm_groups(channels * factor)})")
    size = channels // groups
    layout = (groups, factor, size)
    src = torch.arange(channels).view(groups, 1, size).expand(layout).reshape(-1)
    copy = torch.arange(factor).view(1, factor, 1).expand(layout).reshape(-1)
    return src, copy


def split_shares(shape: tuple[int, ...], factor: int, noise: float,
                 generator: torch.Generator) -> Tensor:
    """[factor, *shape] random shares per weight that sum to one over the first axis."""
    if factor == 1:
        return torch.ones(1, *shape)
    e = torch.randn(factor, *shape, generator=generator) * noise
    return 1.0 / factor + e - e.mean(dim=0, keepdim=True)


def _widen_map(old: dict[str, Tensor], new: dict[str, Tensor], factor: int, noise: float,
               generator: torch.Generator, roi_cells: int) -> None:
    """Net2Wider on the ROI map block and the first FC layer that reads the map."""
    c = old[MAP + "bn1.weight"].shape[0]
    src, copy = copy_layout(c, factor)
    for key in ("conv1.weight", "bn1.weight", "bn1.bias", "bn2.weight", "bn2.bias",
                "downsample.0.weight", "downsample.1.weight", "downsample.1.bias"):
        new[MAP + key] = old[MAP + key][src].clone()  # producers' rows: copied
    # conv2 reads the widened conv1 and writes the widened map: rows copied, inputs split
    w = old[MAP + "conv2.weight"][src][:, src]  # [kC, kC, 3, 3]
    new[MAP + "conv2.weight"] = _split_inputs(w, src, copy, c, noise, generator)
    # the FC layer reads the flattened [C, P, P] map (channel-major)
    fc = old[FC + "weight"]
    d = fc.shape[0]
    fc3 = fc.view(d, c, roi_cells)[:, src]  # [D, kC, P*P]
    new[FC + "weight"] = _split_inputs(fc3, src, copy, c, noise, generator
                                       ).reshape(d, c * factor * roi_cells)
    new[FC + "bias"] = old[FC + "bias"].clone()


def _split_inputs(w: Tensor, src: Tensor, copy: Tensor, channels: int, noise: float,
                  generator: torch.Generator) -> Tensor:
    """``w`` [out, kC, ...] whose inputs (axis 1) are copies of ``channels`` old ones: scale
    each copy's weight by its share, the shares of one old input's copies summing to one
    per weight."""
    factor = len(src) // channels
    rest = (w.shape[0],) + tuple(w.shape[2:])
    shares = split_shares((channels,) + rest, factor, noise, generator)  # [k, C, out, ...]
    return w * shares[copy, src].movedim(0, 1)


def grow(model: CGNet, blocks16: int | None = None, map_channels: int | None = None,
         noise: float = 0.05, seed: int = 0, roi_stride: int | None = None) -> CGNet:
    """A new small CGNet, deeper at stride 16, with a wider ROI map and / or pooling its
    ROIs at stride 8, that computes what ``model`` computes (to float rounding; closely
    for a new stride-8 map); None keeps a dimension as it is."""
    config = model.config
    if config.backbone != "small":
        raise GrowError(f"only the small backbone grows, not {config.backbone!r}")
    blocks16 = config.backbone_blocks16 if blocks16 is None else blocks16
    widths = config.backbone_widths
    map_channels = widths[4] if map_channels is None else map_channels
    if blocks16 < config.backbone_blocks16:
        raise GrowError(f"blocks16 {blocks16} < the network's {config.backbone_blocks16}: "
                        "growing never removes blocks")
    if map_channels % widths[4]:
        raise GrowError(f"map_channels {map_channels} is not a multiple of the network's "
                        f"{widths[4]}")
    roi_stride = config.roi_stride if roi_stride is None else roi_stride
    if roi_stride > config.roi_stride:
        raise GrowError(f"roi_stride {roi_stride} > the network's {config.roi_stride}: "
                        "growing never coarsens the ROI map")
    factor = map_channels // widths[4]
    if factor > 1 and config.roi_stride == 8:
        raise GrowError("widening the ROI map of a stride-8 network is not supported; "
                        "widen first, then add the stride-8 map")
    try:
        grown_config = dataclasses.replace(config, backbone_blocks16=blocks16,
                                           backbone_widths=(*widths[:4], map_channels),
                                           roi_stride=roi_stride)
    except ConfigError as e:
        raise GrowError(str(e)) from e
    with torch.random.fork_rng():  # seeds the new blocks, leaves the caller's RNG alone
        torch.manual_seed(seed)
        grown = CGNet(grown_config, model.vocab_size)
    old, new = model.state_dict(), grown.state_dict()
    for key, value in old.items():
        if key in new and new[key].shape == value.shape:
            new[key] = value.clone()
    for b in range(config.backbone_blocks16, blocks16):
        new[f"{STAGE16}{b}.bn2.weight"].zero_()
        new[f"{STAGE16}{b}.bn2.bias"].zero_()
    if factor > 1:
        generator = torch.Generator().manual_seed(seed)
        _widen_map(old, new, factor, noise, generator, config.roi_output_size ** 2)
    grown.load_state_dict(new)
    return grown.train(model.training)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m cgnet.grow", description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", type=Path, required=True, help="trained CGNet checkpoint")
    p.add_argument("--out", type=Path, required=True, help="grown checkpoint to write")
    p.add_argument("--blocks16", type=int, default=None,
                   help="residual blocks at stride 16 (default: the checkpoint's)")
    p.add_argument("--map-channels", type=int, default=None,
                   help="ROI map channels, a multiple of the checkpoint's (default: its own)")
    p.add_argument("--roi-stride", type=int, default=None, choices=(8, 16),
                   help="stride of the map the ROIs are pooled from (default: the checkpoint's)")
    p.add_argument("--noise", type=float, default=0.05,
                   help="spread of the random weight shares between channel copies")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    try:
        ckpt = load_checkpoint(args.checkpoint)
        grown = grow(ckpt.model, args.blocks16, args.map_channels, args.noise, args.seed,
                     args.roi_stride)
    except (CheckpointError, GrowError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    save_checkpoint(args.out, grown, ckpt.vocab)
    c = grown.config
    print(f"{args.out}: blocks16 {c.backbone_blocks16}, map channels {c.backbone_widths[4]}, "
          f"ROI stride {c.roi_stride}, "
          f"{grown.num_parameters():,} parameters (from {ckpt.model.num_parameters():,})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
