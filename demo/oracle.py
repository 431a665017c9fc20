"""The oracle trial: the best visible ground-truth grasp instead of CGNet.

    python -m demo.oracle --target pliers [--objects a,b,c] [--scene single|multi|clutter]
        [--arrangement scatter|on_top|covered] [--seed N] [--unseen] [--gui] --json FILE

Builds the scene from the seed, takes one top-down camera frame, picks the
best visible ground-truth grasp on the target (the best-scored one whose
fingers come down clear of everything, the object's own other parts
included) and runs the whole pick and
handover with the simulated Panda, printing each stage and writing the trial
record (``demo.record.TrialRecord``). It is the upper bound that proves the
robot side: with a perfect grasp detector this is how often the robot hands
the object over.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from demo.record import TrialRecord
from objects.grasps import Grasp
from objects.ground_truth import visible_grasps
from objects.scene import ARRANGEMENTS, KINDS, SceneConfig, build_scene
from robots.camera import Camera, CameraConfig
from robots.grasping import (
    ExecutionResult,
    GraspPose,
    HandoverPose,
    PickConfig,
    ReceiverZone,
    grasp_to_pose,
    pick_and_handover,
    sim_motion,
    sim_sense,
)
from robots.panda import Panda
from robots.sim import Sim

Report = Callable[[str], None]


def command_for(target: str) -> str:
    """The typed command an oracle trial stands for."""
    return f"pass me the {target}"


def run_trial(target: str, objects: Sequence[str] | None = None, scene: str = "single",
              seed: int = 0, unseen: bool = False, arrangement: str = "scatter",
              gui: bool = False, grasp: Grasp | None = None,
              camera: CameraConfig | None = None, handover: HandoverPose | None = None,
              receiver: ReceiverZone | None = None, pick: PickConfig | None = None,
              report: Report | None = print) -> TrialRecord:
    """One oracle trial from ``seed``; the record says what happened at each stage.

    ``grasp`` replaces the ground-truth choice (an image grasp [px, deg] to
    execute as given); ``handover``, ``receiver`` and ``pick`` default to
    ``robots.grasping``'s defaults. Scene-building failures and robot errors become an
    ``error`` record; a bad configuration (unknown category or scene kind)
    raises before anything runs.
    """
    say = report or (lambda _line: None)
    handover = handover or HandoverPose()
    receiver = receiver or ReceiverZone()
    pick = pick or PickConfig()
    config = SceneConfig(kind=scene, objects=tuple(objects) if objects else None, target=target,
                         split="unseen" if unseen else "train", arrangement=arrangement)
    base = dict(command=command_for(config.target), transcript=None, target=config.target,
                seed=seed, tool="oracle", scene=scene, arrangement=arrangement, unseen=unseen)
    timings: dict[str, float] = {}
    clock = time.perf_counter()
    categories: list[str] = []
    try:
        with Sim(gui=gui) as sim, Panda(sim) as panda:
            cam = Camera(camera)
            receiver.spawn(sim)
            built = build_scene(sim, np.random.default_rng(seed), config)
            categories = built.categories
            timings["scene"] = round(time.perf_counter() - clock, 4)
            say(f"scene: {scene} ({arrangement}), {', '.join(categories)}; seed {seed}"
                f"{', unseen instances' if unseen else ''} ({timings['scene']:.2f} s)")
            clock = time.perf_counter()
            frame = cam.capture(sim)
            body = built.target.name
            grasps = visible_grasps(sim, cam, frame, built)[body] if grasp is None else [grasp]
            timings["grasp_detection"] = round(time.perf_counter() - clock, 4)
            grasp_dicts = tuple(g.to_dict() for g in grasps)
            if not grasps:
                say(f"grasp detection: no visible grasp on the {config.target}")
                return TrialRecord(**base, objects=tuple(categories), grasps=(),
                                   stages={"grasp_detection": False}, outcome="no_grasp",
                                   timings=timings, sim_time=round(sim.time, 4))
            chosen, pose = choose_grasp(grasps, frame.depth, cam)
            best = grasps[chosen]
            say(f"grasp detection: {len(grasps)} grasp(s) on the {config.target}, executing "
                f"#{chosen}: x={best.x:.1f} y={best.y:.1f} theta={best.theta:.1f} "
                f"w={best.w:.1f} h={best.h:.1f}")
            motion = sim_motion(sim, panda, pick.speed_scale, realtime=gui)
            result = pick_and_handover(pose, motion,
                                       sim_sense(sim, panda, body, receiver), handover, pick)
            timings.update(_robot_timings(result))
            _say_result(say, result)
            return TrialRecord(
                **base, objects=tuple(categories), grasps=grasp_dicts,
                stages={"grasp_detection": True, "execution": result.execution,
                        "handover": result.handover},
                outcome=result.outcome, timings=timings, chosen_grasp=chosen,
                gripper_pose={"position": [round(v, 5) for v in pose.position],
                              "yaw": round(result.yaw if result.yaw is not None else pose.yaw, 5),
                              "opening": round(pose.opening, 5), "top": round(pose.top, 5),
                              "clear": pose.clear},
                robot_stages=dict(result.stages), detail=result.detail,
                sim_time=round(sim.time, 4))
    except Exception as e:  # noqa: BLE001 - a trial never takes a batch down; the record says why
        say(f"error: {type(e).__name__}: {e}")
        return TrialRecord(**base, objects=tuple(categories), grasps=(), stages={},
                           outcome="error", error=f"{type(e).__name__}: {e}", timings=timings)


def choose_grasp(grasps: Sequence[Grasp], depth: np.ndarray, camera: Camera
                 ) -> tuple[int, GraspPose]:
    """The best grasp to execute: the first (best-scored) whose fingers come down clear
    (``GraspPose.clear``), else the first. Returns its index and gripper pose."""
    poses = [grasp_to_pose(g, depth, camera) for g in grasps]
    chosen = next((i for i, p in enumerate(poses) if p.clear), 0)
    return chosen, poses[chosen]


def _robot_timings(result: ExecutionResult) -> dict[str, float]:
    """Wall seconds of the record's execution (to the 3 s hold) and handover stages."""
    w = result.wall_time
    execution = sum(w.get(k, 0.0) for k in ("pick", "lift", "hold"))
    handover = sum(w.get(k, 0.0) for k in ("transfer", "release"))
    out = {"execution": round(execution, 4)}
    if handover:
        out["handover"] = round(handover, 4)
    return out


def _say_result(say: Report, result: ExecutionResult) -> None:
    s = result.stages
    say(f"execution: grasped={s['grasped']} lifted={s['lifted']} held 3 s={s['held']}"
        f" -> {result.execution}")
    say(f"handover: at pose={s['at_handover']} released into receiver={s['released']}"
        f" -> {result.handover}")
    say(f"outcome: {result.outcome}" + (f" ({result.detail})" if result.detail else "")
        + f"; simulated {sum(result.sim_time.values()):.1f} s in "
        f"{sum(result.wall_time.values()):.2f} s")


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m demo.oracle", description=__doc__.split("\n")[0])
    p.add_argument("--target", required=True, help="category to hand over (must be in the scene)")
    p.add_argument("--objects", default=None,
                   help="comma-separated categories the scene must contain")
    p.add_argument("--scene", choices=KINDS, default="single")
    p.add_argument("--arrangement", choices=ARRANGEMENTS, default="scatter")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--unseen", action="store_true", help="instances of the unseen split")
    p.add_argument("--gui", action="store_true", help="show the pybullet GUI")
    p.add_argument("--json", type=Path, default=None, help="write the trial record here")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    objects = [o.strip() for o in args.objects.split(",") if o.strip()] if args.objects else None
    record = run_trial(args.target, objects, args.scene, args.seed, args.unseen,
                       args.arrangement, args.gui)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(record.to_json(indent=2) + "\n")
    return 0 if record.outcome != "error" else 1


if __name__ == "__main__":
    sys.exit(main())
