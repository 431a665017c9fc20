"""The category agreement check (``CGNetConfig.cmd_category``, ``box_category_agree``) and
``python -m cgnet.agree``, which fits the command-category layer: the config's rules, that
the check drops exactly the candidates whose ROI category disagrees with the command's,
and that fitting keeps every other weight."""

from __future__ import annotations

import json

import pytest
import torch

from cgnet.agree import category_commands, main
from cgnet.checkpoint import load_checkpoint, load_model
from cgnet.commands import mentions, registry_aliases
from cgnet.model import CGNet, CGNetConfig, ConfigError
from cgnet.model.config import parse_category_agree
from cgnet.synthetic import synthetic_scenes, synthetic_vocabulary
from cgnet.test_options import apply_test_options

SIZE = 64


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_config_rules():
    assert parse_category_agree("0.3") == 0.3 and parse_category_agree("none") is None
    for bad in ("0", "1", "-0.2", "some"):
        with pytest.raises(ConfigError, match="category agreement"):
            parse_category_agree(bad)
    with pytest.raises(ConfigError, match="box_category_classes"):
        CGNetConfig.small(cmd_category=True)
    with pytest.raises(ConfigError, match="cmd_category"):
        CGNetConfig.small(box_category_classes=3, box_category_agree=0.5)
    with pytest.raises(ConfigError, match=r"\(0, 1\)"):
        CGNetConfig.small(box_category_classes=3, cmd_category=True, box_category_agree=1.0)
    config = CGNetConfig.small(box_category_classes=3, cmd_category=True,
                               box_category_agree=0.5)
    assert CGNetConfig.from_dict(config.to_dict()) == config
    old = config.to_dict()
    del old["cmd_category"], old["box_category_agree"]  # written before the fields existed
    assert CGNetConfig.from_dict(old).cmd_category is False


def _model(roi_category: int, command_category: int) -> CGNet:
    """A random small network that answers every command, whose ROI head names
    ``roi_category`` for every ROI and whose command layer names ``command_category``."""
    torch.manual_seed(0)
    config = CGNetConfig.small(image_size=SIZE, box_category_classes=3, cmd_category=True)
    model = CGNet(config, len(synthetic_vocabulary())).eval()
    head = model.grasp_head
    with torch.no_grad():
        head.cls.bias[:19] += 1.0  # untrained, it would reject everything
        head.cls.weight.mul_(300.0)
        for layer, k in ((head.category, roi_category),
                         (head.command_category, command_category)):
            layer.weight.zero_()
            layer.bias.zero_()
            layer.bias[k] = 20.0
    return model


def _grasps(model: CGNet, monkeypatch: pytest.MonkeyPatch) -> list[torch.Tensor]:
    item = synthetic_scenes(1, seed=5, size=SIZE)[0]
    boxes = torch.tensor([[4.0, 4.0, 30.0, 20.0], [30.0, 30.0, 60.0, 50.0]])
    monkeypatch.setattr(model.rpn, "forward", lambda *a, **k: ([boxes], {}))
    return model.detect([item["image"]], [item["commands"]], [item["lengths"]])[0]


def test_the_check_drops_only_disagreeing_candidates(monkeypatch: pytest.MonkeyPatch):
    same, other = _model(1, 1), _model(1, 2)
    unchecked = _grasps(same, monkeypatch)
    assert all(len(g) > 0 for g in unchecked)  # the fusion answers every command
    for model in (same, other):
        model.set_category_agree(0.5)
    for kept, full in zip(_grasps(same, monkeypatch), unchecked, strict=True):
        assert torch.equal(kept, full)  # agreeing ROIs: the same grasps, the same order
    assert all(len(g) == 0 for g in _grasps(other, monkeypatch))
    other.set_category_agree(None)
    assert all(len(g) > 0 for g in _grasps(other, monkeypatch))


def test_no_command_layer_no_check():
    model, _ = load_model()
    if model.config.cmd_category:
        pytest.skip("the shipped weights carry the layer")
    with pytest.raises(ConfigError, match="cgnet.agree"):
        apply_test_options(model, category_agree="0.3")


def test_every_command_names_its_category():
    texts, labels = category_commands("test")
    names = sorted(registry_aliases())
    aliases = registry_aliases()
    assert len(texts) == len(labels) > 1000
    for text, k in list(zip(texts, labels, strict=True))[::97]:
        assert mentions(text, aliases) == [names[k]]


def _without_layer(tmp_path) -> str:
    """The shipped weights without the command-category layer (as before cgnet.agree)."""
    from cgnet.checkpoint import DEFAULT_WEIGHTS, read_checkpoint

    payload = read_checkpoint(DEFAULT_WEIGHTS)
    payload["config"] = {**payload["config"], "cmd_category": False,
                         "box_category_agree": None}
    payload["model"] = {k: v for k, v in payload["model"].items()
                        if not k.startswith("grasp_head.command_category.")}
    path = tmp_path / "plain.pt"
    torch.save(payload, path)
    return str(path)


def test_cli_fits_the_layer_keeps_the_other_weights_and_refuses_bad_input(tmp_path, capsys):
    """One fit (the command encoder reads ~17,000 commands): the held-out templates are
    named right, every other weight is the input's, and the check is on at --agree."""
    plain = _without_layer(tmp_path)
    out, figures = tmp_path / "agree.pt", tmp_path / "fit.json"
    assert main(["--checkpoint", plain, "--out", str(out), "--agree", "0.4",
                 "--steps", "150", "--json", str(figures)]) == 0
    fitted = json.loads(figures.read_text())
    assert fitted["test_accuracy"] > 0.98 and fitted["train_commands"] > 10_000
    model, _ = load_model(out)
    assert model.config.box_category_agree == 0.4 and model.config.cmd_category
    before = load_checkpoint(plain).model.state_dict()
    for name, value in model.state_dict().items():
        if not name.startswith("grasp_head.command_category."):
            assert torch.equal(value, before[name]), name
    capsys.readouterr()
    assert main(["--checkpoint", plain, "--out", str(tmp_path / "x.pt"),
                 "--agree", "2"]) == 2
    assert "category agreement '2'" in capsys.readouterr().err
    assert main(["--checkpoint", str(tmp_path / "none.pt"), "--out",
                 str(tmp_path / "x.pt")]) == 2
    assert "no checkpoint" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()
