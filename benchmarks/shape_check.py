"""What the height-map shape check (``cgnet.shape``) adds to a detection, as JSON.

    python -m benchmarks.shape_check [--weights FILE] [--grasps 1,10,50] [--iters 20]
                                     [--threads 1] [--json FILE]

The check runs after the network on every grasp it kept: one ``ShapeCheck.probabilities``
call a frame (four views of a 64 x 64 window a grasp). Times the median of ``--iters`` calls
for each number of grasps on a 320 x 320 height map with a few raised blocks, with
``--threads`` torch threads; also the load average (other processes on a 2-core machine
slow this down: read the times with it).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.report import emit
from cgnet import shape


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--weights", type=Path, default=shape.SHIPPED)
    p.add_argument("--grasps", default="1,10,50", help="numbers of grasps a call")
    p.add_argument("--iters", type=int, default=20)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    try:
        counts = [int(x) for x in args.grasps.split(",") if x.strip()]
    except ValueError:
        p.error(f"--grasps takes numbers separated by commas, got {args.grasps!r}")
    if not counts or min(counts) < 1 or args.iters < 1:
        p.error("--grasps and --iters must be >= 1")
    torch.set_num_threads(args.threads)
    try:
        check = shape.load(args.weights)
    except shape.ShapeError as e:
        p.error(str(e))
    rng = np.random.default_rng(0)
    heights = np.zeros((320, 320), np.float32)
    for _ in range(6):
        x, y = rng.integers(20, 280, 2)
        heights[y:y + 30, x:x + 12] = rng.uniform(0.01, 0.05)
    times = {}
    for n in counts:
        centres = rng.uniform(40, 280, (n, 2))
        thetas = rng.uniform(-90, 90, n)
        check.probabilities(heights, centres, thetas)  # warm-up
        runs = []
        for _ in range(args.iters):
            t0 = time.perf_counter()
            check.probabilities(heights, centres, thetas)
            runs.append(time.perf_counter() - t0)
        times[str(n)] = round(float(np.median(runs)) * 1000.0, 2)
    emit({"weights": str(args.weights), "threads": args.threads, "iters": args.iters,
          "median_ms_by_grasps": times, "load_average": list(os.getloadavg()),
          "parameters": sum(q.numel() for q in check.net.parameters())}, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
