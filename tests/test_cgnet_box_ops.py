"""Box / grasp helpers of cgnet.model.box_ops on hand-written tensors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cgnet.model import box_ops


def test_box_iou_hand_case():
    a = torch.tensor([[0.0, 0, 10, 10]])
    b = torch.tensor([[0.0, 0, 10, 10], [5.0, 0, 15, 10], [20.0, 20, 30, 30]])
    iou = box_ops.box_iou(a, b)
    assert iou.shape == (1, 3)
    assert torch.allclose(iou, torch.tensor([[1.0, 50 / 150, 0.0]]))
    assert box_ops.box_iou(torch.zeros(0, 4), b).shape == (0, 3)


@pytest.mark.parametrize("theta, bounds", [(0.0, (-20, -5, 20, 5)), (-90.0, (-5, -20, 5, 20)),
                                           (45.0, (-25 / math.sqrt(2),) * 2
                                            + (25 / math.sqrt(2),) * 2)])
def test_grasp_bounds(theta: float, bounds: tuple[float, ...]):
    g = torch.tensor([[0.0, 0.0, theta, 40.0, 10.0]])
    expect = torch.tensor([bounds], dtype=torch.float32)
    assert torch.allclose(box_ops.grasp_bounds(g), expect, atol=1e-4)


def test_box_coder_round_trip():
    coder = box_ops.BoxCoder((1.0, 2.0, 3.0, 4.0))
    refs = torch.tensor([[0.0, 0, 16, 16], [10.0, 20, 50, 30]])
    boxes = torch.tensor([[2.0, 3, 20, 12], [5.0, 25, 70, 60]])
    deltas = coder.encode(boxes, refs)
    assert torch.allclose(coder.decode(deltas, refs), boxes, atol=1e-4)
    assert torch.allclose(coder.encode(refs, refs), torch.zeros(2, 4))


def test_grasp_coder_round_trip():
    coder = box_ops.GraspCoder()
    refs = torch.tensor([[0.0, 0, 16, 16], [10.0, 20, 50, 30]])
    grasps = torch.tensor([[9.0, 7, 30.0, 20, 8], [30.0, 26, -60.0, 35, 12]])
    deltas = coder.encode(grasps, refs)
    back = coder.decode(deltas, refs, grasps[:, 2])
    assert torch.allclose(back, grasps, atol=1e-4)


def test_nms_keeps_best_of_overlapping_and_caps():
    boxes = torch.tensor([[0.0, 0, 10, 10], [1.0, 0, 11, 10], [20.0, 0, 30, 10], [0.0, 1, 10, 11]])
    scores = torch.tensor([0.5, 0.9, 0.8, 0.1])
    assert box_ops.nms(boxes, scores, 0.5).tolist() == [1, 2]
    assert box_ops.nms(boxes, scores, 0.95).tolist() == [1, 2, 0, 3]
    assert box_ops.nms(boxes, scores, 0.5, max_keep=1).tolist() == [1]
    assert box_ops.nms(torch.zeros(0, 4), torch.zeros(0), 0.5).numel() == 0


def test_nms_matches_torchvision():
    ops = pytest.importorskip("torchvision.ops")
    g = torch.Generator().manual_seed(0)
    xy = torch.rand(200, 2, generator=g) * 100
    boxes = torch.cat([xy, xy + 5 + torch.rand(200, 2, generator=g) * 30], dim=1)
    scores = torch.rand(200, generator=g)
    order = torch.argsort(scores, descending=True)
    ours = order[torch.as_tensor(box_ops._np_nms(boxes[order].numpy(), 0.5, 200))]
    assert ours.tolist() == ops.nms(boxes, scores, 0.5).tolist()


def _one_at_a_time_nms(b: np.ndarray, threshold: float, max_keep: int) -> list[int]:
    """Greedy NMS by its definition: keep the best box left, drop what overlaps it."""
    keep, rest = [], list(range(len(b)))
    while rest and len(keep) < max_keep:
        i = rest.pop(0)
        keep.append(i)
        iw = np.clip(np.minimum(b[i, 2], b[rest, 2]) - np.maximum(b[i, 0], b[rest, 0]), 0, None)
        ih = np.clip(np.minimum(b[i, 3], b[rest, 3]) - np.maximum(b[i, 1], b[rest, 1]), 0, None)
        inter = iw * ih
        area = lambda j: max(b[j, 2] - b[j, 0], 0) * max(b[j, 3] - b[j, 1], 0)  # noqa: E731
        union = area(i) + np.array([area(j) for j in rest]) - inter
        rest = [j for j, a, u in zip(rest, inter, union, strict=True) if a <= threshold * u]
    return keep


@pytest.mark.parametrize("seed", range(6))
def test_nms_in_blocks_is_the_greedy_definition(seed: int):
    """Overlaps computed a block of rows at a time give exactly the one-box-at-a-time
    greedy answer, across block edges and with a cap."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    xy = rng.uniform(0, 200, (n, 2))
    b = np.concatenate([xy, xy + rng.uniform(1, 60, (n, 2))], axis=1).astype(np.float32)
    for threshold, cap in ((0.7, 300), (0.3, 40), (0.5, 10**6), (0.5, 0)):
        want = _one_at_a_time_nms(b, threshold, cap)
        assert box_ops._np_nms(b, threshold, cap, block=16) == want
        assert box_ops._np_nms(b, threshold, cap) == want


def test_clip_and_remove_small():
    boxes = torch.tensor([[-5.0, -5, 10, 10], [30.0, 0, 31, 40]])
    assert box_ops.clip_boxes(boxes, (20, 32)).tolist() == [[0, 0, 10, 10], [30, 0, 31, 20]]
    assert box_ops.remove_small_boxes(boxes, 2.0).tolist() == [0]
