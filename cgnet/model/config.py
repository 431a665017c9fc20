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
# what the head is trained to find (``CGNetConfig.box_task``): CGNet's grasps on the
# commanded object; the paper's baselines' task-agnostic grasps; the commanded object's box
TASKS = ("command", "agnostic", "retrieval")
NORMS = ("frozen_bn", "group")


class ConfigError(ValueError):
    """A configuration that cannot build a network (the message lists what is allowed)."""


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
    ``box_task`` is what the head is trained to find (``TASKS``): ``command`` is CGNet's
    (grasps on the object the command asks for); ``agnostic`` is the paper's task-agnostic
    grasp detector (its Agn-Rnd and, with the category head, Obj-Gr baselines: the same
    stages with y_M = f_red(y_img), no command, every grasp of every object labelled with
    its orientation, never NT; detections carry the ROI's category probabilities after the
    score); ``retrieval`` is the cascade's object retrieval (the same network trained on the
    objects' axis-aligned boxes, read from the segmentation, in place of their grasps, theta
    0: its top detection is the box of the commanded object, none = not there;
    ``cgnet.baselines``).
    How the trained network answers at test time (the views, the acceptance mass, the
    ranking score) is not architecture: ``cgnet.settings.InferenceSettings``.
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
    box_task: str = "command"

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
        if self.box_target_weight <= 0:
            raise ConfigError(f"box_target_weight must be > 0, got {self.box_target_weight}")
        if self.box_task not in TASKS:
            raise ConfigError(f"box_task {self.box_task!r} unknown; use one of {TASKS}")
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
