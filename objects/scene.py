"""Tabletop scenes from a seed: a table and 1 to 8 settled objects.

The one way to build a scene (the demo, the oracle, dataset generation and
the tests all call ``build_scene``). A layout that fails its checks (an
object not at rest, off the table, interpenetrating, or an occlusion that
did not happen) is removed and resampled, never returned.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from objects.model import ObjectError, ObjectInstance, categories, get_category, quat_z
from robots.sim import Sim

if TYPE_CHECKING:
    from objects.meshes import MeshObject

TABLE_NAME = "table"
TABLE_HALF = (0.35, 0.45, 0.05)  # [m] top at z = 0, x in [0.15, 0.85], y in [-0.45, 0.45]
TABLE_CENTER = (0.5, 0.0, -0.05)
TABLE_RGBA = (0.78, 0.72, 0.62, 1.0)  # light wood
# Where objects are placed: inside the camera's view and the Panda's top-down reach.
WORKSPACE_X = (0.35, 0.65)
WORKSPACE_Y = (-0.19, 0.19)
KINDS = ("single", "multi", "clutter")
ARRANGEMENTS = ("scatter", "on_top", "covered")
MAX_OBJECTS = 8
MULTI_OBJECTS = 5  # the paper's multi-object experiment: the target among 4 distractors


# Flat objects on which (under which) every test object settles in the simulation: the
# lower object of an on_top scene or the cover of a covered one where it is flat (the multi
# experiment; the generator's ``--flat-share``).
SUPPORTS = ("box", "notebook", "towel", "wallet", "mobile phone", "card", "remote controller")
COVERS = ("towel", "wallet", "mobile phone", "remote controller", "card")
# ... except these: a stiff flat cover slides off the round apple (0 of 6 layouts settled
# with the remote controller or the card, against 2-3 of 6 for the others; 1 of 6
# for the other covers with any test object at worst); the mobile phone too, 0 of 30
# layouts accepted against 7 of 30 for the wallet and the towel (two multi scenes of
# 1,520 had failed 100 layouts).
NOT_COVERING = {"apple": ("remote controller", "card", "mobile phone")}


class SceneError(ObjectError):
    """A scene that cannot be built as asked (bad config, or no valid layout found)."""


@dataclass(frozen=True)
class SceneConfig:
    """What to build.

    kind: "single" (one object), "multi" (target + 4 distractors) or
    "clutter" (``n_objects``, else 1 to 8 at random but at least the given
    objects); objects: categories that must be present (the target is added
    if it is not among them), the rest are distinct random ones; target:
    a category that must be present (a mesh object of that category counts);
    arrangement: "scatter" (objects apart where they fit), "on_top" (the
    target lies on another object) or "covered" (another object lies partly
    over the target); meshes: objects from mesh files
    (``objects.meshes.MeshObject``) that must be on the table, counted among
    the scene's objects.
    """

    kind: str = "clutter"
    objects: tuple[str, ...] | None = None
    n_objects: int | None = None
    target: str | None = None
    split: str = "train"
    arrangement: str = "scatter"
    meshes: tuple[MeshObject, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise SceneError(f"unknown scene kind {self.kind!r}; use one of {KINDS}")
        if self.arrangement not in ARRANGEMENTS:
            raise SceneError(f"unknown arrangement {self.arrangement!r}; use one of {ARRANGEMENTS}")
        if self.n_objects is not None and not 1 <= self.n_objects <= MAX_OBJECTS:
            raise SceneError(f"n_objects must be in 1..{MAX_OBJECTS}, got {self.n_objects}")
        if self.arrangement != "scatter" and self.target is None:
            raise SceneError(f"arrangement {self.arrangement!r} needs a target")
        names = [get_category(n).name for n in (self.objects or ())]
        object.__setattr__(self, "meshes", tuple(self.meshes))
        mesh_names = [m.name for m in self.meshes]
        if len(set(mesh_names)) < len(mesh_names):
            raise SceneError(f"a mesh object is listed twice: {mesh_names}")
        if self.target is not None:
            target = get_category(self.target).name
            object.__setattr__(self, "target", target)
            if needs_target(target, names, self.meshes):
                names = [target, *names]
        object.__setattr__(self, "objects", tuple(names) if self.objects or names else None)
        given = len(names) + len(self.meshes)
        if given > MAX_OBJECTS:
            raise SceneError(f"at most {MAX_OBJECTS} objects, got {given}")
        if self.kind == "single" and given > 1:
            raise SceneError(f"a single-object scene holds one object, got "
                             f"{[*names, *mesh_names]}")
        if self.kind == "multi" and given > MULTI_OBJECTS:
            raise SceneError(f"a multi-object scene holds {MULTI_OBJECTS} objects, got {given}")
        if self.arrangement != "scatter" and self.count_hint() < 2:
            raise SceneError(f"arrangement {self.arrangement!r} needs at least 2 objects")

    def count_hint(self) -> int:
        """The number of objects, where the config fixes it (else the least allowed)."""
        if self.kind == "single":
            return 1
        if self.kind == "multi":
            return MULTI_OBJECTS
        given = len(self.objects or ()) + len(self.meshes)
        return self.n_objects or (given if given else 2)


@dataclass(frozen=True)
class SceneObject:
    name: str  # body name in the simulation
    category: str  # "" for a nameless mesh object (``objects.meshes.NAMELESS``)
    instance: ObjectInstance = field(repr=False)

    @property
    def mesh(self) -> str:
        """The mesh object's name; "" for a parametric instance."""
        return self.instance.mesh

    @property
    def label(self) -> str:
        """How a person is told about it: "pliers", "box (juice_box)", "blob (nameless)"."""
        if not self.mesh:
            return self.category
        return f"{self.category} ({self.mesh})" if self.category else f"{self.mesh} (nameless)"


@dataclass
class Scene:
    config: SceneConfig
    objects: list[SceneObject]
    attempts: int = 1  # layouts sampled until one passed the checks

    @property
    def target(self) -> SceneObject | None:
        if self.config.target is None:
            return None
        return next(o for o in self.objects if o.category == self.config.target)

    def by_name(self, name: str) -> SceneObject:
        for o in self.objects:
            if o.name == name:
                return o
        names = [o.name for o in self.objects]
        raise SceneError(f"no object {name!r} in the scene; objects: {names}")

    @property
    def categories(self) -> list[str]:
        return [o.category for o in self.objects]


def needs_target(target: str | None, objects: Sequence[str] | None,
                 meshes: Sequence[MeshObject]) -> bool:
    """Whether a scene holding ``objects`` (categories) and ``meshes`` must have an instance
    of ``target`` added: none of them is of that category."""
    return (target is not None and target not in (objects or ())
            and all(m.category != target for m in meshes))


def choose_meshes(meshes: Sequence[MeshObject], kind: str, target: str | None,
                  given: int = 0) -> tuple[MeshObject, ...]:
    """The mesh objects a scene of ``kind`` takes from ``meshes`` beside ``given`` named
    categories: those of the ``target`` category first, then the rest, as many as fit (a
    single-object scene with a target takes only one of its category)."""
    room = {"single": 1, "multi": MULTI_OBJECTS}.get(kind, MAX_OBJECTS) - given
    wanted = [m for m in meshes if m.category == target] if target else []
    pool = wanted if kind == "single" and target is not None else \
        wanted + [m for m in meshes if m not in wanted]
    return tuple(pool[:max(room, 0)])


def flat_lead(rng: np.random.Generator, target: str, arrangement: str) -> str:
    """A random flat object for ``target`` to lie on ("on_top": ``SUPPORTS``) or to be
    partly covered by ("covered": ``COVERS``, less ``NOT_COVERING``)."""
    if arrangement not in ("on_top", "covered"):
        raise SceneError(f"a flat support or cover is for on_top or covered, not {arrangement!r}")
    first = SUPPORTS if arrangement == "on_top" else COVERS
    pool = [c for c in first if c != target
            and not (arrangement == "covered" and c in NOT_COVERING.get(target, ()))]
    return pool[int(rng.integers(len(pool)))]


def add_table(sim: Sim) -> int:
    return sim.add_box(TABLE_NAME, TABLE_HALF, TABLE_CENTER, rgba=TABLE_RGBA, friction=0.9)


def choose_categories(rng: np.random.Generator, config: SceneConfig) -> list[str]:
    """The categories of the parametric objects of the scene: the given ones, topped up
    with distinct random ones (the mesh objects take their places among the scene's
    count; no random one shares a category with them)."""
    given = len(config.objects or ()) + len(config.meshes)
    if config.kind == "single":
        n = 1
    elif config.kind == "multi":
        n = MULTI_OBJECTS
    elif config.n_objects is not None:
        n = config.n_objects
    else:  # the given objects (if any) plus random ones, 1 to 8 in all
        low = 1 if config.arrangement == "scatter" else 2
        n = max(given, int(rng.integers(low, MAX_OBJECTS + 1)))
    chosen = list(config.objects or ())
    if given > n:
        raise SceneError(f"a {config.kind} scene holds {n} objects, got {given}")
    n -= len(config.meshes)
    taken = set(chosen) | {m.category for m in config.meshes}
    pool = [c for c in sorted(categories()) if c not in taken]
    extra = rng.choice(len(pool), size=n - len(chosen), replace=False) if n > len(chosen) else []
    return chosen + [pool[int(i)] for i in extra]


def build_scene(sim: Sim, rng: np.random.Generator, config: SceneConfig,
                max_attempts: int = 20,
                accept: Callable[[Scene], str | None] | None = None) -> Scene:
    """Add the table (once) and a settled, checked layout of objects to ``sim``.

    ``accept``: a further check of a layout that passed ``check_layout``
    (None = accept it, else what is wrong with it), e.g. that the target still
    shows a graspable part; a refused layout is resampled like any other."""
    if TABLE_NAME not in sim.names:
        add_table(sim)
    cats: list[str | MeshObject] = [*config.meshes, *choose_categories(rng, config)]
    for attempt in range(1, max_attempts + 1):
        objects = _place(sim, rng, config, cats)
        settle(sim, [o.name for o in objects])
        problem = check_layout(sim, config, objects)
        if problem is None and accept is not None:
            problem = accept(Scene(config, objects, attempt))
        if problem is None:
            return Scene(config, objects, attempt)
        for o in objects:
            sim.remove(o.name)
    listed = [c if isinstance(c, str) else c.name for c in cats]
    raise SceneError(f"no valid layout for {listed} ({config.arrangement}) in {max_attempts}"
                     f" attempts; last problem: {problem}")


def _category(item: str | MeshObject) -> str:
    return item if isinstance(item, str) else item.category


def _place(sim: Sim, rng: np.random.Generator, config: SceneConfig,
           items: Sequence[str | MeshObject]) -> list[SceneObject]:
    """Drop the objects (categories to sample, or mesh objects) in turn."""
    objects: list[SceneObject] = []
    order = list(items)
    if config.arrangement in ("on_top", "covered"):
        target = next(c for c in order if _category(c) == config.target)
        if config.arrangement == "on_top":
            # the supporting object first, the target dropped onto it second
            base = next(c for c in order if c is not target)
            order.remove(base)
            order.remove(target)
            order = [base, target, *order]
        else:
            # the target first, the covering object dropped partly over it second
            order.remove(target)
            cover = order.pop(0)
            order = [target, cover, *order]
    for i, item in enumerate(order):
        if isinstance(item, str):
            inst = get_category(item).sample(rng, config.split)
            key = item
        else:
            inst = item.instance(rng)
            key = item.name
        cat = inst.category
        name = f"obj{i}_{key.replace(' ', '_')}"
        yaw = float(rng.uniform(-np.pi, np.pi))
        stacked_on = None
        if config.arrangement == "on_top" and i == 1:
            stacked_on = objects[0].name
        elif config.arrangement == "covered" and i == 1:
            stacked_on = objects[0].name
        sim.add_compound(name, inst.body.shapes, inst.body.mass, pos=(0.5, 0.0, -5.0 - i),
                         quat=quat_z(yaw), friction=inst.body.friction)
        if stacked_on is not None:
            _drop_over(sim, rng, name, stacked_on, yaw, partly=config.arrangement == "covered")
        else:
            _drop_free(sim, rng, name, yaw, [o.name for o in objects])
        objects.append(SceneObject(name, cat, inst))
    return objects


def _drop_free(sim: Sim, rng: np.random.Generator, name: str, yaw: float,
               others: Sequence[str], tries: int = 40) -> None:
    """Put ``name`` on the table at a random free spot; stack it loosely if none is free."""
    for _ in range(tries):
        x, y = rng.uniform(*WORKSPACE_X), rng.uniform(*WORKSPACE_Y)
        sim.set_pose(name, (x, y, 0.003), quat_z(yaw))
        if all(sim.closest_distance(name, o, 0.02) > 0.01 for o in others):
            return
    # cluttered: drop it above whatever is there
    top = max((sim.aabb(o)[1][2] for o in others), default=0.0)
    sim.set_pose(name, (x, y, top + 0.01), quat_z(yaw))


def _drop_over(sim: Sim, rng: np.random.Generator, name: str, below: str, yaw: float,
               partly: bool) -> None:
    """Drop ``name`` onto ``below``: centred over it, or offset so it covers it partly.

    Partly: the centres lie apart by 55-85% of the sum of the two half spans, so
    the upper object's edge lies over the lower one and a part of the lower one
    stays in view, whatever their sizes (a towel over an apple included)."""
    lo, hi = sim.aabb(below)
    centre = (lo + hi) / 2.0
    span = float(np.max(hi[:2] - lo[:2]))
    if partly:
        ulo, uhi = sim.aabb(name)
        reach = 0.5 * (span + float(np.min(uhi[:2] - ulo[:2])))
        offset = rng.uniform(0.55, 0.85) * reach
    else:
        offset = rng.uniform(0.0, 0.1) * span
    angle = rng.uniform(-np.pi, np.pi)
    x = centre[0] + offset * np.cos(angle)
    y = centre[1] + offset * np.sin(angle)
    sim.set_pose(name, (x, y, 0.0), quat_z(yaw))
    z0 = sim.aabb(name)[0][2]
    sim.set_pose(name, (x, y, hi[2] - z0 + 0.005), quat_z(yaw))


def settle(sim: Sim, names: Sequence[str], max_seconds: float = 4.0, min_seconds: float = 0.75,
           lin_tol: float = 0.005, ang_tol: float = 0.05) -> bool:
    """Step until every named body is at rest (or ``max_seconds`` of simulated time)."""
    chunk = 24  # 0.1 s
    t0 = sim.time
    while sim.time - t0 < max_seconds:
        sim.step(chunk)
        if sim.time - t0 >= min_seconds and all(_at_rest(sim, n, lin_tol, ang_tol) for n in names):
            return True
    return False


def _at_rest(sim: Sim, name: str, lin_tol: float, ang_tol: float) -> bool:
    lin, ang = sim.velocity(name)
    return bool(np.linalg.norm(lin) < lin_tol and np.linalg.norm(ang) < ang_tol)


def check_layout(sim: Sim, config: SceneConfig, objects: Sequence[SceneObject]) -> str | None:
    """None when the layout is valid, else what is wrong with it."""
    tx0, tx1 = TABLE_CENTER[0] - TABLE_HALF[0], TABLE_CENTER[0] + TABLE_HALF[0]
    ty0, ty1 = TABLE_CENTER[1] - TABLE_HALF[1], TABLE_CENTER[1] + TABLE_HALF[1]
    for o in objects:
        if not _at_rest(sim, o.name, 0.01, 0.1):
            return f"{o.name} is still moving"
        lo, hi = sim.aabb(o.name)
        # pybullet bounds a turned convex hull (a mesh object's parts) by its local box
        # turned, centimetres too low once it tips: for those, how deep it sinks is asked
        sunk = (lo[2] < -0.01 if not o.mesh else
                sim.closest_distance(o.name, TABLE_NAME, 0.02) < -0.01)
        if sunk or lo[0] < tx0 or hi[0] > tx1 or lo[1] < ty0 or hi[1] > ty1:
            return f"{o.name} is off the table"
        pos, _ = sim.pose(o.name)
        margin = 0.03
        if not (WORKSPACE_X[0] - margin <= pos[0] <= WORKSPACE_X[1] + margin
                and WORKSPACE_Y[0] - margin <= pos[1] <= WORKSPACE_Y[1] + margin):
            return f"{o.name} left the workspace"
    for i, a in enumerate(objects):
        for b in objects[i + 1:]:
            if sim.closest_distance(a.name, b.name, 0.01) < -0.004:
                return f"{a.name} and {b.name} interpenetrate"
    if config.arrangement in ("on_top", "covered"):
        lower, upper = objects[0].name, objects[1].name
        if not sim.contacts(upper, lower):
            return f"{upper} does not rest on {lower}"
        if sim.aabb(upper)[1][2] <= sim.aabb(lower)[1][2]:
            return f"{upper} is not above {lower}"
    return None
