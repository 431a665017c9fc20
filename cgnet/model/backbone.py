"""Image encoders (stride 16) and per-ROI heads: ResNet-50 as in the paper, and a small CPU net.

ResNet-50 (torchvision's v1.5 layout and parameter names): ``ResNet50Encoder``
holds conv1, bn1, layer1-3 (1024 channels at stride 16) and
``ResNet50RoiHead`` holds layer4, run on each 14 x 14 ROI and globally
average-pooled to D_I = 2048. ``load_resnet50_weights`` copies a torchvision
``resnet50`` state dict (ImageNet weights a user has on disk; nothing is ever
downloaded) into the two.

Small: three strided conv stages and ``backbone_blocks16`` (default two) residual
blocks to stride 16 (``backbone_widths[3]`` channels); its ROI head runs one more residual block
once on the whole map (to ``backbone_widths[4]`` channels), ROI-aligns a
7 x 7 grid from it and maps that through two FC layers to D_I. The per-ROI
work is two small matrix products, which is what lets the whole model run at
>= 20 FPS on two CPU cores. With ``roi_stride`` 8 the encoder also hands on its
stride-8 stage and the ROI head pools from a stride-8 map: the stride-16 map
upsampled (bilinear) plus a branch (3 x 3 conv, norm, ReLU, 1 x 1 conv) on the
stride-8 features, in the manner of a feature-pyramid lateral. The branch's last
conv starts at zero, so a stride-16 network given the branch starts out pooling the
upsampled map it had (``cgnet.grow --roi-stride 8``).
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import Tensor, nn
from torch.nn import functional

from cgnet.model.config import CGNetConfig
from cgnet.model.roi_align import roi_align

RESNET50_ENCODER_KEYS = ("conv1", "bn1", "layer1", "layer2", "layer3")
RESNET50_HEAD_KEYS = ("layer4",)


class FrozenBatchNorm2d(nn.Module):
    """BatchNorm with fixed statistics and affine parameters (buffers, torchvision's names)."""

    def __init__(self, n: int, eps: float = 1e-5) -> None:
        super().__init__()
        self.eps = eps
        self.register_buffer("weight", torch.ones(n))
        self.register_buffer("bias", torch.zeros(n))
        self.register_buffer("running_mean", torch.zeros(n))
        self.register_buffer("running_var", torch.ones(n))

    def _load_from_state_dict(self, state_dict: dict, prefix: str, *args: object,
                              **kwargs: object) -> None:
        state_dict.pop(prefix + "num_batches_tracked", None)  # BatchNorm2d's counter
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def forward(self, x: Tensor) -> Tensor:
        scale = self.weight * (self.running_var + self.eps).rsqrt()
        shift = self.bias - self.running_mean * scale
        return x * scale.view(1, -1, 1, 1) + shift.view(1, -1, 1, 1)


def norm_groups(channels: int) -> int:
    """GroupNorm groups of a ``group`` norm over ``channels``: 8, or fewer when they do
    not divide the channels."""
    return math.gcd(8, channels)


def make_norm(kind: str, channels: int) -> nn.Module:
    """``frozen_bn`` or ``group`` (``norm_groups(channels)`` groups)."""
    if kind == "frozen_bn":
        return FrozenBatchNorm2d(channels)
    return nn.GroupNorm(norm_groups(channels), channels)


def conv_norm_relu(cin: int, cout: int, stride: int, norm: str) -> nn.Sequential:
    """3 x 3 conv, norm, ReLU."""
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), make_norm(norm, cout),
                         nn.ReLU(inplace=True))


class Bottleneck(nn.Module):
    """ResNet-50 bottleneck (1x1, 3x3 with the stride, 1x1 x4), torchvision's names."""

    expansion = 4

    def __init__(self, cin: int, width: int, stride: int, norm: str) -> None:
        super().__init__()
        cout = width * self.expansion
        self.conv1 = nn.Conv2d(cin, width, 1, bias=False)
        self.bn1 = make_norm(norm, width)
        self.conv2 = nn.Conv2d(width, width, 3, stride, 1, bias=False)
        self.bn2 = make_norm(norm, width)
        self.conv3 = nn.Conv2d(width, cout, 1, bias=False)
        self.bn3 = make_norm(norm, cout)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False),
                                            make_norm(norm, cout))

    def forward(self, x: Tensor) -> Tensor:
        idt = x if self.downsample is None else self.downsample(x)
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.relu(self.bn2(self.conv2(y)))
        return self.relu(self.bn3(self.conv3(y)) + idt)


class BasicBlock(nn.Module):
    """Two 3 x 3 convs with a shortcut (1 x 1 projection when the shape changes)."""

    def __init__(self, cin: int, cout: int, stride: int, norm: str) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = make_norm(norm, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = make_norm(norm, cout)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False),
                                            make_norm(norm, cout))

    def forward(self, x: Tensor) -> Tensor:
        idt = x if self.downsample is None else self.downsample(x)
        y = self.relu(self.bn1(self.conv1(x)))
        return self.relu(self.bn2(self.conv2(y)) + idt)


def _res_layer(cin: int, width: int, blocks: int, stride: int, norm: str) -> nn.Sequential:
    layers = [Bottleneck(cin, width, stride, norm)]
    layers += [Bottleneck(width * 4, width, 1, norm) for _ in range(blocks - 1)]
    return nn.Sequential(*layers)


class ResNet50Encoder(nn.Module):
    """Images [B, 3, H, W] -> features [B, 1024, H/16, W/16] (ResNet-50 base + layer1-3)."""

    out_channels = 1024

    def __init__(self, norm: str) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = make_norm(norm, 64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        self.layer1 = _res_layer(64, 64, 3, 1, norm)
        self.layer2 = _res_layer(256, 128, 4, 2, norm)
        self.layer3 = _res_layer(512, 256, 6, 2, norm)

    def forward(self, x: Tensor) -> Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        return self.layer3(self.layer2(self.layer1(x)))


class ResNet50RoiHead(nn.Module):
    """Features [B, 1024, h, w] + ROIs [K, 5] -> [K, 2048]: 14 x 14 ROI align, layer4, GAP."""

    def __init__(self, norm: str, output_size: int, sampling_ratio: int, stride: int) -> None:
        super().__init__()
        self.layer4 = _res_layer(1024, 512, 3, 2, norm)
        self.output_size, self.sampling_ratio, self.stride = output_size, sampling_ratio, stride
        self.out_dim = 2048

    def map_features(self, features: Tensor) -> Tensor:
        """The map the ROIs are pooled from: the encoder's features themselves."""
        return features

    def pool(self, maps: Tensor, rois: Tensor) -> Tensor:
        """[K, 2048] of ``rois`` [K, 5] on ``maps`` (``map_features``)."""
        x = roi_align(maps, rois, self.output_size, 1.0 / self.stride, self.sampling_ratio)
        return self.layer4(x).mean(dim=(2, 3))

    def forward(self, features: Tensor, rois: Tensor) -> Tensor:
        return self.pool(self.map_features(features), rois)


Features = Tensor | tuple[Tensor, Tensor]


def rpn_features(features: Features) -> Tensor:
    """The stride-16 map of an encoder's output (the RPN's input): the tensor itself, or
    the first of (stride 16, stride 8)."""
    return features[0] if isinstance(features, tuple) else features


class SmallEncoder(nn.Module):
    """Images [B, 3, H, W] -> features [B, widths[3], H/16, W/16]; ``blocks16`` residual
    blocks at stride 16 (the first one strided). With ``keep8`` the output is the pair
    (those features, the stride-8 stage's [B, widths[2], H/8, W/8])."""

    def __init__(self, widths: tuple[int, ...], norm: str, blocks16: int = 2,
                 keep8: bool = False) -> None:
        super().__init__()
        w0, w1, w2, w3 = widths[:4]
        self.stem = nn.Sequential(conv_norm_relu(3, w0, 2, norm), conv_norm_relu(w0, w1, 2, norm))
        self.stage8 = BasicBlock(w1, w2, 2, norm)
        self.stage16 = nn.Sequential(BasicBlock(w2, w3, 2, norm),
                                     *(BasicBlock(w3, w3, 1, norm) for _ in range(blocks16 - 1)))
        self.out_channels = w3
        self.keep8 = keep8

    def forward(self, x: Tensor) -> Features:
        f8 = self.stage8(self.stem(x))
        f16 = self.stage16(f8)
        return (f16, f8) if self.keep8 else f16


def upsample2(x: Tensor) -> Tensor:
    """[B, C, h, w] -> [B, C, 2h, 2w], bilinear, cell i of the output sampling the input at
    i / 2: the geometry of this module's stride-2 convs (and of ``roi_align``'s
    ``aligned=False``), where cell j of a stride-s map sits at pixel s j. So ROI align on the
    output at twice the scale gives what it gives on the input (right and bottom edges
    replicated, as ``roi_align`` clamps there)."""
    h, w = x.shape[-2:]
    x = functional.pad(x, (0, 1, 0, 1), mode="replicate")
    x = functional.interpolate(x, size=(2 * h + 1, 2 * w + 1), mode="bilinear",
                               align_corners=True)
    return x[..., : 2 * h, : 2 * w]


class SmallRoiHead(nn.Module):
    """Features [B, C, h, w] + ROIs [K, 5] -> [K, D_I]: one residual block on the whole map,
    then ROI align (P x P) and two FC + ReLU layers. With ``fine_channels`` > 0 the
    features are (stride 16, stride 8 with that many channels) and the ROIs are pooled
    at ``stride`` 8: ReLU(upsampled map + ``fine``(stride-8 features))."""

    def __init__(self, cin: int, map_channels: int, out_dim: int, norm: str, output_size: int,
                 sampling_ratio: int, stride: int, fine_channels: int = 0) -> None:
        super().__init__()
        self.map_block = BasicBlock(cin, map_channels, 1, norm)
        if (stride == 8) != bool(fine_channels):
            raise ValueError(f"a stride-8 ROI map needs the stride-8 branch and only it: "
                             f"stride {stride}, fine_channels {fine_channels}")
        self.fine = None
        if fine_channels:
            self.fine = nn.Sequential(conv_norm_relu(fine_channels, map_channels, 1, norm),
                                      nn.Conv2d(map_channels, map_channels, 1))
            nn.init.zeros_(self.fine[1].weight)
            nn.init.zeros_(self.fine[1].bias)
        self.fc = nn.Sequential(nn.Linear(map_channels * output_size**2, out_dim),
                                nn.ReLU(inplace=True), nn.Linear(out_dim, out_dim),
                                nn.ReLU(inplace=True))
        self.output_size, self.sampling_ratio, self.stride = output_size, sampling_ratio, stride
        self.out_dim = out_dim

    def map_features(self, features: Features) -> Tensor:
        """The map [B, map_channels, h, w] the ROIs are pooled from (once per image, whatever
        the number of ROIs)."""
        if self.fine is None:
            return self.map_block(features)
        f16, f8 = features
        return functional.relu(upsample2(self.map_block(f16)) + self.fine(f8))

    def pool(self, maps: Tensor, rois: Tensor) -> Tensor:
        """[K, D_I] of ``rois`` [K, 5] on ``maps`` (``map_features``): ROI align, two FCs."""
        x = roi_align(maps, rois, self.output_size, 1.0 / self.stride, self.sampling_ratio)
        return self.fc(x.flatten(1))

    def forward(self, features: Features, rois: Tensor) -> Tensor:
        return self.pool(self.map_features(features), rois)


class MapEncoder(nn.Module):
    """Images -> (encoder features, the ROI head's map of them): a test pass's image stage
    (the frame's and every view's), one module so that it can be traced whole."""

    def __init__(self, encoder: nn.Module, roi_head: nn.Module) -> None:
        super().__init__()
        self.encoder, self.roi_head = encoder, roi_head

    def forward(self, x: Tensor) -> tuple[Features, Tensor]:
        features = self.encoder(x)
        return features, self.roi_head.map_features(features)


def build_backbone(config: CGNetConfig) -> tuple[nn.Module, nn.Module]:
    """(image encoder with ``out_channels``, per-ROI head with ``out_dim`` = D_I)."""
    norm, sr, stride = config.backbone_norm, config.roi_sampling_ratio, config.backbone_stride
    if config.backbone == "resnet50":
        head = ResNet50RoiHead(norm, config.roi_output_size, sr, stride)
        encoder: nn.Module = ResNet50Encoder(norm)
    else:
        fine = config.roi_stride == 8
        encoder = SmallEncoder(config.backbone_widths, norm, config.backbone_blocks16, fine)
        head = SmallRoiHead(encoder.out_channels, config.backbone_widths[4],
                            config.roi_feature_dim, norm, config.roi_output_size, sr,
                            config.roi_stride, config.backbone_widths[2] if fine else 0)
    if head.out_dim != config.roi_feature_dim:
        raise ValueError(f"{config.backbone} gives D_I = {head.out_dim}, "
                         f"config.roi_feature_dim = {config.roi_feature_dim}")
    return encoder, head


def load_resnet50_weights(encoder: ResNet50Encoder, roi_head: ResNet50RoiHead,
                          weights: dict[str, Tensor] | str | Path) -> list[str]:
    """Copy a torchvision ``resnet50`` state dict (a dict or a ``.pth`` path) into the encoder
    (conv1, bn1, layer1-3) and the ROI head (layer4). Returns the keys not used (``fc.*``).
    Raises ``KeyError`` when a needed parameter is missing or shaped differently."""
    if not isinstance(encoder, ResNet50Encoder) or not isinstance(roi_head, ResNet50RoiHead):
        raise TypeError("load_resnet50_weights needs the resnet50 config's encoder and ROI head")
    sd = weights if isinstance(weights, dict) else torch.load(weights, map_location="cpu",
                                                              weights_only=True)
    parts = {RESNET50_ENCODER_KEYS: encoder, RESNET50_HEAD_KEYS: roi_head}
    used: set[str] = set()
    for prefixes, module in parts.items():
        sub = {k: v for k, v in sd.items() if k.split(".")[0] in prefixes}
        missing, _ = module.load_state_dict(sub, strict=False)
        if missing:
            raise KeyError(f"the resnet50 state dict lacks {missing[:5]} ({len(missing)} keys)")
        used |= set(sub)
    return sorted(set(sd) - used)
