"""Pure-torch ROI align against hand-computed values (and torchvision when installed)."""

from __future__ import annotations

import pytest
import torch

from cgnet.model.roi_align import roi_align


def _ramp(h: int = 6, w: int = 8) -> torch.Tensor:
    """[1, 2, h, w] with channel 0 = x + 10 y and channel 1 = 1 (bilinear is exact on it)."""
    ys, xs = torch.meshgrid(torch.arange(h, dtype=torch.float32),
                            torch.arange(w, dtype=torch.float32), indexing="ij")
    return torch.stack([xs + 10 * ys, torch.ones(h, w)])[None]


def test_hand_computed_bins():
    # ROI x 1..5, y 1..3 at scale 1, 2 x 2 bins, 2 x 2 samples per bin: bin (i, j) samples at
    # x = 1 + (j + {0.25, 0.75}) * 2, y = 1 + (i + {0.25, 0.75}) * 1, so its mean is the ramp
    # at the bin centre: x = 2 + 2 j, y = 1.5 + i.
    out = roi_align(_ramp(), torch.tensor([[0.0, 1, 1, 5, 3]]), 2, 1.0, 2,
                    use_torchvision=False)
    expect = torch.tensor([[2 + 15, 4 + 15], [2 + 25, 4 + 25]], dtype=torch.float32)
    assert out.shape == (1, 2, 2, 2)
    assert torch.allclose(out[0, 0], expect)
    assert torch.allclose(out[0, 1], torch.ones(2, 2))


def test_aligned_shifts_half_a_cell_and_scale():
    # aligned: coordinates - 0.5; ROI 2..10 in input px at scale 1/2 -> 0.5..4.5 cells.
    out = roi_align(_ramp(), torch.tensor([[0.0, 2, 2, 10, 10]]), 1, 0.5, 1, aligned=True,
                    use_torchvision=False)
    assert torch.allclose(out[0, 0, 0, 0], torch.tensor(2.5 + 25.0))


def test_outside_samples_are_zero_and_border_clamps():
    out = roi_align(_ramp(), torch.tensor([[0.0, -30, -30, -20, -20]]), 2, 1.0, 2,
                    use_torchvision=False)
    assert torch.equal(out, torch.zeros(1, 2, 2, 2))
    edge = roi_align(_ramp(), torch.tensor([[0.0, 7, 5, 8, 6]]), 1, 1.0, 1,
                     use_torchvision=False)  # sample at (7.5, 5.5) clamps to (7, 5)
    assert torch.allclose(edge[0, 0, 0, 0], torch.tensor(7.0 + 50.0))


def test_batch_index_picks_the_image():
    f = torch.cat([_ramp(), 2 * _ramp()])
    rois = torch.tensor([[1.0, 1, 1, 5, 3], [0.0, 1, 1, 5, 3]])
    out = roi_align(f, rois, 2, 1.0, 2, use_torchvision=False)
    assert torch.allclose(out[0], 2 * out[1])


def test_no_rois_pool_to_nothing():
    out = roi_align(_ramp(), torch.zeros(0, 5), 7, 1 / 8, 2, use_torchvision=False)
    assert out.shape == (0, 2, 7, 7)


def test_gradient_flows_to_features():
    f = _ramp().requires_grad_(True)
    out = roi_align(f, torch.tensor([[0.0, 1, 1, 5, 3]]), 2, 1.0, 2, use_torchvision=False)
    out.sum().backward()
    assert f.grad is not None and f.grad.abs().sum() > 0


@pytest.mark.parametrize("aligned", [False, True])
def test_matches_torchvision(aligned: bool):
    ops = pytest.importorskip("torchvision.ops")
    g = torch.Generator().manual_seed(0)
    f = torch.randn(2, 4, 10, 12, generator=g)
    xy = torch.rand(30, 2, generator=g) * 150 - 10
    rois = torch.cat([torch.randint(0, 2, (30, 1), generator=g).float(), xy,
                      xy + torch.rand(30, 2, generator=g) * 80], dim=1)
    ours = roi_align(f, rois, 7, 1 / 16, 2, aligned, use_torchvision=False)
    ref = ops.roi_align(f, rois, 7, 1 / 16, 2, aligned)
    assert torch.allclose(ours, ref, atol=1e-5)


def _bilinear(f: torch.Tensor, y: float, x: float) -> torch.Tensor:
    """torchvision's bilinear sample of f [C, H, W] at (y, x): zero beyond a cell outside."""
    h, w = f.shape[-2:]
    if y < -1.0 or y > h or x < -1.0 or x > w:
        return torch.zeros(f.shape[0])
    y, x = min(max(y, 0.0), h - 1), min(max(x, 0.0), w - 1)
    y0, x0 = int(y), int(x)
    y1, x1 = min(y0 + 1, h - 1), min(x0 + 1, w - 1)
    ly, lx = y - y0, x - x0
    return ((1 - ly) * (1 - lx) * f[:, y0, x0] + (1 - ly) * lx * f[:, y0, x1]
            + ly * (1 - lx) * f[:, y1, x0] + ly * lx * f[:, y1, x1])


def _loop_roi_align(f: torch.Tensor, rois: torch.Tensor, p: int, scale: float, sr: int,
                    aligned: bool) -> torch.Tensor:
    """ROI align by its definition, one sample at a time."""
    out = torch.zeros(rois.shape[0], f.shape[1], p, p)
    off = 0.5 if aligned else 0.0
    for k, (b, *box) in enumerate(rois.tolist()):
        x1, y1, x2, y2 = (v * scale - off for v in box)
        bw, bh = (x2 - x1, y2 - y1) if aligned else (max(x2 - x1, 1.0), max(y2 - y1, 1.0))
        for i in range(p):
            for j in range(p):
                acc = torch.zeros(f.shape[1])
                for si in range(sr):
                    for sj in range(sr):
                        acc += _bilinear(f[int(b)], y1 + (i + (si + 0.5) / sr) * bh / p,
                                         x1 + (j + (sj + 0.5) / sr) * bw / p)
                out[k, :, i, j] = acc / sr**2
    return out


@pytest.mark.parametrize("aligned", [False, True])
def test_matches_the_definition_sample_by_sample(aligned: bool):
    g = torch.Generator().manual_seed(1)
    f = torch.randn(2, 3, 9, 11, generator=g)
    xy = torch.rand(12, 2, generator=g) * 200 - 30  # some ROIs partly or wholly outside
    rois = torch.cat([torch.randint(0, 2, (12, 1), generator=g).float(), xy,
                      xy + torch.rand(12, 2, generator=g) * 90], dim=1)
    ours = roi_align(f, rois, 3, 1 / 16, 2, aligned, use_torchvision=False)
    assert torch.allclose(ours, _loop_roi_align(f, rois, 3, 1 / 16, 2, aligned), atol=1e-5)
