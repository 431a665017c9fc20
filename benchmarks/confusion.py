"""Which categories CGNet takes an object alone on the table for: every category's
instances alone, asked for every category, as JSON and a matrix picture.

    python -m benchmarks.confusion [--split unseen|train] [--scenes K] [--seed S]
                                   [--categories all|test|NAME,NAME] [--phrasings P]
                                   [--checkpoint CKPT]
                                   [--test-flips LIST] [--accept-mass M] [--view-rois N]
                                   [--shape-check T] [--shape-weights FILE]
                                   [--json FILE] [--png FILE] [--threads T]

The ``single`` experiment asks 5 absent categories of each of its 8 test objects: 40
commands a batch, too few to tell a 1% false acceptance from none. Here each category's
object stands alone on the table (``DemoSession`` with the ``single`` scene, as the
experiment builds it; ``--split unseen`` = the experiments' unseen instances) in ``--scenes``
scenes, and CGNet is asked, in one pass a scene (``CGNetDetector.detect_many``: the network,
then the shape check), one test-template
command for each of the 31 categories: the own one is judged as a trial's detection stage
(the grasp the robot would run on the object), every other one must get no grasp. Prints
per category the found count and the commands accepted, the pairs most confused, and the
totals; ``--png`` draws the rate matrix (rows: the object on the table, columns: the
category asked for; the diagonal is the found rate).

``--phrasings P`` asks every absent category P ways a scene (the first as with P = 1, then
P - 1 more random test templates and aliases): ``accepted`` still counts scenes (some
phrasing got a grasp), ``phrasings_accepted`` the phrasings, ``cells_all_phrasings`` the
scene-category cells where every phrasing got one, ``aliases_most_accepted`` the aliases
by rate. Whether a look-alike is answered turns on the scene far more than on the words
(docs/decisions.md).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from benchmarks.report import emit
from cgnet.commands import registry_aliases, sample_command
from cgnet.settings import add_inference_options, inference_options, parse_checked
from demo.detectors import CGNetDetector
from demo.experiments import TEST_OBJECTS, TrialSpec
from demo.session import DemoSession


def object_scene(category: str, split: str, seed: int, detector: CGNetDetector,
                 aliases: Mapping[str, Sequence[str]], rng: np.random.Generator,
                 phrasings: int = 1) -> dict[str, Any]:
    """One scene: ``category`` alone (instances of ``split``), asked for each category of
    ``aliases`` (a random test-template command each, and ``phrasings`` - 1 more for every
    other category); {"found": bool, "accepted": [categories], "asked": [(category,
    alias, text, answered)] for the other categories' phrasings}."""
    first = {c: sample_command(rng, c, aliases, split="test") for c in sorted(aliases)}
    asked = [(c, cmd) for c, cmd in first.items() if c != category]
    asked += [(c, sample_command(rng, c, aliases, split="test")) for c in sorted(aliases)
              if c != category for _ in range(phrasings - 1)]
    own = [first[category].text] if category in first else []
    spec = TrialSpec(text=own[0] if own else category, objects=(category,),
                     target=category, scene="single", unseen=split == "unseen", seed=seed)
    with contextlib.redirect_stdout(io.StringIO()), \
            DemoSession(spec.scene_config(), spec.seed) as session:
        frame = session.capture()
        answers = detector.detect_many(frame, own + [cmd.text for _, cmd in asked])
        found = False
        if own and answers[0]:
            grasps = answers[0]
            chosen = session.choose(grasps, frame).index
            _, found, _ = session.judge_grasp(frame, grasps[chosen],
                                              session.target_body(category))
    answered = [(c, cmd.alias, cmd.text, bool(g))
                for (c, cmd), g in zip(asked, answers[len(own):], strict=True)]
    return {"found": bool(found), "asked": answered,
            "accepted": sorted({c for c, _, _, yes in answered if yes})}


def confusion(categories: Sequence[str], split: str, scenes: int, seed: int,
              detector: CGNetDetector, progress: bool = True, phrasings: int = 1
              ) -> dict[str, Any]:
    """Every category of ``categories`` alone in ``scenes`` scenes, asked for every registry
    category (every other one ``phrasings`` ways); the counts (see the module docstring)."""
    aliases = registry_aliases()
    asked = sorted(aliases)
    per: dict[str, dict[str, Any]] = {}
    by_alias: dict[str, list[int]] = {}  # alias -> [answered, asked] on absent objects
    cells_all = 0
    jobs = [(c, k) for c in categories for k in range(scenes)]
    for c, k in tqdm(jobs, desc=f"confusion ({split})", unit="scene", file=sys.stderr,
                     disable=not progress):
        rng = np.random.default_rng((seed, 7, asked.index(c), k))
        row = per.setdefault(c, {"scenes": 0, "found": 0, "accepted": {}, "examples": []})
        out = object_scene(c, split, int(rng.integers(1_000_000)), detector, aliases, rng,
                           phrasings)
        row["scenes"] += 1
        row["found"] += out["found"]
        phrased = row.setdefault("phrasings_accepted", {})
        for other, alias, _, yes in out["asked"]:
            count = by_alias.setdefault(alias, [0, 0])
            count[0] += yes
            count[1] += 1
            if yes:
                phrased[other] = phrased.get(other, 0) + 1
        for other in out["accepted"]:
            row["accepted"][other] = row["accepted"].get(other, 0) + 1
            cells_all += all(yes for o, _, _, yes in out["asked"] if o == other)
            if len(row["examples"]) < 5:
                row["examples"].append({"scene": k, "asked": other, "text": next(
                    t for o, _, t, yes in out["asked"] if o == other and yes)})
    pairs = sorted(((n, c, o) for c, r in per.items() for o, n in r["accepted"].items()),
                   reverse=True)
    absent = sum(r["scenes"] for r in per.values()) * (len(asked) - 1)
    return {"split": split, "scenes_per_category": scenes, "seed": seed,
            **detector.settings, "categories_asked": len(asked),
            "found": sum(r["found"] for r in per.values()),
            "own_asked": sum(r["scenes"] for r in per.values()),
            "absent_asked": absent,
            "absent_accepted": sum(n for n, _, _ in pairs),
            "phrasings": phrasings,
            "absent_phrasings_asked": sum(n for _, n in by_alias.values()),
            "absent_phrasings_accepted": sum(n for n, _ in by_alias.values()),
            "cells_all_phrasings": cells_all,
            "aliases_most_accepted": [
                {"alias": a, "accepted": n, "asked": m}
                for a, (n, m) in sorted(by_alias.items(), key=lambda kv: (-kv[1][0] / kv[1][1],
                                                                          kv[0]))[:20] if n],
            "most_confused": [{"object": c, "asked": o, "accepted": n}
                              for n, c, o in pairs[:15]],
            "per_category": per}


def draw_matrix(result: dict[str, Any], path: Path) -> None:
    """The rate matrix as a PNG: rows the object on the table, columns the category asked
    for, white 0 to red 1 (the diagonal: the found rate, in green)."""
    rows = list(result["per_category"])
    cols = sorted(registry_aliases())
    cell, left, top = 22, 150, 150
    img = np.full((top + cell * len(rows) + 10, left + cell * len(cols) + 10, 3), 255,
                  np.uint8)
    for i, r in enumerate(rows):
        row = result["per_category"][r]
        cv2.putText(img, r[:20], (4, top + cell * i + 15), cv2.FONT_HERSHEY_SIMPLEX, 0.38,
                    (0, 0, 0), 1, cv2.LINE_AA)
        for j, c in enumerate(cols):
            n = row["found"] if c == r else row["accepted"].get(c, 0)
            rate = n / max(1, row["scenes"])
            fade = int(255 * (1 - rate))
            colour = (fade, 255, fade) if c == r else (fade, fade, 255)  # BGR
            x, y = left + cell * j, top + cell * i
            cv2.rectangle(img, (x, y), (x + cell - 1, y + cell - 1), colour, -1)
            cv2.rectangle(img, (x, y), (x + cell - 1, y + cell - 1), (200, 200, 200), 1)
            if n and c != r:
                cv2.putText(img, str(n), (x + 5, y + 15), cv2.FONT_HERSHEY_SIMPLEX, 0.38,
                            (0, 0, 0), 1, cv2.LINE_AA)
    img[:top, left:left + cell * len(cols)] = _column_labels(cols, cell, top)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)


def _column_labels(cols: Sequence[str], cell: int, top: int) -> np.ndarray:
    """The header strip: each column's name written upwards above it."""
    strip = np.full((cell * len(cols), top, 3), 255, np.uint8)  # one text row a column
    for j, c in enumerate(cols):
        cv2.putText(strip, c[:20], (4, cell * j + 15), cv2.FONT_HERSHEY_SIMPLEX, 0.38,
                    (0, 0, 0), 1, cv2.LINE_AA)
    return cv2.rotate(strip, cv2.ROTATE_90_COUNTERCLOCKWISE)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--split", choices=("unseen", "train"), default="unseen",
                   help="the instances on the table (unseen = the experiments')")
    p.add_argument("--scenes", type=int, default=5, help="scenes per category")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--categories", default="all",
                   help="'all' (31), 'test' (the experiments' 8) or a comma list")
    p.add_argument("--phrasings", type=int, default=1,
                   help="commands a scene for every absent category (random templates, aliases)")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="CGNet weights (default: the shipped)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", type=Path, default=None, help="also write the JSON here")
    p.add_argument("--png", type=Path, default=None, help="draw the rate matrix here")
    p.add_argument("--no-progress", action="store_true")
    add_inference_options(p, shape=True)
    args = parse_checked(p, argv)
    known = sorted(registry_aliases())
    if args.categories == "all":
        cats = known
    elif args.categories == "test":
        cats = list(TEST_OBJECTS)
    else:
        cats = [c.strip() for c in args.categories.split(",") if c.strip()]
        unknown = [c for c in cats if c not in known]
        if unknown or not cats:
            p.error(f"--categories: unknown {unknown or '(none given)'}; "
                    f"known: {', '.join(known)}")
    if args.scenes < 1 or args.phrasings < 1:
        p.error(f"--scenes and --phrasings must be >= 1, got {args.scenes}, {args.phrasings}")
    detector = CGNetDetector(args.checkpoint, threads=args.threads, **inference_options(args))
    result = {"checkpoint": str(args.checkpoint or "shipped"), **detector.settings,
              **confusion(cats, args.split, args.scenes, args.seed, detector,
                          progress=not args.no_progress, phrasings=args.phrasings)}
    if args.png is not None:
        draw_matrix(result, args.png)
    emit(result, args.json, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
