"""CGNet: the five-stage pipeline and the predict API.

    images, grasps = transform(images, grasps)
    features = backbone(images.tensors)
    y_cmd = command_encoder(tokens, lengths)
    proposals, rpn_losses = rpn(images, features, grasp_bounds)
    detections, head_losses = grasp_head(features, proposals, y_cmd, targets)

Every stage is built from the config unless passed in. ``forward`` returns
``(grasps, losses)`` always: with targets the losses (and no grasps), without
them the ranked grasps per image per command (and no losses).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
import torch
from torch import Tensor, nn

from cgnet.model import box_ops
from cgnet.model.backbone import build_backbone, load_resnet50_weights, rpn_features
from cgnet.model.command_encoder import CommandEncoder
from cgnet.model.config import CGNetConfig
from cgnet.model.grasp_head import GraspHead
from cgnet.model.rpn import GraspRPN
from cgnet.model.transform import GraspTransform, scale_grasps
from cgnet.model.views import class_map, fits, view_boxes, view_image
from cgnet.vocab import Vocabulary
from objects.grasps import Grasp


def scene_inputs(items: Sequence[dict]) -> tuple[list[Tensor], list[Tensor], list[Tensor],
                                                  list[dict[str, Tensor]]]:
    """(images, tokens, lengths, targets) for ``CGNet.forward`` from dataset scene items
    (``cgnet.data.dataset.CommandGraspDataset``: image, grasps, owner, commands, lengths,
    target, and "category" [M] when the auxiliary category loss is on)."""
    return ([it["image"] for it in items], [it["commands"] for it in items],
            [it["lengths"] for it in items],
            [{k: it[k] for k in ("grasps", "owner", "target", "category") if k in it}
             for it in items])


class CGNet(nn.Module):
    """Language-conditioned grasp detector (Chen, Xu, Lin, Vela 2021).

    ``vocab_size`` = ``len(vocabulary)`` (ids 0 = ``<pad>``, 1 = ``<unk>``).
    """

    def __init__(self, config: CGNetConfig, vocab_size: int,
                 transform: nn.Module | None = None, backbone: nn.Module | None = None,
                 command_encoder: nn.Module | None = None, rpn: nn.Module | None = None,
                 grasp_head: nn.Module | None = None) -> None:
        super().__init__()
        self.config = config
        self.vocab_size = vocab_size
        if backbone is None or grasp_head is None:
            default_backbone, roi_features = build_backbone(config)
            backbone = default_backbone if backbone is None else backbone
            if grasp_head is None:
                grasp_head = GraspHead(roi_features, config)
        if transform is None:
            transform = GraspTransform(config.image_size, config.image_mean, config.image_std,
                                       config.backbone_stride)
        if command_encoder is None:
            command_encoder = CommandEncoder(vocab_size, config.cmd_embed_dim,
                                             config.cmd_lstm_dims, config.cmd_dim,
                                             config.cmd_word_dropout)
        self.transform = transform
        self.backbone = backbone
        self.command_encoder = command_encoder
        self.rpn = GraspRPN(backbone.out_channels, config) if rpn is None else rpn
        self.grasp_head = grasp_head
        # set_probes: the ids move with the model (not saved); the lengths stay on the CPU
        self.register_buffer("probe_ids", None, persistent=False)
        self.probe_lengths: Tensor | None = None
        self._probe_source: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None

    def forward(self, images: list[Tensor], tokens: list[Tensor], lengths: list[Tensor],
                targets: list[dict[str, Tensor]] | None = None
                ) -> tuple[list[list[Tensor]], dict[str, Tensor]]:
        """Images uint8 [3, H_i, W_i]; per image its commands' ids [C_i, L_i] (0-padded) and
        lengths [C_i]; targets per image {"grasps": [N, 5] (x, y, theta, w, h) image px,
        "owner": [N] object index, "target": [C_i] object index or -1 (no target)}.

        Returns (grasps, losses): without targets, per image per command the ranked grasps
        [G, 6] (x, y, theta, w, h, score) in image px and ``{}``; with targets, ``[]`` and
        the four losses (``loss_rpn_*``, ``loss_grasp_*``)."""
        if not (len(images) == len(tokens) == len(lengths)):
            raise ValueError(f"{len(images)} images need as many token and length tensors, "
                             f"got {len(tokens)} and {len(lengths)}")
        gt = None if targets is None else [t["grasps"] for t in targets]
        batch, gt = self.transform(images, gt)
        features = self.backbone(batch.tensors)
        y_cmd = self._encode_commands(tokens, lengths)
        bounds = None if gt is None else [box_ops.grasp_bounds(g) for g in gt]
        proposals, rpn_losses = self.rpn(batch, rpn_features(features), bounds)
        head_targets = None
        if targets is not None:
            head_targets = [{**t, "grasps": g} for g, t in zip(gt, targets, strict=True)]
        views = [] if targets is not None else [
            self._view(images, proposals, batch.sizes, flip) for flip in self.config.test_flips
            if all(fits(flip, im.shape[-1], im.shape[-2]) for im in images)]
        probes = None  # without them the head refuses the check
        if targets is None and self.config.box_probe_margin is not None:
            tokens = self.probe_tokens()
            if tokens is not None:
                probes = self.command_encoder(*tokens)
        detections, head_losses = self.grasp_head(features, proposals, y_cmd, head_targets,
                                                  views, probes)
        detections = [[scale_grasps(d, 1.0 / s) for d in per_image]
                      for per_image, s in zip(detections, batch.scales, strict=False)]
        return detections, {**rpn_losses, **head_losses}

    def _view(self, images: list[Tensor], proposals: list[Tensor],
              sizes: list[tuple[int, int]], view: str) -> tuple[Tensor, list[Tensor], Tensor]:
        """(features, proposals in its px, class map) of the images seen through ``view``
        (``CGNetConfig.test_flips``, ``cgnet.model.views``) for ``GraspHead``: the same
        boxes, moved with the pixels; the class map gives the frame's class probabilities
        from the view's."""
        batch, _ = self.transform([view_image(im, view) for im in images], None)
        boxes = [view_boxes(p, view, w, h) for p, (h, w) in zip(proposals, sizes, strict=True)]
        features = self.backbone(batch.tensors)
        return features, boxes, class_map(view).to(batch.tensors.device)

    def _encode_commands(self, tokens: list[Tensor], lengths: list[Tensor]) -> list[Tensor]:
        """One LSTM pass over every command of the batch; y_cmd [C_i, 512] per image."""
        counts = [t.shape[0] for t in tokens]
        width = max(1, max(t.shape[1] for t in tokens))
        ids = torch.cat([nn.functional.pad(t, (0, width - t.shape[1])) for t in tokens])
        y = self.command_encoder(ids, torch.cat(lengths))
        return list(torch.split(y, counts))

    @torch.no_grad()
    def detect(self, images: list[Tensor], tokens: list[Tensor],
               lengths: list[Tensor]) -> list[list[Tensor]]:
        """Ranked grasps [G, 6] (x, y, theta, w, h, score) per image per command, in eval
        mode (the module's mode is restored)."""
        was_training = self.training
        self.eval()
        try:
            return self(images, tokens, lengths)[0]
        finally:
            self.train(was_training)

    def predict_many(self, image: np.ndarray, texts: Sequence[str], vocab: Vocabulary
                     ) -> list[list[Grasp]]:
        """Ranked grasps per command for one RGB image uint8 [H, W, 3]; [] where the network
        finds the commanded object absent."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"predict needs an RGB uint8 image [H, W, 3], got "
                             f"{image.dtype} {image.shape}")
        ids, lengths = vocab.encode_batch(list(texts))
        img = torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1)))
        out = self.detect([img], [torch.from_numpy(ids)], [torch.from_numpy(lengths)])[0]
        return [[Grasp(*map(float, row[:5]), score=float(row[5])) for row in d] for d in out]

    def predict(self, image: np.ndarray, text: str, vocab: Vocabulary) -> list[Grasp]:
        """Ranked grasps on the object ``text`` asks for in an RGB uint8 image [H, W, 3];
        the empty list = the object is not there."""
        return self.predict_many(image, [text], vocab)[0]

    def set_box_score(self, box_score: str) -> None:
        """Rank test grasps by ``box_score`` ("target" or "orientation", the paper's; see
        ``CGNetConfig``): a test-time setting, the weights are the same."""
        self._set_config(box_score=box_score)

    def set_test_flips(self, flips: Sequence[str]) -> None:
        """Average the class probabilities over these views at test (see
        ``CGNetConfig.test_flips``; () = off): a test-time setting, the weights are the same."""
        self._set_config(test_flips=tuple(flips))

    def set_accept_mass(self, mass: float | None) -> None:
        """Also keep candidates whose on-target mass is above ``mass`` (see
        ``CGNetConfig.box_accept_mass``; None = the paper's rule alone): test-time only."""
        self._set_config(box_accept_mass=mass)

    def set_category_agree(self, agree: float | None) -> None:
        """Drop candidates whose ROI category agrees with the command's below ``agree`` (see
        ``CGNetConfig.box_category_agree``; None = off): test-time only."""
        self._set_config(box_category_agree=agree)

    def set_probe_margin(self, margin: float | None) -> None:
        """Drop candidates that a probe command explains better than the command by more
        than ``margin`` (see ``CGNetConfig.box_probe_margin``; None = off): test-time only."""
        self._set_config(box_probe_margin=margin)

    def set_probes(self, ids: Tensor, lengths: Tensor) -> None:
        """The probe commands of ``box_probe_margin``: token ids [P, L] and lengths [P]
        (``cgnet.commands.probe_commands`` encoded by the model's vocabulary)."""
        if ids.ndim != 2 or lengths.shape != (ids.shape[0],) or ids.shape[0] == 0:
            raise ValueError(f"probe ids [P, L] and lengths [P], got {tuple(ids.shape)} and "
                             f"{tuple(lengths.shape)}")
        self.probe_ids = ids.long().to(next(self.parameters()).device)
        self.probe_lengths = lengths.long().cpu()

    def set_probe_source(self, source: Callable[[], tuple[np.ndarray, np.ndarray]]) -> None:
        """Where the probes come from when first needed: (ids [P, L], lengths [P]) arrays
        (``load_checkpoint``: ``probe_commands`` through the checkpoint's vocabulary)."""
        self._probe_source = source

    def probe_tokens(self) -> tuple[Tensor, Tensor] | None:
        """The probe commands' (ids, lengths), from the source on first use; None: none."""
        if self.probe_ids is None and self._probe_source is not None:
            ids, lengths = self._probe_source()
            self.set_probes(torch.from_numpy(ids), torch.from_numpy(lengths))
        return None if self.probe_ids is None else (self.probe_ids, self.probe_lengths)

    def _set_config(self, **changes: object) -> None:
        """The config with test-time ``changes`` (validated), shared with the head."""
        self.config = dataclasses.replace(self.config, **changes)
        self.grasp_head.config = self.config

    def load_imagenet(self, weights: dict[str, Tensor] | str) -> list[str]:
        """Load torchvision ResNet-50 ImageNet weights (resnet50 config); the unused keys."""
        return load_resnet50_weights(self.backbone, self.grasp_head.roi_features, weights)

    def losses(self, items: Sequence[dict]) -> dict[str, Tensor]:
        """The training losses of a batch of dataset scene items (see ``scene_inputs``)."""
        return self(*scene_inputs(items))[1]

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())
