"""The fused grasp head: ROI features, the command fusion, location and classification.

For ROI r and command c (the paper's Fig. 2): y_img[r] = roi_features(ROI r)
in R^{D_I}; y_M[c, r] = f_red(y_img[r]) (.) y_cmd[c] (Hadamard product); the
location branch regresses (x, y, w, h) deltas per orientation class from
y_img alone; the classification branch scores 19 orientations + BG + NT from
y_M (21 logits).

Training: proposals (plus the ground-truth grasp bounds) are matched to the
grasp bounds (IoU >= 0.5 positive, else negative) and 128 are sampled per
image (at most a quarter positive). The location loss covers the positives
(each regressed in its matched grasp's orientation class, whatever the
command: the branch never sees it). Only the positives plus as many negatives
(at least ``box_fusion_min_negatives``) go through the fusion; labels are BG
for a negative ROI, NT for a positive one on an object other than the
command's target, else the matched grasp's orientation class.

Test: for each command and ROI the winning orientation class k* gives the
grasp (its deltas, theta = the class centre); a candidate is rejected when
max(p(BG), p(NT)) > p(k*); the score is the ROI's on-target probability, the
sum of its orientation probabilities (``score="target"``, the default) or
p(k*) (``"orientation"``, the paper); NMS on the grasps' bounds; ranked by
score. ``accept_mass`` also keeps a candidate whose on-target mass is above it.
With ``test_flips`` the class probabilities are first averaged over views of
the image (mirrors, turns: ``CGNet``, ``cgnet.model.views``); with ``view_rois`` = n
only each command's n most on-target ROIs of the frame are pooled in the views and may
answer. These four are the head's ``settings`` (``cgnet.settings.InferenceSettings``),
not its config.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch.nn import functional

from cgnet.model import box_ops
from cgnet.model.config import BG_CLASS, N_CLASSES, N_ORIENT, NT_CLASS, CGNetConfig
from cgnet.model.sampling import BalancedPositiveNegativeSampler, Matcher
from cgnet.settings import InferenceSettings
from objects import grasps as geometry


def orientation_class(theta: Tensor) -> Tensor:
    """Orientation class [N] (int64 in [0, 19)) of angles [N] [deg] (``objects.grasps``')."""
    k = geometry.orientation_class(theta.detach().cpu().numpy().reshape(-1))
    return torch.as_tensor(k, dtype=torch.int64, device=theta.device)


def class_theta(k: Tensor) -> Tensor:
    """Centre angle [N] [deg] of orientation classes [N] (``objects.grasps``')."""
    t = geometry.class_theta(k.detach().cpu().numpy().reshape(-1))
    return torch.as_tensor(t, dtype=torch.float32, device=k.device)


def assign_grasp_labels(matched: Tensor, owner: Tensor, grasp_class: Tensor,
                        target: Tensor) -> Tensor:
    """Labels [C, R] for ROIs matched to grasps ``matched`` [R] (grasp index, < 0 = negative)
    under commands asking for objects ``target`` [C] (-1 = no target): BG for a negative ROI,
    NT for one on a grasp whose ``owner`` [N] is not the target, else ``grasp_class`` [N]."""
    c, r = target.shape[0], matched.shape[0]
    labels = torch.full((c, r), BG_CLASS, dtype=torch.int64, device=matched.device)
    pos = matched >= 0
    if owner.numel() == 0 or not bool(pos.any()):
        return labels
    m = matched.clamp(min=0)
    on_target = owner[m][None, :] == target[:, None]  # [C, R]
    fg = torch.where(on_target, grasp_class[m][None, :].expand(c, r),
                     torch.full_like(labels, NT_CLASS))
    return torch.where(pos[None, :], fg, labels)


def agnostic_labels(matched: Tensor, grasp_class: Tensor) -> Tensor:
    """Labels [1, R] of a task-agnostic head (``box_task="agnostic"``) for ROIs matched to
    grasps ``matched`` [R] (< 0 = negative): BG, else the grasp's orientation class."""
    labels = torch.full((1, matched.shape[0]), BG_CLASS, dtype=torch.int64,
                        device=matched.device)
    if grasp_class.numel() == 0:
        return labels
    pos = matched >= 0
    return torch.where(pos[None, :], grasp_class[matched.clamp(min=0)][None, :], labels)


def reject(probs: Tensor) -> Tensor:
    """Mask [...] of candidates to drop: max(p(BG), p(NT)) beats the best orientation score.

    ``probs`` [..., 21]: 19 orientations, BG, NT (softmax or any monotone scores)."""
    best = probs[..., :N_ORIENT].max(dim=-1).values
    return torch.maximum(probs[..., BG_CLASS], probs[..., NT_CLASS]) > best


IGNORED_CATEGORY = -1  # the category index of a nameless object: no category loss


class GraspHead(nn.Module):
    """ROI features + commands -> per-command ranked grasps (and losses given targets)."""

    def __init__(self, roi_features: nn.Module, config: CGNetConfig,
                 settings: InferenceSettings | None = None) -> None:
        super().__init__()
        d_i, d_m = config.roi_feature_dim, config.cmd_dim
        self.config = config
        self.settings = InferenceSettings() if settings is None else settings
        self.roi_features = roi_features
        self.loc = nn.Linear(d_i, 4 * N_ORIENT)
        self.f_red = nn.Linear(d_i, d_m)
        self.cls = nn.Linear(d_m, N_CLASSES)
        self.category = (nn.Linear(d_i, config.box_category_classes)
                         if config.box_category_classes > 0 else None)
        nn.init.normal_(self.loc.weight, std=0.001)
        nn.init.zeros_(self.loc.bias)
        class_weight = torch.ones(N_CLASSES)
        class_weight[:N_ORIENT] = config.box_target_weight
        self.register_buffer("class_weight", class_weight, persistent=False)
        self.coder = box_ops.GraspCoder()
        self.matcher = Matcher(config.box_fg_iou_thresh, config.box_bg_iou_thresh)
        self.sampler = BalancedPositiveNegativeSampler(config.box_batch_size_per_image,
                                                       config.box_positive_fraction)

    def forward(self, features: Tensor, proposals: list[Tensor], commands: list[Tensor],
                targets: list[dict[str, Tensor]] | None = None
                ) -> tuple[list[list[Tensor]], dict[str, Tensor]]:
        """``features`` [B, C_f, h, w]; ``proposals`` [K_i, 4] per image; ``commands`` y_cmd
        [C_i, 512] per image; ``targets`` per image {"grasps": [N, 5] (network px), "owner":
        [N], "target": [C_i], optionally "category": [M] object categories}.

        Without targets: ``detect`` on the features' ROI map, and no losses; with targets:
        the losses ``loss_grasp_classifier``, ``loss_grasp_box_reg`` (and
        ``loss_grasp_category`` when ``box_category_classes`` > 0) and no grasps."""
        if targets is None:
            return self.detect(self.roi_features.map_features(features), proposals,
                               commands), {}
        return [], self._losses(features, proposals, commands, targets)

    def detect(self, maps: Tensor, proposals: list[Tensor], commands: list[Tensor],
               views: Sequence[tuple[Tensor, list[Tensor], Tensor]] = ()
               ) -> list[list[Tensor]]:
        """Grasps per image per command [G, 6] (x, y, theta, w, h, score) best first, network
        px (a task-agnostic head with a category head: [G, 6 + categories], the ROI's
        category probabilities after the score), from the ROI head's maps of the images
        (``roi_features.map_features``). ``views``: more views of the same images as (their
        maps, the same proposals in that view's px, class map [21, 21]:
        ``cgnet.model.views.class_map``): each ROI's class probabilities are averaged over
        the image and its views (each view's mapped back to the image's orientation
        classes) before selection; the deltas come from the image's map."""
        y_img = self.roi_features.pool(maps, _with_batch_index(proposals))
        frames, start = [], 0  # per image: its ROI features, class probabilities, candidates
        for props, y_cmd in zip(proposals, commands, strict=True):
            y = y_img[start:start + props.shape[0]]
            start += props.shape[0]
            logits = self._class_logits(y, y_cmd)  # [C, K, 21]
            probs = functional.softmax(logits, dim=-1)
            frames.append((y, probs, self._candidates(logits, bool(views))))
        sums = [probs.gather(1, picks[..., None].expand(-1, -1, N_CLASSES))
                for _, probs, picks in frames]  # [C, M, 21] per image
        if views:
            self._add_views(views, frames, commands, sums)
        out = []
        for props, (y, _, picks), total in zip(proposals, frames, sums, strict=True):
            deltas = self.loc(y).view(-1, N_ORIENT, 4)
            picked = []
            for p, rois in zip(total / (1 + len(views)), picks, strict=True):
                grasps, i = self._select(p, deltas[rois], props[rois])
                picked.append((grasps, rois[i]))
            if self.config.box_task == "agnostic" and self.category is not None:
                cats = functional.softmax(self.category(y), dim=-1)
                out.append([torch.cat([g, cats[i]], dim=1) for g, i in picked])
            else:
                out.append([g for g, _ in picked])
        return out

    def _roi_feats(self, features: Tensor, boxes: list[Tensor]) -> Tensor:
        return self.roi_features(features, _with_batch_index(boxes))

    def _candidates(self, logits: Tensor, views: bool) -> Tensor:
        """The ROIs [C, M] each command may answer with, from the frame's class logits
        [C, K, 21]: every one, or with views and ``settings.view_rois`` = n, its n of most
        on-target probability (ranked by its log-odds, which do not round to 1 as the
        probability does; ties by ROI order)."""
        c, k = logits.shape[:2]
        n = self.settings.view_rois
        if not views or n is None or n >= k:
            return torch.arange(k, device=logits.device).expand(c, k)
        odds = (torch.logsumexp(logits[..., :N_ORIENT], dim=-1)
                - torch.logsumexp(logits[..., N_ORIENT:], dim=-1))
        return odds.sort(dim=1, descending=True, stable=True).indices[:, :n]

    def _add_views(self, views: Sequence[tuple[Tensor, list[Tensor], Tensor]],
                   frames: list[tuple[Tensor, Tensor, Tensor]], commands: list[Tensor],
                   sums: list[Tensor]) -> None:
        """Add to ``sums`` (per image [C, M, 21]) each view's class probabilities of the
        same candidate ROIs, mapped to the frame's classes; the views pool only the ROIs
        some command of their image may answer with, every view's in one pass (the views'
        maps stacked as one batch)."""
        seen = [torch.unique(picks) for _, _, picks in frames]  # sorted ROI indices
        where = [torch.searchsorted(s, picks.contiguous())
                 for s, (_, _, picks) in zip(seen, frames, strict=True)]
        n_views = len(views)
        maps = torch.cat([m for m, _, _ in views])  # view v, image i at v * images + i
        boxes = [b[s] for _, per_image, _ in views
                 for b, s in zip(per_image, seen, strict=True)]
        mappings = torch.stack([mapping for _, _, mapping in views])  # [V, 21, 21]
        y_v = self.roi_features.pool(maps, _with_batch_index(boxes))
        per_view = y_v.view(n_views, sum(s.numel() for s in seen), y_v.shape[-1])
        start = 0
        for i, (s, pos, y_cmd) in enumerate(zip(seen, where, commands, strict=True)):
            n = s.numel()
            y = per_view[:, start:start + n].reshape(n_views * n, y_v.shape[-1])  # view-major
            start += n
            probs = self._class_probs(y, y_cmd)  # [C, V * n_i, 21]
            probs = probs.view(probs.shape[0], n_views, n, N_CLASSES)
            index = pos[:, None, :, None].expand(-1, n_views, -1, N_CLASSES)
            picked = probs.gather(2, index)  # [C, V, M, 21]
            sums[i] = sums[i] + torch.einsum("cvmk,vkl->cml", picked, mappings)

    def _class_logits(self, y: Tensor, y_cmd: Tensor) -> Tensor:
        """Class logits [C, K, 21] of ROI features y_img [K, D_I] under y_cmd [C, 512]."""
        return self.cls(self._fuse(y, y_cmd))

    def _class_probs(self, y: Tensor, y_cmd: Tensor) -> Tensor:
        """Class probabilities [C, K, 21] of ROI features y_img [K, D_I] under y_cmd [C, 512]."""
        return functional.softmax(self._class_logits(y, y_cmd), dim=-1)

    def _fuse(self, y: Tensor, y_cmd: Tensor) -> Tensor:
        """y_M [C, K, 512] of ROI features [K, D_I] under commands [C, 512]: the Hadamard
        product, or f_red(y_img) for every command where the head is task-agnostic."""
        reduced = self.f_red(y)[None]
        if self.config.box_task == "agnostic":
            return reduced.expand(y_cmd.shape[0], -1, -1)
        return reduced * y_cmd[:, None]

    def _select(self, probs: Tensor, deltas: Tensor, props: Tensor) -> tuple[Tensor, Tensor]:
        """Grasps [G, 6] of one command from class probabilities [K, 21], and the index [G]
        of the proposal each came from."""
        orient = probs[:, :N_ORIENT]
        best, k = orient.max(dim=1)
        mass = orient.sum(dim=1)
        score = mass if self.settings.score == "target" else best
        accept = ~reject(probs)
        if self.settings.accept_mass is not None:
            accept |= mass > self.settings.accept_mass
        keep = torch.where(accept & (score > self.config.box_score_thresh))[0]
        d = deltas[keep, k[keep]]
        grasps = self.coder.decode(d, props[keep], class_theta(k[keep]))
        score = score[keep]
        order = box_ops.nms(box_ops.grasp_bounds(grasps), score, self.config.box_nms_thresh,
                            max_keep=self.config.box_detections_per_command)
        return torch.cat([grasps[order], score[order, None]], dim=1), keep[order]

    def _losses(self, features: Tensor, proposals: list[Tensor], commands: list[Tensor],
                targets: list[dict[str, Tensor]]) -> dict[str, Tensor]:
        cfg = self.config
        boxes, matches, n_pos, grasp_class = [], [], [], []
        for props, t in zip(proposals, targets, strict=True):
            bounds = box_ops.grasp_bounds(t["grasps"])
            cand = torch.cat([props, bounds])
            matched = self.matcher(box_ops.box_iou(bounds, cand))
            pos, neg = self.sampler(matched)
            neg = neg[: max(pos.numel(), cfg.box_fusion_min_negatives)]
            idx = torch.cat([pos, neg])
            boxes.append(cand[idx])
            matches.append(matched[idx])
            n_pos.append(pos.numel())
            grasp_class.append(orientation_class(t["grasps"][:, 2]))
        y_img = self._roi_feats(features, boxes)
        cls_terms, reg_terms, cat_terms, start = [], [], [], 0
        for i, t in enumerate(targets):
            y = y_img[start:start + boxes[i].shape[0]]
            start += boxes[i].shape[0]
            if cfg.box_task == "agnostic":  # one set of labels whatever the command
                labels = agnostic_labels(matches[i], grasp_class[i])
                logits = self.cls(self._fuse(y, commands[i][:1]))  # [1, R, 21]
            else:
                labels = assign_grasp_labels(matches[i], t["owner"], grasp_class[i],
                                             t["target"])
                logits = self.cls(self._fuse(y, commands[i]))  # [C, R, 21]
            cls_terms.append(
                self._classifier_loss(logits.reshape(-1, N_CLASSES), labels.reshape(-1))
                if labels.numel() else logits.sum() * 0.0)
            p = n_pos[i]
            if p:
                gi = matches[i][:p]
                deltas = self.loc(y[:p]).view(p, N_ORIENT, 4)[torch.arange(p), grasp_class[i][gi]]
                target = self.coder.encode(t["grasps"][gi], boxes[i][:p])
                reg = functional.smooth_l1_loss(deltas, target, beta=1 / 9, reduction="sum")
                reg_terms.append(reg / max(1, y.shape[0]))
            else:
                reg_terms.append(self.loc(y).sum() * 0.0)
            if self.category is not None:
                cat_terms.append(self._category_loss(y[:p], matches[i][:p], t))
        b = len(targets)
        losses = {"loss_grasp_classifier": torch.stack(cls_terms).sum() / b,
                  "loss_grasp_box_reg": torch.stack(reg_terms).sum() / b}
        if cat_terms:
            losses["loss_grasp_category"] = (cfg.box_category_weight
                                             * torch.stack(cat_terms).sum() / b)
        return losses

    def _classifier_loss(self, logits: Tensor, labels: Tensor) -> Tensor:
        """Cross-entropy over the 21 classes; orientation labels weighted by
        ``box_target_weight`` (a weighted mean; 1 = the paper's plain mean)."""
        if self.config.box_target_weight == 1.0:
            return functional.cross_entropy(logits, labels)
        return functional.cross_entropy(logits, labels, weight=self.class_weight)

    def _category_loss(self, y_pos: Tensor, matched: Tensor, target: dict[str, Tensor]
                       ) -> Tensor:
        """Cross-entropy of the object category of positive ROIs [P, D_I] (auxiliary)."""
        logits = self.category(y_pos)
        if "category" not in target:
            raise ValueError("box_category_classes > 0 needs a 'category' [M] tensor (category "
                             "index of each object) in every target")
        labels = target["category"][target["owner"][matched]] if matched.numel() else matched
        named = labels != IGNORED_CATEGORY  # a nameless object has none to learn
        if not bool(named.any()):
            return logits.sum() * 0.0
        return functional.cross_entropy(logits[named], labels[named])


def _with_batch_index(boxes: list[Tensor]) -> Tensor:
    """ROIs [sum K_i, 5] (image index, x1, y1, x2, y2) of boxes [K_i, 4] per image."""
    return torch.cat([torch.cat([b.new_full((b.shape[0], 1), i), b], dim=1)
                      for i, b in enumerate(boxes)])
