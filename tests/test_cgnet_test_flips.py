"""Test-time views (``InferenceSettings.test_flips``: mirrors, turns, transposes), the
ROIs the views look at again (``view_rois``) and the mass acceptance's parsing: the
settings, the pixel and class maps, and that the averaged probabilities are the same
whichever view of the frame is given."""

from __future__ import annotations

import pytest
import torch

from cgnet.model import CGNet, CGNetConfig
from cgnet.model.grasp_head import class_theta
from cgnet.model.views import QUARTER, class_map, view_affine, view_boxes, view_image
from cgnet.settings import FLIPS, InferenceSettings, SettingsError, parse_flips
from cgnet.synthetic import synthetic_scenes, synthetic_vocabulary
from objects.grasps import BIN_DEG

SIZE = 64


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_parse_and_validate():
    assert parse_flips("hflip, rot180") == ("hflip", "rot180")
    assert parse_flips("none") == () == parse_flips("")
    for bad in ("hflip,hflip", "turn90", "none,hflip"):
        with pytest.raises(SettingsError, match="flips"):
            parse_flips(bad)
    base = InferenceSettings()
    assert base.with_text(accept_mass="0.6").accept_mass == 0.6
    assert base.with_text(accept_mass="None").accept_mass is None
    for bad in ("0", "1", "1.5", "much"):
        with pytest.raises(SettingsError, match="accept mass"):
            base.with_text(accept_mass=bad)
    with pytest.raises(SettingsError, match="flips"):
        InferenceSettings(test_flips=("turn90",))
    settings = InferenceSettings(test_flips=FLIPS, accept_mass=0.55)
    assert InferenceSettings.from_dict(settings.to_dict()) == settings
    assert InferenceSettings.from_dict({}) == base  # every setting has the paper's default
    with pytest.raises(SettingsError, match="unknown"):
        InferenceSettings.from_dict({"views": []})
    assert base.with_text(view_rois="32").view_rois == 32
    assert base.with_text(view_rois="none").view_rois is None
    for bad in ("0", "-3", "2.5", "many"):
        with pytest.raises(SettingsError, match="view ROIs"):
            base.with_text(view_rois=bad)
    for bad in (0, True, 2.5):
        with pytest.raises(SettingsError, match="view ROIs"):
            InferenceSettings(view_rois=bad)
    few = InferenceSettings(test_flips=FLIPS, accept_mass=0.55, view_rois=32)
    assert InferenceSettings.from_dict(few.to_dict()) == few


def test_mirror_maps_each_class_to_the_negated_angle():
    k = torch.arange(19)
    for view in ("hflip", "vflip"):
        m = class_map(view)
        assert torch.equal(m, m.round()) and m[19, 19] == m[20, 20] == 1  # a permutation
        assert torch.allclose(class_theta(m[:19, :19].argmax(dim=0)), -class_theta(k))
    assert torch.equal(class_map("rot180"), torch.eye(21))


@pytest.mark.parametrize("view", sorted(QUARTER))
def test_a_quarter_turn_shares_each_class_between_two(view: str):
    """A quarter turn moves an angle by 90 degrees = 9.5 classes: each class of the view
    gives half its probability to each of the two classes its angle falls between."""
    m = class_map(view)
    assert torch.allclose(m.sum(dim=1), torch.ones(21))
    assert sorted(set(m[:19, :19].flatten().tolist())) == [0.0, 0.5]
    lin = torch.as_tensor(view_affine(view, 1, 1)[:, :2], dtype=torch.float32)
    for j in range(19):
        rad = torch.deg2rad(class_theta(torch.tensor([j])))
        d = torch.linalg.solve(lin, torch.cat([torch.cos(rad), torch.sin(rad)]))
        back = (torch.rad2deg(torch.atan2(d[1], d[0])) + 90) % 180 - 90  # the frame's angle
        for k in torch.nonzero(m[j, :19]).flatten():
            gap = (class_theta(k[None]) - back + 90) % 180 - 90
            assert abs(float(gap)) == pytest.approx(BIN_DEG / 2, abs=1e-3)


@pytest.mark.parametrize("view", FLIPS)
def test_view_image_moves_pixels_as_view_affine_says(view: str):
    h, w = (5, 5) if view in QUARTER else (4, 6)
    image = torch.arange(h * w, dtype=torch.float32).view(1, h, w)
    shown, a = view_image(image, view), view_affine(view, w, h)
    for y in range(h):
        for x in range(w):
            vx, vy = a[:, :2] @ [x + 0.5, y + 0.5] + a[:, 2]
            assert shown[0, int(vy), int(vx)] == image[0, y, x]
    box = torch.tensor([[1.0, 0.5, 3.0, 2.5]])
    inside = view_boxes(box, view, w, h)[0]
    for x, y in ((1.2, 0.7), (2.9, 2.4)):
        vx, vy = a[:, :2] @ [x, y] + a[:, 2]
        assert inside[0] <= vx <= inside[2] and inside[1] <= vy <= inside[3]
    if view in QUARTER:
        with pytest.raises(ValueError, match="square"):
            view_image(torch.zeros(1, 4, 6), view)


def _answers(model: CGNet, image: torch.Tensor, boxes: torch.Tensor, item: dict,
             monkeypatch: pytest.MonkeyPatch) -> list[torch.Tensor]:
    """(score, theta) [G, 2] per command of ``image``, best first, with the RPN's proposals
    replaced by ``boxes``."""
    monkeypatch.setattr(model.rpn, "forward", lambda *a, **k: ([boxes], {}))
    out = model.detect([image], [item["commands"]], [item["lengths"]])[0]
    return [d[:, [5, 2]] for d in out]


def _model(flips: tuple[str, ...]) -> CGNet:
    """A random small network whose head answers, and answers differently per ROI."""
    torch.manual_seed(0)
    config = CGNetConfig.small(image_size=SIZE, box_nms_thresh=1.0)
    model = CGNet(config, len(synthetic_vocabulary()),
                  InferenceSettings(test_flips=flips)).eval()
    with torch.no_grad():
        model.grasp_head.cls.bias[:19] += 1.0  # untrained, it would reject everything
        model.grasp_head.cls.weight.mul_(300.0)  # and score every ROI alike
        model.grasp_head.cls.bias[4] += 3.0  # an angle off 0, which a mirror changes
    return model


@pytest.mark.parametrize("view", FLIPS)
def test_views_average_the_same_whichever_view_is_given(view: str,
                                                        monkeypatch: pytest.MonkeyPatch):
    """With all eight views on, a frame and its view (with the proposals moved) pool the
    same eight (image, box) pairs, so each ROI gets the same on-target mass (the score) and,
    for a mirror or the half turn, the same probabilities with the angles mapped (a quarter
    turn's shared classes blur them: the best angle may move). A wrong box mapping or class
    map breaks this; a single view does not have it."""
    model = _model(FLIPS)
    item = synthetic_scenes(1, seed=5, size=SIZE)[0]
    image = item["image"]
    boxes = torch.tensor([[4.0, 6, 30, 20], [33.0, 10, 60, 41], [10.0, 35, 28, 62]])
    moved = view_boxes(boxes, view, SIZE, SIZE)
    lin = torch.as_tensor(view_affine(view, 1, 1)[:, :2], dtype=torch.float32)
    a = _answers(model, image, boxes, item, monkeypatch)
    b = _answers(model, view_image(image, view), moved, item, monkeypatch)
    assert sum(len(x) for x in a) > 3 and any((x[:, 1].abs() > 1.0).any() for x in a)
    for xa, xb in zip(a, b, strict=True):
        assert xa[:, 0].tolist() == pytest.approx(xb[:, 0].tolist(), abs=1e-5)
        if view in QUARTER:
            continue
        rad = torch.deg2rad(xa[:, 1])
        d = torch.stack([torch.cos(rad), torch.sin(rad)], dim=1) @ lin.T
        want = torch.rad2deg(torch.atan2(d[:, 1], d[:, 0]))
        gap = ((xb[:, 1] - want + 90) % 180 - 90).abs()
        assert (gap <= 1e-3).all(), gap
    model.configure(test_flips=())  # one view: the two frames are different inputs
    a1 = _answers(model, image, boxes, item, monkeypatch)
    b1 = _answers(model, view_image(image, view), moved, item, monkeypatch)
    assert any(xa[:, 0].tolist() != pytest.approx(xb[:, 0].tolist(), abs=1e-4)
               for xa, xb in zip(a1, b1, strict=True))


def test_off_is_the_single_view(monkeypatch: pytest.MonkeyPatch):
    model = _model(())
    item = synthetic_scenes(1, seed=5, size=SIZE)[0]
    calls = []
    real = model.backbone.forward
    monkeypatch.setattr(model.backbone, "forward", lambda x: calls.append(1) or real(x))
    model.detect([item["image"]], [item["commands"]], [item["lengths"]])
    assert len(calls) == 1
    model.configure(test_flips=FLIPS)
    model.detect([item["image"]], [item["commands"]], [item["lengths"]])
    assert len(calls) == 1 + 1 + len(FLIPS)  # the one-view pass, then the frame, 7 views


def test_a_frame_that_is_not_square_gets_the_views_that_keep_its_shape(monkeypatch):
    model = _model(FLIPS)
    item = synthetic_scenes(1, seed=5, size=SIZE)[0]
    calls = []
    real = model.backbone.forward
    monkeypatch.setattr(model.backbone, "forward", lambda x: calls.append(x.shape) or real(x))
    model.detect([item["image"][:, :, : SIZE - 16]], [item["commands"]], [item["lengths"]])
    assert len(calls) == 1 + len(set(FLIPS) - QUARTER)  # the frame, then 3 views


def test_view_rois_look_again_only_at_each_commands_most_on_target_rois(monkeypatch):
    """With ``view_rois`` = n the views pool only each command's n ROIs of most on-target
    probability in the frame, and only those answer, each with the probabilities it has
    when every ROI is looked at again; n at least the proposals is every ROI."""
    model = _model(FLIPS)
    item = synthetic_scenes(1, seed=5, size=SIZE)[0]
    g = torch.Generator().manual_seed(3)
    xy = torch.rand(12, 2, generator=g) * 40
    boxes = torch.cat([xy, xy + 8 + torch.rand(12, 2, generator=g) * 16], dim=1)
    every = _answers(model, item["image"], boxes, item, monkeypatch)
    model.configure(view_rois=12)
    assert all(torch.equal(a, b) for a, b in zip(
        every, _answers(model, item["image"], boxes, item, monkeypatch), strict=True))
    pooled = []
    real = model.grasp_head.roi_features.pool
    monkeypatch.setattr(model.grasp_head.roi_features, "pool",
                        lambda maps, rois: pooled.append(len(rois)) or real(maps, rois))
    model.configure(view_rois=3)
    few = _answers(model, item["image"], boxes, item, monkeypatch)
    n_commands = item["commands"].shape[0]
    assert pooled[0] == 12 and len(pooled) == 2  # the frame's, then every view's at once
    # the commands' candidates, in each view
    assert 3 * len(FLIPS) <= pooled[1] <= 3 * n_commands * len(FLIPS)
    assert pooled[1] % len(FLIPS) == 0
    assert sum(len(a) for a in few) > 0
    for answer, full in zip(few, every, strict=True):
        assert len(answer) <= 3
        rows = {tuple(r) for r in full.round(decimals=4).tolist()}
        assert {tuple(r) for r in answer.round(decimals=4).tolist()} <= rows


def test_view_rois_are_the_frames_most_on_target_and_batching_does_not_matter(monkeypatch):
    """The ROIs that may answer under ``view_rois`` = n are exactly each command's n of most
    on-target mass in the frame alone; two images batched answer as each does alone."""
    model = _model(FLIPS)
    items = synthetic_scenes(2, seed=5, size=SIZE)
    item = items[0]
    g = torch.Generator().manual_seed(3)
    xy = torch.rand(12, 2, generator=g) * 40
    boxes = torch.cat([xy, xy + 8 + torch.rand(12, 2, generator=g) * 16], dim=1)
    seen = []
    real = model.grasp_head._select
    monkeypatch.setattr(model.grasp_head, "_select",
                        lambda p, d, b: seen.append((p, b)) or real(p, d, b))
    model.configure(test_flips=())
    _answers(model, item["image"], boxes, item, monkeypatch)
    frame = [p[:, :19].sum(dim=1) for p, _ in seen]  # each command's ROI masses
    assert all(len(set(m.round(decimals=4).tolist())) > 6 for m in frame)  # no ties
    seen.clear()
    model.configure(test_flips=FLIPS, view_rois=4)
    _answers(model, item["image"], boxes, item, monkeypatch)
    for mass, (_, candidates) in zip(frame, seen, strict=True):
        top = boxes[mass.argsort(descending=True)[:4]]
        assert {tuple(b) for b in candidates.tolist()} == {tuple(b) for b in top.tolist()}
    monkeypatch.undo()
    model.configure(test_flips=FLIPS, view_rois=4)
    images = [it["image"] for it in items]
    both = model.detect(images, [it["commands"] for it in items],
                        [it["lengths"] for it in items])
    for it, batched in zip(items, both, strict=True):
        alone = model.detect([it["image"]], [it["commands"]], [it["lengths"]])[0]
        for a, b in zip(alone, batched, strict=True):
            assert torch.allclose(a, b, atol=1e-4)
