"""The small network overfits two synthetic scenes: 3 or 4 of the 4 bars found at rank 1
and no grasp for the absent one.

Where one bar in four lands under the paper's test after N steps depends on the CPU's
float rounding: on one machine 150 steps found all 4, on another (2026-12-18, AMD EPYC)
1 of 4 at 150 and 3-4 of 4 from 325 to 400 steps on torch seeds 0, 1 and 2, so 400 steps
and at least 3 of 4."""

from __future__ import annotations

import pytest
import torch

from cgnet.evaluate import evaluate_scenes, predict_scenes
from cgnet.model import CGNet, CGNetConfig
from cgnet.synthetic import synthetic_scenes, synthetic_vocabulary

SIZE = 96  # grasps of 18 x 8 px: large enough for IoU > 0.25 after a short training
STEPS = 400
LR = 3e-3


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.mark.slow
def test_overfits_two_scenes(overfit_trainer):
    torch.manual_seed(0)
    items = synthetic_scenes(2, seed=0, size=SIZE)  # 2 bars + 1 absent colour per scene
    config = CGNetConfig.small(image_size=SIZE, rpn_anchor_sizes=(12.0, 20.0, 32.0),
                               cmd_word_dropout=0.0)
    model = overfit_trainer(CGNet(config, len(synthetic_vocabulary())), items, STEPS, LR)
    metrics = evaluate_scenes(model, items)
    assert metrics["n_target"] == 4 and metrics["n_no_target"] == 2
    assert metrics["R@1"] >= 0.75
    assert metrics["no_target_success"] == 1.0
    for r in predict_scenes(model, items):
        assert (len(r["pred"]) == 0) == (r["target"] < 0)
