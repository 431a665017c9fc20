"""Objects nobody here modelled: does CGNet find them, refuse what is absent, and can the
robot hand them over?

    python -m benchmarks.novel_objects [--objects-dir benchmarks/novel] [--seeds 6]
        [--checkpoint shipped --checkpoint runs/x/model.pt] [--oracle-seeds 10]
        [--shape-check T] [--shape-weights FILE ...] [--registered both|yes|no]
        [--robot-seeds N] [--on-top] [--picture PNG] [--json FILE]

The held-out objects are ``benchmarks/novel/objects.toml`` (robosuite's bottle, can,
cereal box and milk carton, pybullet_data's mug; nameless lemon, bread and 8 random
shapes), none of them in any training set. For every named object and seed, with
each checkpoint (the same scenes for each), once with the directory's objects registered
(``CGNetDetector.register``, as ``demo.run --object-dir`` registers a user's: their looks
learned from renders of them, ``objects.views``) and once ``unregistered`` (CGNet alone
on objects it never saw; ``--registered`` picks one):

- ``alone``: the object alone on the table; ``clutter``: among 4 of the project's
  unseen-instance distractors of other categories and a nameless shape. A command
  of the test templates names its category (an alias drawn by the seed). Counted:
  the top-ranked grasp's centre lies on the object's pixels (``top_on_object``).
- ``own``: the same seed and distractors with the project's own unseen instance of
  that category instead of the mesh (its place on the table is drawn anew): the
  figure the mesh's is compared with.
- ``on_top`` (with ``--on-top``): the object lying on another among 4 distractors (the
  ``on_top`` arrangement, as the paper's multi-object experiment puts a target), and
  ``own_on_top`` the project's own instance so.
- ``absent``: the clutter scene, commanded to pass a category that is not on the
  table: refused when CGNet returns no grasp; ``nameless_answered`` counts top
  grasps that land on a nameless shape for any command (never wanted).

With several ``--shape-weights`` the figures of each are under ``"cgnet (FILE)"``. The
robot side: whole trials with CGNet and the objects registered, each named object alone
and in clutter (``--robot-seeds``), and the oracle with the automatic labels, each named
object alone (``--oracle-seeds``). ``--picture`` draws the clutter scenes of
``--first-seed`` with both answers. An object that cannot be prepared (the hand held it
by too few grasps, say) is left out and named, with why, under ``"skipped"``; a broken
manifest stops the run before any work. Prints JSON; the figures are in docs/results.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cgnet.commands import registry_aliases, sample_absent, sample_command
from demo.detectors import CGNetDetector
from demo.oracle import run_trial
from demo.session import DemoSession
from objects.meshes import MeshError, MeshObject, prepare, read_manifest
from objects.scene import SceneConfig

DEFAULT_DIR = Path(__file__).parent / "novel"


def command(rng: np.random.Generator, category: str) -> str:
    """A test-template command naming ``category`` by a random alias."""
    return sample_command(rng, category, registry_aliases(), "test").text


def top_on(session: DemoSession, detector: CGNetDetector, text: str
           ) -> tuple[str | None, int]:
    """The scene body under CGNet's top grasp for ``text`` (None: no grasp, or nothing
    under it) and how many grasps it returned."""
    frame = session.capture()
    grasps = detector.detect(frame, text, session).grasps
    if not grasps:
        return None, 0
    return session.body_under(frame, grasps[0]), len(grasps)


def scenes(named: Sequence[MeshObject], nameless: Sequence[MeshObject], seeds: range,
           on_top: bool = False):
    """(object, seed, setting, config) of every scene, the same for every checkpoint;
    ``on_top``: also each object lying on another among 4 distractors, and the project's
    own instance so."""
    for obj in named:
        for seed in seeds:
            rng = np.random.default_rng([seed, 7])
            blob = nameless[int(rng.integers(len(nameless)))] if nameless else None
            yield obj, seed, "alone", SceneConfig("single", meshes=(obj,), split="unseen")
            extra = (blob,) if blob else ()
            n = 5 + len(extra)  # the object, 4 distractors and the nameless shape
            yield obj, seed, "clutter", SceneConfig("clutter", n_objects=n, meshes=(obj, *extra),
                                                    split="unseen")
            yield obj, seed, "own", SceneConfig("clutter", n_objects=n, target=obj.category,
                                                meshes=extra, split="unseen")
            if on_top:
                yield obj, seed, "on_top", SceneConfig("multi", target=obj.category,
                                                       arrangement="on_top", meshes=(obj,),
                                                       split="unseen")
                yield obj, seed, "own_on_top", SceneConfig("multi", target=obj.category,
                                                           arrangement="on_top",
                                                           split="unseen")


def run(named: Sequence[MeshObject], nameless: Sequence[MeshObject], checkpoints: Sequence[str],
        seeds: range, threads: int = 2, shape_check: str | None = None,
        shape_weights: str | None = None, register: bool = True, on_top: bool = False
        ) -> dict:
    """The CGNet figures for each checkpoint (see the module docstring); ``shape_check``
    and ``shape_weights``: as ``CGNetDetector``'s (None: the shipped check, "none": the
    network alone); ``register``: the objects are registered (``CGNetDetector.register``)
    as ``demo.run --object-dir`` registers a user's, else CGNet sees them unannounced."""
    jobs = list(scenes(named, nameless, seeds, on_top))
    out: dict = {}
    for ckpt in checkpoints:
        detector = CGNetDetector(None if ckpt == "shipped" else ckpt, threads=threads,
                                 shape_check=shape_check, shape_weights=shape_weights)
        if register:
            detector.register([*named, *nameless], report=None)
        per: dict[str, dict[str, list[bool]]] = {}
        refused, answered_nameless, absent_trials = [], 0, 0
        t0 = time.perf_counter()
        for obj, seed, setting, config in tqdm(jobs, desc=f"novel objects ({ckpt})",
                                               unit="scene"):
            rng = np.random.default_rng([seed, 11])
            with DemoSession(config, seed, report=None) as session:
                bodies = {o.name: o for o in session.scene.objects}
                own = setting.startswith("own")  # the project's instance, else the mesh
                mine = next(o.name for o in session.scene.objects
                            if (o.category == obj.category if own else o.mesh == obj.name))
                body, _ = top_on(session, detector, command(rng, obj.category))
                per.setdefault(obj.name, {}).setdefault(setting, []).append(body == mine)
                if body is not None and not bodies[body].category:
                    answered_nameless += 1
                if setting == "clutter":
                    present = [o.category for o in session.scene.objects]
                    text = command(rng, sample_absent(rng, present, registry_aliases()))
                    body, n = top_on(session, detector, text)
                    refused.append(n == 0)
                    absent_trials += 1
                    if body is not None and not bodies[body].category:
                        answered_nameless += 1
        totals = {s: [v for o in per.values() for v in o.get(s, [])]
                  for s in ("alone", "clutter", "own", "on_top", "own_on_top")}
        totals = {s: v for s, v in totals.items() if v}
        out[ckpt] = {
            "top_on_object": {s: round(100 * float(np.mean(v)), 1) for s, v in totals.items()},
            "mesh_top_on_object": round(100 * float(np.mean(totals["alone"] + totals["clutter"])),
                                        1),
            "absent_refused": round(100 * float(np.mean(refused)), 1) if refused else None,
            "absent_trials": absent_trials, "nameless_answered": answered_nameless,
            "per_object": {o: {s: f"{sum(v)}/{len(v)}" for s, v in d.items()}
                           for o, d in per.items()},
            "seconds": round(time.perf_counter() - t0, 1)}
    return out


def robot(named: Sequence[MeshObject], nameless: Sequence[MeshObject], seeds: range,
          threads: int = 2, on_top: bool = False) -> dict:
    """Whole trials with CGNet, the objects registered: each named object alone and in
    clutter (and on top of another, with ``on_top``; the scenes of ``scenes``), asked for
    by its category, picked and handed over."""
    detector = CGNetDetector(threads=threads)
    detector.register([*named, *nameless], report=None)
    per: dict[str, dict[str, list[bool]]] = {}
    failures: list[dict] = []
    jobs = [j for j in scenes(named, nameless, seeds, on_top) if not j[2].startswith("own")]
    for obj, seed, setting, config in tqdm(jobs, desc="robot (cgnet, registered)",
                                           unit="trial"):
        rng = np.random.default_rng([seed, 11])
        with DemoSession(config, seed, report=None) as session:
            record = session.serve(command(rng, obj.category), detector, target=obj.category)
        per.setdefault(obj.name, {}).setdefault(setting, []).append(record.success)
        if not record.success:
            failures.append({"object": obj.name, "seed": seed, "setting": setting,
                             "outcome": record.outcome, "detail": record.detail or record.error})
    flat = [v for d in per.values() for vs in d.values() for v in vs]
    return {"handed_over": round(100 * float(np.mean(flat)), 1) if flat else None,
            "per_object": {o: {s: f"{sum(v)}/{len(v)}" for s, v in d.items()}
                           for o, d in per.items()},
            "failures": failures}


def picture(named: Sequence[MeshObject], nameless: Sequence[MeshObject], seed: int,
            path: Path, threads: int = 2) -> Path:
    """One row per named object, its clutter scene of ``seed``: CGNet's top grasps with
    nothing registered (left), then with the objects registered, the regions it recognised
    outlined and named (right); written as a PNG at ``path``."""
    import cv2

    from objects.grasps import draw_grasps

    plain = CGNetDetector(threads=threads)
    registered = CGNetDetector(threads=threads)
    registered.register([*named, *nameless], report=None)
    assert registered.registry is not None
    rows = []
    for obj, s, setting, config in scenes(named, nameless, range(seed, seed + 1)):
        if setting != "clutter":
            continue
        text = command(np.random.default_rng([s, 11]), obj.category)
        with DemoSession(config, s, report=None) as session:
            frame = session.capture()
            tiles = []
            for detector in (plain, registered):
                img = draw_grasps(frame.rgb, detector.detect(frame, text, session).grasps[:3])
                if detector is registered:
                    for region in registered.registry.recognise(frame):
                        edge = region.mask & ~cv2.erode(region.mask.astype(np.uint8),
                                                        np.ones((3, 3))).astype(bool)
                        img[edge] = (0, 200, 255)
                        v, u = np.argwhere(region.mask).min(0)
                        cv2.putText(img, region.name, (int(u), max(int(v) - 3, 9)),
                                    cv2.FONT_HERSHEY_SIMPLEX, 0.32, (0, 0, 0), 1, cv2.LINE_AA)
                img = cv2.resize(img, (img.shape[1] * 2, img.shape[0] * 2),
                                 interpolation=cv2.INTER_NEAREST)
                caption = f"{text!r}, " + ("registered" if detector is registered
                                           else "nothing registered")
                cv2.rectangle(img, (0, 0), (img.shape[1], 20), (255, 255, 255), -1)
                cv2.putText(img, caption[:70], (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.42,
                            (0, 0, 0), 1, cv2.LINE_AA)
                tiles.append(img)
            rows.append(np.concatenate(tiles, axis=1))
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(np.concatenate(rows, axis=0), cv2.COLOR_RGB2BGR))
    return path


def oracle(named: Sequence[MeshObject], seeds: range) -> dict:
    """The oracle's pick and handover of each named object alone, with its automatic
    labels."""
    per: dict[str, list[bool]] = {}
    details: list[dict] = []
    for obj in tqdm(named, desc="oracle", unit="object"):
        for seed in seeds:
            record = run_trial(obj.category, scene="single", seed=seed, unseen=True,
                               report=None, meshes=(obj,))
            per.setdefault(obj.name, []).append(record.success)
            if not record.success:
                details.append({"object": obj.name, "seed": seed, "outcome": record.outcome,
                                "detail": record.detail or record.error})
    flat = [v for vs in per.values() for v in vs]
    return {"handed_over": round(100 * float(np.mean(flat)), 1) if flat else None,
            "per_object": {o: f"{sum(v)}/{len(v)}" for o, v in per.items()},
            "failures": details}


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.novel_objects",
                                description=__doc__.split("\n")[0])
    p.add_argument("--objects-dir", type=Path, default=DEFAULT_DIR,
                   help="the held-out objects' directory (objects.toml)")
    p.add_argument("--seeds", type=int, default=6, help="seeds per object and setting")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--checkpoint", action="append", default=None,
                   help="CGNet weights ('shipped' for the shipped ones; repeatable: each is "
                        "measured on the same scenes)")
    p.add_argument("--oracle-seeds", type=int, default=10,
                   help="oracle trials per named object (0: none)")
    p.add_argument("--robot-seeds", type=int, default=0,
                   help="whole trials with CGNet, the objects registered, per named object "
                        "and setting (alone, clutter), from --first-seed (0: none)")
    p.add_argument("--shape-check", default=None, metavar="T",
                   help="the shape check's threshold, or 'none' for the network alone "
                        "(default: the shipped check)")
    p.add_argument("--shape-weights", action="append", default=None, metavar="FILE",
                   help="shape-check weights (default: the shipped ones; repeatable: the "
                        "figures of each on the same scenes)")
    p.add_argument("--on-top", action="store_true",
                   help="also each named object lying on another among 4 distractors "
                        "(setting on_top; the robot's trials too), and the project's own "
                        "instance so (own_on_top)")
    p.add_argument("--registered", choices=("both", "yes", "no"), default="both",
                   help="whether CGNetDetector knows the objects' looks (registered, as "
                        "--object-dir does in demo.run), does not (unregistered: CGNet alone "
                        "on objects it never saw), or both (default)")
    p.add_argument("--picture", type=Path, default=None, metavar="PNG",
                   help="also draw each named object's clutter scene of --first-seed, "
                        "with CGNet's answer unregistered and registered, here")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)

    def say(message: str) -> None:
        print(message, file=sys.stderr)

    objs, skipped = [], {}
    for entry in read_manifest(args.objects_dir):  # a broken manifest stops here, before work
        try:
            objs.append(prepare(entry, report=say))
        except MeshError as e:  # one object the hand cannot hold does not stop the rest
            skipped[entry.name] = str(e)
            say(f"skipped: {e}")
    named = [o for o in objs if o.category]
    nameless = [o for o in objs if not o.category]
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    figures = {"objects": [o.name for o in named], "nameless": len(nameless),
               "seeds": [seeds.start, seeds.stop],
               "shape_check": args.shape_check or "shipped", "skipped": skipped}
    weights = args.shape_weights or [None]
    modes = {"both": (True, False), "yes": (True,), "no": (False,)}[args.registered]
    for w in weights:
        for register in modes:
            key = "cgnet" if len(weights) == 1 else f"cgnet ({w or 'shipped'})"
            key += "" if register else " unregistered"
            figures[key] = run(named, nameless, args.checkpoint or ["shipped"], seeds,
                               args.threads, args.shape_check, w, register, args.on_top)
        if w is not None:
            figures.setdefault("shape_weights", []).append(w)
    if args.picture is not None:
        figures["picture"] = str(picture(named, nameless, args.first_seed, args.picture,
                                         args.threads))
    if args.robot_seeds:
        figures["robot"] = robot(named, nameless, range(args.first_seed,
                                                        args.first_seed + args.robot_seeds),
                                 args.threads, args.on_top)
    if args.oracle_seeds:
        figures["oracle"] = oracle(named, range(args.oracle_seeds))
    text = json.dumps(figures, indent=1)
    print(text)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
