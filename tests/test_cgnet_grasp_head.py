"""Target assignment (BG / NT / orientation class), the rejection rule and the head's output."""

from __future__ import annotations

import pytest
import torch

from cgnet.model import CGNetConfig
from cgnet.model.backbone import build_backbone
from cgnet.model.config import BG_CLASS, N_CLASSES, N_ORIENT, NT_CLASS, ConfigError
from cgnet.model.grasp_head import (
    GraspHead,
    assign_grasp_labels,
    class_theta,
    orientation_class,
    reject,
)
from cgnet.settings import InferenceSettings, SettingsError
from objects import grasps as geometry

BG, NT = BG_CLASS, NT_CLASS


def test_labels_bg_nt_and_orientation_class():
    # grasps 0, 1 on object 0 (classes 3, 7), grasp 2 on object 1 (class 12)
    owner = torch.tensor([0, 0, 1])
    grasp_class = torch.tensor([3, 7, 12])
    matched = torch.tensor([0, -1, 2, 1, -1])  # ROI -> grasp index, -1 = negative
    target = torch.tensor([0, 1, -1])  # commands: object 0, object 1, absent object
    labels = assign_grasp_labels(matched, owner, grasp_class, target)
    assert labels.tolist() == [[3, BG, NT, 7, BG],
                               [NT, BG, 12, NT, BG],
                               [NT, BG, NT, NT, BG]]


def test_labels_without_ground_truth_are_background():
    labels = assign_grasp_labels(torch.tensor([-1, -1]), torch.zeros(0, dtype=torch.int64),
                                 torch.zeros(0, dtype=torch.int64), torch.tensor([0, -1]))
    assert labels.tolist() == [[BG, BG], [BG, BG]]
    empty = assign_grasp_labels(torch.zeros(0, dtype=torch.int64), torch.tensor([0]),
                                torch.tensor([4]), torch.tensor([0]))
    assert empty.shape == (1, 0)


def test_orientation_classes_match_objects_grasps():
    theta = torch.tensor([-90.0, -80.6, 0.0, 45.0, 89.9])
    assert orientation_class(theta).tolist() == list(geometry.orientation_class(theta.numpy()))
    k = torch.arange(N_ORIENT)
    assert torch.allclose(class_theta(k), torch.tensor(geometry.class_theta(k.numpy()),
                                                       dtype=torch.float32))


def test_reject_when_bg_or_nt_beats_best_orientation():
    def probs(orient: float, bg: float, nt: float) -> torch.Tensor:
        p = torch.zeros(N_CLASSES)
        p[5], p[BG], p[NT] = orient, bg, nt
        return p

    batch = torch.stack([probs(0.5, 0.3, 0.2), probs(0.3, 0.6, 0.1), probs(0.3, 0.1, 0.6),
                         probs(0.4, 0.4, 0.2)])
    assert reject(batch).tolist() == [False, True, True, False]


def test_head_rejects_everything_when_nt_dominates():
    config = CGNetConfig.small(image_size=64)
    _, roi_features = build_backbone(config)
    head = GraspHead(roi_features, config).eval()
    with torch.no_grad():
        head.cls.weight.zero_()
        head.cls.bias.zero_()
        head.cls.bias[NT] = 5.0
        feats = torch.randn(1, config.backbone_widths[3], 4, 4)
        props = [torch.tensor([[4.0, 4, 30, 20], [20.0, 20, 50, 40]])]
        out, losses = head(feats, props, [torch.ones(2, config.cmd_dim)])
        assert losses == {} and [o.shape for o in out[0]] == [(0, 6), (0, 6)]
        head.cls.bias[NT] = 0.0
        head.cls.bias[2] = 5.0  # orientation class 2 wins everywhere
        out, _ = head(feats, props, [torch.ones(1, config.cmd_dim)])
        g = out[0][0]
        assert g.shape[1] == 6 and g.shape[0] >= 1
        assert torch.allclose(g[:, 2], class_theta(torch.tensor([2])).expand(g.shape[0]))
        assert (g[:-1, 5] >= g[1:, 5]).all()  # ranked by score


@pytest.mark.parametrize("box_score", ["target", "orientation"])
def test_ranking_by_on_target_or_best_orientation_probability(box_score: str):
    config = CGNetConfig.small(image_size=64)
    _, roi_features = build_backbone(config)
    head = GraspHead(roi_features, config, InferenceSettings(score=box_score)).eval()
    props = torch.tensor([[4.0, 4, 20, 14], [40.0, 40, 56, 50], [4.0, 40, 20, 50]])
    probs = torch.zeros(3, N_CLASSES)
    probs[0, 4], probs[0, BG], probs[0, NT] = 0.5, 0.49, 0.01  # peaked: best = on target 0.5
    probs[1, 5:8] = torch.tensor([0.15, 0.4, 0.15])  # spread: best 0.4 (class 6), on target 0.7
    probs[1, BG], probs[1, NT] = 0.2, 0.1
    probs[2, 7], probs[2, NT] = 0.3, 0.7  # rejected: NT wins
    g, _ = head._select(probs, torch.zeros(3, N_ORIENT, 4), props)
    assert g.shape[0] == 2
    if box_score == "target":
        assert g[:, 5].tolist() == pytest.approx([0.7, 0.5])
        assert g[0, 2] == pytest.approx(float(class_theta(torch.tensor([6]))[0]))
    else:
        assert g[:, 5].tolist() == pytest.approx([0.5, 0.4])
        assert g[0, 2] == pytest.approx(float(class_theta(torch.tensor([4]))[0]))


def test_unknown_score_is_a_settings_error():
    with pytest.raises(SettingsError, match="score"):
        InferenceSettings(score="max")
    with pytest.raises(ConfigError, match="unknown config keys"):
        CGNetConfig.from_dict({**CGNetConfig.small().to_dict(), "box_score": "target"})


def test_auxiliary_category_loss():
    from cgnet.model import CGNet
    from cgnet.synthetic import synthetic_scenes, synthetic_vocabulary

    torch.manual_seed(0)
    config = CGNetConfig.small(image_size=64, box_category_classes=6, box_category_weight=0.5)
    model = CGNet(config, len(synthetic_vocabulary())).train()
    items = synthetic_scenes(2, seed=0, size=64)
    losses = model.losses(items)
    assert torch.isfinite(losses["loss_grasp_category"])
    assert "loss_grasp_category" not in CGNet(CGNetConfig.small(image_size=64),
                                              len(synthetic_vocabulary())).losses(items)
    bare = [{k: v for k, v in it.items() if k != "category"} for it in items]
    with pytest.raises(ValueError, match="category"):
        model.losses(bare)


def test_target_weight_changes_only_the_classifier_loss():
    from cgnet.model import CGNet
    from cgnet.synthetic import synthetic_scenes, synthetic_vocabulary

    items = synthetic_scenes(2, seed=0, size=64)
    losses = {}
    for w in (1.0, 4.0):
        torch.manual_seed(0)
        model = CGNet(CGNetConfig.small(image_size=64, box_target_weight=w),
                      len(synthetic_vocabulary())).train()
        torch.manual_seed(1)
        losses[w] = model.losses(items)
    assert torch.allclose(losses[1.0]["loss_grasp_box_reg"], losses[4.0]["loss_grasp_box_reg"])
    assert not torch.allclose(losses[1.0]["loss_grasp_classifier"],
                              losses[4.0]["loss_grasp_classifier"])
    with pytest.raises(ValueError, match="box_target_weight"):
        CGNetConfig.small(box_target_weight=0.0)


def test_configure_switches_the_ranking_of_a_built_model():
    from cgnet.model import CGNet

    model = CGNet(CGNetConfig.small(image_size=64), 10)
    assert model.settings.score == "target"
    model.configure(score="orientation")
    assert model.settings.score == model.grasp_head.settings.score == "orientation"
    model.settings = model.settings.with_text(score="target", accept_mass="0.6")
    assert model.grasp_head.settings == InferenceSettings(accept_mass=0.6)
    with pytest.raises(TypeError, match="InferenceSettings"):
        model.settings = {"score": "target"}


def test_accept_by_mass_keeps_a_spread_target_the_paper_rejects():
    """An apple's mass over several angles: no class beats NT, the sum does."""
    props = torch.tensor([[4.0, 4, 20, 14], [40.0, 40, 56, 50]])
    probs = torch.zeros(2, N_CLASSES)
    probs[0, 3:8] = 0.14  # mass 0.7, best 0.14 < NT 0.25
    probs[0, BG], probs[0, NT] = 0.05, 0.25
    probs[1, 6], probs[1, BG], probs[1, NT] = 0.3, 0.1, 0.6  # mass 0.3: refused either way
    for mass, kept in ((None, 0), (0.6, 1), (0.75, 0)):
        config = CGNetConfig.small(image_size=64)
        _, roi_features = build_backbone(config)
        head = GraspHead(roi_features, config, InferenceSettings(accept_mass=mass)).eval()
        g, _ = head._select(probs, torch.zeros(2, N_ORIENT, 4), props)
        assert g.shape[0] == kept
        if kept:
            assert g[0, 5] == pytest.approx(0.7)
    for bad in (0.0, 1.0, -0.2):
        with pytest.raises(SettingsError, match="accept mass"):
            InferenceSettings(accept_mass=bad)
