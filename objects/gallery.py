"""Pictures of every category and of cluttered scenes with their ground-truth grasps.

    python -m objects.gallery --out DIR [--seed N] [--split train|unseen] [--scenes K]
        [--object-dir DIR]

Writes DIR/<category>.png (the object alone, top-down, cropped around it,
its visible GT grasps drawn: red/green jaws, blue opening lines), a contact
sheet DIR/categories.png, and DIR/clutter_<k>.png with every visible grasp.
With ``--object-dir`` (repeatable) also DIR/mesh_<name>.png for each of its mesh
objects (``objects.meshes``, with their automatic grasp labels) and their sheet
DIR/objects.png.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from objects.grasps import draw_grasps
from objects.ground_truth import visible_grasps
from objects.meshes import MeshError, MeshObject, load_dirs
from objects.model import categories
from objects.scene import SceneConfig, build_scene
from robots.camera import Camera, CameraConfig
from robots.sim import Sim

TILE = 240  # [px] side of a category tile


def _save(path: Path, rgb: np.ndarray) -> None:
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def _label(img: np.ndarray, text: str) -> np.ndarray:
    out = img.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 22), (255, 255, 255), -1)
    cv2.putText(out, text, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def category_tile(name: str, seed: int, split: str, camera: Camera,
                  meshes: tuple[MeshObject, ...] = ()) -> tuple[np.ndarray, int]:
    """A zoomed top-down picture of one instance with its visible GT grasps; and their
    count. ``meshes``: the mesh object to show instead (``name`` labels it)."""
    config = SceneConfig("single", meshes=meshes, split=split) if meshes else \
        SceneConfig("single", target=name, split=split)
    with Sim() as sim:
        scene = build_scene(sim, np.random.default_rng(seed), config)
        shown = scene.objects[0].name
        frame = camera.capture(sim)
        grasps = visible_grasps(sim, camera, frame, scene)[shown]
        seg = frame.seg == sim.body_id(shown)
    img = draw_grasps(frame.rgb, grasps)
    ys, xs = np.nonzero(seg)
    cx, cy = (int(xs.mean()), int(ys.mean())) if len(xs) else (img.shape[1] // 2, img.shape[0] // 2)
    half = TILE // 2 // 2  # crop TILE/2 px around the object, shown at 2x
    pad = np.pad(img, ((half, half), (half, half), (0, 0)), mode="edge")
    crop = pad[cy:cy + 2 * half, cx:cx + 2 * half]
    tile = cv2.resize(crop, (TILE, TILE), interpolation=cv2.INTER_NEAREST)
    return _label(tile, f"{name} ({len(grasps)} grasps)"), len(grasps)


def contact_sheet(tiles: list[np.ndarray], columns: int = 8) -> np.ndarray:
    rows = []
    for i in range(0, len(tiles), columns):
        row = tiles[i:i + columns]
        row += [np.full_like(tiles[0], 255)] * (columns - len(row))
        rows.append(np.hstack(row))
    return np.vstack(rows)


def clutter_picture(seed: int, split: str, camera: Camera, n_objects: int = 8) -> np.ndarray:
    with Sim() as sim:
        scene = build_scene(sim, np.random.default_rng(seed),
                            SceneConfig("clutter", n_objects=n_objects, split=split))
        frame = camera.capture(sim)
        gts = visible_grasps(sim, camera, frame, scene)
    img = draw_grasps(frame.rgb, [g for gs in gts.values() for g in gs])
    img = cv2.resize(img, (img.shape[1] * 2, img.shape[0] * 2), interpolation=cv2.INTER_NEAREST)
    return _label(img, f"seed {seed}: {', '.join(scene.categories)}")


def output_dir(text: str) -> Path:
    """An argparse type: a directory that can be written, or made (its nearest existing
    ancestor a writable directory), checked before any picture is drawn."""
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a file, not a directory: give a "
                                         "directory to write into (it is made if missing)")
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise argparse.ArgumentTypeError(f"{path} cannot be made: {existing} is a file, "
                                         "not a directory")
    try:
        with tempfile.NamedTemporaryFile(dir=existing, prefix=".write-check-"):
            pass
    except OSError as e:
        raise argparse.ArgumentTypeError(f"{path} cannot be written: {existing}: "
                                         f"{e.strerror or e}") from None
    return path


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=output_dir, required=True)
    ap.add_argument("--seed", type=int, default=0, help="first seed (>= 0)")
    ap.add_argument("--split", choices=("train", "unseen"), default="train")
    ap.add_argument("--scenes", type=int, default=2, help="cluttered scenes to draw (>= 0)")
    ap.add_argument("--object-dir", action="append", default=[], metavar="DIR",
                    help="also draw the mesh objects of this directory (objects.toml)")
    args = ap.parse_args(argv)
    for name in ("seed", "scenes"):
        if getattr(args, name) < 0:
            ap.error(f"--{name} {getattr(args, name)} is below 0: give a whole number >= 0")
    try:
        meshes = load_dirs(args.object_dir) if args.object_dir else []
    except MeshError as e:
        ap.error(str(e))
    args.out.mkdir(parents=True, exist_ok=True)
    camera = Camera(CameraConfig())
    if meshes:
        mesh_tiles = []
        for obj in tqdm(meshes, desc="mesh objects"):
            tile, _ = category_tile(obj.name, args.seed, args.split, camera, (obj,))
            _save(args.out / f"mesh_{obj.name}.png", tile)
            mesh_tiles.append(tile)
        _save(args.out / "objects.png", contact_sheet(mesh_tiles))
    tiles = []
    for name in tqdm(sorted(categories()), desc="categories"):
        tile, _ = category_tile(name, args.seed, args.split, camera)
        _save(args.out / f"{name.replace(' ', '_')}.png", tile)
        tiles.append(tile)
    _save(args.out / "categories.png", contact_sheet(tiles))
    for k in tqdm(range(args.scenes), desc="clutter"):
        _save(args.out / f"clutter_{k}.png", clutter_picture(args.seed + k, args.split, camera))
    print(f"wrote {len(tiles)} category pictures and {args.scenes} scenes to {args.out}")


if __name__ == "__main__":
    main()
