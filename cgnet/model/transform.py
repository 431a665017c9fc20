"""The first stage: uint8 RGB images -> a normalised, padded float batch (and grasps scaled).

Each image is resized so that its longer side is ``image_size`` (aspect kept,
so angles are unchanged), normalised with the ImageNet mean/std and padded at
the bottom/right to a multiple of the backbone stride. Ground-truth grasps
are scaled with the image; ``postprocess`` scales predictions back.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.nn import functional


@dataclass(frozen=True)
class ImageBatch:
    """``tensors`` [B, 3, H, W] float; ``sizes`` the (h, w) of each image inside the padding;
    ``scales`` the factor each image was resized by (network px = image px * scale)."""

    tensors: Tensor
    sizes: list[tuple[int, int]]
    scales: list[float]


class GraspTransform(nn.Module):
    """Resize, normalise and batch images; scale target grasps the same way."""

    def __init__(self, image_size: int, mean: tuple[float, float, float],
                 std: tuple[float, float, float], size_divisible: int = 16) -> None:
        super().__init__()
        self.image_size = image_size
        self.size_divisible = size_divisible
        self.register_buffer("mean", torch.tensor(mean).view(3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std).view(3, 1, 1), persistent=False)

    def forward(self, images: list[Tensor],
                grasps: list[Tensor] | None = None) -> tuple[ImageBatch, list[Tensor] | None]:
        """Images: uint8 (or float in [0, 1]) [3, H_i, W_i]; grasps: [N_i, 5] (x, y, theta,
        w, h) in image px. Returns the batch and the grasps in network px."""
        if not images:
            raise ValueError("GraspTransform needs at least one image")
        resized, sizes, scales = [], [], []
        for img in images:
            if img.dim() != 3 or img.shape[0] != 3:
                raise ValueError(f"an image is a [3, H, W] RGB tensor, got {tuple(img.shape)}")
            x = img.float() / 255.0 if img.dtype == torch.uint8 else img.float()
            scale = self.image_size / max(x.shape[-2:])
            if scale != 1.0:
                x = functional.interpolate(x[None], scale_factor=scale, mode="bilinear",
                                  align_corners=False, recompute_scale_factor=False)[0]
            resized.append((x - self.mean) / self.std)
            sizes.append((x.shape[-2], x.shape[-1]))
            scales.append(scale)
        batch = ImageBatch(self._pad(resized), sizes, scales)
        if grasps is None:
            return batch, None
        return batch, [scale_grasps(g, s) for g, s in zip(grasps, scales, strict=True)]

    def _pad(self, images: list[Tensor]) -> Tensor:
        d = self.size_divisible
        h = max(i.shape[-2] for i in images)
        w = max(i.shape[-1] for i in images)
        h, w = -(-h // d) * d, -(-w // d) * d
        out = images[0].new_zeros((len(images), 3, h, w))
        for i, img in enumerate(images):
            out[i, :, : img.shape[-2], : img.shape[-1]] = img
        return out


def scale_grasps(grasps: Tensor, scale: float) -> Tensor:
    """Grasps [N, 5+] (x, y, theta, w, h, ...) with x, y, w, h multiplied by ``scale``."""
    out = grasps.clone()
    out[:, [0, 1, 3, 4]] = out[:, [0, 1, 3, 4]] * scale
    return out
