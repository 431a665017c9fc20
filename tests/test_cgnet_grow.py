"""cgnet.grow: a deeper, wider network that starts out computing what the trained one does."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from cgnet.checkpoint import load_checkpoint, load_model
from cgnet.data.dataset import CommandGraspDataset
from cgnet.grow import GrowError, copy_layout, grow, main, split_shares
from cgnet.model import CGNet, CGNetConfig, ConfigError, scene_inputs
from cgnet.model.backbone import norm_groups, upsample2
from cgnet.model.roi_align import roi_align
from cgnet.model.threads import torch_threads
from cgnet.ship import FIXTURE

# The small network shipped from session 6 to 13 (CGNetConfig.small, 4.4 M parameters,
# ROIs at stride 16): what cgnet.grow grows. The shipped weights are grown ones now.
SMALL = Path(__file__).parent / "data" / "cgnet_small_session6.pt"


@pytest.fixture(scope="module")
def small() -> tuple[CGNet, object]:
    model, vocab = load_model(SMALL)
    assert model.config.backbone_blocks16 == CGNetConfig.small().backbone_blocks16
    return model, vocab


def test_copies_stay_inside_their_groupnorm_group():
    src, _ = copy_layout(32, 2)
    assert src.shape == (64,) and sorted(src.tolist()) == sorted(list(range(32)) * 2)
    old_size, new_size = 32 // norm_groups(32), 64 // norm_groups(64)
    for n, j in enumerate(src.tolist()):
        assert n // new_size == j // old_size  # new group = the old channel's group
    with pytest.raises(GrowError, match="GroupNorm"):
        copy_layout(4, 2)  # 4 groups of 1 -> 8 groups of 1: the statistics would change


def test_shares_sum_to_one_and_differ():
    g = torch.Generator().manual_seed(0)
    s = split_shares((5, 3), 3, 0.05, g)
    assert torch.allclose(s.sum(dim=0), torch.ones(5, 3), atol=1e-6)
    assert not torch.allclose(s[0], s[1])


def test_grown_network_detects_what_the_small_one_does(small):
    model, vocab = small
    rng = torch.random.get_rng_state()
    grown = grow(model, blocks16=4, map_channels=64).eval()
    assert torch.equal(rng, torch.random.get_rng_state())  # the caller's RNG untouched
    assert grown.config.backbone_blocks16 == 4 and grown.config.backbone_widths[4] == 64
    assert grown.num_parameters() > model.num_parameters()
    items = [CommandGraspDataset(FIXTURE, "test", vocab=vocab, augment=False)[i]
             for i in range(3)]
    images, tokens, lengths, _ = scene_inputs(items)
    with torch_threads(1):
        want = model.detect(images, tokens, lengths)
        got = grown.detect(images, tokens, lengths)
    n_grasps = 0
    for per_w, per_g in zip(want, got, strict=True):
        for w, g in zip(per_w, per_g, strict=True):
            assert w.shape == g.shape
            assert torch.allclose(w, g, atol=1e-3), (w[:3], g[:3])
            n_grasps += len(w)
    assert n_grasps > 0


def test_copies_learn_apart(small):
    model, vocab = small
    grown = grow(model, map_channels=64).train()
    ds = CommandGraspDataset(FIXTURE, "test", vocab=vocab, augment=False)
    n_objects = len(ds.records[0]["objects"])
    item = {**ds[0], "category": torch.zeros(n_objects, dtype=torch.int64)}  # aux loss input
    losses = grown.losses([item])
    sum(losses.values()).backward()
    grad = grown.grasp_head.roi_features.map_block.conv1.weight.grad
    src, _ = copy_layout(32, 2)
    first = [int((src == 0).nonzero()[k]) for k in range(2)]
    assert grad[first].abs().sum() > 0
    assert not torch.allclose(grad[first[0]], grad[first[1]])


def test_growing_refuses_what_cannot_keep_the_function(small):
    model, _ = small
    fine = grow(model, roi_stride=8)
    big = CGNet(CGNetConfig.resnet50(), 10)
    for net, kwargs, match in [(model, {"map_channels": 48}, "multiple"),
                               (model, {"blocks16": 1}, "never removes"),
                               (fine, {"map_channels": 128}, "stride-8"),
                               (fine, {"roi_stride": 16}, "coarsens"),
                               (big, {}, "small backbone")]:
        with pytest.raises(GrowError, match=match):
            grow(net, **kwargs)
    for make, kwargs, match in [(CGNetConfig.small, {"backbone_blocks16": 0}, "backbone_blocks16"),
                                (CGNetConfig.small, {"roi_stride": 4}, "roi_stride"),
                                (CGNetConfig.resnet50, {"roi_stride": 8}, "small backbone")]:
        with pytest.raises(ConfigError, match=match):
            make(**kwargs)


def test_cli_writes_a_checkpoint_that_loads(tmp_path, capsys):
    out = tmp_path / "grown.pt"
    assert main(["--checkpoint", str(SMALL), "--out", str(out),
                 "--blocks16", "3"]) == 0
    ckpt = load_checkpoint(out)
    assert ckpt.model.config.backbone_blocks16 == 3
    assert "blocks16 3" in capsys.readouterr().out
    assert main(["--checkpoint", str(tmp_path / "absent.pt"), "--out", str(out)]) == 2
    assert "no checkpoint" in capsys.readouterr().err


def test_upsampled_map_pools_what_the_stride16_map_pools():
    g = torch.Generator().manual_seed(0)
    x = torch.rand(1, 4, 10, 12, generator=g)
    xy = torch.rand(20, 2, generator=g) * torch.tensor([150.0, 120.0])
    wh = 16 + torch.rand(20, 2, generator=g) * 60  # >= one stride-16 cell: no length clamp
    rois = torch.cat([torch.zeros(20, 1), xy, xy + wh], dim=1)
    up = upsample2(x)
    assert up.shape == (1, 4, 20, 24)
    assert torch.equal(up[..., ::2, ::2], x)  # cell i of the output samples the input at i/2
    for tv in (True, False):
        want = roi_align(x, rois, 7, 1 / 16, 2, use_torchvision=tv)
        got = roi_align(up, rois, 7, 1 / 8, 2, use_torchvision=tv)
        assert torch.allclose(want, got, atol=1e-5)


def test_stride8_growth_starts_from_the_same_roi_features_and_trains(small):
    model, vocab = small
    grown = grow(model, roi_stride=8).eval()
    assert grown.config.roi_stride == 8 and model.config.roi_stride == 16
    ds = CommandGraspDataset(FIXTURE, "test", vocab=vocab, augment=False)
    image = ds[0]["image"]
    rois = torch.tensor([[0, 40.0, 60.0, 90.0, 80.0], [0, 100.0, 30.0, 130.0, 110.0],
                         [0, 10.0, 200.0, 60.0, 230.0]])
    with torch.no_grad():
        batch, _ = model.transform([image])
        want = model.grasp_head.roi_features(model.backbone(batch.tensors), rois)
        f16, f8 = grown.backbone(batch.tensors)
        assert f8.shape[-1] == 2 * f16.shape[-1]
        got = grown.grasp_head.roi_features((f16, f8), rois)
    assert torch.allclose(want, got, atol=1e-4)
    grown.train()
    item = {**ds[0], "category": torch.zeros(len(ds.records[0]["objects"]), dtype=torch.int64)}
    sum(grown.losses([item]).values()).backward()
    assert grown.grasp_head.roi_features.fine[1].weight.grad.abs().sum() > 0


def test_cli_grows_a_stride8_checkpoint(tmp_path, capsys):
    out = tmp_path / "fine.pt"
    assert main(["--checkpoint", str(SMALL), "--out", str(out),
                 "--roi-stride", "8"]) == 0
    assert load_checkpoint(out).model.config.roi_stride == 8
    assert "ROI stride 8" in capsys.readouterr().out
