"""ROI align in pure torch, equal to ``torchvision.ops.roi_align`` (used when importable).

Each output bin of ROI k is the mean of ``sampling_ratio``² bilinear samples of the map,
and a bilinear sample is a weighted sum of the four cells around it. So each bin is a
weighted sum of at most (2 ``sampling_ratio``)² cells: the row weights of its samples times
their column weights. ``torch.nn.functional.embedding_bag`` (mode ``sum`` with per-sample
weights) computes exactly such sums over the rows of the map laid out as [B H W, C], in
one compiled call for every bin of every ROI; gradients reach the map as they do through
any embedding. This is written here because torchvision's compiled kernel does not
install beside the CPU torch build the project uses; on 300 ROIs of a 40 x 40 x 64 map it
takes about 1 ms on two threads (a separable-product formulation took 7).
"""

from __future__ import annotations

import torch
from torch import Tensor
from torch.nn import functional

try:  # optional: the same numbers, a compiled kernel
    from torchvision.ops import roi_align as _tv_roi_align
except ImportError:  # pragma: no cover - depends on the environment
    _tv_roi_align = None


def roi_align(features: Tensor, rois: Tensor, output_size: int, spatial_scale: float,
              sampling_ratio: int = 2, aligned: bool = False,
              use_torchvision: bool = True) -> Tensor:
    """Pool ``features`` [B, C, H, W] over ``rois`` [K, 5] (batch index, x1, y1, x2, y2) in
    input pixels to [K, C, output_size, output_size].

    ``spatial_scale`` maps input pixels to feature cells (1/16 at stride 16);
    ``sampling_ratio`` (>= 1) is the number of bilinear samples per bin side;
    ``aligned`` shifts by half a cell as torchvision's ``aligned=True``.
    """
    if sampling_ratio < 1:
        raise ValueError(f"sampling_ratio must be >= 1 (adaptive sampling is not supported), "
                         f"got {sampling_ratio}")
    if use_torchvision and _tv_roi_align is not None:
        return _tv_roi_align(features, rois.to(features.dtype), output_size, spatial_scale,
                             sampling_ratio, aligned)
    rois = rois.detach().to(features.dtype)
    b, c, h, w = features.shape
    p, k = output_size, rois.shape[0]
    offset = 0.5 if aligned else 0.0
    box = rois[:, 1:] * spatial_scale - offset
    rows, row_w = _axis_taps(box[:, 1], box[:, 3], h, p, sampling_ratio, aligned)
    cols, col_w = _axis_taps(box[:, 0], box[:, 2], w, p, sampling_ratio, aligned)
    image = (rois[:, 0].long() * (h * w))[:, None, None, None, None]
    # bin (i, j) of ROI k sums cell (row r, column s) of its image with weight a_r * b_s
    cells = image + rows[:, :, None, :, None] * w + cols[:, None, :, None, :]
    weights = row_w[:, :, None, :, None] * col_w[:, None, :, None, :]
    table = features.permute(0, 2, 3, 1).reshape(b * h * w, c).contiguous()
    taps = (2 * sampling_ratio) ** 2  # the cells one bin reads
    pooled = functional.embedding_bag(cells.reshape(k * p * p, taps), table, mode="sum",
                                      per_sample_weights=weights.reshape(k * p * p, taps))
    return pooled.view(k, p, p, c).permute(0, 3, 1, 2)


def _axis_taps(lo: Tensor, hi: Tensor, n: int, p: int, sr: int, aligned: bool
               ) -> tuple[Tensor, Tensor]:
    """Along one axis of ``n`` cells, for each ROI [lo, hi] (in cells) and each of its ``p``
    bins: the 2 ``sr`` cells its samples read [K, p, 2 sr] and their weights (bilinear,
    divided by ``sr``; 0 for a sample more than a cell outside the map, torchvision's rule)."""
    length = hi - lo
    if not aligned:
        length = length.clamp(min=1.0)
    step = length / p  # bin size [K]
    frac = (torch.arange(sr, dtype=lo.dtype, device=lo.device) + 0.5) / sr
    pos = torch.arange(p, dtype=lo.dtype, device=lo.device)[:, None] + frac[None, :]  # [p, sr]
    coords = lo[:, None, None] + pos[None] * step[:, None, None]  # [K, p, sr]
    valid = ((coords >= -1.0) & (coords <= n)).to(lo.dtype)
    at = coords.clamp(0, n - 1)
    low = at.floor()
    t = at - low
    low = low.long()
    cells = torch.stack([low, (low + 1).clamp(max=n - 1)], dim=-1).flatten(2)
    weights = (torch.stack([1.0 - t, t], dim=-1) * (valid / sr)[..., None]).flatten(2)
    return cells, weights
