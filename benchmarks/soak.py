"""Soak: a thousand mixed trials in one process, memory and pybullet clients sampled.

    python -m benchmarks.soak [--trials 1000] [--every 100] [--seed 9000] [--out DIR]

One batch of ``--trials`` trials drawn in turn from the paper's three experiments
(``demo.experiments`` single, multi and voice, from ``--seed``: typed and spoken
commands), the oracle and CGNet alternating, all in this process one after another
(``demo.trials.run_trial``, as a one-worker batch runs them). Every ``--every`` trials
it samples the resident memory (RSS, from /proc/self/statm), the open pybullet clients
(connections 0-63 that report connected) and the records written so far. Prints JSON:
the samples, RSS growth after the warm-up (the first sample) in MiB and per 100 trials,
the clients left open, the outcomes, and whether every trial wrote its record. The
records go to ``--out/trials.jsonl`` (default a temporary directory) as a batch's do.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import pybullet

from benchmarks.oracle_success import _quiet_stdout
from demo.experiments import experiment_specs, parse_lines, spec_lines
from demo.trials import RECORDS, RunOptions, append_record, make_detector, run_trial


def rss_mib() -> float:
    """This process's resident memory [MiB] (Linux ``/proc/self/statm``)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def open_clients(upto: int = 64) -> int:
    """pybullet connections 0..upto-1 that say they are connected."""
    return sum(bool(pybullet.getConnectionInfo(physicsClientId=i).get("isConnected"))
               for i in range(upto))


def mixed_lines(n: int, seed: int) -> list[str]:
    """``n`` spec lines taking the three experiments' specs in turn (ids made unique)."""
    pools = [spec_lines(experiment_specs(name, seed + k))
             for k, name in enumerate(("single", "multi", "voice"))]
    out = []
    for i in range(n):
        pool = pools[i % 3]
        d = json.loads(pool[(i // 3) % len(pool)])
        d["id"] = f"soak-{i:05d}"
        out.append(json.dumps(d))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.soak",
                                description=__doc__.split("\n")[0])
    p.add_argument("--trials", type=int, default=1000)
    p.add_argument("--every", type=int, default=100)
    p.add_argument("--seed", type=int, default=9000)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    if args.trials < 1 or args.every < 1:
        p.error("--trials and --every must be at least 1")
    tmp = None
    if args.out is None:
        tmp = tempfile.TemporaryDirectory(prefix="soak-")
        args.out = Path(tmp.name)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / RECORDS
    path.unlink(missing_ok=True)
    entries = parse_lines(mixed_lines(args.trials, args.seed), "soak")
    detectors = {name: make_detector(RunOptions(out=args.out, detector=name))
                 for name in ("oracle", "cgnet")}
    samples, outcomes, t0 = [], Counter(), time.perf_counter()
    for i, entry in enumerate(entries, 1):
        name = "oracle" if i % 2 else "cgnet"
        with _quiet_stdout():
            record = run_trial(entry, RunOptions(out=args.out, detector=name),
                               detectors[name])
        append_record(path, record)
        outcomes[f"{name}:{record.outcome}"] += 1
        if i % args.every == 0 or i == len(entries):
            written = sum(1 for _ in path.open())
            samples.append({"trials": i, "rss_mib": round(rss_mib(), 1),
                            "pybullet_clients": open_clients(), "records": written,
                            "wall_s": round(time.perf_counter() - t0, 1)})
            print(f"soak: {samples[-1]}", file=sys.stderr, flush=True)
    first, last = samples[0], samples[-1]
    span = max(1, last["trials"] - first["trials"])
    print(json.dumps({
        "trials": len(entries), "seed": args.seed, "samples": samples,
        "rss_growth_after_warmup_mib": round(last["rss_mib"] - first["rss_mib"], 1),
        "rss_growth_mib_per_100_trials": round((last["rss_mib"] - first["rss_mib"])
                                               * 100 / span, 2),
        "pybullet_clients_open_at_end": last["pybullet_clients"],
        "records_lost": len(entries) - last["records"],
        "wall_s_per_trial": round(last["wall_s"] / len(entries), 2),
        "outcomes": dict(sorted(outcomes.items()))}, indent=2))
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
