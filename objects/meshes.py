"""Objects from mesh files: a manifest per directory; each mesh normalised, decomposed
into convex parts and grasp-labelled once, and cached.

A directory of objects holds ``objects.toml``, one ``[[object]]`` table per object
(paths relative to the manifest)::

    [[object]]
    name = "soda_can"                 # optional: the mesh file's name without suffix
    category = "can"                  # a category or one of its aliases; leave it out
                                      # for a nameless shape (clutter nobody asks for)
    mesh = "002_can/textured.obj"     # OBJ or STL; or urdf = "can.urdf" (one link)
    texture = "002_can/texture.png"   # optional: where the OBJ's material has none
    color = [0.8, 0.1, 0.1]           # optional plain colour (an untextured mesh)
    scale = 1.0                       # mesh units to metres (0.001 for millimetres)
    mass = 0.35                       # [kg]; if left out, a URDF's own inertial mass,
                                      # else 250 kg/m^3 of its bounding box (0.02-1 kg)
    rest = [[0, 0, 0], [90, 0, 0]]    # resting orientation(s): roll, pitch, yaw [deg]
                                      # applied to the mesh as modelled; default upright
    friction = 0.9                    # optional

A file name may start ``pkg:PACKAGE/`` for a file inside an installed Python package
(``pkg:pybullet_data/objects/mug.urdf``): assets that install from PyPI are read
where pip put them, never copied into the repository.

Preparing an object (``load_dir``), once per mesh, scale and orientation (the cache
key is a hash of the files and those numbers): the mesh (trimesh reads OBJ / STL
with their materials) is scaled, turned into each resting orientation and moved so
that it stands on z = 0 centred over the origin, the body frame every object here
has (``objects.model``); written as OBJ with its texture; decomposed into convex
parts by V-HACD (``robots.sim.convex_decomposition``; a URDF's own collision mesh
is used as it is); and labelled with grasps that the simulated Panda verified
(``objects.labeller``). The cache lives in ``$CGNET_CACHE`` (default
``~/.cache/cgnet-handover``) under ``meshes/``.

A prepared ``MeshObject`` is first-class wherever a parametric instance is:
``SceneConfig(meshes=...)`` puts it on the table, its annotations are the ground
truth, and the oracle, the dataset generator and the demo treat it as any object.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import tomllib

from objects.model import Body, GraspAnnotation, ObjectError, ObjectInstance, get_category
from robots.sim import Shape, convex_decomposition

MANIFEST = "objects.toml"
CACHE_ENV = "CGNET_CACHE"
PREPARED = 2  # how objects are prepared (normalising, decomposition, labeller): in the key
MESH_SUFFIXES = (".obj", ".stl")
MAX_EXTENT = 0.30  # [m] longest side an object may have on this table
MIN_EXTENT = 0.004  # [m] ... and shortest
MIN_GRASPS = 2  # verified grasps an object that can be asked for needs
# A mass left out of the manifest: this density [kg/m^3] of the mesh's bounding box
# (household objects are mostly hollow or light and fill part of their box: a cup, a
# bottle, a banana; a solid would be far heavier) within these bounds [kg].
BOX_DENSITY = 250.0
MASS_RANGE = (0.02, 1.0)
KEYS = {"name", "category", "mesh", "urdf", "texture", "color", "scale", "mass", "rest",
        "friction"}
NAMELESS = ""  # the category of a shape nobody asks for


class MeshError(ObjectError):
    """A manifest or mesh that cannot make an object (the message says which and why)."""


@dataclass(frozen=True)
class MeshPose:
    """One resting orientation, prepared: the files in the body frame, the volume [m^3],
    centre of mass [m], extents [m] and the verified grasp annotations."""

    rest: tuple[float, float, float]  # roll, pitch, yaw [deg]
    visual: str
    collision: str
    volume: float
    centroid: tuple[float, float, float]
    extents: tuple[float, float, float]
    grasps: tuple[GraspAnnotation, ...]


@dataclass(frozen=True)
class MeshObject:
    """An object from a mesh file, ready for the table."""

    name: str
    category: str  # NAMELESS: never the answer to a command
    source: str  # the mesh (or URDF) file it came from
    mass: float
    friction: float
    rgba: tuple[float, float, float, float]  # (1, 1, 1, 1) over a texture
    poses: tuple[MeshPose, ...]

    def instance(self, rng: np.random.Generator) -> ObjectInstance:
        """The object lying in one of its resting orientations (drawn by ``rng``)."""
        k = int(rng.integers(len(self.poses)))
        pose = self.poses[k]
        shape = Shape("file", (pose.volume,), rgba=self.rgba, files=(pose.visual, pose.collision),
                      centroid=pose.centroid)
        body = Body((shape,), pose.grasps, self.mass, self.friction)
        return ObjectInstance(self.category, "mesh", {"rest": float(k)}, "texture", body,
                              {"rest": k}, mesh=self.name)


@dataclass(frozen=True)
class Entry:
    """One manifest entry, checked (paths absolute)."""

    name: str
    category: str
    mesh: Path | None
    urdf: Path | None
    texture: Path | None
    color: tuple[float, float, float] | None
    scale: float
    mass: float | None
    rests: tuple[tuple[float, float, float], ...]
    friction: float


def cache_dir() -> Path:
    """Where prepared meshes are kept (``$CGNET_CACHE`` or ``~/.cache/cgnet-handover``)."""
    root = os.environ.get(CACHE_ENV)
    return Path(root) if root else Path.home() / ".cache" / "cgnet-handover"


def _number(where: str, key: str, value: object, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MeshError(f"{where}: {key} must be a number, got {value!r}")
    if positive and not value > 0:
        raise MeshError(f"{where}: {key} must be positive, got {value!r}")
    return float(value)


def resolve(directory: Path, name: str, where: str) -> Path:
    """A manifest's file name as a path: relative to the manifest, absolute, or
    ``pkg:PACKAGE/path`` inside an installed package."""
    if not name.startswith("pkg:"):
        return (directory / os.path.expanduser(name)).resolve()
    package, _, rest = name[4:].partition("/")
    import importlib.util

    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.submodule_search_locations:
        raise MeshError(f"{where}: {name} is in the Python package {package!r}, which is not "
                        f"installed (pip install {package.replace('_', '-')}; see the README)")
    return (Path(list(spec.submodule_search_locations)[0]) / rest).resolve()


def read_manifest(directory: str | Path) -> list[Entry]:
    """The checked entries of ``directory/objects.toml``; a ``MeshError`` that names the
    entry and the problem for anything wrong, before any mesh is read."""
    directory = Path(directory)
    path = directory / MANIFEST
    if not directory.is_dir():
        raise MeshError(f"object directory {directory} does not exist")
    if not path.is_file():
        raise MeshError(f"{directory} has no {MANIFEST}; write one [[object]] table per "
                        "object (the README's 'Your own objects' shows one)")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise MeshError(f"{path}: not valid TOML ({e})") from None
    items = data.get("object")
    extra = sorted(set(data) - {"object"})
    if extra:
        raise MeshError(f"{path}: unknown top-level key(s) {extra}; use [[object]] tables")
    if not isinstance(items, list) or not items:
        raise MeshError(f"{path}: no [[object]] tables")
    entries: list[Entry] = []
    for i, item in enumerate(items, 1):
        where = f"{path}, object {i}"
        unknown = sorted(set(item) - KEYS)
        if unknown:
            raise MeshError(f"{where}: unknown key(s) {unknown}; use {sorted(KEYS)}")
        if ("mesh" in item) == ("urdf" in item):
            raise MeshError(f"{where}: give one of mesh = \"file.obj\" or urdf = \"file.urdf\"")
        files: dict[str, Path | None] = {}
        for key in ("mesh", "urdf", "texture"):
            if key not in item:
                files[key] = None
                continue
            if not isinstance(item[key], str) or not item[key]:
                raise MeshError(f"{where}: {key} must be a file name")
            f = resolve(directory, item[key], where)
            if not f.is_file():
                raise MeshError(f"{where}: {key} file {f} does not exist")
            files[key] = f
        if files["mesh"] is not None and files["mesh"].suffix.lower() not in MESH_SUFFIXES:
            raise MeshError(f"{where}: mesh {files['mesh'].name} is not one of {MESH_SUFFIXES}")
        source = files["mesh"] or files["urdf"]
        assert source is not None
        where = f"{path}, object {i} ({source.name})"
        category = item.get("category", NAMELESS)
        if not isinstance(category, str):
            raise MeshError(f"{where}: category must be a name, got {category!r}")
        if category:
            try:
                category = get_category(category).name
            except ObjectError as e:
                raise MeshError(f"{where}: {e}") from None
        name = item.get("name", source.stem)
        if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
            raise MeshError(f"{where}: name {name!r} must be letters, digits, - and _")
        color = item.get("color")
        if color is not None:
            if (not isinstance(color, list) or len(color) != 3
                    or any(_number(where, "color", c, positive=False) < 0
                           or c > 1 for c in color)):
                raise MeshError(f"{where}: color must be [r, g, b] in 0..1, got {color!r}")
            color = tuple(float(c) for c in color)
        rests = item.get("rest", [[0, 0, 0]])
        if (not isinstance(rests, list) or not rests
                or any(not isinstance(r, list) or len(r) != 3 for r in rests)):
            raise MeshError(f"{where}: rest must be a list of [roll, pitch, yaw] in degrees, "
                            f"got {rests!r}")
        rests = tuple(tuple(_number(where, "rest", a, positive=False) for a in r) for r in rests)
        entries.append(Entry(
            name=name, category=category, mesh=files["mesh"], urdf=files["urdf"],
            texture=files["texture"], color=color,
            scale=_number(where, "scale", item.get("scale", 1.0)),
            mass=_number(where, "mass", item["mass"]) if "mass" in item else None,
            rests=rests, friction=_number(where, "friction", item.get("friction", 0.9))))
    names = [e.name for e in entries]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise MeshError(f"{path}: object names used twice: {dupes} (give each a name)")
    return entries


@dataclass(frozen=True)
class _Urdf:
    visual: Path
    collision: Path | None
    scale: tuple[float, float, float]
    mass: float | None
    color: tuple[float, float, float] | None


def _read_urdf(path: Path) -> _Urdf:
    """The mesh files, scale, mass and colour of a one-link URDF."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise MeshError(f"{path}: not valid URDF XML ({e})") from None
    links = root.findall("link")
    if len(links) != 1 or root.findall("joint"):
        raise MeshError(f"{path}: only a URDF of one link can be an object here "
                        f"(it has {len(links)} links and {len(root.findall('joint'))} joints)")
    link = links[0]
    for tag in ("visual", "collision"):
        if len(link.findall(tag)) > 1:
            raise MeshError(f"{path}: its link has {len(link.findall(tag))} {tag} elements; "
                            f"only one {tag} mesh can be read here (join the parts into one "
                            "mesh file)")

    def mesh_of(tag: str) -> tuple[Path | None, tuple[float, float, float]]:
        m = link.find(f"{tag}/geometry/mesh")
        if m is None:
            return None, (1.0, 1.0, 1.0)
        name = m.get("filename", "")
        if "://" in name:
            raise MeshError(f"{path}: mesh {name!r}: only file names relative to the URDF "
                            "can be read here (no package:// addresses)")
        f = (path.parent / name).resolve()
        if not f.is_file():
            raise MeshError(f"{path}: its {tag} mesh {f} does not exist")
        scale = [float(s) for s in (m.get("scale") or "1 1 1").split()]
        if len(scale) != 3 or min(scale) <= 0:
            raise MeshError(f"{path}: {tag} scale {scale} is not three positive numbers")
        return f, (scale[0], scale[1], scale[2])

    visual, scale = mesh_of("visual")
    if visual is None:
        raise MeshError(f"{path}: its link has no visual mesh")
    collision, _ = mesh_of("collision")
    mass_el = link.find("inertial/mass")
    mass = float(mass_el.get("value", "0")) if mass_el is not None else None
    rgba = link.find("visual/material/color")
    color = None
    if rgba is not None:
        color = tuple(float(v) for v in rgba.get("rgba", "0.7 0.7 0.7 1").split()[:3])
    return _Urdf(visual, collision, scale, mass if mass and mass > 0 else None, color)


def _digest(*parts: object, base: hashlib._Hash | None = None) -> hashlib._Hash:
    """A hash of ``parts`` (a file by its bytes, anything else by its repr), continuing
    ``base`` (a copy of it) when given."""
    h = base.copy() if base is not None else hashlib.sha256()
    for p in parts:
        if isinstance(p, Path):
            h.update(p.read_bytes())
        else:
            h.update(repr(p).encode())
    return h


def materials(path: Path) -> list[Path]:
    """The material libraries an OBJ names (``mtllib``) and the images they map
    (``map_Kd``), as paths relative to the file naming each; an STL has none."""
    if path.suffix.lower() != ".obj":
        return []
    out: list[Path] = []
    with open(path, errors="replace") as f:
        libs = [path.parent / line.split(None, 1)[1].strip() for line in f
                if line.startswith("mtllib ") and len(line.split()) > 1]
    for lib in libs:
        out.append(lib)
        if lib.is_file():
            out += [lib.parent / line.split()[-1] for line in lib.read_text(errors="replace")
                    .splitlines() if line.strip().startswith("map_Kd ")]
    return out


def _load_mesh(path: Path, texture: Path | None):  # noqa: ANN202 - a trimesh.Trimesh
    import trimesh  # imported here: only preparing a mesh needs it

    try:
        # images beside the mesh or elsewhere (robosuite's ../../textures, GSO's
        # ../materials/textures): trimesh 5 reads only those under the mesh's directory
        resolver = trimesh.resolvers.FilePathResolver(str(path), allow_anywhere=True)
        mesh = trimesh.load(path, force="mesh", resolver=resolver)
    except Exception as e:  # noqa: BLE001 - trimesh raises many kinds for a bad file
        raise MeshError(f"{path}: could not be read as a mesh ({type(e).__name__}: {e})"
                        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshError(f"{path}: holds no triangles")
    if texture is not None:
        from PIL import Image

        if getattr(mesh.visual, "uv", None) is None:
            raise MeshError(f"{path}: has no texture coordinates for {texture.name}")
        material = trimesh.visual.material.SimpleMaterial(image=Image.open(texture))
        mesh.visual = trimesh.visual.TextureVisuals(uv=mesh.visual.uv, material=material)
    return mesh


def rest_rotation(rest: Sequence[float]) -> np.ndarray:
    """4x4 rotation of roll, pitch, yaw [deg] (about x, then y, then z)."""
    r, p, y = np.radians(rest)
    cx, sx, cy, sy, cz, sz = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.array([[cy * cz, sx * sy * cz - cx * sz, cx * sy * cz + sx * sz],
                  [cy * sz, sx * sy * sz + cx * cz, cx * sy * sz - sx * cz],
                  [-sy, sx * cy, cx * cy]])
    T = np.eye(4)
    T[:3, :3] = R
    return T


def _placement(mesh, scale: Sequence[float], rest: Sequence[float]  # noqa: ANN001
               ) -> np.ndarray:
    """4x4 transform that scales ``mesh`` to metres, turns it to ``rest`` and stands it on
    z = 0 centred over the origin."""
    T = rest_rotation(rest)
    T[:3, :3] = T[:3, :3] @ np.diag(np.asarray(scale, float))
    pts = np.asarray(mesh.vertices) @ T[:3, :3].T
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    T[:3, 3] = [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]]
    return T


def box_mass(source: Path, scale: Sequence[float]) -> float:
    """The mass [kg] of an object whose manifest gives none: ``BOX_DENSITY`` of its
    bounding box at ``scale``, within ``MASS_RANGE``."""
    volume = float(np.prod(_load_mesh(source, None).extents * np.asarray(scale, float)))
    return float(np.clip(BOX_DENSITY * volume, *MASS_RANGE))


def prepare(entry: Entry, cache: Path | None = None,
            report: Callable[[str], None] | None = print) -> MeshObject:
    """The object of one manifest entry, from the cache or prepared now (then cached)."""
    cache = (cache or cache_dir()) / "meshes"
    urdf = _read_urdf(entry.urdf) if entry.urdf is not None else None
    source = entry.mesh if urdf is None else urdf.visual
    assert source is not None
    scale = tuple(entry.scale * s for s in (urdf.scale if urdf else (1.0, 1.0, 1.0)))
    given = entry.mass or (urdf.mass if urdf else None)  # None: from its bounding box
    mass = given
    where = f"{entry.name} ({source.name})"
    color = entry.color or (urdf.color if urdf else None)
    named = materials(source)
    if entry.texture is None and color is None:  # else the object would turn white
        missing = [m for m in named if not m.is_file()]
        if missing:
            raise MeshError(f"{where}: its material names {missing[0]}, which is not there; "
                            "put it back, or give texture = \"IMAGE\" or color = [r, g, b] "
                            "in the manifest")
    files = [source] + [f for f in (entry.texture, urdf.collision if urdf else None) if f]
    files += [m for m in named if m.is_file()]
    poses = []
    files_hash = _digest(PREPARED, *files)  # the files read once, whatever the poses
    for rest in entry.rests:
        # the labels depend on the mass and friction the Panda felt: in the key too
        key = _digest(scale, rest, color is None, given, entry.friction,
                      base=files_hash).hexdigest()[:20]
        out = cache / key
        meta = out / "pose.json"
        if not meta.is_file():
            if mass is None:  # the mesh read for it only when a pose is prepared
                mass = box_mass(source, scale)
                if report:
                    report(f"{where}: no mass given; {mass:.3f} kg from its bounding box "
                           f"({BOX_DENSITY:.0f} kg/m^3)")
            _prepare_pose(entry, source, urdf, scale, mass, rest, color, out, report)
        data = json.loads(meta.read_text())
        mass = data["mass"] if mass is None else mass
        grasps = tuple(GraspAnnotation(tuple(g["center"]), g["yaw"], g["opening"], g["jaw"],
                                       g["part"]) for g in data["grasps"])
        poses.append(MeshPose(tuple(rest), str(out / "visual.obj"), str(out / "collision.obj"),
                              data["volume"], tuple(data["centroid"]), tuple(data["extents"]),
                              grasps))
    if entry.category != NAMELESS and all(len(p.grasps) < MIN_GRASPS for p in poses):
        raise MeshError(f"{where}: the Panda held it by fewer than {MIN_GRASPS} of the grasps "
                        "tried in the simulation: too wide for the hand (it opens 8 cm), too "
                        "flat, or too slippery; check its scale and mass")
    rgba = (*color, 1.0) if color is not None else (1.0, 1.0, 1.0, 1.0)
    usable = tuple(p for p in poses if entry.category == NAMELESS or len(p.grasps) >= MIN_GRASPS)
    return MeshObject(entry.name, entry.category, str(source), float(mass), entry.friction,
                      rgba, usable)


def _prepare_pose(entry: Entry, source: Path, urdf: _Urdf | None, scale: Sequence[float],
                  mass: float,
                  rest: Sequence[float], color: tuple[float, float, float] | None, out: Path,
                  report: Callable[[str], None] | None) -> None:
    from objects.labeller import label  # the labeller builds scenes: imported when needed

    where = f"{entry.name} ({source.name}, rest {list(rest)})"
    mesh = _load_mesh(source, entry.texture)
    placement = _placement(mesh, scale, rest)
    mesh.apply_transform(placement)
    ext = mesh.extents
    if ext.max() > MAX_EXTENT or ext.min() < MIN_EXTENT:
        raise MeshError(f"{where}: at scale {entry.scale:g} it measures "
                        f"{ext[0]:.3f} x {ext[1]:.3f} x {ext[2]:.3f} m; an object here is "
                        f"{MIN_EXTENT * 1000:.0f} mm to {MAX_EXTENT:.2f} m (is the scale right? "
                        "0.001 turns millimetres into metres)")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=".prep-", dir=out.parent))
    except OSError as e:
        raise MeshError(f"the mesh cache {out.parent} is not writable ({e}); set "
                        f"{CACHE_ENV} to a writable directory") from None
    try:
        if color is not None and hasattr(mesh.visual, "uv"):
            import trimesh

            mesh.visual = trimesh.visual.ColorVisuals(mesh)
        mesh.export(work / "visual.obj")
        decompose = work / "visual.obj"
        if urdf is not None and urdf.collision is not None:  # its own, placed as the visual
            col = _load_mesh(urdf.collision, None)
            col.apply_transform(placement)
            decompose = work / "collision_source.obj"
            col.export(decompose)
        parts = convex_decomposition(decompose, work / "collision.obj")
        if parts == 0:
            raise MeshError(f"{where}: V-HACD could not decompose it into convex parts (is it "
                            "a closed surface with volume?)")
        # mass properties from the convex parts (closed, unlike many visual meshes)
        hulls = _load_mesh(work / "collision.obj", None)
        volume = float(abs(hulls.volume))
        centroid = hulls.center_mass if volume > 1e-9 else hulls.centroid
        shape = Shape("file", (max(volume, 1e-7),), rgba=(1, 1, 1, 1),
                      files=(str(work / "visual.obj"), str(work / "collision.obj")),
                      centroid=tuple(float(c) for c in centroid))
        if report:
            report(f"labelling {entry.name} (rest {list(rest)}): trying grasps with the Panda")
        labels = label([shape], mass, entry.friction)
        if report:
            report(f"  {len(labels.grasps)} of {labels.tried} tried grasps held "
                   f"({labels.candidates} candidates)")
        data = {"name": entry.name, "source": str(source), "rest": list(rest),
                "scale": list(scale), "mass": mass,
                "volume": max(volume, 1e-7), "centroid": [float(c) for c in centroid],
                "extents": [float(e) for e in ext], "parts": parts,
                "candidates": labels.candidates, "tried": labels.tried,
                "grasps": [asdict(g) for g in labels.grasps]}
        (work / "pose.json").write_text(json.dumps(data, indent=1) + "\n")
        if out.exists():
            shutil.rmtree(out)
        work.rename(out)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise


def load_entries(entries: Sequence[Entry], cache: Path | None = None,
                 report: Callable[[str], None] | None = print) -> list[MeshObject]:
    """The objects of checked manifest entries (``read_manifest``), prepared (the first
    time: decomposed and labelled, a few seconds each; then from the cache); their names
    must be unique, which is checked before any is prepared."""
    names = [e.name for e in entries]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise MeshError(f"two objects are named {twice[0]!r} (in two manifests); rename one "
                        "in its manifest")
    return [prepare(e, cache, report) for e in entries]


def load_dir(directory: str | Path, cache: Path | None = None,
             report: Callable[[str], None] | None = print) -> list[MeshObject]:
    """Every object of a directory's manifest, prepared (``load_entries``)."""
    return load_entries(read_manifest(directory), cache, report)


def load_dirs(directories: Sequence[str | Path], cache: Path | None = None,
              report: Callable[[str], None] | None = print) -> list[MeshObject]:
    """``load_dir`` over several directories; object names must be unique across them."""
    return load_entries([e for d in directories for e in read_manifest(d)], cache, report)
