"""Oracle success: how often the robot side hands over the paper's 8 test objects.

    python -m benchmarks.oracle_success [--seeds 20] [--settings alone,clutter]
        [--objects apple,pliers] [--jsonl FILE]

For every test object and seed, one ``demo.oracle`` trial (the best visible
ground-truth grasp executed by the simulated Panda): alone on the table
(``single`` scene) and among 4 distractors (``multi`` scene), unseen
instances. Prints JSON: success rates per object and setting and overall,
outcome counts, wall time per trial and the ratio of simulated to wall time.
Targets: >= 95% alone, >= 90% among distractors.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path

from tqdm import tqdm

from demo.oracle import run_trial

TEST_OBJECTS = ("apple", "banana", "wrist developer", "tape", "toothpaste", "wrench", "pliers",
                "screwdriver")
SETTINGS = {"alone": "single", "clutter": "multi"}  # setting -> scene kind


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.oracle_success",
                                description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 per object and setting")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--settings", default="alone,clutter",
                   help=f"comma-separated of {', '.join(SETTINGS)}")
    p.add_argument("--objects", default=",".join(TEST_OBJECTS))
    p.add_argument("--jsonl", type=Path, default=None, help="also write every trial record here")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    settings = [s.strip() for s in args.settings.split(",") if s.strip()]
    bad = [s for s in settings if s not in SETTINGS]
    if bad:
        raise SystemExit(f"unknown settings {bad}; use {list(SETTINGS)}")
    objects = [o.strip() for o in args.objects.split(",") if o.strip()]
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    jobs = [(s, o, seed) for s in settings for o in objects for seed in seeds]
    out = args.jsonl.open("w") if args.jsonl else None
    per: dict[str, dict[str, list[bool]]] = {s: {o: [] for o in objects} for s in settings}
    outcomes: dict[str, Counter] = {s: Counter() for s in settings}
    failures: list[dict] = []
    wall, sim = [], []
    for setting, obj, seed in tqdm(jobs, desc="oracle trials", file=sys.stderr):
        t0 = time.perf_counter()
        with _quiet_stdout():
            rec = run_trial(obj, scene=SETTINGS[setting], seed=seed, unseen=True, report=None)
        wall.append(time.perf_counter() - t0)
        sim.append(rec.sim_time or 0.0)
        per[setting][obj].append(rec.success)
        outcomes[setting][rec.outcome] += 1
        if not rec.success:
            failures.append({"setting": setting, "object": obj, "seed": seed,
                             "outcome": rec.outcome, "detail": rec.detail or rec.error})
        if out is not None:
            out.write(json.dumps({"setting": setting, **rec.to_dict()}) + "\n")
            out.flush()
    if out is not None:
        out.close()
    report = {
        "seeds": args.seeds,
        "unseen": True,
        "success": {s: {o: _rate(v) for o, v in per[s].items()} for s in settings},
        "overall": {s: _rate([x for v in per[s].values() for x in v]) for s in settings},
        "outcomes": {s: dict(c) for s, c in outcomes.items()},
        "trials": len(jobs),
        "wall_s_per_trial": round(sum(wall) / max(len(wall), 1), 3),
        "sim_to_wall": round(sum(sim) / max(sum(wall), 1e-9), 2),
        "failures": failures,
    }
    print(json.dumps(report, indent=2))
    return 0


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence file descriptor 1 (pybullet's C code prints on connect), keeping the
    JSON on stdout clean."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


def _rate(values: list[bool]) -> float | None:
    return round(sum(values) / len(values), 4) if values else None


if __name__ == "__main__":
    sys.exit(main())
