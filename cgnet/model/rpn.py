"""Grasp region proposals: anchors over grasp regions, objectness + box deltas, NMS, top N.

A grasp region is the axis-aligned bound of a ground-truth grasp rectangle
(``box_ops.grasp_bounds``): the RPN says "a grasp lies here", not "an object
lies here". Anchors (``rpn_anchor_sizes`` x ``rpn_aspect_ratios``, h / w) sit
at the centre of every stride-16 cell. Training matches anchors to grasp
bounds (IoU >= 0.5 positive, < 0.3 negative, plus each grasp's best anchor),
samples 128 per image (half positive at most) and returns
``loss_rpn_objectness`` (binary cross-entropy) and ``loss_rpn_box_reg``
(smooth L1).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional

from cgnet.model import box_ops
from cgnet.model.config import CGNetConfig
from cgnet.model.sampling import BalancedPositiveNegativeSampler, Matcher
from cgnet.model.transform import ImageBatch


class AnchorGenerator:
    """Anchors [h * w * A, 4] (x1, y1, x2, y2) [px] in (row, column, anchor) order."""

    def __init__(self, sizes: tuple[float, ...], aspect_ratios: tuple[float, ...],
                 stride: int) -> None:
        self.stride = stride
        ratios = torch.tensor(aspect_ratios, dtype=torch.float32)
        scales = torch.tensor(sizes, dtype=torch.float32)
        h = (scales[None, :] * ratios.sqrt()[:, None]).reshape(-1)
        w = (scales[None, :] / ratios.sqrt()[:, None]).reshape(-1)
        self.cell_anchors = torch.stack([-w, -h, w, h], dim=1) / 2  # [A, 4] around (0, 0)
        self._cache: dict[tuple[int, int], Tensor] = {}

    @property
    def num_anchors(self) -> int:
        return self.cell_anchors.shape[0]

    def __call__(self, feature_size: tuple[int, int]) -> Tensor:
        if feature_size not in self._cache:
            fh, fw = feature_size
            ys = (torch.arange(fh, dtype=torch.float32) + 0.5) * self.stride
            xs = (torch.arange(fw, dtype=torch.float32) + 0.5) * self.stride
            cy, cx = torch.meshgrid(ys, xs, indexing="ij")
            shifts = torch.stack([cx, cy, cx, cy], dim=-1).reshape(-1, 1, 4)
            self._cache[feature_size] = (shifts + self.cell_anchors[None]).reshape(-1, 4)
        return self._cache[feature_size]


class RPNHead(nn.Module):
    """3 x 3 conv + ReLU, then per-anchor objectness [B, A, h, w] and deltas [B, 4A, h, w]."""

    def __init__(self, channels: int, num_anchors: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(channels, channels, 3, padding=1)
        self.cls_logits = nn.Conv2d(channels, num_anchors, 1)
        self.bbox_pred = nn.Conv2d(channels, 4 * num_anchors, 1)
        for layer in (self.conv, self.cls_logits, self.bbox_pred):
            nn.init.normal_(layer.weight, std=0.01)
            nn.init.zeros_(layer.bias)

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        t = functional.relu(self.conv(x))
        return self.cls_logits(t), self.bbox_pred(t)


class GraspRPN(nn.Module):
    """The proposal stage: features -> grasp region proposals (and losses given targets)."""

    def __init__(self, in_channels: int, config: CGNetConfig) -> None:
        super().__init__()
        self.config = config
        self.anchor_generator = AnchorGenerator(config.rpn_anchor_sizes, config.rpn_aspect_ratios,
                                                config.backbone_stride)
        self.head = RPNHead(in_channels, self.anchor_generator.num_anchors)
        self.box_coder = box_ops.BoxCoder()
        self.matcher = Matcher(config.rpn_fg_iou_thresh, config.rpn_bg_iou_thresh,
                               allow_low_quality_matches=True)
        self.sampler = BalancedPositiveNegativeSampler(config.rpn_batch_size_per_image,
                                                       config.rpn_positive_fraction)

    def forward(self, images: ImageBatch, features: Tensor,
                target_bounds: list[Tensor] | None = None
                ) -> tuple[list[Tensor], dict[str, Tensor]]:
        """Proposals per image [K_i, 4] (x1, y1, x2, y2, network px, best first) and, when
        ``target_bounds`` (grasp bounds [N_i, 4] per image) are given, the RPN losses."""
        logits, deltas = self.head(features)
        b, a, fh, fw = logits.shape
        objectness = logits.permute(0, 2, 3, 1).reshape(b, -1)  # [B, h*w*A]
        deltas = deltas.view(b, a, 4, fh, fw).permute(0, 3, 4, 1, 2).reshape(b, -1, 4)
        anchors = self.anchor_generator((fh, fw)).to(features.device)
        proposals = [self._select(objectness[i].detach(), deltas[i].detach(), anchors,
                                  images.sizes[i]) for i in range(b)]
        losses: dict[str, Tensor] = {}
        if target_bounds is not None:
            losses = self._losses(objectness, deltas, anchors, target_bounds)
        return proposals, losses

    def _select(self, scores: Tensor, deltas: Tensor, anchors: Tensor,
                size: tuple[int, int]) -> Tensor:
        cfg = self.config
        pre = cfg.rpn_pre_nms_top_n_train if self.training else cfg.rpn_pre_nms_top_n_test
        post = cfg.rpn_post_nms_top_n_train if self.training else cfg.rpn_post_nms_top_n_test
        top = scores.topk(min(pre, scores.numel())).indices
        boxes = box_ops.clip_boxes(self.box_coder.decode(deltas[top], anchors[top]), size)
        scores = scores[top]
        keep = box_ops.remove_small_boxes(boxes, cfg.rpn_min_size)
        boxes, scores = boxes[keep], scores[keep]
        keep = box_ops.nms(boxes, scores, cfg.rpn_nms_thresh, max_keep=post)
        return boxes[keep]

    def _losses(self, objectness: Tensor, deltas: Tensor, anchors: Tensor,
                target_bounds: list[Tensor]) -> dict[str, Tensor]:
        cls_terms, reg_terms = [], []
        for i, gt in enumerate(target_bounds):
            matched = self.matcher(box_ops.box_iou(gt, anchors))
            pos, neg = self.sampler(matched)
            idx = torch.cat([pos, neg])
            labels = torch.cat([torch.ones_like(pos), torch.zeros_like(neg)]).float()
            n = max(1, idx.numel())
            cls_terms.append(functional.binary_cross_entropy_with_logits(
                objectness[i, idx], labels, reduction="sum") / n)
            if pos.numel():
                target = self.box_coder.encode(gt[matched[pos]], anchors[pos])
                reg_terms.append(functional.smooth_l1_loss(deltas[i, pos], target, beta=1 / 9,
                                                  reduction="sum") / n)
            else:
                reg_terms.append(deltas[i].sum() * 0.0)
        b = len(target_bounds)
        return {"loss_rpn_objectness": torch.stack(cls_terms).sum() / b,
                "loss_rpn_box_reg": torch.stack(reg_terms).sum() / b}
