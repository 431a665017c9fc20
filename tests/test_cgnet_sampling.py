"""Matcher and balanced sampler of cgnet.model.sampling, empty ground truth included."""

from __future__ import annotations

import torch

from cgnet.model.sampling import (
    BELOW_LOW_THRESHOLD,
    BETWEEN_THRESHOLDS,
    BalancedPositiveNegativeSampler,
    Matcher,
)


def test_matcher_thresholds():
    iou = torch.tensor([[0.9, 0.5, 0.1, 0.0],
                        [0.2, 0.6, 0.2, 0.0]])
    assert Matcher(0.7, 0.3)(iou).tolist() == [0, BETWEEN_THRESHOLDS, BELOW_LOW_THRESHOLD,
                                               BELOW_LOW_THRESHOLD]


def test_matcher_low_quality_keeps_each_gt_best():
    iou = torch.tensor([[0.9, 0.5, 0.1, 0.0],
                        [0.2, 0.6, 0.2, 0.0]])
    assert Matcher(0.7, 0.3, allow_low_quality_matches=True)(iou).tolist() == [
        0, 1, BELOW_LOW_THRESHOLD, BELOW_LOW_THRESHOLD]


def test_matcher_empty_ground_truth():
    out = Matcher(0.5, 0.5)(torch.zeros(0, 3))
    assert out.tolist() == [BELOW_LOW_THRESHOLD] * 3


def test_sampler_counts_and_labels():
    torch.manual_seed(0)
    matched = torch.tensor([0, 1, 2, 3, -1, -1, -1, -1, -1, -1, -2, -2])
    pos, neg = BalancedPositiveNegativeSampler(8, 0.25)(matched)
    assert pos.numel() == 2 and neg.numel() == 6
    assert (matched[pos] >= 0).all() and (matched[neg] == BELOW_LOW_THRESHOLD).all()
    pos, neg = BalancedPositiveNegativeSampler(8, 0.5)(torch.full((5,), -1))
    assert pos.numel() == 0 and neg.numel() == 5
