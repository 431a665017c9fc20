"""cgnet.mine (false acceptances of absent objects) and cgnet.train --negatives."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from cgnet import mine, train
from cgnet.commands import registry_aliases, templates
from cgnet.data.records import DataError, read_index, write_index
from cgnet.synthetic import write_synthetic_dataset

DATA = Path(__file__).parent / "data" / "cgnet_test20"


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture
def two_train_scenes(tmp_path: Path) -> Path:
    """Two real rendered scenes of the test fixture, relabelled as a train split."""
    root = tmp_path / "real"
    shutil.copytree(DATA, root)
    records = read_index(root)[:2]
    for r in records:
        r["split"] = "train"
    write_index(root, records)
    return root


def test_absent_commands_name_every_missing_category_with_train_templates():
    aliases = registry_aliases()
    present = ["banana", "pliers"]
    commands = mine.absent_commands(np.random.default_rng(3), present, aliases)
    assert sorted(c.category for c in commands) == sorted(set(aliases) - set(present))
    train_ids = {t.id for t in templates("train")}
    assert all(c.template_id in train_ids and c.alias in aliases[c.category] for c in commands)
    again = mine.absent_commands(np.random.default_rng(3), present, aliases)
    assert [c.text for c in again] == [c.text for c in commands]


def test_mine_writes_accepted_absent_commands_and_resumes(two_train_scenes: Path,
                                                          tmp_path: Path):
    out = tmp_path / "neg" / "mined.jsonl"
    # accept mass ~0 answers every command: all absent ones are written, nothing present
    summary = mine.mine(two_train_scenes, out, accept_mass="0.001", progress=False)
    records = read_index(two_train_scenes, "train")
    absent = sum(len(registry_aliases()) - len({o["category"] for o in r["objects"]})
                 for r in records)
    assert summary["scenes"] == 2 and summary["asked"] == absent == summary["accepted"]
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    for line in lines:
        r = next(r for r in records if r["scene_id"] == line["scene_id"])
        assert line["data"] == "real" and line["target"] == -1
        assert line["category"] not in {o["category"] for o in r["objects"]}
    again = mine.mine(two_train_scenes, out, accept_mass="0.001", progress=False)
    assert again == summary  # both scenes journalled: nothing asked twice
    by_scene = mine.read_negatives(out)
    assert set(by_scene) == {("real", r["scene_id"]) for r in records}


def test_the_shipped_weights_refuse_most_absent_commands(two_train_scenes: Path,
                                                         tmp_path: Path):
    summary = mine.mine(two_train_scenes, tmp_path / "m.jsonl", progress=False)
    assert summary["asked"] > 40 and summary["accepted"] < summary["asked"] / 2


def test_read_negatives_drops_a_resumed_scenes_repeated_lines(tmp_path: Path):
    mined = _mined(tmp_path / "m.jsonl", "syn", "train_00000", ["a red bar", "a red bar",
                                                                 "a blue bar"])
    texts = [s["text"] for s in mine.read_negatives(mined)[("syn", "train_00000")]]
    assert texts == ["a red bar", "a blue bar"]


def test_read_negatives_names_a_broken_line(tmp_path: Path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"data": "x", "scene_id": "train_00000"}\n')
    with pytest.raises(ValueError, match="bad.jsonl:1"):
        mine.read_negatives(bad)


def _mined(path: Path, data: str, scene: str, texts: list[str]) -> Path:
    path.write_text("".join(json.dumps({"data": data, "scene_id": scene, "category": "x",
                                        "alias": "x", "template_id": "t", "text": t,
                                        "target": -1, "score": 0.9}) + "\n" for t in texts))
    return path


def test_train_adds_mined_negatives_to_their_scenes(tmp_path: Path):
    data = write_synthetic_dataset(tmp_path / "syn", n_train=2, n_test=1, size=64)
    texts = ["give me the red bar", "give me the blue bar", "give me the green bar"]
    neg = _mined(tmp_path / "n.jsonl", "syn", "train_00001", texts)
    plain, _, _, _ = train.open_data(data, False, train.TrainConfig())
    cfg = train.TrainConfig(negatives=(str(neg),), negatives_per_scene=2)
    mined, _, _, _ = train.open_data(data, False, cfg)
    assert mined.get(0)["texts"] == plain.get(0)["texts"]  # scene 0 has none mined
    before, after = plain.get(1), mined.get(1)
    n = len(before["texts"])
    assert after["texts"][:n] == before["texts"] and len(after["texts"]) == n + 2
    assert set(after["texts"][n:]) <= set(texts)
    assert after["target"].tolist() == [*before["target"].tolist(), -1, -1]
    assert after["commands"].shape[0] == after["lengths"].shape[0] == n + 2
    picks = set()
    for epoch in range(6):
        mined.set_epoch(epoch)
        picks.add(tuple(mined.get(1)["texts"][n:]))
    assert len(picks) > 1  # drawn anew each epoch
    run = tmp_path / "run"
    assert train.main(["--tiny", "--threads", "1", "--no-progress", "--data", str(data),
                       "--out", str(run), "--steps", "2", "--negatives", str(neg)]) == 0
    saved = json.loads((run / "config.json").read_text())["train"]
    assert saved["negatives"] == [str(neg)] and saved["negatives_per_scene"] == 2


def test_negatives_mined_on_another_dataset_are_refused(tmp_path: Path):
    data = write_synthetic_dataset(tmp_path / "syn", n_train=2, n_test=1, size=64)
    neg = _mined(tmp_path / "n.jsonl", "cgnet_v3", "train_00001", ["give me the red bar"])
    with pytest.raises(DataError, match="cgnet_v3"):
        train.open_data(data, False, train.TrainConfig(negatives=(str(neg),)))
    with pytest.raises(DataError, match="missing.jsonl"):
        missing = str(tmp_path / "missing.jsonl")
        train.open_data(data, False, train.TrainConfig(negatives=(missing,)))
    with pytest.raises(SystemExit):
        train.main(["--tiny", "--out", str(tmp_path / "r"), "--negatives-per-scene", "0"])
