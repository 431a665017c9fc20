"""Dataset generation end to end (10 scenes), the index, the torch views, augmentation."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from cgnet.commands import registry_aliases, templates
from cgnet.data import generate
from cgnet.data.augment import (
    AugmentConfig,
    augment,
    flip_horizontal,
    flip_vertical,
    rotate90,
    shift,
    transform_grasps,
)
from cgnet.data.card import write_card
from cgnet.data.dataset import (
    CommandGraspDataset,
    CommandGraspSamples,
    collate_scenes,
    read_mask,
    scene_grasps,
)
from cgnet.data.records import INDEX, JOURNAL, DataError, read_index
from objects.grasps import rect_corners

N_SCENES = 10
SEED = 5
NEAR_PX = 2  # a grasp centre lies on (or within this many pixels of) its object's mask


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("data")
    report = generate.generate(root, N_SCENES, workers=1, seed=SEED, test_share=0.3,
                               progress=False)
    assert report.generated == N_SCENES
    return root


def _records(root: Path) -> list[dict]:
    return read_index(root)


def _near(mask: np.ndarray, label: int, x: float, y: float, r: int = NEAR_PX) -> bool:
    h, w = mask.shape
    u, v = int(np.floor(x)), int(np.floor(y))
    patch = mask[max(0, v - r):min(h, v + r + 1), max(0, u - r):min(w, u + r + 1)]
    return bool((patch == label).any())


def _region_share(mask: np.ndarray, label: int, g: np.ndarray) -> float:
    """Share of the grasp rectangle's pixels that show object ``label`` (rasterised to
    1/16 px; OpenCV puts pixel centres on integers, ours are at + 0.5)."""
    region = np.zeros(mask.shape, np.uint8)
    corners = np.round((rect_corners(g) - 0.5) * 16).astype(np.int32)
    cv2.fillConvexPoly(region, corners, 1, shift=4)
    n = max(int(region.sum()), 1)
    return float(((mask == label) & (region > 0)).sum()) / n


def test_end_to_end_files_and_counts(data: Path):
    records = _records(data)
    assert [r["split"] for r in records].count("test") == 3
    assert len(records) == N_SCENES
    meta = json.loads((data / "meta.json").read_text())
    assert meta["seed"] == SEED and meta["counts"]["scenes"] == {"train": 7, "test": 3}
    for r in records:
        assert (data / r["image"]).exists() and (data / r["mask"]).exists()
        assert 1 <= len(r["objects"]) <= 8
        assert len(r["grasps"]) == len(r["owner"])
        assert all(-90.0 <= g[2] < 90.0 for g in r["grasps"])
        targets = [s["target"] for s in r["samples"]]
        assert targets.count(-1) == 1
        with_grasps = sorted(set(r["owner"]))
        assert sorted(t for t in targets if t >= 0) == with_grasps
        assert r["seed"][:3] == [SEED, generate.SPLIT_IDS[r["split"]], r["index"]]


def test_target_grasps_lie_on_the_target_mask(data: Path):
    for r in _records(data):
        mask = read_mask(data / r["mask"])
        grasps, owner = scene_grasps(r)
        for s in r["samples"]:
            if s["target"] < 0:
                continue
            own = grasps[owner == s["target"]]
            assert len(own) >= 1
            for g in own:
                assert _near(mask, s["target"] + 1, g[0], g[1]), (r["scene_id"], s, g)


def test_no_target_samples_name_an_absent_category(data: Path):
    flat = CommandGraspSamples(data, "test")
    seen = 0
    for k in range(len(flat)):
        item = flat[k]
        if item["target"] < 0:
            seen += 1
            assert item["grasps"].shape == (0, 5)
            r = next(r for r in _records(data) if r["scene_id"] == item["scene_id"])
            assert item["category"] not in {o["category"] for o in r["objects"]}
        else:
            assert item["grasps"].shape[0] >= 1
    assert seen == 3


def test_splits_use_their_own_templates_and_instances(data: Path):
    ids = {split: {t.id for t in templates(split)} for split in ("train", "test")}
    for r in _records(data):
        for s in r["samples"]:
            assert s["template_id"] in ids[r["split"]]


def test_same_seed_same_files_with_two_workers_and_fewer_scenes(data: Path, tmp_path: Path):
    # 4 scenes: train 0-2 and test 0, the same scenes as in the 10-scene run
    generate.generate(tmp_path, 4, workers=2, seed=SEED, test_share=0.3, progress=False)
    lines = (data / INDEX).read_text().splitlines()
    ids = {"train_00000", "train_00001", "train_00002", "test_00000"}
    expect = [line for line in lines if json.loads(line)["scene_id"] in ids]
    assert (tmp_path / INDEX).read_text().splitlines() == expect
    for r in _records(tmp_path):
        for key in ("image", "mask"):
            a = hashlib.sha256((data / r[key]).read_bytes()).hexdigest()
            b = hashlib.sha256((tmp_path / r[key]).read_bytes()).hexdigest()
            assert a == b, r[key]


def test_resume_after_interruption(data: Path, tmp_path: Path):
    records = _records(data)
    # an interrupted run: 8 scenes finished, a torn journal line, a lost image
    for r in records:
        for key in ("image", "mask"):
            dst = tmp_path / r[key]
            dst.parent.mkdir(exist_ok=True)
            dst.write_bytes((data / r[key]).read_bytes())
    for name in ("meta.json", "vocab.json"):
        (tmp_path / name).write_bytes((data / name).read_bytes())
    journal = (data / JOURNAL).read_text().splitlines(keepends=True)
    (tmp_path / JOURNAL).write_text("".join(journal[:8]) + journal[8][:40])
    (tmp_path / records[0]["image"]).unlink()
    report = generate.generate(tmp_path, N_SCENES, seed=SEED, test_share=0.3, progress=False)
    assert report.generated == 3  # the lost one, the torn one and the missing one
    assert (tmp_path / INDEX).read_bytes() == (data / INDEX).read_bytes()
    with pytest.raises(DataError, match="seed"):
        generate.generate(tmp_path, N_SCENES, seed=SEED + 1, progress=False)
    meta = json.loads((tmp_path / "meta.json").read_text())
    (tmp_path / "meta.json").write_text(json.dumps({**meta, "code_sha": "0" * 16}))
    with pytest.raises(DataError, match="other code"):
        generate.generate(tmp_path, N_SCENES, seed=SEED, progress=False)


def test_scene_items_have_the_agreed_format(data: Path):
    ds = CommandGraspDataset(data, "train")
    assert ds.augment and len(ds) == 7
    batch = collate_scenes([ds[0], ds[1]])
    assert isinstance(batch, list) and len(batch) == 2
    item = batch[0]
    r = _records(data)[0]
    n, c = len(r["grasps"]), len(r["samples"])
    assert item["image"].dtype == torch.uint8 and item["image"].shape == (3, 320, 320)
    assert item["grasps"].dtype == torch.float32 and item["grasps"].shape == (n, 5)
    assert item["owner"].dtype == torch.int64 and item["owner"].shape == (n,)
    assert item["commands"].dtype == torch.int64 and item["commands"].shape[0] == c
    assert item["lengths"].tolist() == [len(ds.vocab.encode(t)) for t in item["texts"]]
    assert item["target"].dtype == torch.int64 and item["target"].tolist() == [
        s["target"] for s in r["samples"]]
    assert item["scene_id"] == r["scene_id"]
    assert ds.vocab.decode(item["commands"][0].tolist()).split() == ds.vocab.tokenize(
        item["texts"][0])
    plain = CommandGraspDataset(data, "test")
    assert not plain.augment
    flat = CommandGraspSamples(data, "train")
    assert len(flat) == sum(len(r["samples"]) for r in _records(data) if r["split"] == "train")


def test_augmentation_is_seeded_and_changes_with_the_epoch(data: Path):
    ds = CommandGraspDataset(data, "train", seed=1)
    a, b = ds[2], ds[2]
    assert torch.equal(a["image"], b["image"]) and torch.equal(a["grasps"], b["grasps"])
    ds.set_epoch(1)
    assert not torch.equal(a["image"], ds[2]["image"])


def test_augmentation_keeps_every_grasp_on_its_object(data: Path):
    ds = CommandGraspDataset(data, "train", return_mask=True)
    records = _records(data)
    for epoch in range(4):
        ds.set_epoch(epoch)
        for i in range(len(ds)):
            item = ds[i]
            orig_mask = read_mask(data / records[i]["mask"])
            orig, _ = scene_grasps(records[i])
            mask = item["mask"].numpy()
            assert mask.shape == orig_mask.shape
            assert item["grasps"].shape[0] == len(orig)
            for g0, g, o in zip(orig, item["grasps"].numpy(), item["owner"].tolist(),
                                strict=True):
                assert -90.0 <= g[2] < 90.0
                assert _near(mask, o + 1, g[0], g[1])
                # theta turned with the image: the rectangle covers the object as before
                before = _region_share(orig_mask, o + 1, g0)
                assert abs(_region_share(mask, o + 1, g) - before) < 0.03


@pytest.mark.parametrize("op", ["hflip", "vflip", "rot1", "rot2", "rot3", "shift"])
def test_geometric_steps_move_points_with_pixels(op: str):
    h, w = 6, 9
    img = np.zeros((h, w, 3), np.uint8)
    mask = np.zeros((h, w), np.uint8)
    mask[1, 2] = 1
    step = {"hflip": lambda: flip_horizontal(img, mask), "vflip": lambda: flip_vertical(img, mask),
            "rot1": lambda: rotate90(img, mask, 1), "rot2": lambda: rotate90(img, mask, 2),
            "rot3": lambda: rotate90(img, mask, 3), "shift": lambda: shift(img, mask, 2, -1)}[op]
    _, out, affine = step()
    g = transform_grasps(np.array([[2.5, 1.5, 30.0, 4.0, 2.0]]), affine)[0]
    (v,), (u,) = np.nonzero(out)
    assert (g[0], g[1]) == pytest.approx((u + 0.5, v + 0.5))
    # a direction's angle follows the same map
    d = affine[:, :2] @ np.array([np.cos(np.radians(30)), np.sin(np.radians(30))])
    expect = (np.degrees(np.arctan2(d[1], d[0])) + 90) % 180 - 90
    assert g[2] == pytest.approx(expect) and -90 <= g[2] < 90


def test_known_angles():
    g = np.array([[10.0, 10.0, 30.0, 4.0, 2.0]])
    img, mask = np.zeros((20, 20, 3), np.uint8), np.zeros((20, 20), np.uint8)
    assert transform_grasps(g, flip_horizontal(img, mask)[2])[0, 2] == pytest.approx(-30.0)
    assert transform_grasps(g, flip_vertical(img, mask)[2])[0, 2] == pytest.approx(-30.0)
    assert transform_grasps(g, rotate90(img, mask, 1)[2])[0, 2] == pytest.approx(-60.0)
    assert transform_grasps(np.zeros((0, 5)), rotate90(img, mask, 1)[2]).shape == (0, 5)


def test_shift_never_pushes_a_grasp_out():
    img, mask = np.zeros((40, 40, 3), np.uint8), np.zeros((40, 40), np.uint8)
    grasps = np.array([[0.5, 39.5, 0.0, 4.0, 2.0], [39.2, 0.3, 10.0, 4.0, 2.0]])
    cfg = AugmentConfig(max_shift=10)
    for seed in range(30):
        _, _, g = augment(img, mask, grasps, np.random.default_rng(seed), cfg)
        assert np.all(g[:, :2] >= 0) and np.all(g[:, :2] < 40)


@pytest.mark.parametrize("factor", [2.0, 0.5])
def test_zoom_moves_points_with_pixels(factor: float):
    from cgnet.data.augment import zoom

    img, mask = np.zeros((24, 20, 3), np.uint8), np.zeros((24, 20), np.uint8)
    img[9:13, 6:10] = 200  # a 4 x 4 block centred at (x, y) = (8, 11); image centre (10, 12)
    mask[9:13, 6:10] = 1
    out, out_mask, affine = zoom(img, mask, factor)
    g = transform_grasps(np.array([[8.0, 11.0, 30.0, 4.0, 2.0]]), affine)[0]
    weight = out[..., 0].astype(float)
    v, u = np.mgrid[:24, :20] + 0.5
    centroid = ((weight * u).sum() / weight.sum(), (weight * v).sum() / weight.sum())
    assert (g[0], g[1]) == pytest.approx(centroid, abs=0.05)
    assert out_mask.sum() == pytest.approx(16 * factor**2, rel=0.3)
    assert (g[0], g[1]) == pytest.approx((10 + factor * (8 - 10), 12 + factor * (11 - 12)))
    assert g[2] == pytest.approx(30.0)


def test_zoom_scales_grasps_and_keeps_them_in_view():
    img, mask = np.zeros((40, 40, 3), np.uint8), np.zeros((40, 40), np.uint8)
    grasps = np.array([[2.0, 20.0, 0.0, 4.0, 2.0], [30.0, 35.0, 10.0, 6.0, 3.0]])
    cfg = AugmentConfig(flip_p=0.0, rotate=False, max_shift=0, scale=0.3)
    ratios = []
    for seed in range(40):
        _, _, g = augment(img, mask, grasps, np.random.default_rng(seed), cfg)
        assert np.all(g[:, :2] >= 0) and np.all(g[:, :2] < 40)
        r = g[:, 3:5] / grasps[:, 3:5]
        assert np.allclose(r, r[0, 0])  # one factor for every size
        ratios.append(r[0, 0])
    assert min(ratios) < 0.9 and max(ratios) > 1.0 and 0.7 <= min(ratios) and max(ratios) <= 1.3


def test_data_card_is_written_with_pictures(data: Path, tmp_path: Path):
    card = write_card(data, tmp_path / "card.md", tmp_path / "img")
    text = card.read_text()
    assert "## Per category" in text and "## Sample pictures" in text
    pictures = sorted((tmp_path / "img").glob("*.png"))
    assert pictures and all(f"img/{p.name}" in text for p in pictures)


def test_object_hue_turns_only_object_pixels():
    from cgnet.data.augment import turn_object_hues

    image = np.zeros((8, 8, 3), np.uint8)
    image[...] = (200, 180, 160)  # the table
    image[2:4, 2:4] = (220, 30, 30)  # object 1: red
    mask = np.zeros((8, 8), np.uint8)
    mask[2:4, 2:4] = 1
    out = turn_object_hues(image, mask, np.random.default_rng(0), p=1.0)
    assert np.array_equal(out[mask == 0], image[mask == 0])
    assert not np.array_equal(out[mask == 1], image[mask == 1])
    assert np.array_equal(turn_object_hues(image, mask, np.random.default_rng(0), p=0.0), image)


def test_stacked_share_sets_the_arrangements_and_is_kept_on_resume(tmp_path: Path):
    names = ["apple", "box", "cup", "pen"]
    stacked = [generate.sample_config(np.random.default_rng(i), "train", names, 1.0)
               for i in range(40)]
    assert {c.arrangement for c in stacked if c.n_objects >= 2} == {"on_top", "covered"}
    assert all(c.arrangement == "scatter" for c in stacked if c.n_objects == 1)
    default = [generate.sample_config(np.random.default_rng(i), "train", names)
               for i in range(40)]
    assert {c.arrangement for c in default if c.n_objects >= 2} == {"scatter", "on_top",
                                                                    "covered"}
    with pytest.raises(DataError, match="stacked-share"):
        generate.generate(tmp_path / "bad", 1, seed=SEED, stacked_share=1.5, progress=False)
    assert not (tmp_path / "bad").exists()
    generate.generate(tmp_path / "d", 2, seed=SEED, split="train", stacked_share=1.0,
                      progress=False)
    assert json.loads((tmp_path / "d" / "meta.json").read_text())["stacked_share"] == 1.0
    card = write_card(tmp_path / "d", tmp_path / "card.md", tmp_path / "img").read_text()
    assert "--split train --stacked-share 1`" in card
    with pytest.raises(DataError, match="stacked-share 1.0"):
        generate.generate(tmp_path / "d", 2, seed=SEED, split="train", progress=False)


def test_flat_share_lays_stacked_targets_on_or_under_flat_objects(tmp_path: Path):
    from objects.scene import COVERS, NOT_COVERING, SUPPORTS, SceneError, flat_lead
    with pytest.raises(SceneError, match="on_top or covered"):
        flat_lead(np.random.default_rng(0), "apple", "scatter")
    names = sorted(registry_aliases())
    flat = [generate.sample_config(np.random.default_rng(i), "train", names, 1.0, 1.0)
            for i in range(60)]
    stacked = [c for c in flat if c.arrangement != "scatter"]
    assert stacked and all(c.objects[0] == c.target for c in stacked)
    for c in stacked:
        lead = c.objects[1]
        assert lead != c.target
        assert lead in (SUPPORTS if c.arrangement == "on_top" else COVERS)
        assert c.arrangement == "on_top" or lead not in NOT_COVERING.get(c.target, ())
    # no flat share: no extra draw, the scenes of sets made before the option stay the same
    for i in range(20):
        assert generate.sample_config(np.random.default_rng(i), "train", names, 1.0, 0.0) \
            == generate.sample_config(np.random.default_rng(i), "train", names, 1.0)
    with pytest.raises(DataError, match="flat-share"):
        generate.generate(tmp_path / "bad", 1, seed=SEED, flat_share=-0.5, progress=False)
    assert not (tmp_path / "bad").exists()
    generate.generate(tmp_path / "d", 1, seed=SEED, split="train", stacked_share=1.0,
                      flat_share=1.0, progress=False)
    meta = json.loads((tmp_path / "d" / "meta.json").read_text())
    assert meta["flat_share"] == 1.0
    record = json.loads((tmp_path / "d" / "index.jsonl").read_text().splitlines()[0])
    if record["arrangement"] != "scatter":
        lower = record["objects"][0]["category"] if record["arrangement"] == "on_top" \
            else record["objects"][1]["category"]
        assert lower in SUPPORTS + COVERS
    card = write_card(tmp_path / "d", tmp_path / "card.md", tmp_path / "img").read_text()
    assert "--stacked-share 1 --flat-share 1`" in card
    with pytest.raises(DataError, match="flat-share 1.0"):
        generate.generate(tmp_path / "d", 1, seed=SEED, split="train", stacked_share=1.0,
                          progress=False)


def test_stacked_targets_draw_the_stacked_target_from_the_list_and_are_kept(tmp_path: Path):
    names = sorted(registry_aliases())
    aimed = [generate.sample_config(np.random.default_rng(i), "train", names, 1.0, 1.0,
                                    ("apple", "apple", "tape"))
             for i in range(80)]
    targets = [c.target for c in aimed if c.arrangement != "scatter"]
    assert set(targets) == {"apple", "tape"}
    assert targets.count("apple") > targets.count("tape")  # a name twice: twice as often
    # the same draws otherwise: object counts and arrangements do not change
    plain = [generate.sample_config(np.random.default_rng(i), "train", names, 1.0, 1.0)
             for i in range(80)]
    assert [(c.n_objects, c.arrangement) for c in aimed] == \
        [(c.n_objects, c.arrangement) for c in plain]
    with pytest.raises(DataError, match="unknown category 'aple'.*the categories are"):
        generate.generate(tmp_path / "bad", 1, seed=SEED, stacked_targets=["aple"],
                          progress=False)
    assert not (tmp_path / "bad").exists()
    assert generate.main(["--out", str(tmp_path / "bad"), "--scenes", "1",
                          "--stacked-targets", ",", "--quiet"]) == 2
    generate.generate(tmp_path / "d", 2, seed=SEED, split="train", stacked_share=1.0,
                      stacked_targets=["wrist developer"], progress=False)
    assert json.loads((tmp_path / "d" / "meta.json").read_text())["stacked_targets"] == \
        ["wrist developer"]
    records = [json.loads(line) for line in
               (tmp_path / "d" / "index.jsonl").read_text().splitlines()]
    stacked = [r["objects"][r["arrangement_target"]]["category"] for r in records
               if r["arrangement"] != "scatter"]
    assert stacked == ["wrist developer"] * len(stacked) and stacked
    card = write_card(tmp_path / "d", tmp_path / "card.md", tmp_path / "img").read_text()
    assert "--stacked-share 1 --stacked-targets wrist developer`" in card
    with pytest.raises(DataError, match="--stacked-targets wrist developer; use that"):
        generate.generate(tmp_path / "d", 2, seed=SEED, split="train", stacked_share=1.0,
                          progress=False)
    with pytest.raises(DataError, match="all stacked targets; use that"):
        generate.generate(tmp_path / "e", 1, seed=SEED, split="train", progress=False)
        generate.generate(tmp_path / "e", 1, seed=SEED, split="train",
                          stacked_targets=["apple"], progress=False)


def test_object_tones_scale_each_object_alone_and_keep_its_hue():
    from cgnet.data.augment import scale_object_tones

    image = np.zeros((8, 8, 3), np.uint8)
    image[...] = (200, 180, 160)  # the table
    image[2:4, 2:4] = (200, 60, 60)  # object 1: red
    image[5:7, 5:7] = (40, 40, 160)  # object 2: blue
    mask = np.zeros((8, 8), np.uint8)
    mask[2:4, 2:4], mask[5:7, 5:7] = 1, 2
    out = scale_object_tones(image, mask, np.random.default_rng(0), 0.4)
    assert np.array_equal(out[mask == 0], image[mask == 0])
    hsv_in = cv2.cvtColor(image, cv2.COLOR_RGB2HSV).astype(int)
    hsv_out = cv2.cvtColor(out, cv2.COLOR_RGB2HSV).astype(int)
    for i in (1, 2):
        assert not np.array_equal(out[mask == i], image[mask == i])
        assert np.abs(hsv_out[mask == i, 0] - hsv_in[mask == i, 0]).max() <= 2  # same hue
    a, b = (hsv_out[mask == i, 2].mean() / hsv_in[mask == i, 2].mean() for i in (1, 2))
    assert a != pytest.approx(b, abs=1e-3)  # each object its own factor
    assert np.array_equal(scale_object_tones(image, mask, np.random.default_rng(0), 0.0), image)


def test_supports_are_drawn_under_objects_on_table_pixels_only():
    from cgnet.data.augment import SUPPORT_MARGIN, augment, lay_on_supports

    image = np.full((96, 96, 3), (200, 180, 160), np.uint8)  # the table
    mask = np.zeros((96, 96), np.uint8)
    image[20:30, 20:50], mask[20:30, 20:50] = (200, 60, 60), 1  # object 1, a bar
    image[70:80, 70:80], mask[70:80, 70:80] = (40, 40, 160), 2  # object 2, a block
    out = lay_on_supports(image, mask, np.random.default_rng(0), 1.0)
    assert np.array_equal(out[mask > 0], image[mask > 0])  # no object is painted over
    changed = (out != image).any(-1)
    for rows, cols in ((slice(20, 30), slice(20, 50)), (slice(70, 80), slice(70, 80))):
        # a ring of support just around each object
        ring = np.zeros_like(mask, bool)
        ring[rows.start - SUPPORT_MARGIN // 2:rows.stop + SUPPORT_MARGIN // 2,
             cols.start - SUPPORT_MARGIN // 2:cols.stop + SUPPORT_MARGIN // 2] = True
        ring &= mask == 0
        assert changed[ring].mean() > 0.9
    assert not changed[0:4, 90:96].any()  # far from both: still the table
    assert np.array_equal(lay_on_supports(image, mask, np.random.default_rng(0), 0.0), image)
    # in the pipeline the mask and the grasps stay as the geometric steps leave them
    grasps = np.array([[35.0, 25.0, 0.0, 20.0, 8.0]])
    plain = augment(image, mask, grasps, np.random.default_rng(3))
    laid = augment(image, mask, grasps, np.random.default_rng(3), AugmentConfig(support=1.0))
    assert np.array_equal(plain[1], laid[1]) and np.allclose(plain[2], laid[2])
    assert not np.array_equal(plain[0], laid[0])
