"""Dataset generation speed: scenes/s with 1 and 2 workers, printed as JSON.

    python -m benchmarks.datagen [--scenes 40] [--workers 1,2] [--seed 0]

Each run generates the same ``--scenes`` scenes (train and test as the
default split) into a fresh temporary directory through the public CLI, and
reports wall time, CPU time of the generator and its workers, scenes/s, and
the projected time of the default dataset (``cgnet.data.generate``'s
``DEFAULT_SCENES``) at that rate. CPU time per scene does not depend on
other load on the machine; wall time does.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

from cgnet.data.generate import DEFAULT_SCENES


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(scenes: int, workers: int, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "cgnet.data.generate", "--out", out, "--scenes",
               str(scenes), "--workers", str(workers), "--seed", str(seed), "--quiet"]
        cpu0, t0 = _children_cpu(), time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
        wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    rate = scenes / wall
    return {
        "workers": workers, "scenes": scenes, "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2), "cpu_s_per_scene": round(cpu / scenes, 3),
        "scenes_per_s": round(rate, 3), "samples": report["samples"],
        "default_dataset_scenes": DEFAULT_SCENES,
        "default_dataset_minutes": round(DEFAULT_SCENES / rate / 60.0, 1),
    }


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.datagen", description=__doc__)
    p.add_argument("--scenes", type=int, default=40)
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    runs = [run(args.scenes, int(w), args.seed) for w in args.workers.split(",")]
    print(json.dumps({"benchmark": "datagen", "cpus": os.cpu_count(),
                      "load_average_1min": round(os.getloadavg()[0], 2),
                      "python": platform.python_version(), "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
