"""The paper's baselines (``cgnet.baselines``): the retrieval filter and the rankings, each
method on networks that overfit two synthetic scenes, Table I's command line, and the
robot detectors in ``demo.trials``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from cgnet import evaluate, train
from cgnet.baselines import (
    Networks,
    agn_rnd,
    box_of,
    cg_ret,
    inside,
    nearest_first,
    obj_gr,
    ret_gr,
)
from cgnet.checkpoint import load_checkpoint
from cgnet.data.dataset import object_boxes, with_object_targets
from cgnet.model import CGNet, CGNetConfig
from cgnet.model.threads import torch_threads
from cgnet.synthetic import COLOURS, synthetic_scenes, synthetic_vocabulary, write_synthetic_dataset

SIZE = 96
# 200 and 250 steps found 4 of 4 bars with Ret-Gr and Obj-Gr on this machine, 300 found 4
# and 3, 150 too few: the float rounding of a CPU moves a near tie
# (tests/test_cgnet_overfit.py); the test asks for 3 of 4
STEPS = 200
LR = 3e-3


def row(x: float, y: float, score: float = 0.5, *probs: float) -> list[float]:
    return [x, y, 0.0, 10.0, 5.0, score, *probs]


# ------------------------------------------------------------------ the rules
def test_the_retrieval_filter_keeps_exactly_the_centres_in_the_box():
    box = np.array([10.0, 20.0, 50.0, 60.0])
    rows = np.array([row(10, 20), row(30, 40), row(50, 60), row(9.9, 40), row(30, 60.1),
                     row(49, 21)])
    assert inside(rows, box).tolist() == [True, True, True, False, False, True]
    assert not inside(rows, None).any() and len(inside(np.zeros((0, 6)), box)) == 0
    # CG+Ret keeps CGNet's order; the box is the retrieval network's top detection
    retrieval = np.array([[30.0, 40.0, 0.0, 40.0, 40.0, 0.9], [80.0, 80.0, 0.0, 4.0, 4.0, 0.5]])
    np.testing.assert_allclose(box_of(retrieval), box)
    kept = cg_ret(rows, retrieval)
    np.testing.assert_array_equal(kept, rows[[0, 1, 2, 5]])
    assert len(cg_ret(rows, retrieval[:0])) == 0  # no box: no target
    assert cg_ret(rows[:0], retrieval).shape == (0, 6)


def test_ret_gr_ranks_the_grasps_in_the_box_nearest_its_centre_first():
    retrieval = np.array([[30.0, 40.0, 0.0, 40.0, 40.0, 0.9]])
    agnostic = np.array([row(12, 22, 0.9), row(31, 41, 0.1), row(90, 90, 0.99), row(40, 40)])
    out = ret_gr(retrieval, agnostic)
    assert out[:, :2].tolist() == [[31, 41], [40, 40], [12, 22]]
    assert len(ret_gr(retrieval[:0], agnostic)) == 0
    np.testing.assert_array_equal(nearest_first(agnostic[:1], np.array([0, 0, 1, 1])),
                                  agnostic[:1])


def test_obj_gr_keeps_the_told_category_and_agn_rnd_shuffles_everything():
    agnostic = np.array([row(1, 1, 0.9, 0.2, 0.8), row(2, 2, 0.5, 0.9, 0.1),
                         row(3, 3, 0.6, 0.3, 0.7)])
    out = obj_gr(agnostic, 1)
    assert out[:, 0].tolist() == [1, 3]  # 0.9 x 0.8 before 0.6 x 0.7
    np.testing.assert_allclose(out[:, 5], [0.72, 0.42])
    assert obj_gr(agnostic, 0)[:, 0].tolist() == [2]
    shuffled = agn_rnd(agnostic, np.random.default_rng(3))
    assert sorted(shuffled[:, 0].tolist()) == [1, 2, 3] and shuffled.shape == (3, 6)


def test_object_boxes_cover_each_objects_pixels():
    mask = np.zeros((40, 50), np.uint8)
    mask[5:15, 10:30] = 1
    mask[20:38, 40:44] = 3
    mask[0, 0] = 2  # too few pixels to retrieve
    boxes, owner = object_boxes(mask)
    assert owner.tolist() == [0, 2]
    np.testing.assert_allclose(boxes, [[20, 10, 0, 20, 10], [42, 29, 0, 4, 18]])


# ------------------------------------------------------------------ overfit
@pytest.fixture(scope="module")
def overfit(overfit_trainer) -> tuple[Networks, list[dict]]:
    """The agnostic and the retrieval networks trained on two scenes of two bars each."""
    items = synthetic_scenes(2, seed=0, size=SIZE)
    base = dict(image_size=SIZE, cmd_word_dropout=0.0)
    vocab = len(synthetic_vocabulary())

    def trained(config: CGNetConfig, scenes: list[dict]) -> CGNet:
        torch.manual_seed(0)
        return overfit_trainer(CGNet(config, vocab), scenes, STEPS, LR)

    with torch_threads(1):
        agnostic = trained(CGNetConfig.small(**base, rpn_anchor_sizes=(12.0, 20.0, 32.0),
                                             box_task="agnostic",
                                             box_category_classes=len(COLOURS)), items)
        retrieval = trained(CGNetConfig.small(**base, rpn_anchor_sizes=(16.0, 28.0, 44.0),
                                              box_task="retrieval"),
                            [with_object_targets(it) for it in items])
    names = [f"{c} bar" for c in COLOURS]
    return Networks({"agnostic": agnostic, "retrieval": retrieval}, synthetic_vocabulary(),
                    names), items


def _on(item: dict, grasp: np.ndarray, target: int) -> bool:
    mask = item["mask"].numpy()
    y, x = int(round(float(grasp[1]))), int(round(float(grasp[0])))
    return int(mask[np.clip(y, 0, SIZE - 1), np.clip(x, 0, SIZE - 1)]) == target + 1


@pytest.mark.slow
def test_each_baseline_finds_the_commanded_bar_and_refuses_an_absent_one(overfit):
    networks, items = overfit
    rng = np.random.default_rng(0)
    found = {"ret-gr": 0, "obj-gr": 0, "cg+ret": 0}
    with torch_threads(1):
        for item in items:
            out = networks.run(item["image"], item["commands"], item["lengths"])
            for c, (text, target) in enumerate(zip(item["texts"], item["target"].tolist(),
                                                   strict=True)):
                category = text.removeprefix("pass me the ")
                answers = {m: networks.answer(m, out, c, category, rng)
                           for m in ("agn-rnd", "ret-gr", "obj-gr")}
                # CG+Ret's filter on a trained retrieval box (the agnostic grasps standing in
                # for CGNet's, whose own overfit test is tests/test_cgnet_overfit.py)
                answers["cg+ret"] = cg_ret(out.rows["agnostic"][c], out.rows["retrieval"][c])
                assert len(answers["agn-rnd"]) > 0  # it never reads the command
                for m in found:
                    if target < 0:
                        assert len(answers[m]) == 0, (m, text)
                    elif len(answers[m]) and _on(item, answers[m][0], target):
                        found[m] += 1
                box = box_of(out.rows["retrieval"][c])
                assert (box is None) == (target < 0), text
    assert min(found.values()) >= 3, found  # of the 4 bars


# ------------------------------------------------------------------ Table I
TINY = ["--tiny", "--threads", "1", "--no-progress", "--steps", "2", "--log-every", "1",
        "--ckpt-every", "2", "--val-every", "2"]


@pytest.fixture(scope="module")
def tiny_weights(tmp_path_factory) -> dict[str, Path]:
    """Two steps of each network on a synthetic dataset dir (with masks), through the CLI."""
    root = tmp_path_factory.mktemp("baselines")
    data = write_synthetic_dataset(root / "data", n_train=2, n_test=2, size=128)
    with torch_threads(1):
        assert train.main([*TINY, "--data", str(data), "--out", str(root / "cgnet")]) == 0
        for task in ("agnostic", "retrieval"):
            assert train.main([*TINY, "--data", str(data), "--out", str(root / task),
                               "--init", str(root / "cgnet" / "model.pt"),
                               "--set", f"box_task={task}"]) == 0
    return {"data": data, **{k: root / k / "model.pt" for k in ("cgnet", "agnostic",
                                                                  "retrieval")}}


def test_init_with_set_gives_the_task_and_names_the_categories(tiny_weights):
    for task in ("agnostic", "retrieval"):
        ckpt = load_checkpoint(tiny_weights[task])
        assert ckpt.model.config.box_task == task
        # the categories the train scenes name, sorted
        assert len(ckpt.categories) == ckpt.model.config.box_category_classes >= 2
        assert list(ckpt.categories) == sorted(ckpt.categories)
        assert set(ckpt.categories) <= {f"{c} bar" for c in COLOURS}


def test_table_has_every_method_and_column(tiny_weights, tmp_path: Path):
    out = tmp_path / "table.json"
    assert evaluate.main(["--table", "--data", str(tiny_weights["data"]),
                          "--checkpoint", str(tiny_weights["cgnet"]),
                          "--agnostic", str(tiny_weights["agnostic"]),
                          "--retrieval", str(tiny_weights["retrieval"]),
                          "--json", str(out), "--threads", "1", "--fps-iters", "2"]) == 0
    result = json.loads(out.read_text())
    assert list(result["methods"]) == ["cgnet", "agn-rnd", "ret-gr", "cg+ret", "obj-gr"]
    for m, r in result["methods"].items():
        assert r["metrics"]["n_samples"] == 6 and r["metrics"]["n_no_target"] == 2, m
        assert set(r["metrics"]) >= {"R@1", "R@3", "R@5", "R@10", "P@1", "P@3", "P@5",
                                     "P@10", "no_target_success"}
        assert r["fps"]["fps"] > 0
    assert out.with_suffix(".png").stat().st_size > 1000
    table = out.with_suffix(".md").read_text()
    for label in ("Agn-Rnd", "Ret-Gr", "CGNet", "CG+Ret", "Obj-Gr"):
        assert f"| **{label}**, this" in table
    assert "| Ret-Gr, paper (VMRD, GPU) | 63.1 |" in table
    assert "| R@1 | R@3 | R@5 | R@10 | P@1 | P@3 | P@5 | P@10 | No-target | FPS |" in table


def test_table_refuses_unknown_methods_and_wrong_weights(tiny_weights, tmp_path: Path,
                                                         capsys):
    args = ["--table", "--data", str(tiny_weights["data"]), "--json",
            str(tmp_path / "t.json")]
    assert evaluate.main([*args, "--methods", "cgnet,magic"]) == 2
    assert "method 'magic' unknown" in capsys.readouterr().err
    assert evaluate.main([*args, "--methods", "ret-gr", "--agnostic",
                          str(tiny_weights["retrieval"]), "--retrieval",
                          str(tiny_weights["retrieval"])]) == 2
    assert "is a 'retrieval' network, not the agnostic network" in capsys.readouterr().err
    assert evaluate.main([*args, "--methods", "obj-gr", "--agnostic",
                          str(tmp_path / "none.pt")]) == 2
    assert "agnostic network's weights" in capsys.readouterr().err
    assert not (tmp_path / "t.json").exists()


def test_init_refuses_to_change_what_its_weights_mean(tiny_weights, tmp_path: Path, capsys):
    assert train.main([*TINY, "--data", str(tiny_weights["data"]), "--out",
                       str(tmp_path / "r"), "--init", str(tiny_weights["cgnet"]),
                       "--set", "roi_stride=8"]) == 2
    assert "only box_task, rpn_anchor_sizes, rpn_aspect_ratios can change" in \
        capsys.readouterr().err


def test_a_baselines_network_is_never_taken_for_cgnet(tiny_weights, tmp_path: Path, capsys):
    from cgnet.checkpoint import CheckpointError, load_model
    from demo import trials

    with pytest.raises(CheckpointError, match="the baselines' retrieval network, not CGNet"):
        load_model(tiny_weights["retrieval"])
    assert evaluate.main(["--checkpoint", str(tiny_weights["agnostic"]), "--data",
                          str(tiny_weights["data"]), "--json", str(tmp_path / "m.json")]) == 2
    assert "agnostic network, not CGNet's grasp detector" in capsys.readouterr().err
    spec = tmp_path / "s.jsonl"
    spec.write_text(json.dumps({"text": "pass me the pliers"}) + "\n")
    assert trials.main(["--spec", str(spec), "--out", str(tmp_path / "o"), "--detector",
                        "ret-gr", "--checkpoint", str(tiny_weights["cgnet"])]) == 2
    assert "are CGNet's; --detector ret-gr runs" in capsys.readouterr().err
