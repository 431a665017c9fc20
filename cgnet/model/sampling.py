"""Target matching and balanced sampling of anchors / proposals (pure helpers).

As torchvision's ``Matcher`` and ``BalancedPositiveNegativeSampler``: the
random draws use torch's generator (seeded by the caller, e.g. ``cgnet.train``).
"""

from __future__ import annotations

import torch
from torch import Tensor

BELOW_LOW_THRESHOLD = -1  # a negative: IoU below the background threshold
BETWEEN_THRESHOLDS = -2  # ignored: neither positive nor negative


class Matcher:
    """Assign each prediction the ground truth it overlaps most, or a negative/ignore code.

    A prediction with best IoU >= ``high`` is matched to that ground truth; one with
    best IoU < ``low`` gets ``BELOW_LOW_THRESHOLD``; one in between
    ``BETWEEN_THRESHOLDS``. With ``allow_low_quality_matches`` every ground truth also
    keeps the predictions it overlaps best (so no ground truth goes without a match).
    """

    def __init__(self, high: float, low: float, allow_low_quality_matches: bool = False) -> None:
        if low > high:
            raise ValueError(f"Matcher needs low <= high, got low={low}, high={high}")
        self.high, self.low = high, low
        self.allow_low_quality_matches = allow_low_quality_matches

    def __call__(self, iou: Tensor) -> Tensor:
        """Matched ground-truth index (or a negative code) [M] of an IoU matrix [N_gt, M]."""
        if iou.shape[0] == 0:
            return torch.full((iou.shape[1],), BELOW_LOW_THRESHOLD, dtype=torch.int64,
                              device=iou.device)
        best, matches = iou.max(dim=0)
        out = matches.clone()
        out[best < self.low] = BELOW_LOW_THRESHOLD
        out[(best >= self.low) & (best < self.high)] = BETWEEN_THRESHOLDS
        if self.allow_low_quality_matches:
            best_per_gt = iou.max(dim=1, keepdim=True).values
            _, pred_idx = torch.where((iou == best_per_gt) & (best_per_gt > 0))
            out[pred_idx] = matches[pred_idx]
        return out


class BalancedPositiveNegativeSampler:
    """Draw up to ``batch_size_per_image`` of which at most ``positive_fraction`` positives."""

    def __init__(self, batch_size_per_image: int, positive_fraction: float) -> None:
        self.batch_size_per_image = batch_size_per_image
        self.positive_fraction = positive_fraction

    def __call__(self, matched: Tensor) -> tuple[Tensor, Tensor]:
        """Indices (positives [P], negatives [Q]) drawn from matches [M] (>= 0 positive,
        ``BELOW_LOW_THRESHOLD`` negative, anything else ignored); P + Q <= batch size."""
        positive = torch.where(matched >= 0)[0]
        negative = torch.where(matched == BELOW_LOW_THRESHOLD)[0]
        n_pos = min(positive.numel(), int(self.batch_size_per_image * self.positive_fraction))
        n_neg = min(negative.numel(), self.batch_size_per_image - n_pos)
        pos = positive[torch.randperm(positive.numel(), device=matched.device)[:n_pos]]
        neg = negative[torch.randperm(negative.numel(), device=matched.device)[:n_neg]]
        return pos, neg
