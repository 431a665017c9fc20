"""The oracle trial: the best visible ground-truth grasp instead of CGNet.

    python -m demo.oracle --target pliers [--objects a,b,c] [--scene single|multi|clutter]
        [--arrangement scatter|on_top|covered] [--seed N] [--unseen] [--gui] --json FILE
        [--object-dir DIR]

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
from collections.abc import Sequence

from demo import cli
from demo.detectors import FixedDetector, OracleDetector
from demo.record import TrialRecord
from demo.session import DemoSession, Report
from objects.grasps import Grasp
from objects.meshes import MeshObject
from objects.model import ObjectError
from objects.scene import ARRANGEMENTS, KINDS, SceneConfig, choose_meshes
from robots.camera import CameraConfig
from robots.grasping import HandoverPose, PickConfig, ReceiverZone


def command_for(target: str) -> str:
    """The typed command an oracle trial stands for."""
    return f"pass me the {target}"


def run_trial(target: str, objects: Sequence[str] | None = None, scene: str = "single",
              seed: int = 0, unseen: bool = False, arrangement: str = "scatter",
              gui: bool = False, grasp: Grasp | None = None,
              camera: CameraConfig | None = None, handover: HandoverPose | None = None,
              receiver: ReceiverZone | None = None, pick: PickConfig | None = None,
              report: Report | None = print, meshes: Sequence[MeshObject] = ()
              ) -> TrialRecord:
    """One oracle trial from ``seed``; the record says what happened at each stage.

    ``grasp`` replaces the ground-truth choice (an image grasp [px, deg] to
    execute as given); ``meshes``: mesh objects on the table (``objects.meshes``), a
    target of theirs counts. Scene-building failures and robot errors become an
    ``error`` record; a bad configuration (unknown category or scene kind)
    raises before anything runs.
    """
    config = SceneConfig(kind=scene, objects=tuple(objects) if objects else None, target=target,
                         split="unseen" if unseen else "train", arrangement=arrangement,
                         meshes=meshes)
    detector = OracleDetector(config.target) if grasp is None else FixedDetector([grasp])
    command = command_for(config.target)
    try:
        with DemoSession(config, seed, gui=gui, camera=camera, handover=handover,
                         receiver=receiver, pick=pick, report=report) as session:
            return session.serve(command, detector, target=config.target)
    except Exception as e:  # noqa: BLE001 - the scene could not be built: an error record
        if report:
            report(f"error: {type(e).__name__}: {e}")
        return TrialRecord(command=command, transcript=None, target=config.target, seed=seed,
                           objects=(), grasps=(), stages={}, outcome="error",
                           error=f"{type(e).__name__}: {e}", tool=detector.name, scene=scene,
                           arrangement=arrangement, unseen=unseen)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line, checked before any work (``demo.cli``): a known target and
    objects that make a scene, a seed >= 0, a writable ``--json``; else argparse's message
    and exit status 2."""
    p = argparse.ArgumentParser(prog="python -m demo.oracle", description=__doc__.split("\n")[0])
    p.add_argument("--target", required=True, type=cli.category,
                   help="category to hand over (must be in the scene)")
    p.add_argument("--objects", type=cli.categories, default=None,
                   help="comma-separated categories the scene must contain")
    p.add_argument("--scene", choices=KINDS, default="single")
    p.add_argument("--arrangement", choices=ARRANGEMENTS, default="scatter")
    p.add_argument("--seed", type=cli.seed, default=0, help="the scene's seed (>= 0)")
    p.add_argument("--unseen", action="store_true", help="instances of the unseen split")
    p.add_argument("--gui", action="store_true", help="show the pybullet GUI")
    p.add_argument("--json", type=cli.output_file, default=None,
                   help="write the trial record here")
    cli.add_object_dirs(p)
    args = p.parse_args(argv)
    try:  # the scene the options ask for, before the simulation starts
        SceneConfig(kind=args.scene, objects=args.objects, target=args.target,
                    arrangement=args.arrangement)
    except ObjectError as e:
        p.error(str(e))
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        meshes = choose_meshes(cli.load_objects(args.object_dir), args.scene, args.target,
                               len(args.objects or ()))
        SceneConfig(kind=args.scene, objects=args.objects, target=args.target,
                    arrangement=args.arrangement, meshes=meshes)
    except ObjectError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    record = run_trial(args.target, args.objects, args.scene, args.seed, args.unseen,
                       args.arrangement, args.gui, meshes=meshes)
    if args.json is not None:
        try:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(record.to_json(indent=2) + "\n")
        except OSError as e:  # checked up front; a full disk, say: keep the record
            print(record.to_json(indent=2))
            print(f"error: the trial ran, but {args.json} could not be written ({e}); its "
                  "record is printed above", file=sys.stderr)
            return 2
    return 0 if record.outcome != "error" else 1


if __name__ == "__main__":
    sys.exit(main())
