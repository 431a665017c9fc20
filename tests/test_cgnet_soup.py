"""``python -m cgnet.soup``: the parameter-wise average of fine-tunes of one network."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from cgnet.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint
from cgnet.model import CGNet, CGNetConfig
from cgnet.soup import main, make_soup
from cgnet.synthetic import synthetic_vocabulary
from cgnet.vocab import Vocabulary

SIZE = 64

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _checkpoint(path: Path, seed: int, vocab: Vocabulary | None = None, **config) -> Path:
    torch.manual_seed(seed)
    vocab = vocab or synthetic_vocabulary()
    model = CGNet(CGNetConfig.small(image_size=SIZE, **config), len(vocab))
    return save_checkpoint(path, model, vocab)


def test_the_soup_is_the_mean_of_its_ingredients_and_loads(tmp_path: Path, capsys):
    paths = [_checkpoint(tmp_path / f"{i}.pt", seed=i) for i in range(3)]
    states = [read_checkpoint(p)["model"] for p in paths]
    assert main([*sum((["--checkpoint", str(p)] for p in paths), []),
                 "--out", str(tmp_path / "soup.pt")]) == 0
    assert json.loads(capsys.readouterr().out)["ingredients"] == [str(p) for p in paths]
    soup = load_checkpoint(tmp_path / "soup.pt")
    assert soup.train == {"soup": [str(p) for p in paths]}
    floats = 0
    for name, value in soup.model.state_dict().items():
        if value.is_floating_point():
            mean = sum(s[name].double() for s in states) / 3
            # stored in float16, as the shipped weights are
            assert torch.allclose(value.double(), mean, rtol=1e-3, atol=1e-4), name
            floats += 1
        else:
            assert torch.equal(value, states[0][name]), name
    assert floats > 10
    assert soup.vocab.to_dict() == synthetic_vocabulary().to_dict()


def test_a_soup_of_one_network_with_itself_is_that_network(tmp_path: Path):
    one = _checkpoint(tmp_path / "one.pt", seed=4)
    make_soup([one, one], tmp_path / "same.pt")
    a = load_checkpoint(one).model.state_dict()
    b = load_checkpoint(tmp_path / "same.pt").model.state_dict()
    for name, value in a.items():
        assert torch.allclose(value.float(), b[name].float(), rtol=1e-3, atol=1e-4), name


def test_other_networks_vocabularies_and_single_ingredients_are_refused(tmp_path: Path,
                                                                      capsys):
    a = _checkpoint(tmp_path / "a.pt", seed=0)
    wide = _checkpoint(tmp_path / "wide.pt", seed=1, box_category_classes=3)
    words = Vocabulary([*synthetic_vocabulary().words, "extra"])
    cases = [([a, wide], "another network config"), ([a], "at least 2"),
             ([a, tmp_path / "missing.pt"], "no checkpoint"),
             ([a, _checkpoint(tmp_path / "v.pt", seed=2, vocab=words)], "another vocabulary")]
    for ingredients, message in cases:
        argv = sum((["--checkpoint", str(p)] for p in ingredients), [])
        assert main([*argv, "--out", str(tmp_path / "bad.pt")]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "bad.pt").exists()
