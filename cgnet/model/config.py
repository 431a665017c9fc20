"""The one frozen hyperparameter record of the network (CGNet, Chen et al. 2021).

Fields are grouped by stage prefix as in torchvision's detectors: ``image_*``
(transform), ``backbone_*`` / ``roi_*`` (image encoder and per-ROI head),
``cmd_*`` (command encoder), ``rpn_*`` (grasp proposals) and ``box_*`` (the
fused grasp head). ``CGNetConfig.resnet50()`` is the paper's network;
``CGNetConfig.small()`` changes only what a 2-core CPU needs changed (the
backbone, the per-ROI head and its feature size ``D_I``). Training settings
(learning rate, steps) live in ``cgnet.train``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from objects.grasps import N_ORIENT  # 19 orientation classes over 180 degrees

BG_CLASS = N_ORIENT  # 19: background, nothing graspable in the ROI
NT_CLASS = N_ORIENT + 1  # 20: a grasp, but not on the commanded object
N_CLASSES = N_ORIENT + 2  # 21 logits of the classification branch

BACKBONES = ("resnet50", "small")
NORMS = ("frozen_bn", "group")
SCORES = ("target", "orientation")
# test-time views (``test_flips``): the mirrors and the half turn, and the quarter turns
# and transposes (square frames only), which the training augmentation covers as well
FLIPS = ("hflip", "vflip", "rot180", "rot90", "rot270", "transpose", "antitranspose")


class ConfigError(ValueError):
    """A configuration that cannot build a network (the message lists what is allowed)."""


def _valid_flips(flips: tuple[str, ...]) -> bool:
    return all(f in FLIPS for f in flips) and len(set(flips)) == len(flips)


def parse_flips(text: str) -> tuple[str, ...]:
    """``test_flips`` from a comma-separated list ("hflip,vflip,rot180"; "none" or "" = ())."""
    flips = tuple(f.strip() for f in text.split(",") if f.strip())
    if flips in ((), ("none",)):
        return ()
    if not _valid_flips(flips):
        raise ConfigError(f"test flips {text!r}: each at most once, of {', '.join(FLIPS)} "
                          "(or 'none')")
    return flips


def parse_accept_mass(text: str) -> float | None:
    """``box_accept_mass`` from text: a number in (0, 1), or "none" (the paper's rule)."""
    return _parse_fraction(text, "accept mass", "the paper's rule")


def parse_category_agree(text: str) -> float | None:
    """``box_category_agree`` from text: a number in (0, 1), or "none" (no check)."""
    return _parse_fraction(text, "category agreement", "no check")


def parse_probe_margin(text: str) -> float | None:
    """``box_probe_margin`` from text: a number in (0, 1), or "none" (no check)."""
    return _parse_fraction(text, "probe margin", "no check")


def _parse_fraction(text: str, what: str, off: str) -> float | None:
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 < value < 1.0:
        raise ConfigError(f"{what} {text!r}: a number in (0, 1), or 'none' ({off})")
    return value


@dataclass(frozen=True)
class CGNetConfig:
    """Hyperparameters of CGNet; defaults are the paper's (ResNet-50, 320 px images).

    Image: ``image_size`` is the longer side [px] the transform resizes to;
    ``image_mean`` / ``image_std`` normalise RGB in [0, 1] (ImageNet's).

    Backbone: ``backbone`` in ``BACKBONES``; ``backbone_norm`` in ``NORMS``
    (``frozen_bn`` for ImageNet weights, ``group`` for training from scratch at
    batch 1); ``backbone_widths`` are the small backbone's stage widths
    (stem, stride 4, 8, 16, head map), unused by ResNet-50; ``backbone_blocks16``
    the small backbone's residual blocks at stride 16 (the first one strided).
    ``roi_stride`` is the stride of the map the ROIs are pooled from: 16 (the
    paper's, the encoder's output) or 8 (small backbone only: the stride-16 ROI map
    upsampled and added to a branch from the encoder's stride-8 stage, for grasp
    regions of median 26 px that span under two stride-16 cells). The RPN stays at
    stride 16 either way.

    Per-ROI head: ``roi_output_size`` is the ROI-align grid (ResNet-50: 14,
    then layer4 halves it and global average pooling gives ``roi_feature_dim``
    = D_I = 2048); ``roi_sampling_ratio`` the bilinear samples per bin side.

    Command encoder: ``cmd_embed_dim`` D_E, ``cmd_lstm_dims`` (256, 512),
    ``cmd_dim`` (FC + ReLU, = the fused size), ``cmd_word_dropout`` p of
    replacing a word by ``<unk>`` in training.

    RPN over grasp regions: anchors of ``rpn_anchor_sizes`` [px at
    ``image_size``] x ``rpn_aspect_ratios`` (h / w) per stride-16 cell, matched
    to the axis-aligned bounds of the ground-truth grasp rectangles (sizes fitted
    to the simulated data: bounds of median 26 px, h / w 0.3-3). Positives at
    IoU >= 0.5, not Faster R-CNN's 0.7: grasp regions are small against the
    16 px stride and 0.7 would leave most grasps only their single best anchor.

    Grasp head: ``box_*`` as torchvision's ``roi_heads`` plus
    ``box_fusion_min_negatives`` (the fusion sees the sampled positives plus as
    many negatives, at least this many); at test it scores the
    ``rpn_post_nms_top_n_test`` (the paper's 300) proposals; ``box_nms_thresh``
    applies to the axis-aligned bounds of the decoded rotated grasps.
    ``box_category_classes`` > 0 adds an auxiliary training loss that is not in
    the paper: the object category of each positive ROI predicted from y_img
    (weight ``box_category_weight``), for a backbone without ImageNet features;
    0 = off (the paper). ``box_target_weight`` weighs the orientation classes (the
    labels of ROIs on the commanded object) in the classification cross-entropy
    against BG and NT, a training-only setting that is not in the paper (1 = the
    paper's plain cross-entropy); > 1 counters the few on-target ROIs among many NT
    and BG ones, which otherwise teach the head to reject (docs/cgnet_network.md).
    ``box_score`` is what ranks the kept grasps of a command at test: ``"target"``
    the ROI's probability of lying on the commanded object (the sum of its 19
    orientation probabilities; the default, 4-5 points of R@1 better on the
    simulated test scenes) or ``"orientation"`` that of its best orientation class
    alone (the paper). Either way the paper's rule rejects a candidate and the
    best class gives the angle. ``test_flips`` (test only, not in the paper; ()
    = off) adds views of the image (``FLIPS``: mirrors, turns and transposes, which the
    training augmentation covers): the proposals of the image as it is are also
    pooled from each view's features, and each ROI's class probabilities are the
    mean over the views (a view's orientation classes mapped back: a mirror's
    k <-> 18 - k; a quarter turn's angle lands half-way between two classes, which
    share it) before the rejection rule and the ranking (a frame that is not square
    gets only the views that keep its shape: the mirrors and the half turn); the boxes
    regress from the image as it is (docs/cgnet_network.md "Session 15", "Session 31").
    ``box_accept_mass`` (test only, not in the paper; None = off) keeps as well a
    candidate the paper's rule rejects when its on-target probability (the sum of the 19)
    is above it: a round target spreads its mass over several angles, so that no single
    one beats NT.

    ``cmd_category`` (not in the paper) adds a command-category layer: the category a
    command names, predicted from y_cmd over the ``box_category_classes`` categories of
    the auxiliary ROI head (``python -m cgnet.agree`` fits it). ``box_category_agree``
    (test only, not in the paper; None = off; needs ``cmd_category``) then drops a
    candidate whose ROI is unlikely to be of the commanded category: the agreement
    sum_c p_cmd(c) p_roi(c) (both heads' softmax, the ROI's mean over the test views) must
    be above it. It catches grasps the fusion accepts on an object of another category
    (docs/cgnet_network.md "Session 20").

    ``box_probe_margin`` D (test only, not in the paper; None = off) asks the fusion the
    other way round: each candidate ROI's on-target mass is also computed under a plain
    probe command for every alias of every category ("Pass me the {alias}.", set by
    ``CGNet.set_probes``; ``load_checkpoint`` sets them from the vocabulary), and the
    candidate is dropped when some probe's mass exceeds the command's by more than D: an
    object that another category's name explains far better than the command is that
    other object (docs/cgnet_network.md "Session 21"). Mass as for the score: the mean
    over the test views.
    """

    image_size: int = 320
    image_mean: tuple[float, float, float] = (0.485, 0.456, 0.406)
    image_std: tuple[float, float, float] = (0.229, 0.224, 0.225)

    backbone: str = "resnet50"
    backbone_norm: str = "frozen_bn"
    backbone_widths: tuple[int, ...] = ()
    backbone_blocks16: int = 2
    backbone_stride: int = 16
    roi_stride: int = 16

    roi_output_size: int = 14
    roi_sampling_ratio: int = 2
    roi_feature_dim: int = 2048

    cmd_embed_dim: int = 128
    cmd_lstm_dims: tuple[int, int] = (256, 512)
    cmd_dim: int = 512
    cmd_word_dropout: float = 0.1

    rpn_anchor_sizes: tuple[float, ...] = (16.0, 26.0, 40.0)
    rpn_aspect_ratios: tuple[float, ...] = (0.4, 1.0, 2.5)
    rpn_fg_iou_thresh: float = 0.5
    rpn_bg_iou_thresh: float = 0.3
    rpn_batch_size_per_image: int = 128
    rpn_positive_fraction: float = 0.5
    rpn_pre_nms_top_n_train: int = 2000
    rpn_post_nms_top_n_train: int = 1000
    rpn_pre_nms_top_n_test: int = 1000
    rpn_post_nms_top_n_test: int = 300
    rpn_nms_thresh: float = 0.7
    rpn_min_size: float = 2.0

    box_fg_iou_thresh: float = 0.5
    box_bg_iou_thresh: float = 0.5
    box_batch_size_per_image: int = 128
    box_positive_fraction: float = 0.25
    box_fusion_min_negatives: int = 16
    box_score_thresh: float = 0.0
    box_nms_thresh: float = 0.3
    box_detections_per_command: int = 100
    box_category_classes: int = 0
    box_category_weight: float = 1.0
    box_target_weight: float = 1.0
    box_score: str = "target"
    test_flips: tuple[str, ...] = ()
    box_accept_mass: float | None = None
    cmd_category: bool = False
    box_category_agree: float | None = None
    box_probe_margin: float | None = None

    def __post_init__(self) -> None:
        if self.backbone not in BACKBONES:
            raise ConfigError(f"backbone {self.backbone!r} unknown; use one of {BACKBONES}")
        if self.backbone_norm not in NORMS:
            raise ConfigError(f"backbone_norm {self.backbone_norm!r} unknown; use one of {NORMS}")
        if self.backbone == "small" and len(self.backbone_widths) != 5:
            raise ConfigError("the small backbone needs 5 backbone_widths "
                              f"(stem, stride 4, 8, 16, head map), got {self.backbone_widths}")
        if self.backbone_blocks16 < 1:
            raise ConfigError(f"backbone_blocks16 must be >= 1, got {self.backbone_blocks16}")
        if self.backbone_stride != 16:
            raise ConfigError(f"backbone_stride is 16 for every backbone, "
                              f"got {self.backbone_stride}")
        if self.roi_stride not in (8, 16):
            raise ConfigError(f"roi_stride is 16 or 8, got {self.roi_stride}")
        if self.roi_stride == 8 and self.backbone != "small":
            raise ConfigError("roi_stride 8 needs the small backbone (its stride-8 stage)")
        if self.image_size % self.backbone_stride or self.image_size < 32:
            raise ConfigError(f"image_size must be a multiple of 16 and >= 32, "
                              f"got {self.image_size}")
        if not 0.0 <= self.cmd_word_dropout < 1.0:
            raise ConfigError(f"cmd_word_dropout must be in [0, 1), got {self.cmd_word_dropout}")
        if self.box_score not in SCORES:
            raise ConfigError(f"box_score {self.box_score!r} unknown; use one of {SCORES}")
        if not _valid_flips(self.test_flips):
            raise ConfigError(f"test_flips {self.test_flips!r}: each at most once, of {FLIPS}")
        if self.box_accept_mass is not None and not 0.0 < self.box_accept_mass < 1.0:
            raise ConfigError(f"box_accept_mass must be in (0, 1) or None, "
                              f"got {self.box_accept_mass}")
        if self.cmd_category and self.box_category_classes <= 0:
            raise ConfigError("cmd_category needs the auxiliary ROI category head "
                              "(box_category_classes > 0)")
        if self.box_category_agree is not None:
            if not 0.0 < self.box_category_agree < 1.0:
                raise ConfigError(f"box_category_agree must be in (0, 1) or None, "
                                  f"got {self.box_category_agree}")
            if not self.cmd_category:
                raise ConfigError("box_category_agree needs the command-category layer "
                                  "(cmd_category; fit it with python -m cgnet.agree)")
        if self.box_probe_margin is not None and not 0.0 < self.box_probe_margin < 1.0:
            raise ConfigError(f"box_probe_margin must be in (0, 1) or None, "
                              f"got {self.box_probe_margin}")
        if self.box_target_weight <= 0:
            raise ConfigError(f"box_target_weight must be > 0, got {self.box_target_weight}")
        if self.roi_sampling_ratio < 1:
            raise ConfigError(f"roi_sampling_ratio must be >= 1, got {self.roi_sampling_ratio}")

    @classmethod
    def resnet50(cls, **overrides: object) -> CGNetConfig:
        """The paper's network: ResNet-50 (ImageNet-initialised), D_I = 2048."""
        return cls(**overrides)

    @classmethod
    def small(cls, **overrides: object) -> CGNetConfig:
        """A CPU network (>= 20 FPS at 320 px on 2 cores): 5 light stages, 7 x 7 ROIs -> MLP."""
        base = dict(backbone="small", backbone_norm="group",
                    backbone_widths=(16, 32, 64, 128, 32),
                    roi_output_size=7, roi_feature_dim=512)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def named(cls, name: str, **overrides: object) -> CGNetConfig:
        """``"small"`` or ``"resnet50"``."""
        if name not in BACKBONES:
            raise ConfigError(f"config {name!r} unknown; use one of {BACKBONES}")
        return getattr(cls, name)(**overrides)

    @property
    def n_anchors(self) -> int:
        """Anchors per feature-map cell."""
        return len(self.rpn_anchor_sizes) * len(self.rpn_aspect_ratios)

    def to_dict(self) -> dict:
        """Plain dict (lists for tuples) that ``torch.load(weights_only=True)`` accepts."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> CGNetConfig:
        """Inverse of ``to_dict``; unknown keys are an error (a checkpoint from another model)."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"unknown config keys {unknown}; known: {sorted(names)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})
