"""Generate the command-grasp dataset: the paper's VMRD+C, reproduced in simulation.

    python -m cgnet.data.generate --out DIR [--scenes N] [--workers W] [--seed S]
                                  [--split train|test|both] [--test-share F]
                                  [--stacked-share F] [--flat-share F] [--ray [ADDRESS]]
                                  [--object-dir DIR --mesh-share F]

Each scene: 1 to 8 objects of the 31 categories on the table (scattered, or
with one object on top of / partly covered by another), rendered by the
top-down camera, with every object's visible ground-truth grasps. Its
samples: per object with at least one visible grasp, a command naming it
(a random template of the split and a random alias); plus one no-target
command naming a category absent from the scene. Train scenes use train
instances and train templates; test scenes use unseen instances and the
held-out templates. ``--stacked-share F`` is the share of the scenes of two or
more objects that are stacked (half on top, half partly covered; default 0.4):
an extra train set with ``--stacked-share 1`` and another seed gives the network
more targets on or under another object (``cgnet.train --data A --data B``).
``--flat-share F`` (default 0): the share of the stacked scenes whose lower
object (on top) or cover (partly covered) is a flat one, a box, a notebook, a
phone... (``objects.scene.SUPPORTS``, ``COVERS``), as in the multi experiment.
``--stacked-targets A,B,...`` draws the stacked scenes' target (the object on top or
partly covered) from these categories instead of all 31, a name given twice twice as
often: a set aimed at the targets a network misses (the other objects, the scattered
scenes and the commands are drawn as before).
``--object-dir DIR`` (repeatable) with ``--mesh-share F``: a share F of the scenes
holds one or two of the directories' mesh objects (``objects.meshes``; a nameless
one is clutter that no command names).
Deterministic per seed: scene ``i`` of a split draws everything from
``numpy.random.default_rng([seed, split_id, i])`` in a fresh simulation, so
the files do not depend on the worker count, nor on ``--ray`` (the scenes as Ray tasks
on a local Ray or the cluster at ADDRESS, ``cgnet.cluster``). An interrupted run resumes:
finished scenes (in ``journal.jsonl``, images on disk) are skipped and the
index is rebuilt from the journal. Layout and record format: ``records.py``.
"""

from __future__ import annotations

import argparse
import ctypes
import hashlib
import json
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from cgnet.cluster import ClusterError, write_files
from cgnet.commands import (
    TEMPLATES_FILE,
    Aliases,
    registry_aliases,
    sample_absent,
    sample_command,
    training_vocabulary,
)
from cgnet.data.records import (
    FORMAT_VERSION,
    JOURNAL,
    META,
    SPLIT_IDS,
    SPLITS,
    VOCAB,
    DataError,
    dumps,
    encode_heights,
    height_path,
    image_path,
    mask_path,
    read_jsonl,
    read_meta,
    scene_id,
    write_atomic,
    write_index,
)
from objects.grasps import Grasp, wrap_theta
from objects.ground_truth import visible_grasps
from objects.meshes import MeshError, MeshObject, load_dirs
from objects.scene import SceneConfig, SceneError, build_scene, flat_lead
from robots.camera import Camera
from robots.sim import Sim

DEFAULT_SCENES = 4800
DEFAULT_TEST_SHARE = 0.1  # the paper: 1,852 of 19,239 samples are test samples
# Objects per scene, 1..8, mean 3.26; about 95% of objects show a visible grasp, so a scene
# gives about 3.1 have-target samples and 1 no-target one: a quarter, as in VMRD+C.
N_OBJECTS_P = (0.13, 0.26, 0.25, 0.15, 0.09, 0.06, 0.035, 0.025)
# Arrangements of scenes with two or more objects: this share stacked, half on top, half
# partly covered, the rest scattered.
DEFAULT_STACKED_SHARE = 0.4
DEFAULT_FLAT_SHARE = 0.0  # of the stacked scenes: on or under a flat object (SUPPORTS, COVERS)
INSTANCE_SPLIT = {"train": "train", "test": "unseen"}  # dataset split -> object instances
TEMPLATE_SPLIT = {"train": "train", "test": "test"}  # dataset split -> templates
# A scene whose objects find no valid layout in LAYOUT_ATTEMPTS tries is drawn afresh
# (other objects), up to MAX_ATTEMPTS times.
LAYOUT_ATTEMPTS = 5
MAX_ATTEMPTS = 10


@dataclass(frozen=True)
class SceneTask:
    root: str
    split: str
    index: int
    seed: int
    stacked_share: float = DEFAULT_STACKED_SHARE
    flat_share: float = DEFAULT_FLAT_SHARE
    stacked_targets: tuple[str, ...] | None = None
    meshes: tuple[MeshObject, ...] = ()
    mesh_share: float = 0.0


@dataclass(frozen=True)
class Report:
    root: str
    seed: int
    scenes: dict[str, int]  # per split, in the index
    samples: dict[str, int]
    no_target: dict[str, int]
    generated: int  # scenes made by this run (the rest were already there)
    seconds: float

    @property
    def scenes_per_second(self) -> float:
        return self.generated / self.seconds if self.seconds > 0 else 0.0


def scene_seed(seed: int, split: str, index: int) -> list[int]:
    return [int(seed), SPLIT_IDS[split], int(index)]


def plan(n_scenes: int, split: str = "both", test_share: float = DEFAULT_TEST_SHARE
         ) -> dict[str, int]:
    """Scenes per split: ``n_scenes`` of one split, or shared by ``test_share``."""
    if n_scenes < 0:
        raise DataError(f"--scenes must be >= 0, got {n_scenes}")
    if split == "both":
        if not 0.0 <= test_share <= 1.0:
            raise DataError(f"--test-share must be in [0, 1], got {test_share}")
        n_test = int(round(n_scenes * test_share))
        return {"train": n_scenes - n_test, "test": n_test}
    if split not in SPLITS:
        raise DataError(f"unknown split {split!r}; use one of {(*SPLITS, 'both')}")
    return {split: n_scenes}


def stacked_share_of(meta: dict) -> float:
    """The ``--stacked-share`` a dataset was made with (a meta without it: the default)."""
    return float(meta.get("stacked_share", DEFAULT_STACKED_SHARE))


def flat_share_of(meta: dict) -> float:
    """The ``--flat-share`` a dataset was made with (a meta without it: the default)."""
    return float(meta.get("flat_share", DEFAULT_FLAT_SHARE))


def stacked_targets_of(meta: dict) -> tuple[str, ...] | None:
    """The ``--stacked-targets`` a dataset was made with (None: all categories)."""
    targets = meta.get("stacked_targets")
    return None if targets is None else tuple(targets)


def check_stacked_targets(targets: Sequence[str] | None) -> tuple[str, ...] | None:
    """``targets`` as a tuple, each a known category; None stays None (all of them)."""
    if targets is None:
        return None
    targets = tuple(t.strip() for t in targets)
    known = registry_aliases()
    unknown = [t for t in targets if t not in known]
    if not targets or unknown:
        raise DataError(f"--stacked-targets: unknown categor{'ies' if len(unknown) > 1 else 'y'} "
                        f"{', '.join(map(repr, unknown)) or '(none given)'}; the categories "
                        f"are {', '.join(sorted(known))}")
    return targets


def _check_share(name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise DataError(f"--{name} must be in [0, 1], got {value}")


def arrangement_p(stacked_share: float = DEFAULT_STACKED_SHARE) -> dict[str, float]:
    """Probabilities of the arrangements of a scene of two or more objects."""
    _check_share("stacked-share", stacked_share)
    return {"scatter": 1.0 - stacked_share, "on_top": stacked_share / 2,
            "covered": stacked_share / 2}


def sample_config(rng: np.random.Generator, split: str, names: Sequence[str],
                  stacked_share: float = DEFAULT_STACKED_SHARE,
                  flat_share: float = DEFAULT_FLAT_SHARE,
                  stacked_targets: Sequence[str] | None = None,
                  meshes: Sequence[MeshObject] = (), mesh_share: float = 0.0) -> SceneConfig:
    """The scene's object count, arrangement and (for stacked arrangements) target, drawn
    from ``stacked_targets`` if given, with probability ``flat_share`` the flat object
    it lies on or under, and with probability ``mesh_share`` one or two of ``meshes``."""
    n = int(rng.choice(len(N_OBJECTS_P), p=N_OBJECTS_P)) + 1
    arrangement = "scatter"
    if n >= 2:
        probs = arrangement_p(stacked_share)
        kinds = list(probs)
        arrangement = kinds[int(rng.choice(len(kinds), p=list(probs.values())))]
    pool = names if stacked_targets is None else stacked_targets
    target = None if arrangement == "scatter" else pool[int(rng.integers(len(pool)))]
    objects = None
    # drawn only with a flat share, so that sets made without one keep their scenes
    if target is not None and flat_share > 0.0 and rng.random() < flat_share:
        objects = (target, flat_lead(rng, target, arrangement))  # the second: under / over
    chosen: tuple[MeshObject, ...] = ()
    if meshes and mesh_share > 0.0 and rng.random() < mesh_share:  # drawn only then, too
        k = min(len(meshes), int(rng.integers(1, 3)))
        picks = rng.choice(len(meshes), size=k, replace=False)
        chosen = tuple(meshes[int(i)] for i in picks
                       if meshes[int(i)].category not in (objects or ()))
        n = min(max(n, len(objects or ()) + len(chosen) + (target is not None
                    and target not in (objects or ()))), 8)
    return SceneConfig(kind="clutter", n_objects=n, objects=objects, target=target,
                       split=INSTANCE_SPLIT[split], arrangement=arrangement, meshes=chosen)


def _round_grasp(g: Grasp) -> list[float]:
    """(x, y, theta, w, h) to 0.01, theta kept in [-90, 90) after rounding."""
    theta = round(wrap_theta(g.theta), 2)
    theta = theta - 180.0 if theta >= 90.0 else theta
    return [round(g.x, 2), round(g.y, 2), theta, round(g.w, 2), round(g.h, 2)]


def render_scene(sim: Sim, camera: Camera, rng: np.random.Generator, split: str,
                 aliases: Aliases, stacked_share: float = DEFAULT_STACKED_SHARE,
                 flat_share: float = DEFAULT_FLAT_SHARE,
                 stacked_targets: Sequence[str] | None = None,
                 meshes: Sequence[MeshObject] = (), mesh_share: float = 0.0
                 ) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray]:
    """Build, render and label one scene in ``sim``.

    Returns the record fields that describe the scene (objects, grasps, owner,
    samples, arrangement), the RGB image [H, W, 3], the object mask [H, W]
    (uint8, 0 = background, i + 1 = object i) and the heights above the table [H, W] [m].
    """
    config = sample_config(rng, split, sorted(aliases), stacked_share, flat_share,
                           stacked_targets, meshes, mesh_share)
    scene = build_scene(sim, rng, config, max_attempts=LAYOUT_ATTEMPTS)
    frame = camera.capture(sim)
    gts = visible_grasps(sim, camera, frame, scene)
    mask = np.zeros(frame.seg.shape, np.uint8)
    for i, obj in enumerate(scene.objects):
        mask[frame.seg == sim.body_id(obj.name)] = i + 1
    under = _resting_under(sim, [o.name for o in scene.objects])
    objects, grasps, owner, samples = [], [], [], []
    for i, obj in enumerate(scene.objects):
        objects.append({"name": obj.name, "category": obj.category,
                        "color": obj.instance.color, "pixels": int((mask == i + 1).sum()),
                        "annotations": len(obj.instance.body.grasps), "under": under[i],
                        **({"mesh": obj.mesh} if obj.mesh else {})})
        for g in gts[obj.name]:
            grasps.append(_round_grasp(g))
            owner.append(i)
    for i, obj in enumerate(scene.objects):
        if gts[obj.name] and obj.category:  # a nameless shape is never asked for
            cmd = sample_command(rng, obj.category, aliases, TEMPLATE_SPLIT[split])
            samples.append({"text": cmd.text, "target": i, "category": obj.category,
                            "alias": cmd.alias, "template_id": cmd.template_id})
    absent = sample_absent(rng, [c for c in scene.categories if c], aliases)
    cmd = sample_command(rng, absent, aliases, TEMPLATE_SPLIT[split])
    samples.append({"text": cmd.text, "target": -1, "category": absent, "alias": cmd.alias,
                    "template_id": cmd.template_id})
    stacked = -1 if scene.target is None else scene.objects.index(scene.target)
    fields = {"arrangement": config.arrangement, "arrangement_target": stacked,
              "objects": objects, "grasps": grasps,
              "owner": owner, "samples": samples}
    return fields, frame.rgb, mask, camera.config.heights(frame.depth)


def _resting_under(sim: Sim, names: Sequence[str]) -> list[bool]:
    """Per object: does another object lie on it? (They touch, the other's top is higher,
    and they touch in this object's upper half, not side by side on the table.)"""
    boxes = [sim.aabb(n) for n in names]
    under = [False] * len(names)
    for i, a in enumerate(names):
        bottom, top = float(boxes[i][0][2]), float(boxes[i][1][2])
        for j, b in enumerate(names):
            if i == j or float(boxes[j][1][2]) <= top:
                continue
            contacts = sim.contacts(a, b)
            if contacts and max(c.position[2] for c in contacts) > (bottom + top) / 2.0:
                under[i] = True
    return under


def make_scene(task: SceneTask) -> dict:
    """Generate scene ``task.index`` of ``task.split``, write its PNGs, return its record."""
    record, files = render_task(task)
    write_files(Path(task.root), files)
    return record


def render_task(task: SceneTask) -> tuple[dict, dict[str, bytes]]:
    """Scene ``task.index`` of ``task.split``: its record and its PNG files (path relative
    to the dataset root -> bytes), written by nobody yet (a Ray worker returns them)."""
    aliases = registry_aliases()
    camera = Camera()
    base = scene_seed(task.seed, task.split, task.index)
    problem = None
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng(base + [attempt] if attempt else base)
        with _quiet_stdout():
            sim = Sim()
        with sim:
            try:
                fields, rgb, mask, heights = render_scene(
                    sim, camera, rng, task.split, aliases, task.stacked_share,
                    task.flat_share, task.stacked_targets, task.meshes, task.mesh_share)
            except SceneError as e:
                problem = e
                continue
        img, msk = image_path(task.split, task.index), mask_path(task.split, task.index)
        hgt = height_path(task.split, task.index)
        files = {img: _png(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)), msk: _png(mask),
                 hgt: _png(encode_heights(heights))}
        h, w = mask.shape
        return {"scene_id": scene_id(task.split, task.index), "split": task.split,
                "index": task.index, "seed": base, "attempt": attempt, "image": img,
                "mask": msk, "heights": hgt, "width": int(w), "height": int(h),
                **fields}, files
    raise DataError(f"scene {task.split} {task.index} (seed {base}): no valid layout in "
                    f"{MAX_ATTEMPTS} attempts; last: {problem}")


@contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Send the process's C-level stdout to /dev/null (pybullet prints "argv[0]=" on every
    connect, which would garble the progress bar and the JSON report)."""
    sys.stdout.flush()
    libc = ctypes.CDLL(None)
    saved, devnull = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _png(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise DataError("PNG encoding failed")
    return buf.tobytes()


def code_sha() -> str:
    """Fingerprint of the sources a scene depends on (objects, sim, camera, templates, this
    module): a dataset is resumed only with the code that began it."""
    top = Path(__file__).resolve().parents[2]
    files = sorted([*top.glob("objects/**/*.py"), top / "robots/sim.py", top / "robots/camera.py",
                    top / "cgnet/commands.py", TEMPLATES_FILE.resolve(), Path(__file__).resolve()])
    h = hashlib.sha256()
    for f in files:
        h.update(f.relative_to(top).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def _prepare(root: Path, seed: int, stacked_share: float = DEFAULT_STACKED_SHARE,
             flat_share: float = DEFAULT_FLAT_SHARE,
             stacked_targets: tuple[str, ...] | None = None,
             extra: dict | None = None) -> dict[str, dict]:
    """Create ``root``, check/write meta and vocab, and return the finished records by id
    (a journal with a torn last line is rewritten without it)."""
    root.mkdir(parents=True, exist_ok=True)
    for split in SPLITS:
        (root / split).mkdir(exist_ok=True)
    meta = read_meta(root)
    if meta and (meta.get("seed") != seed or meta.get("format") != FORMAT_VERSION):
        raise DataError(f"{root} holds a dataset of seed {meta.get('seed')} (format "
                        f"{meta.get('format')}); use --seed {meta.get('seed')} or a new --out")
    if meta and meta.get("code_sha") != code_sha():
        raise DataError(f"{root} was begun by other code (objects, sim, camera, templates or "
                        "the generator changed since); finish it with that code or use a new --out")
    for option, made, asked in (("stacked-share", stacked_share_of(meta), stacked_share),
                                ("flat-share", flat_share_of(meta), flat_share)):
        if meta and made != asked:
            raise DataError(f"{root} holds a dataset of --{option} {made}; use that or a "
                            "new --out")
    extra = extra or {}
    for key, asked in extra.items():
        if meta and meta.get(key, 0.0 if key != "meshes" else []) != asked:
            raise DataError(f"{root} holds a dataset of {key} {meta.get(key)}; use that or a "
                            "new --out")
    if meta and stacked_targets_of(meta) != stacked_targets:
        made = stacked_targets_of(meta)
        what = f"--stacked-targets {','.join(made)}" if made else "all stacked targets"
        raise DataError(f"{root} holds a dataset of {what}; use that or a new --out")
    if not meta:
        meta = {"format": FORMAT_VERSION, "seed": seed, "code_sha": code_sha(),
                "stacked_share": stacked_share, "flat_share": flat_share,
                **({"stacked_targets": list(stacked_targets)} if stacked_targets else {}),
                **{k: v for k, v in extra.items() if v}, "camera": asdict(Camera().config)}
        write_atomic(root / META, (json.dumps(meta, indent=1) + "\n").encode())
        vocab = training_vocabulary(registry_aliases())
        write_atomic(root / VOCAB, (json.dumps(vocab.to_dict()) + "\n").encode())
    done = {r["scene_id"]: r for r in read_jsonl(root / JOURNAL)
            if (root / r["image"]).exists() and (root / r["mask"]).exists()}
    write_atomic(root / JOURNAL, "".join(dumps(r) + "\n" for r in done.values()).encode())
    return done


def _run(tasks: list[SceneTask], workers: int, ray_address: str | None = None
         ) -> Iterator[dict]:
    if ray_address is not None and tasks:
        from cgnet.cluster import map_tasks, start_ray

        ray = start_ray(ray_address)
        for task, result, error in map_tasks(ray, render_task, tasks):
            if error is not None:
                raise DataError(f"scene {task.split} {task.index}: {error}")
            record, files = result
            write_files(Path(task.root), files)
            yield record
        return
    if workers <= 1 or len(tasks) <= 1:
        yield from map(make_scene, tasks)
        return
    ctx = mp.get_context("spawn")  # a fresh interpreter per worker: no inherited clients
    with ctx.Pool(workers) as pool:
        yield from pool.imap_unordered(make_scene, tasks, chunksize=2)


def generate(root: str | Path, n_scenes: int = DEFAULT_SCENES, workers: int = 1,
             seed: int = 0, split: str = "both", test_share: float = DEFAULT_TEST_SHARE,
             progress: bool = True, stacked_share: float = DEFAULT_STACKED_SHARE,
             flat_share: float = DEFAULT_FLAT_SHARE,
             stacked_targets: Sequence[str] | None = None,
             ray_address: str | None = None,
             meshes: Sequence[MeshObject] = (), mesh_share: float = 0.0) -> Report:
    """Generate (or finish) the dataset in ``root``; see the module docstring.
    ``ray_address``: make the scenes as Ray tasks (``cgnet.cluster``; ``"local"`` for a
    local Ray) instead of ``workers`` processes."""
    root = Path(root)
    counts = plan(n_scenes, split, test_share)
    _check_share("stacked-share", stacked_share)  # all checked before anything is written
    _check_share("flat-share", flat_share)
    _check_share("mesh-share", mesh_share)
    if mesh_share > 0 and not meshes:
        raise DataError("--mesh-share needs the objects: give --object-dir DIR")
    meshes = tuple(sorted(meshes, key=lambda m: m.name))
    targets = check_stacked_targets(stacked_targets)
    extra = {"mesh_share": mesh_share,
             "meshes": [m.name for m in meshes] if mesh_share > 0 else []}
    done = _prepare(root, seed, stacked_share, flat_share, targets, extra)
    tasks = [SceneTask(str(root), s, i, seed, stacked_share, flat_share, targets,
                       meshes if mesh_share > 0 else (), mesh_share)
             for s, n in counts.items()
             for i in range(n) if scene_id(s, i) not in done]
    t0 = time.perf_counter()
    try:
        with (root / JOURNAL).open("a") as journal, \
                tqdm(total=len(tasks), unit="scene", disable=not progress, desc="scenes") as bar:
            for record in _run(tasks, workers, ray_address):
                journal.write(dumps(record) + "\n")
                journal.flush()
                done[record["scene_id"]] = record
                bar.update()
    finally:  # an interrupted run leaves a usable index of what it finished
        write_index(root, done.values())
    seconds = time.perf_counter() - t0
    report = _report(root, seed, list(done.values()), len(tasks), seconds)
    meta = read_meta(root)
    meta["counts"] = {"scenes": report.scenes, "samples": report.samples,
                      "no_target": report.no_target}
    write_atomic(root / META, (json.dumps(meta, indent=1) + "\n").encode())
    return report


def _report(root: Path, seed: int, records: list[dict], generated: int, seconds: float) -> Report:
    scenes = {s: 0 for s in SPLITS}
    samples = {s: 0 for s in SPLITS}
    no_target = {s: 0 for s in SPLITS}
    for r in records:
        scenes[r["split"]] += 1
        samples[r["split"]] += len(r["samples"])
        no_target[r["split"]] += sum(s["target"] < 0 for s in r["samples"])
    return Report(str(root), seed, scenes, samples, no_target, generated, seconds)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m cgnet.data.generate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, help="dataset directory (created; resumed if there)")
    p.add_argument("--scenes", type=int, default=DEFAULT_SCENES,
                   help=f"scenes in all (default {DEFAULT_SCENES})")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split", choices=(*SPLITS, "both"), default="both")
    p.add_argument("--test-share", type=float, default=DEFAULT_TEST_SHARE,
                   help="share of the scenes in the test split with --split both")
    p.add_argument("--stacked-share", type=float, default=DEFAULT_STACKED_SHARE,
                   help="share of the scenes of 2+ objects stacked: half on top, half partly "
                        f"covered (default {DEFAULT_STACKED_SHARE})")
    p.add_argument("--flat-share", type=float, default=DEFAULT_FLAT_SHARE,
                   help="share of the stacked scenes on or under a flat object (a box, a "
                        f"phone...; default {DEFAULT_FLAT_SHARE:g})")
    p.add_argument("--stacked-targets", metavar="A,B,...",
                   type=lambda v: [t for t in v.split(",") if t.strip()],
                   help="draw the stacked scenes' targets from these categories (comma-"
                        "separated; repeat one to weight it; default: all)")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="make the scenes as Ray tasks: on the Ray cluster at ADDRESS, or a "
                        "local Ray when no address is given (pip install -e '.[ray]')")
    p.add_argument("--object-dir", action="append", default=[], metavar="DIR",
                   help="a directory of mesh objects with its objects.toml (repeatable)")
    p.add_argument("--mesh-share", type=float, default=0.0,
                   help="share of the scenes holding one or two of the --object-dir objects")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    try:
        # the objects are prepared (labelled, the first time) only when scenes take them
        meshes = load_dirs(args.object_dir) if args.object_dir and args.mesh_share > 0 else []
        report = generate(args.out, args.scenes, args.workers, args.seed, args.split,
                          args.test_share, progress=not args.quiet,
                          stacked_share=args.stacked_share, flat_share=args.flat_share,
                          stacked_targets=args.stacked_targets, ray_address=args.ray,
                          meshes=meshes, mesh_share=args.mesh_share)
    except (DataError, ClusterError, MeshError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps({**asdict(report), "scenes_per_second": round(report.scenes_per_second, 3)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
