"""R@k, P@k and no-target success on hand-made predictions."""

from __future__ import annotations

import numpy as np
import pytest

from cgnet.metrics import correct_flags, grasp_metrics, precision_at_k, recall_at_k

GT = np.array([[50.0, 50.0, 0.0, 30.0, 10.0]])
HIT = [50.0, 50.0, 5.0, 30.0, 10.0, 0.9]
WRONG_ANGLE = [50.0, 50.0, 60.0, 30.0, 10.0, 0.8]  # same place, but 60 deg off (>= 30)
FAR = [150.0, 150.0, 0.0, 30.0, 10.0, 0.7]  # no overlap
NONE = np.zeros((0, 6))


def test_correct_flags_use_the_papers_test():
    assert correct_flags(np.array([HIT, WRONG_ANGLE, FAR]), GT, 10) == [True, False, False]
    assert correct_flags(np.array([HIT, FAR]), GT, 1) == [True]
    assert correct_flags(NONE, GT, 5) == []


def test_recall_and_precision_hand_cases():
    flags = [[False, True, False], [True], []]  # sample 3 output nothing
    assert recall_at_k(flags, 1) == pytest.approx(1 / 3)
    assert recall_at_k(flags, 3) == pytest.approx(2 / 3)
    # P@1: correct 0 + 1 over 1 + 1 outputs; P@3: 2 correct over 3 + 1 outputs
    assert precision_at_k(flags, 1) == pytest.approx(1 / 2)
    assert precision_at_k(flags, 3) == pytest.approx(2 / 4)
    assert precision_at_k([[], []], 5) == 0.0
    assert recall_at_k([], 1) is None and precision_at_k([], 1) is None


def test_grasp_metrics_with_no_target_samples():
    preds = [np.array([FAR, HIT, WRONG_ANGLE]), np.array([HIT]), NONE,  # have target
             NONE, np.array([FAR])]  # no target: success, failure
    gts = [GT, GT, GT, np.zeros((0, 5)), np.zeros((0, 5))]
    m = grasp_metrics(preds, gts)
    assert m["n_samples"] == 5 and m["n_target"] == 3 and m["n_no_target"] == 2
    assert m["R@1"] == pytest.approx(1 / 3)
    assert m["R@3"] == m["R@5"] == m["R@10"] == pytest.approx(2 / 3)
    assert m["P@1"] == pytest.approx(1 / 2)
    assert m["P@3"] == m["P@10"] == pytest.approx(2 / 4)
    assert m["no_target_success"] == pytest.approx(1 / 2)


def test_grasp_metrics_edge_cases():
    m = grasp_metrics([NONE], [np.zeros((0, 5))])
    assert m["R@1"] is None and m["no_target_success"] == 1.0
    m = grasp_metrics([np.array([HIT])], [GT])
    assert m["R@1"] == 1.0 and m["P@1"] == 1.0 and m["no_target_success"] is None
    with pytest.raises(ValueError, match="predictions"):
        grasp_metrics([NONE], [])
