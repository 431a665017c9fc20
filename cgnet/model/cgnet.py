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
from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor, nn

from cgnet.model import box_ops
from cgnet.model.backbone import MapEncoder, build_backbone, load_resnet50_weights, rpn_features
from cgnet.model.command_encoder import CommandEncoder
from cgnet.model.config import CGNetConfig
from cgnet.model.grasp_head import GraspHead
from cgnet.model.int8 import Calibration, Int8Twin, check_calibration
from cgnet.model.rpn import GraspRPN
from cgnet.model.transform import GraspTransform, ImageBatch, scale_grasps
from cgnet.model.views import class_map, fits, view_boxes, view_image
from cgnet.settings import InferenceSettings, SettingsError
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

    ``vocab_size`` = ``len(vocabulary)`` (ids 0 = ``<pad>``, 1 = ``<unk>``); ``settings``
    how it answers at test time (``cgnet.settings``; default the paper's rule);
    ``int8_ranges`` the calibrated ranges ``settings.precision = "int8"`` needs
    (``cgnet.model.int8``; a checkpoint carries them).
    """

    def __init__(self, config: CGNetConfig, vocab_size: int,
                 settings: InferenceSettings | None = None,
                 transform: nn.Module | None = None, backbone: nn.Module | None = None,
                 command_encoder: nn.Module | None = None, rpn: nn.Module | None = None,
                 grasp_head: nn.Module | None = None,
                 int8_ranges: Calibration | None = None) -> None:
        super().__init__()
        self.config = config
        self.vocab_size = vocab_size
        self._int8_ranges: Calibration | None = None
        self._twin: Int8Twin | None = None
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
        if int8_ranges is not None:
            self.int8_ranges = int8_ranges
        self.settings = InferenceSettings() if settings is None else settings

    @property
    def settings(self) -> InferenceSettings:
        """The test-time settings (shared with the grasp head, which applies them)."""
        return self.grasp_head.settings

    @settings.setter
    def settings(self, settings: InferenceSettings) -> None:
        if not isinstance(settings, InferenceSettings):
            raise TypeError(f"settings must be InferenceSettings, got {type(settings).__name__}")
        if settings.precision == "int8" and self._int8_ranges is None:
            raise SettingsError("int8 precision needs weights shipped with int8 ranges "
                                "(python -m cgnet.ship --checkpoint MODEL --calibrate DATA); "
                                "these have none: use float32")
        self.grasp_head.settings = settings

    @property
    def int8_ranges(self) -> Calibration | None:
        """The calibrated int8 ranges (``cgnet.model.int8.calibrate``), or None."""
        return self._int8_ranges

    @int8_ranges.setter
    def int8_ranges(self, ranges: Calibration | None) -> None:
        if ranges is not None:
            check_calibration(self, ranges)
        elif self.settings.precision == "int8":
            raise SettingsError("the settings ask for int8: set precision float32 first")
        self._int8_ranges = None if ranges is None else {k: list(v) for k, v in ranges.items()}
        self._twin = None

    def train(self, mode: bool = True) -> CGNet:
        """As ``nn.Module.train``. Training changes the weights the int8 ranges were measured
        on, so they are dropped (and an int8 setting becomes float32): a trained model is
        calibrated again when it is shipped (``cgnet.ship --calibrate``)."""
        if mode:
            self._twin = None
            if self._int8_ranges is not None:
                self._int8_ranges = None
                self.configure(precision="float32")
        return super().train(mode)

    def load_state_dict(self, state_dict: dict, strict: bool = True, assign: bool = False
                        ) -> object:
        """As ``nn.Module.load_state_dict``; the int8 twin is rebuilt from the new weights."""
        self._twin = None
        return super().load_state_dict(state_dict, strict=strict, assign=assign)

    def _test_stages(self) -> tuple[nn.Module, nn.Module, GraspHead]:
        """(encoder of images to (features, ROI map), command encoder, grasp head) of a test
        pass: the float modules, or with int8 precision their int8 twin (built from the
        weights on first use)."""
        if self.settings.precision == "float32":
            return (MapEncoder(self.backbone, self.grasp_head.roi_features),
                    self.command_encoder, self.grasp_head)
        if self._twin is None:
            self._twin = Int8Twin(self, self._int8_ranges, self.config.image_size)
        self._twin.grasp_head.settings = self.settings
        return self._twin.encoder, self._twin.command_encoder, self._twin.grasp_head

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
        if targets is not None:
            y_cmd = self._encode_commands(self.command_encoder, tokens, lengths)
            features = self.backbone(batch.tensors)
            bounds = [box_ops.grasp_bounds(g) for g in gt]
            proposals, rpn_losses = self.rpn(batch, rpn_features(features), bounds)
            head_targets = [{**t, "grasps": g} for g, t in zip(gt, targets, strict=True)]
            _, head_losses = self.grasp_head(features, proposals, y_cmd, head_targets)
            return [], {**rpn_losses, **head_losses}
        encoder, command_encoder, head = self._test_stages()
        y_cmd = self._encode_commands(command_encoder, tokens, lengths)
        features, maps = encoder(batch.tensors)
        proposals, _ = self.rpn(batch, rpn_features(features))
        views = [self._view(encoder, images, batch, proposals, flip)
                 for flip in self.settings.test_flips
                 if all(fits(flip, im.shape[-1], im.shape[-2]) for im in images)]
        detections = head.detect(maps, proposals, y_cmd, views)
        return [[scale_grasps(d, 1.0 / s) for d in per_image]
                for per_image, s in zip(detections, batch.scales, strict=False)], {}

    def _view(self, encoder: nn.Module, images: list[Tensor], batch: ImageBatch,
              proposals: list[Tensor], view: str) -> tuple[Tensor, list[Tensor], Tensor]:
        """(ROI map, proposals in its px, class map) of the images seen through ``view``
        (``InferenceSettings.test_flips``, ``cgnet.model.views``) for ``GraspHead.detect``:
        the same boxes, moved with the pixels; the class map gives the frame's class
        probabilities from the view's. Where the batch is the images neither resized nor
        padded, the view is taken of the normalised batch (the same numbers as normalising
        the view)."""
        h, w = batch.tensors.shape[-2:]
        if all(s == 1.0 for s in batch.scales) and all(sz == (h, w) for sz in batch.sizes):
            tensors = view_image(batch.tensors, view)
        else:
            tensors = self.transform([view_image(im, view) for im in images], None)[0].tensors
        boxes = [view_boxes(p, view, sw, sh) for p, (sh, sw) in
                 zip(proposals, batch.sizes, strict=True)]
        return encoder(tensors)[1], boxes, class_map(view).to(tensors.device)

    def _encode_commands(self, encoder: nn.Module, tokens: list[Tensor],
                         lengths: list[Tensor]) -> list[Tensor]:
        """One LSTM pass over every command of the batch; y_cmd [C_i, 512] per image."""
        counts = [t.shape[0] for t in tokens]
        width = max(1, max(t.shape[1] for t in tokens))
        ids = torch.cat([nn.functional.pad(t, (0, width - t.shape[1])) for t in tokens])
        y = encoder(ids, torch.cat(lengths))
        return list(torch.split(y, counts))

    @torch.no_grad()
    def detect(self, images: list[Tensor], tokens: list[Tensor],
               lengths: list[Tensor]) -> list[list[Tensor]]:
        """Ranked grasps [G, 6] (x, y, theta, w, h, score) per image per command, in eval
        mode (the module's mode is restored)."""
        if not self.training:
            return self(images, tokens, lengths)[0]
        self.eval()
        try:
            return self(images, tokens, lengths)[0]
        finally:
            self.train()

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

    def configure(self, **changes: object) -> None:
        """Replace test-time settings (``InferenceSettings`` fields: ``test_flips``,
        ``accept_mass``, ``score``, ``view_rois``, ``precision``), validated; the weights are
        the same."""
        self.settings = dataclasses.replace(self.settings, **changes)

    def load_imagenet(self, weights: dict[str, Tensor] | str) -> list[str]:
        """Load torchvision ResNet-50 ImageNet weights (resnet50 config); the unused keys."""
        self._twin = None
        return load_resnet50_weights(self.backbone, self.grasp_head.roi_features, weights)

    def losses(self, items: Sequence[dict]) -> dict[str, Tensor]:
        """The training losses of a batch of dataset scene items (see ``scene_inputs``)."""
        return self(*scene_inputs(items))[1]

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())
