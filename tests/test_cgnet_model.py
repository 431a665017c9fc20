"""CGNet stage by stage on 64 x 64 inputs, its losses, the predict API, the ResNet-50 names."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cgnet.model import CGNet, CGNetConfig, ConfigError, scene_inputs
from cgnet.model.backbone import ResNet50Encoder, ResNet50RoiHead, load_resnet50_weights
from cgnet.model.command_encoder import CommandEncoder
from cgnet.synthetic import synthetic_scenes, synthetic_vocabulary
from objects.grasps import Grasp

SIZE = 64


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture
def model() -> CGNet:
    torch.manual_seed(0)
    return CGNet(CGNetConfig.small(image_size=SIZE), len(synthetic_vocabulary()))


@pytest.fixture
def items() -> list[dict]:
    return synthetic_scenes(2, seed=3, size=SIZE)


def test_shapes_through_every_stage(model: CGNet, items: list[dict]):
    model.eval()
    images, tokens, lengths, _ = scene_inputs(items)
    with torch.no_grad():
        batch, _ = model.transform(images)
        assert batch.tensors.shape == (2, 3, SIZE, SIZE) and batch.sizes == [(SIZE, SIZE)] * 2
        features = model.backbone(batch.tensors)
        assert features.shape == (2, model.backbone.out_channels, SIZE // 16, SIZE // 16)
        y_cmd = model._encode_commands(model.command_encoder, tokens, lengths)
        assert [y.shape for y in y_cmd] == [(3, 512), (3, 512)]
        proposals, losses = model.rpn(batch, features)
        assert losses == {}
        for p in proposals:
            assert p.dim() == 2 and p.shape[1] == 4
            assert 0 < p.shape[0] <= model.config.rpn_post_nms_top_n_test
        feats = model.grasp_head.roi_features(features, torch.cat(
            [torch.zeros(len(proposals[0]), 1), proposals[0]], dim=1))
        assert feats.shape == (len(proposals[0]), model.config.roi_feature_dim)
        detections, losses = model.grasp_head(features, proposals, y_cmd)
        assert losses == {} and len(detections) == 2
        assert all(d.dim() == 2 and d.shape[1] == 6 for per in detections for d in per)
        out, losses = model(images, tokens, lengths)
        assert losses == {} and [len(per) for per in out] == [3, 3]


def test_training_losses_finite_and_falling(model: CGNet, items: list[dict]):
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    totals = []
    for _ in range(8):
        losses = model.losses(items)
        assert set(losses) == {"loss_rpn_objectness", "loss_rpn_box_reg",
                               "loss_grasp_classifier", "loss_grasp_box_reg"}
        assert all(torch.isfinite(v) for v in losses.values())
        total = sum(losses.values())
        opt.zero_grad()
        total.backward()
        opt.step()
        totals.append(float(total.detach()))
    assert totals[-1] < totals[0]


def test_losses_with_no_grasps_in_the_image(model: CGNet, items: list[dict]):
    item = dict(items[0], grasps=torch.zeros(0, 5), owner=torch.zeros(0, dtype=torch.int64))
    losses = model.train().losses([item])
    assert all(torch.isfinite(v) for v in losses.values())
    sum(losses.values()).backward()


def test_predict_api(model: CGNet, items: list[dict]):
    vocab = synthetic_vocabulary()
    image = np.ascontiguousarray(items[0]["image"].permute(1, 2, 0).numpy())
    model.train()
    grasps = model.predict(image, "pass me the red bar", vocab)
    assert model.training  # predict restores the mode
    assert isinstance(grasps, list) and all(isinstance(g, Grasp) for g in grasps)
    many = model.predict_many(image[:48], ["pass me the red bar", "hello"], vocab)
    assert len(many) == 2
    with pytest.raises(ValueError, match="RGB uint8"):
        model.predict(image.astype(np.float32), "pass me the red bar", vocab)


def test_command_encoder_uses_last_valid_token_and_word_dropout():
    torch.manual_seed(0)
    enc = CommandEncoder(10, word_dropout=0.5).eval()
    a = enc(torch.tensor([[3, 4, 5, 0, 0]]), torch.tensor([3]))
    b = enc(torch.tensor([[3, 4, 5, 7, 7]]), torch.tensor([3]))
    assert a.shape == (1, 512) and torch.allclose(a, b)  # padding after the end is ignored
    assert (a >= 0).all()  # FC + ReLU
    enc.train()
    outs = {tuple(enc(torch.tensor([[3, 4, 5]]), torch.tensor([3])).detach()[0, :4].tolist())
            for _ in range(8)}
    assert len(outs) > 1  # words randomly replaced by <unk> in training


def test_configs_differ_only_where_they_must():
    small, big = CGNetConfig.small(), CGNetConfig.resnet50()
    differ = {k for k, v in small.to_dict().items() if big.to_dict()[k] != v}
    assert differ == {"backbone", "backbone_norm", "backbone_widths", "roi_output_size",
                      "roi_feature_dim"}
    assert CGNetConfig.from_dict(small.to_dict()) == small
    with pytest.raises(ConfigError, match="backbone"):
        CGNetConfig(backbone="vgg")
    with pytest.raises(ConfigError, match="multiple of 16"):
        CGNetConfig.small(image_size=100)
    with pytest.raises(ConfigError, match="unknown config keys"):
        CGNetConfig.from_dict({**small.to_dict(), "lr": 1.0})


def test_resnet50_names_and_imagenet_loader():
    encoder, head = ResNet50Encoder("frozen_bn"), ResNet50RoiHead("frozen_bn", 14, 2, 16)
    names = {**{k: v.shape for k, v in encoder.state_dict().items()},
             **{k: v.shape for k, v in head.state_dict().items()}}
    # torchvision resnet50 (v1.5): stride on conv2, downsample = (conv, bn)
    assert names["conv1.weight"] == (64, 3, 7, 7)
    assert names["layer1.0.downsample.0.weight"] == (256, 64, 1, 1)
    assert names["layer1.0.downsample.1.running_var"] == (256,)
    assert names["layer3.5.conv3.weight"] == (1024, 256, 1, 1)
    assert names["layer4.0.conv2.weight"] == (512, 512, 3, 3)
    assert names["layer4.2.bn3.bias"] == (2048,)
    assert sum(k.endswith("conv1.weight") or k.endswith("conv2.weight") or
               k.endswith("conv3.weight") or k.endswith("downsample.0.weight")
               for k in names) == 53
    g = torch.Generator().manual_seed(0)
    fake = {k: torch.randn(tuple(s), generator=g) for k, s in names.items()}
    fake.update({"fc.weight": torch.zeros(1000, 2048), "fc.bias": torch.zeros(1000),
                 "bn1.num_batches_tracked": torch.tensor(0)})
    unused = load_resnet50_weights(encoder, head, fake)
    assert unused == ["fc.bias", "fc.weight"]
    assert torch.equal(encoder.layer2[1].conv2.weight, fake["layer2.1.conv2.weight"])
    assert torch.equal(head.layer4[2].bn3.running_mean, fake["layer4.2.bn3.running_mean"])
    del fake["layer4.1.conv1.weight"]
    with pytest.raises(KeyError, match="layer4.1.conv1.weight"):
        load_resnet50_weights(encoder, head, fake)


def test_resnet50_matches_torchvision_names():
    models = pytest.importorskip("torchvision.models")
    ref = {k: v.shape for k, v in models.resnet50().state_dict().items()
           if not k.startswith("fc.") and not k.endswith("num_batches_tracked")}
    encoder, head = ResNet50Encoder("frozen_bn"), ResNet50RoiHead("frozen_bn", 14, 2, 16)
    ours = {**{k: v.shape for k, v in encoder.state_dict().items()},
            **{k: v.shape for k, v in head.state_dict().items()}}
    assert ours == ref
