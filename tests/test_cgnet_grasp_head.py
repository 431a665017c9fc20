"""Target assignment (BG / NT / orientation class), the rejection rule and the head's output."""

from __future__ import annotations

import pytest
import torch

from cgnet.model import CGNetConfig
from cgnet.model.backbone import build_backbone
from cgnet.model.config import BG_CLASS, N_CLASSES, N_ORIENT, NT_CLASS
from cgnet.model.grasp_head import (
    GraspHead,
    assign_grasp_labels,
    class_theta,
    orientation_class,
    reject,
)
from cgnet.model.views import class_map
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
    config = CGNetConfig.small(image_size=64, box_score=box_score)
    _, roi_features = build_backbone(config)
    head = GraspHead(roi_features, config).eval()
    props = torch.tensor([[4.0, 4, 20, 14], [40.0, 40, 56, 50], [4.0, 40, 20, 50]])
    probs = torch.zeros(3, N_CLASSES)
    probs[0, 4], probs[0, BG], probs[0, NT] = 0.5, 0.49, 0.01  # peaked: best = on target 0.5
    probs[1, 5:8] = torch.tensor([0.15, 0.4, 0.15])  # spread: best 0.4 (class 6), on target 0.7
    probs[1, BG], probs[1, NT] = 0.2, 0.1
    probs[2, 7], probs[2, NT] = 0.3, 0.7  # rejected: NT wins
    g = head._select(probs, torch.zeros(3, N_ORIENT, 4), props)
    assert g.shape[0] == 2
    if box_score == "target":
        assert g[:, 5].tolist() == pytest.approx([0.7, 0.5])
        assert g[0, 2] == pytest.approx(float(class_theta(torch.tensor([6]))[0]))
    else:
        assert g[:, 5].tolist() == pytest.approx([0.5, 0.4])
        assert g[0, 2] == pytest.approx(float(class_theta(torch.tensor([4]))[0]))


def test_unknown_box_score_is_a_config_error():
    from cgnet.model.config import ConfigError

    with pytest.raises(ConfigError, match="box_score"):
        CGNetConfig.small(box_score="max")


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


def test_set_box_score_switches_the_ranking_of_a_built_model():
    from cgnet.model import CGNet

    model = CGNet(CGNetConfig.small(image_size=64), 10)
    assert model.config.box_score == "target"
    model.set_box_score("orientation")
    assert model.config.box_score == model.grasp_head.config.box_score == "orientation"


def test_accept_by_mass_keeps_a_spread_target_the_paper_rejects():
    """An apple's mass over several angles: no class beats NT, the sum does."""
    props = torch.tensor([[4.0, 4, 20, 14], [40.0, 40, 56, 50]])
    probs = torch.zeros(2, N_CLASSES)
    probs[0, 3:8] = 0.14  # mass 0.7, best 0.14 < NT 0.25
    probs[0, BG], probs[0, NT] = 0.05, 0.25
    probs[1, 6], probs[1, BG], probs[1, NT] = 0.3, 0.1, 0.6  # mass 0.3: refused either way
    for mass, kept in ((None, 0), (0.6, 1), (0.75, 0)):
        config = CGNetConfig.small(image_size=64, box_accept_mass=mass)
        _, roi_features = build_backbone(config)
        head = GraspHead(roi_features, config).eval()
        g = head._select(probs, torch.zeros(2, N_ORIENT, 4), props)
        assert g.shape[0] == kept
        if kept:
            assert g[0, 5] == pytest.approx(0.7)
    from cgnet.model.config import ConfigError

    for bad in (0.0, 1.0, -0.2):
        with pytest.raises(ConfigError, match="box_accept_mass"):
            CGNetConfig.small(box_accept_mass=bad)


def test_probe_margin_drops_what_a_probe_explains_better_than_the_command():
    """Three candidates, masses 0.9 / 0.7 / 0.5; the best probe's mass on each 0.95 / 0.99 /
    0.5: with D = 0.2 the second is dropped (0.7 < 0.99 - 0.2), the others kept."""
    props = torch.tensor([[4.0, 4, 20, 14], [40.0, 40, 56, 50], [4.0, 40, 20, 50]])
    probs = torch.zeros(3, N_CLASSES)
    for i, mass in enumerate((0.9, 0.7, 0.5)):
        probs[i, 3], probs[i, BG] = mass, 1.0 - mass
    probe = torch.tensor([0.95, 0.99, 0.5])
    deltas = torch.zeros(3, N_ORIENT, 4)
    for margin, kept in ((None, [0.9, 0.7, 0.5]), (0.2, [0.9, 0.5]), (0.04, [0.5]),
                         (0.3, [0.9, 0.7, 0.5])):
        config = CGNetConfig.small(image_size=64, box_probe_margin=margin)
        _, roi_features = build_backbone(config)
        head = GraspHead(roi_features, config).eval()
        g = head._select(probs, deltas, props, probe=probe if margin else None)
        assert g[:, 5].tolist() == pytest.approx(kept), margin
    from cgnet.model.config import ConfigError, parse_probe_margin

    assert parse_probe_margin("0.2") == 0.2 and parse_probe_margin("none") is None
    for bad in ("0", "1", "-0.1", "wide"):
        with pytest.raises(ConfigError, match="probe margin"):
            parse_probe_margin(bad)
    with pytest.raises(ConfigError, match="box_probe_margin"):
        CGNetConfig.small(box_probe_margin=1.5)
    old = CGNetConfig.small().to_dict()
    del old["box_probe_margin"]  # a checkpoint written before the field existed
    assert CGNetConfig.from_dict(old).box_probe_margin is None


def test_probe_mass_is_the_mean_mass_of_the_best_probe():
    """The one-product form of the probes' masses equals the fusion's own probabilities,
    averaged over the views and summed over the orientations."""
    torch.manual_seed(0)
    config = CGNetConfig.small(image_size=64)
    _, roi_features = build_backbone(config)
    head = GraspHead(roi_features, config).eval()
    d_i = head.f_red.in_features
    y = torch.randn(7, d_i)
    views = [(torch.randn(7, d_i), class_map(v)) for v in ("hflip", "rot180", "rot90")]
    probes = torch.randn(5, head.f_red.out_features)
    with torch.no_grad():
        want = head._mean_probs(y, views, probes)[..., :N_ORIENT].sum(-1).max(dim=0).values
        got = head._probe_mass(y, [v for v, _ in views], probes)
    assert torch.allclose(got, want, atol=1e-5)
