"""ROI align in pure torch, equal to ``torchvision.ops.roi_align`` (used when importable).

Bilinear sampling is separable: each output bin is a mean over a grid of
sample points, each point a product of a row weight and a column weight. So
for ROI k the pooled map is ``A_y[k] @ F @ A_x[k]^T`` with ``A_y[k]`` [P, H]
(the per-bin mean of the row weights) and ``A_x[k]`` [P, W]: one matrix
product for all ROIs and one batched product instead of a gather per sample
point.
"""

from __future__ import annotations

import torch
from torch import Tensor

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
    _, c, h, w = features.shape
    p = output_size
    out = features.new_zeros((rois.shape[0], c, p, p))
    for b in torch.unique(rois[:, 0].long()).tolist():
        sel = torch.where(rois[:, 0].long() == b)[0]
        a_y, a_x = _axis_weights(rois[sel, 1:], (h, w), p, spatial_scale, sampling_ratio,
                                 aligned)
        k = sel.numel()
        # rows[k, i, c, x] = sum_y a_y[k, i, y] F[c, y, x]: one matrix product for all ROIs
        rows = a_y.reshape(k * p, h) @ features[b].permute(1, 0, 2).reshape(h, c * w)
        # out[k, i, c, j] = sum_x rows[k, i, c, x] a_x[k, j, x]: one product per ROI
        pooled = torch.bmm(rows.view(k, p * c, w), a_x.transpose(1, 2))
        out[sel] = pooled.view(k, p, c, p).permute(0, 2, 1, 3)
    return out


def _axis_weights(boxes: Tensor, size: tuple[int, int], p: int, scale: float, sr: int,
                  aligned: bool) -> tuple[Tensor, Tensor]:
    """Per-bin mean interpolation weights: rows [K, p, H] and columns [K, p, W]."""
    offset = 0.5 if aligned else 0.0
    b = boxes * scale - offset
    height, width = size
    return (_weights(b[:, 1], b[:, 3], height, p, sr, aligned),
            _weights(b[:, 0], b[:, 2], width, p, sr, aligned))


def _weights(lo: Tensor, hi: Tensor, n: int, p: int, sr: int, aligned: bool) -> Tensor:
    length = hi - lo
    if not aligned:
        length = length.clamp(min=1.0)
    step = length / p  # bin size [K]
    frac = (torch.arange(sr, dtype=lo.dtype, device=lo.device) + 0.5) / sr
    pos = torch.arange(p, dtype=lo.dtype, device=lo.device)[:, None] + frac[None, :]  # [p, sr]
    coords = lo[:, None, None] + pos[None] * step[:, None, None]  # [K, p, sr]
    valid = (coords >= -1.0) & (coords <= n)
    c = coords.clamp(0, n - 1)
    grid = torch.arange(n, dtype=lo.dtype, device=lo.device)
    w = (1.0 - (c[..., None] - grid).abs()).clamp(min=0) * valid[..., None]  # [K, p, sr, n]
    return w.mean(dim=2)
