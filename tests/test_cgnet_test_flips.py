"""Mirrored test-time views (``CGNetConfig.test_flips``) and the mass acceptance's
parsing: the config, the class mapping, and that the averaged probabilities are the same
whichever of the mirrored frames is given."""

from __future__ import annotations

import pytest
import torch

from cgnet.model import CGNet, CGNetConfig, ConfigError
from cgnet.model.config import FLIPS, parse_accept_mass, parse_flips
from cgnet.model.grasp_head import MIRRORED, class_theta
from cgnet.synthetic import synthetic_scenes, synthetic_vocabulary

SIZE = 64


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_parse_and_validate():
    assert parse_flips("hflip, rot180") == ("hflip", "rot180")
    assert parse_flips("none") == () == parse_flips("")
    for bad in ("hflip,hflip", "transpose", "none,hflip"):
        with pytest.raises(ConfigError, match="flips"):
            parse_flips(bad)
    assert parse_accept_mass("0.6") == 0.6 and parse_accept_mass("None") is None
    for bad in ("0", "1", "1.5", "much"):
        with pytest.raises(ConfigError, match="accept mass"):
            parse_accept_mass(bad)
    with pytest.raises(ConfigError, match="test_flips"):
        CGNetConfig.small(test_flips=("turn90",))
    config = CGNetConfig.small(test_flips=FLIPS)
    assert CGNetConfig.from_dict(config.to_dict()) == config
    old = config.to_dict()
    del old["test_flips"]  # a checkpoint written before the field existed
    assert CGNetConfig.from_dict(old).test_flips == ()


def test_mirror_maps_each_class_to_the_negated_angle():
    k = torch.arange(19)
    assert torch.allclose(class_theta(torch.tensor(MIRRORED[:19])), -class_theta(k))
    assert MIRRORED[19:] == [19, 20]  # BG and NT stay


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
    config = CGNetConfig.small(image_size=SIZE, box_nms_thresh=1.0, test_flips=flips)
    model = CGNet(config, len(synthetic_vocabulary())).eval()
    with torch.no_grad():
        model.grasp_head.cls.bias[:19] += 1.0  # untrained, it would reject everything
        model.grasp_head.cls.weight.mul_(300.0)  # and score every ROI alike
        model.grasp_head.cls.bias[4] += 3.0  # an angle off 0, which a mirror changes
    return model


@pytest.mark.parametrize("flip", FLIPS)
def test_views_average_the_same_whichever_mirror_is_given(flip: str,
                                                          monkeypatch: pytest.MonkeyPatch):
    """With all views on, a frame and its mirror (with mirrored proposals) pool the same four
    (image, box) pairs, so each ROI gets the same averaged probabilities: the same scores,
    and angles negated by a mirror (the same after a half turn). A wrong box mapping or
    class permutation breaks this; a single view does not have it."""
    model = _model(FLIPS)
    item = synthetic_scenes(1, seed=5, size=SIZE)[0]
    image = item["image"]
    boxes = torch.tensor([[4.0, 6, 30, 20], [33.0, 10, 60, 41], [10.0, 35, 28, 62]])
    dims = {"hflip": [-1], "vflip": [-2], "rot180": [-2, -1]}[flip]
    mirrored = boxes.clone()
    if -1 in dims:
        mirrored[:, [0, 2]] = SIZE - boxes[:, [2, 0]]
    if -2 in dims:
        mirrored[:, [1, 3]] = SIZE - boxes[:, [3, 1]]
    sign = 1.0 if flip == "rot180" else -1.0
    a = _answers(model, image, boxes, item, monkeypatch)
    b = _answers(model, image.flip(dims), mirrored, item, monkeypatch)
    assert sum(len(x) for x in a) > 3 and any((x[:, 1].abs() > 1.0).any() for x in a)
    for xa, xb in zip(a, b, strict=True):
        assert xa[:, 0].tolist() == pytest.approx(xb[:, 0].tolist(), abs=1e-5)
        assert xa[:, 1].tolist() == pytest.approx((sign * xb[:, 1]).tolist(), abs=1e-4)
    model.set_test_flips(())  # one view: the two frames are different inputs
    a1 = _answers(model, image, boxes, item, monkeypatch)
    b1 = _answers(model, image.flip(dims), mirrored, item, monkeypatch)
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
    model.set_test_flips(FLIPS)
    model.detect([item["image"]], [item["commands"]], [item["lengths"]])
    assert len(calls) == 1 + 4
