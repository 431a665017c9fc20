"""benchmarks.acceptance: the rules and the per-rule top grasp."""

import math

import torch

from benchmarks.acceptance import RULES, top1_per_rule
from cgnet.model import CGNet, CGNetConfig
from cgnet.model.config import BG_CLASS, N_CLASSES, N_ORIENT, NT_CLASS
from cgnet.synthetic import synthetic_vocabulary


def probs_row(orient: list[float], bg: float, nt: float) -> torch.Tensor:
    row = torch.zeros(N_CLASSES)
    row[:len(orient)] = torch.tensor(orient)
    row[BG_CLASS], row[NT_CLASS] = bg, nt
    return row


def test_a_spread_target_is_kept_by_its_mass_and_not_by_the_paper() -> None:
    model = CGNet(CGNetConfig.small(image_size=64), len(synthetic_vocabulary()))
    # ROI 0: an apple, mass 0.77 spread over 6 classes (best 0.15), NT 0.21: the paper
    # rejects it; ROI 1: a sharp, weak one (best 0.3, mass 0.3, NT 0.6): rejected by all
    probs = torch.stack([probs_row([0.15, 0.14, 0.13, 0.13, 0.12, 0.10], 0.02, 0.21),
                         probs_row([0.3], 0.1, 0.6)])
    deltas = torch.zeros(2, N_ORIENT, 4)
    props = torch.tensor([[10.0, 10.0, 30.0, 20.0], [40.0, 40.0, 50.0, 60.0]])
    names = ["paper: p(k*) > max(BG, NT)", "mass > max(BG, NT)", "mass > 0.8"]
    rows = top1_per_rule(probs, deltas, props, model, [RULES[n] for n in names])
    assert rows.shape == (3, 6)
    assert math.isnan(rows[0, 0]) and math.isnan(rows[2, 0])  # paper, mass > 0.8: nothing
    x, y, theta, w, h, mass = rows[1].tolist()
    assert (x, y) == (20.0, 15.0)  # ROI 0's centre (zero deltas)
    assert abs(mass - 0.77) < 1e-5
    assert -90.0 <= theta < -80.0  # class 0's angle, its best orientation
