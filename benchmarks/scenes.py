"""Scenes per second: build, settle, render and label a 5-object scene at 320 x 320.

    python benchmarks/scenes.py [--scenes 20] [--objects 5] [--seed 0]

Prints JSON with the rate and the share of time per phase.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from tqdm import tqdm

from objects.ground_truth import visible_grasps
from objects.scene import SceneConfig, build_scene
from robots.camera import Camera
from robots.sim import Sim


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--objects", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    camera = Camera()
    phases = {"build_and_settle": 0.0, "render": 0.0, "label": 0.0}
    attempts, grasps = 0, 0
    t_all = time.perf_counter()
    for k in tqdm(range(args.scenes), desc="scenes"):
        with Sim() as sim:
            t0 = time.perf_counter()
            scene = build_scene(sim, np.random.default_rng([args.seed, k]),
                                SceneConfig("clutter", n_objects=args.objects))
            t1 = time.perf_counter()
            frame = camera.capture(sim)
            t2 = time.perf_counter()
            gts = visible_grasps(sim, camera, frame, scene)
            t3 = time.perf_counter()
        phases["build_and_settle"] += t1 - t0
        phases["render"] += t2 - t1
        phases["label"] += t3 - t2
        attempts += scene.attempts
        grasps += sum(len(g) for g in gts.values())
    total = time.perf_counter() - t_all
    print(json.dumps({
        "scenes": args.scenes,
        "objects_per_scene": args.objects,
        "image": [camera.config.width, camera.config.height],
        "scenes_per_second": round(args.scenes / total, 3),
        "seconds_per_scene": {k: round(v / args.scenes, 4) for k, v in phases.items()},
        "layout_attempts_per_scene": round(attempts / args.scenes, 2),
        "visible_grasps_per_scene": round(grasps / args.scenes, 1),
    }, indent=2))


if __name__ == "__main__":
    main()
