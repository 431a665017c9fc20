"""Old code against new on the same trials, in one run: wall time and outcome per trial.

    python -m benchmarks.speedup --against REV [--experiment multi] [--trials 10]
        [--first-seed 7000] [--detector cgnet|oracle] [--spoken] [--order alternate]

Writes one spec of ``--trials`` trials of an experiment's kind (``demo.experiments``,
drawn from ``--first-seed``, so never-run scenes when the seed is new; their commands
name their object, and with ``--spoken`` they are spoken), then runs it with ``python -m
demo.trials --spec ... --workers 1`` twice: in a ``git worktree`` of ``REV`` (the old
code) and in this tree (the new). Each batch runs as its own process with the same
Python, so start-up is excluded from the per-trial figure (the record's
``timings.trial``: from the scene to the last stage). The two batches alternate trial by
trial (``--order alternate``, the default: one trial old, one new, so that a noisy
machine slows both alike) or run one after the other (``--order sequential``).

Prints JSON: per batch the median, mean and maximum wall seconds a trial, simulated
seconds, the outcome counts; the median ratio old/new over the same trials; and every
trial whose outcome differs. Nothing is written outside a temporary directory (the
worktree is removed after).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from demo.experiments import VOICE_SNR_DB, experiment_specs, spec_lines

ROOT = Path(__file__).resolve().parents[1]


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.speedup",
                                description=__doc__.split("\n")[0])
    p.add_argument("--against", required=True,
                   help="the old code: a git revision of this repository (a commit, tag, "
                        "branch)")
    p.add_argument("--experiment", choices=("single", "multi", "voice"), default="multi")
    p.add_argument("--trials", type=int, default=10)
    p.add_argument("--first-seed", type=int, default=7000,
                   help="the experiment's seed the trials are drawn from")
    p.add_argument("--detector", choices=("cgnet", "oracle"), default="cgnet")
    p.add_argument("--spoken", action="store_true",
                   help="speak the commands (piper, at the voice experiment's SNR)")
    p.add_argument("--order", choices=("alternate", "sequential"), default="alternate")
    args = p.parse_args(argv)
    if args.trials < 1:
        p.error("--trials must be at least 1")
    return args


def spec(experiment: str, n: int, seed: int, spoken: bool) -> list[str]:
    """``n`` trials of ``experiment`` whose commands name an object on the table, spread
    over its specs; spoken by piper's voice at the voice experiment's SNR with
    ``spoken``."""
    specs = [s for s in experiment_specs(experiment, seed) if s.target is not None]
    picked = [specs[int(i)] for i in np.linspace(0, len(specs) - 1, n).round()]
    lines = spec_lines(picked)
    if not spoken:
        return lines
    return [json.dumps({**json.loads(x), "voice": "piper-joe", "snr_db": VOICE_SNR_DB})
            for x in lines]


def run_batch(tree: Path, spec_file: Path, out: Path, detector: str) -> list[dict]:
    """``demo.trials`` on ``spec_file`` from ``tree`` (its own code first on the path)."""
    cmd = [sys.executable, "-m", "demo.trials", "--spec", str(spec_file), "--out", str(out),
           "--detector", detector, "--workers", "1"]
    done = subprocess.run(cmd, cwd=tree, capture_output=True, text=True,
                          env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin",
                               "OMP_NUM_THREADS": "2", "HOME": str(Path.home())})
    path = out / "trials.jsonl"
    if not path.exists():
        raise RuntimeError(f"demo.trials in {tree} wrote no records: {done.stderr[-1500:]}")
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def figures(records: list[dict]) -> dict:
    wall = [r["timings"]["trial"] for r in records if "trial" in r.get("timings", {})]
    return {"trials": len(records),
            "wall_s_median": round(statistics.median(wall), 3) if wall else None,
            "wall_s_mean": round(statistics.fmean(wall), 3) if wall else None,
            "wall_s_max": round(max(wall), 3) if wall else None,
            "sim_s_mean": round(statistics.fmean([r.get("sim_time") or 0.0
                                                  for r in records]), 3),
            "outcomes": dict(Counter(r["outcome"] for r in records))}


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    lines = spec(args.experiment, args.trials, args.first_seed, args.spoken)
    with tempfile.TemporaryDirectory(prefix="speedup-") as tmp:
        tmp_path = Path(tmp)
        old_tree = tmp_path / "old"
        subprocess.run(["git", "worktree", "add", "--detach", str(old_tree), args.against],
                       cwd=ROOT, check=True, capture_output=True)
        try:
            trees = {"old": old_tree, "new": ROOT}
            by: dict[str, list[dict]] = {"old": [], "new": []}
            chunks = ([[x] for x in lines] if args.order == "alternate" else [lines])
            for k, chunk in enumerate(chunks):
                for name, tree in trees.items():
                    spec_file = tmp_path / f"{name}_{k}.jsonl"
                    spec_file.write_text("\n".join(chunk) + "\n")
                    by[name] += run_batch(tree, spec_file, tmp_path / f"{name}_{k}",
                                          args.detector)
                print(f"speedup: {len(by['new'])}/{len(lines)} trials", file=sys.stderr,
                      flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old_tree)], cwd=ROOT,
                           capture_output=True)
    pairs = list(zip(by["old"], by["new"], strict=True))
    ratios = [o["timings"]["trial"] / n["timings"]["trial"] for o, n in pairs
              if o.get("timings", {}).get("trial") and n.get("timings", {}).get("trial")]
    differ = [{"spec": json.loads(line), "old": o["outcome"], "new": n["outcome"]}
              for line, (o, n) in zip(lines, pairs, strict=True) if o["outcome"] != n["outcome"]]
    print(json.dumps({"against": args.against, "experiment": args.experiment,
                      "first_seed": args.first_seed, "detector": args.detector,
                      "spoken": args.spoken, "order": args.order,
                      "old": figures(by["old"]), "new": figures(by["new"]),
                      "ratio_old_over_new_median": round(statistics.median(ratios), 2)
                      if ratios else None,
                      "outcomes_differ": differ}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
