"""The automatic grasp labeller against the hand annotations of the 31 categories.

    python -m benchmarks.labeller [--seeds 4] [--categories a,b]

For each category and seed, the unseen instance that seed's single-object scene
draws: the labeller's verified grasps (``objects.labeller.label``) beside the
category's hand annotations, both in the object frame:

- agreement: the share of hand annotations with an automatic one within
  ``MATCH_M`` of its centre and ``MATCH_DEG`` of its closing direction (recall of
  the hand's), and the share of automatic ones near a hand one (the other way);
- oracle success with each: the oracle's pick and handover in that scene, once with
  the hand annotations as its ground truth and once (the same scene again) with the
  automatic ones.

Prints JSON per category and overall; the figures are in docs/results.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence

import numpy as np
from tqdm import tqdm

from demo.detectors import OracleDetector
from demo.oracle import command_for
from demo.session import DemoSession
from objects.labeller import label
from objects.model import GraspAnnotation, ObjectInstance, categories, get_category
from objects.scene import Scene, SceneConfig, SceneObject

MATCH_M = 0.015  # [m]
MATCH_DEG = 20.0


def _near(a: GraspAnnotation, b: GraspAnnotation) -> bool:
    d = float(np.linalg.norm(np.subtract(a.center[:2], b.center[:2])))
    turn = abs((np.degrees(a.yaw - b.yaw) + 90.0) % 180.0 - 90.0)
    return d <= MATCH_M and turn <= MATCH_DEG


def agreement(hand: Sequence[GraspAnnotation], auto: Sequence[GraspAnnotation]
              ) -> tuple[float | None, float | None]:
    """(share of hand annotations matched by an automatic one, and the other way)."""
    hand_hit = [any(_near(h, a) for a in auto) for h in hand]
    auto_hit = [any(_near(a, h) for h in hand) for a in auto]
    return (float(np.mean(hand_hit)) if hand_hit else None,
            float(np.mean(auto_hit)) if auto_hit else None)


def _with_grasps(scene: Scene, grasps: tuple[GraspAnnotation, ...]) -> None:
    """The scene's one object, annotated with ``grasps`` instead (in place)."""
    obj = scene.objects[0]
    body = dataclasses.replace(obj.instance.body, grasps=grasps)
    scene.objects[0] = SceneObject(obj.name, obj.category,
                                   dataclasses.replace(obj.instance, body=body))


def oracle_trial(category: str, seed: int, grasps: tuple[GraspAnnotation, ...] | None = None
                 ) -> tuple[bool, ObjectInstance]:
    """The oracle's trial on the unseen ``category`` instance of ``seed`` alone on the
    table, with ``grasps`` as its ground truth (None: its hand annotations); whether it
    was handed over, and the instance."""
    config = SceneConfig("single", target=category, split="unseen")
    with DemoSession(config, seed, report=None) as session:
        instance = session.scene.objects[0].instance
        if grasps is not None:
            _with_grasps(session.scene, grasps)
        record = session.serve(command_for(category), OracleDetector(category))
    return record.success, instance


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.labeller",
                                description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=4,
                   help="scenes per category, each with its own unseen instance")
    p.add_argument("--categories", default=None, help="comma-separated (default: all 31)")
    args = p.parse_args(argv)
    cats = sorted(categories()) if not args.categories else [
        get_category(c.strip()).name for c in args.categories.split(",") if c.strip()]
    per: dict[str, dict] = {}
    t0 = time.perf_counter()
    for cat in tqdm(cats, desc="categories", unit="category"):
        rows = []
        for seed in range(args.seeds):
            hand_ok, inst = oracle_trial(cat, seed)
            labels = label(inst.body.shapes, inst.body.mass, inst.body.friction)
            hand_recall, auto_precision = agreement(inst.body.grasps, labels.grasps)
            auto_ok = bool(labels.grasps) and oracle_trial(cat, seed, labels.grasps)[0]
            rows.append({"hand": len(inst.body.grasps), "auto": len(labels.grasps),
                         "tried": labels.tried, "hand_matched": hand_recall,
                         "auto_matched": auto_precision, "oracle_hand": int(hand_ok),
                         "oracle_auto": int(auto_ok)})
        n = len(rows)
        hand_ok, auto_ok = sum(r["oracle_hand"] for r in rows), sum(r["oracle_auto"] for r in rows)
        per[cat] = {"instances": rows, "oracle_hand": f"{hand_ok}/{n}",
                    "oracle_auto": f"{auto_ok}/{n}",
                    "better": "auto" if auto_ok > hand_ok else "hand" if hand_ok > auto_ok
                    else "same"}

    def mean(key: str) -> float | None:
        vals = [r[key] for c in per.values() for r in c["instances"] if r[key] is not None]
        return round(100 * float(np.mean(vals)), 1) if vals else None

    total = sum(len(c["instances"]) for c in per.values())
    out = {"categories": len(per), "scenes_each": args.seeds,
           "hand_matched": mean("hand_matched"), "auto_matched": mean("auto_matched"),
           "oracle_hand": round(100 * sum(r["oracle_hand"] for c in per.values()
                                          for r in c["instances"]) / max(total, 1), 1),
           "oracle_auto": round(100 * sum(r["oracle_auto"] for c in per.values()
                                          for r in c["instances"]) / max(total, 1), 1),
           "no_auto_label": sorted(c for c, v in per.items()
                                   if any(r["auto"] == 0 for r in v["instances"])),
           "auto_better": sorted(c for c, v in per.items() if v["better"] == "auto"),
           "hand_better": sorted(c for c, v in per.items() if v["better"] == "hand"),
           "seconds": round(time.perf_counter() - t0, 1), "per_category": per}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
