"""Write the data card of a generated dataset: counts, occlusion, grasps, sample pictures.

    python -m cgnet.data.card --data DIR [--out docs/data_card.md] [--img docs/img]

Every number in the card is computed here from ``DIR/index.jsonl``; the
pictures (target grasps green, not-target grasps orange) go to ``--img``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from cgnet.commands import STRUCTURES, registry_aliases, templates
from cgnet.data.dataset import load_vocabulary, read_image, scene_grasps
from cgnet.data.generate import (
    DEFAULT_FLAT_SHARE,
    DEFAULT_SCENES,
    DEFAULT_STACKED_SHARE,
    flat_share_of,
    plan,
    stacked_share_of,
    stacked_targets_of,
)
from cgnet.data.records import SPLITS, DataError, read_index, read_meta
from cgnet.vocab import UNK_ID
from objects.grasps import draw_grasps
from objects.scene import SUPPORTS

TARGET_RGB = (0, 200, 0)
NOT_TARGET_RGB = (255, 150, 0)


def _pct(a: int, b: int) -> str:
    return f"{100.0 * a / b:.1f}%" if b else "-"


def _table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines + [""]


def _have(record: dict) -> list[dict]:
    return [s for s in record["samples"] if s["target"] >= 0]


def size_section(by_split: dict[str, list[dict]]) -> list[str]:
    rows, projected = [], []
    default = plan(DEFAULT_SCENES)
    for split, recs in by_split.items():
        n = sum(len(r["samples"]) for r in recs)
        nt = sum(s["target"] < 0 for r in recs for s in r["samples"])
        rows.append([split, len(recs), n, n - nt, f"{nt} ({_pct(nt, n)})",
                     sum(len(r["grasps"]) for r in recs)])
        if recs:
            projected.append(f"{split} {default[split]} scenes, about"
                             f" {round(default[split] * n / len(recs), -1):,.0f} samples")
    out = ["## Size", ""] + _table(
        ["split", "scenes", "samples", "have-target", "no-target", "GT grasps"], rows)
    return out + [f"At these samples per scene the default dataset holds {'; '.join(projected)}"
                  " (VMRD+C: 4,683 images, 17,387 train and 1,852 test samples).", ""]


def scene_section(by_split: dict[str, list[dict]]) -> list[str]:
    counts = {s: Counter(len(r["objects"]) for r in recs) for s, recs in by_split.items()}
    rows = [[n, *(counts[s][n] for s in by_split)] for n in range(1, 9)]
    means = [f"{np.mean([len(r['objects']) for r in recs]):.2f}" if recs else "-"
             for recs in by_split.values()]
    rows.append(["mean", *means])
    arr = {s: Counter(r["arrangement"] for r in recs) for s, recs in by_split.items()}
    kinds = ("scatter", "on_top", "covered")
    out = ["## Objects per scene", ""] + _table(["objects", *by_split], rows)
    out += ["Arrangements: `scatter` (objects apart where they fit, stacked loosely when"
            " crowded), `on_top` (one object lies on another), `covered` (one object lies"
            " partly over another).", ""]
    return out + _table(["arrangement", *by_split], [[k, *(arr[s][k] for s in by_split)]
                                                     for k in kinds])


def occlusion_section(by_split: dict[str, list[dict]]) -> list[str]:
    rows = []
    for split, recs in by_split.items():
        have = [(r, s) for r in recs for s in _have(r)]
        under = sum(r["objects"][s["target"]]["under"] for r, s in have)
        tops = [r for r, s in have
                if r["arrangement"] == "on_top" and r["arrangement_target"] == s["target"]]
        on_top = len(tops)
        flat = sum(r["objects"][0]["category"] in SUPPORTS for r in tops)  # [0]: the base
        objs = [o for r in recs for o in r["objects"]]
        owners = [set(r["owner"]) for r in recs]
        hidden = sum(len(r["objects"]) - len(o) for r, o in zip(recs, owners, strict=True))
        rows.append([split, f"{under} ({_pct(under, len(have))})",
                     f"{on_top} ({_pct(on_top, len(have))}; {flat} on a flat one)",
                     f"{hidden} of {len(objs)} ({_pct(hidden, len(objs))})"])
    return ["## Occlusion", "",
            "A target is *partly covered* when another object lies on it: they touch in the"
            " target's upper half and the other's top is higher (`generate._resting_under`;"
            " it finds about 85% of the `covered` arrangements' targets and nearly every"
            " `on_top` base). Objects with no visible grasp (covered, tipped over or at the"
            " image border) get no have-target sample; their pixels stay in the image."
            " A flat one: a box, a notebook, a towel, a wallet, a phone, a card or a remote"
            " (`objects.scene.SUPPORTS`, the multi experiment's supports).", ""
            ] + _table(["split", "targets partly covered", "targets on top of another",
                        "objects without visible grasps"], rows)


def grasp_section(by_split: dict[str, list[dict]]) -> list[str]:
    rows = []
    for split, recs in by_split.items():
        per = [c for r in recs for c in Counter(r["owner"]).values()]
        ann = [o["annotations"] for r in recs for o in r["objects"]]
        if not per:
            rows.append([split, "-", "-", "-", "-"])
            continue
        rows.append([split, f"{np.mean(per):.2f}", int(np.median(per)),
                     f"{min(per)}-{max(per)}", f"{np.mean(ann):.2f}"])
    return ["## Grasps per object", "", "Over objects with at least one visible grasp.", ""
            ] + _table(["split", "mean", "median", "range", "annotated (mean)"], rows)


def category_section(by_split: dict[str, list[dict]], names: Sequence[str]) -> list[str]:
    objs = {s: Counter(o["category"] for r in recs for o in r["objects"])
            for s, recs in by_split.items()}
    have = {s: Counter(x["category"] for r in recs for x in _have(r))
            for s, recs in by_split.items()}
    absent = {s: Counter(x["category"] for r in recs for x in r["samples"] if x["target"] < 0)
              for s, recs in by_split.items()}
    rows = []
    for c in names:
        row = [c]
        for s in by_split:
            row += [objs[s][c], have[s][c], absent[s][c]]
        rows.append(row)
    header = ["category"] + [f"{s} {k}" for s in by_split
                             for k in ("objects", "samples", "no-target")]
    return ["## Per category", "",
            "Objects in scenes, have-target samples naming the category, and no-target"
            " samples naming it while it is absent.", ""] + _table(header, rows)


def command_section(by_split: dict[str, list[dict]], root: Path) -> list[str]:
    vocab = load_vocabulary(root)
    rows = []
    for s in STRUCTURES:
        t = [x for x in templates() if x.structure == s]
        rows.append([s, len(t), sum(x.split == "test" for x in t)])
    rows.append(["all", len(templates()), len(templates("test"))])
    out = ["## Commands", "",
           f"Templates (`cgnet/templates.json`, our own wording): {len(templates())}, of which"
           f" {len(templates('test'))} are held out for the test split"
           " (no test template text occurs in train). Both splits draw from all aliases of"
           " a category, so test commands combine unseen phrasings with known names.", ""]
    out += _table(["structure", "templates", "held out (test)"], rows)
    rows = []
    for split, recs in by_split.items():
        texts = [x["text"] for r in recs for x in r["samples"]]
        ids = [i for t in texts for i in vocab.encode(t)]
        used = {x["template_id"] for r in recs for x in r["samples"]}
        aliases = {x["alias"] for r in recs for x in r["samples"]}
        rows.append([split, len(used), len(aliases),
                     _pct(sum(i == UNK_ID for i in ids), len(ids))])
    out += [f"Vocabulary (`cgnet/vocab.py`; train templates + all aliases): {len(vocab)} ids"
            " with `<pad>` = 0 and `<unk>` = 1. Tokens are lower case, punctuation and hyphens"
            " split words, inner apostrophes stay (\"I'd\" -> `i'd`). Words only the held-out"
            " templates use become `<unk>` at test time:", ""]
    return out + _table(["split", "templates used", "aliases used", "tokens -> <unk>"], rows)


def _pick(recs: list[dict]) -> list[tuple[dict, dict]]:
    """One have-target sample per arrangement (the stacked object where there is one),
    plus one no-target sample."""
    picks = []
    for kind in ("scatter", "on_top", "covered"):
        for r in recs:
            have = _have(r)
            if r["arrangement"] != kind or not have or len(r["objects"]) < 2:
                continue
            focus = [s for s in have if s["target"] == r["arrangement_target"]]
            picks.append((r, (focus or have)[0]))
            break
    for r in recs:
        if len(r["objects"]) >= 3:
            picks.append((r, r["samples"][-1]))
            break
    return picks


def draw_sample(root: Path, record: dict, sample: dict) -> np.ndarray:
    """The scene image with the sample's target grasps green and the others orange."""
    image = read_image(root / record["image"])
    grasps, owner = scene_grasps(record)
    is_target = owner == sample["target"]
    image = draw_grasps(image, list(grasps[~is_target]), color=NOT_TARGET_RGB)
    return draw_grasps(image, list(grasps[is_target]), color=TARGET_RGB, thickness=2)


def picture_section(by_split: dict[str, list[dict]], root: Path, img_dir: Path,
                    card_dir: Path) -> list[str]:
    img_dir.mkdir(parents=True, exist_ok=True)
    out = ["## Sample pictures", "",
           "Target grasps green (thick), not-target grasps orange; blue lines are the jaws.",
           ""]
    for recs in by_split.values():
        for r, s in _pick(recs):
            j = r["samples"].index(s)
            name = f"data_{r['scene_id']}_{j}.png"
            bgr = cv2.cvtColor(draw_sample(root, r, s), cv2.COLOR_RGB2BGR)
            cv2.imwrite(str(img_dir / name), bgr)
            rel = os.path.relpath(img_dir / name, card_dir)
            target = ("no target: all grasps NT" if s["target"] < 0 else
                      f"target {r['objects'][s['target']]['category']}")
            objects = ", ".join(o["category"] for o in r["objects"])
            out += [f"![{r['scene_id']}]({rel})", "",
                    f"`{r['scene_id']}` ({r['arrangement']}; {objects}): \"{s['text']}\""
                    f" -> {target}", ""]
    return out


def write_card(root: str | Path, out: str | Path = "docs/data_card.md",
               img_dir: str | Path = "docs/img") -> Path:
    root, out, img_dir = Path(root), Path(out), Path(img_dir)
    records = read_index(root)
    if not records:
        raise DataError(f"{root} holds no scenes")
    meta = read_meta(root)
    by_split = {s: [r for r in records if r["split"] == s] for s in SPLITS}
    names = sorted(registry_aliases())
    options = f"--seed {meta.get('seed')}"
    if not by_split["test"] or not by_split["train"]:
        options += f" --split {'train' if by_split['train'] else 'test'}"
    if stacked_share_of(meta) != DEFAULT_STACKED_SHARE:
        options += f" --stacked-share {stacked_share_of(meta):g}"
    if flat_share_of(meta) != DEFAULT_FLAT_SHARE:
        options += f" --flat-share {flat_share_of(meta):g}"
    if stacked_targets_of(meta):
        options += f" --stacked-targets {','.join(stacked_targets_of(meta))}"
    lines = [
        "# Data card: the command-grasp dataset (VMRD+C reproduced in simulation)", "",
        f"Written by `python -m cgnet.data.card --data {root}` from the dataset made with"
        f" `python -m cgnet.data.generate --out {root} {options}`"
        " (format and fields: `cgnet/data/records.py`).", "",
        f"It holds {len(records)} scenes. The default dataset (`--scenes {DEFAULT_SCENES}`)"
        " is made by the same command without `--scenes`; as each scene depends only on"
        " (seed, split, index), a smaller dataset of the same seed is its first scenes.", "",
        "## What it is", "",
        "Top-down 320 x 320 renders (PyBullet TinyRenderer, the project camera) of 1 to 8"
        " objects of the 31 VMRD categories on a table, with every object's visible"
        " ground-truth grasps `(x, y, theta, w, h)` (`objects.ground_truth`). Per scene, one"
        " have-target sample per object with a visible grasp (a command naming it; its"
        " grasps are the targets, every other object's grasps are not-target, NT) and one"
        " no-target sample naming a category absent from the scene (all grasps NT), as in"
        " the paper's VMRD+C. Train scenes use train object instances and train templates;"
        " test scenes use unseen instances (other shape parameter bands and colours) and"
        " the held-out templates. Scene i of a split is drawn from"
        " `numpy.random.default_rng([seed, split_id, i])` (split_id 0 train, 1 test).", "",
    ]
    lines += size_section(by_split)
    lines += scene_section(by_split)
    lines += occlusion_section(by_split)
    lines += grasp_section(by_split)
    lines += command_section(by_split, root)
    lines += category_section(by_split, names)
    lines += picture_section(by_split, root, img_dir, out.parent)
    lines += [
        "## Limitations", "",
        "- Simulated objects built from primitives with flat colours and no texture; one"
        " camera height and light. Real VMRD photos are far more varied.",
        "- Commands come from templates: no spelling errors, disfluencies, attributes"
        " (\"the red cup\") or relations (\"the one left of the mouse\").",
        "- Aliases are shared by both splits, so a test command's object word is known;"
        " what is new at test time is the phrasing and the object instances.",
        "- An object's grasps are its annotated ones that the visibility checks keep;"
        " grasps a person would also label may be missing.", "",
    ]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m cgnet.data.card", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="dataset directory")
    p.add_argument("--out", default="docs/data_card.md")
    p.add_argument("--img", default="docs/img", help="directory of the sample pictures")
    args = p.parse_args(argv)
    try:
        path = write_card(args.data, args.out, args.img)
    except DataError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
