"""The one wrapper around a pybullet client: the only module that imports pybullet.

Conventions: metres, seconds, radians; quaternions (x, y, z, w) as pybullet;
world frame z up with the Panda base at the origin. Bodies are addressed by
name. Time is simulated time (``Sim.time``), advanced only by ``step``.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

SHAPE_KINDS = ("box", "cylinder", "capsule", "sphere", "mesh", "file")
SHAPES_PER_ARRAY = 16  # pybullet's shape arrays truncate (collision) or crash (visual) beyond
TIMESTEP = 1.0 / 240.0  # [s] fixed stepping, pybullet's default and the paper-era standard
# Solver iterations a step: stacks of compound bodies settle still, and a marginal grasp
# (pliers lying on a wallet) holds; 50 dropped some (docs/decisions.md, "Speed").
SOLVER_ITERATIONS = 150


@contextlib.contextmanager
def _stdout_silenced() -> Iterator[None]:
    """Send what C code writes to file descriptor 1 to /dev/null meanwhile (Python's
    ``sys.stdout`` is flushed first; its own writes are not affected afterwards)."""
    with contextlib.suppress(AttributeError, OSError, ValueError):
        sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no descriptor 1 at all
        yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


class SimError(RuntimeError):
    """A simulation request that cannot be carried out (unknown body, bad shape...)."""


@dataclass(frozen=True)
class Shape:
    """One primitive of a compound body, in the body frame.

    kind: "box" (size = half extents x, y, z), "cylinder" (size = radius,
    length along the local z axis), "capsule" (radius, length of the
    cylindrical part), "sphere" (radius,) or "mesh" (vertices, indices
    given in ``mesh``) or "file" (a mesh file: ``files`` = (visual OBJ/STL, collision
    OBJ whose objects are each a convex hull, as V-HACD writes them), size = its
    volume [m^3] and ``centroid`` its centre of mass). ``pos`` [m] and ``quat``
    (x, y, z, w) place the primitive; ``rgba`` colours it. ``collide=False`` makes it
    only seen (no contacts, no mass), ``visible=False`` only felt (not rendered): a
    part may look one way and touch another, e.g. a thin painted layer over a thicker
    solid wall.
    """

    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    mesh: tuple[tuple[tuple[float, float, float], ...], tuple[int, ...]] | None = None
    collide: bool = True
    visible: bool = True
    files: tuple[str, str] | None = None
    centroid: tuple[float, float, float] | None = None

    def volume(self) -> float:
        """Approximate volume [m^3], used to share a body's mass among its shapes."""
        if self.kind == "box":
            return 8.0 * self.size[0] * self.size[1] * self.size[2]
        if self.kind == "cylinder":
            return np.pi * self.size[0] ** 2 * self.size[1]
        if self.kind == "capsule":
            r, length = self.size
            return np.pi * r**2 * length + 4.0 / 3.0 * np.pi * r**3
        if self.kind == "sphere":
            return 4.0 / 3.0 * np.pi * self.size[0] ** 3
        if self.kind == "mesh":
            verts = np.asarray(self.mesh[0])
            ext = verts.max(axis=0) - verts.min(axis=0)
            return float(np.prod(np.maximum(ext, 1e-3))) * 0.5
        if self.kind == "file":
            return float(self.size[0])
        raise SimError(f"unknown shape kind {self.kind!r}; use {', '.join(SHAPE_KINDS)}")


@dataclass(frozen=True)
class Contact:
    """One contact point between two bodies (world frame)."""

    link_a: int
    link_b: int
    position: tuple[float, float, float]
    normal_force: float  # [N]
    distance: float  # [m], negative = penetration


@dataclass(frozen=True)
class JointInfo:
    index: int
    name: str
    kind: str  # "revolute", "prismatic", "fixed", ...
    lower: float
    upper: float
    max_force: float
    max_velocity: float
    link_name: str


_JOINT_KINDS = {
    pybullet.JOINT_REVOLUTE: "revolute",
    pybullet.JOINT_PRISMATIC: "prismatic",
    pybullet.JOINT_FIXED: "fixed",
    pybullet.JOINT_SPHERICAL: "spherical",
    pybullet.JOINT_PLANAR: "planar",
}


class Sim:
    """A pybullet physics client: DIRECT by default, GUI on request.

    Use as a context manager so that the client always disconnects::

        with Sim() as sim:
            sim.load_urdf("plane", "plane.urdf")
            sim.step(240)
    """

    def __init__(self, gui: bool = False, gravity: float = -9.81) -> None:
        self.gui = gui
        with _stdout_silenced():  # pybullet's C code prints "argv[0]=" on every connect
            self._client: BulletClient | None = BulletClient(
                connection_mode=pybullet.GUI if gui else pybullet.DIRECT
            )
        self._bodies: dict[str, int] = {}
        self._steps = 0
        self._step_hooks: list[Callable[[], None]] = []
        c = self.client
        c.setAdditionalSearchPath(pybullet_data.getDataPath())
        c.setGravity(0.0, 0.0, gravity)
        c.setTimeStep(TIMESTEP)
        c.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS,
                                    deterministicOverlappingPairs=1)
        if gui:
            c.configureDebugVisualizer(pybullet.COV_ENABLE_GUI, 0)

    # ------------------------------------------------------------ lifecycle
    @property
    def client(self) -> BulletClient:
        if self._client is None:
            raise SimError("the simulation is closed")
        return self._client

    def close(self) -> None:
        if self._client is not None:
            self._client.disconnect()
            self._client = None

    def __enter__(self) -> Sim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # last resort; ``with`` is the contract
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    # ------------------------------------------------------------ time
    @property
    def time(self) -> float:
        """Simulated time since creation [s]."""
        return self._steps * TIMESTEP

    def step(self, n: int = 1) -> None:
        """Advance the simulation ``n`` fixed steps of 1/240 s (step hooks run after each)."""
        for _ in range(n):
            self.client.stepSimulation()
            self._steps += 1
            for hook in self._step_hooks:
                hook()

    def add_step_hook(self, hook: Callable[[], None]) -> None:
        """Call ``hook()`` after every simulation step (a video recorder, say)."""
        self._step_hooks.append(hook)

    def remove_step_hook(self, hook: Callable[[], None]) -> None:
        if hook in self._step_hooks:
            self._step_hooks.remove(hook)

    # ------------------------------------------------------------ bodies
    @property
    def names(self) -> list[str]:
        return list(self._bodies)

    def body_id(self, name: str) -> int:
        try:
            return self._bodies[name]
        except KeyError:
            raise SimError(f"no body named {name!r}; bodies: {sorted(self._bodies)}") from None

    def name_of(self, body_id: int) -> str | None:
        for name, bid in self._bodies.items():
            if bid == body_id:
                return name
        return None

    def _register(self, name: str, body_id: int) -> int:
        if name in self._bodies:
            raise SimError(f"a body named {name!r} exists already")
        if body_id < 0:
            raise SimError(f"pybullet failed to create body {name!r}")
        self._bodies[name] = body_id
        return body_id

    def load_urdf(
        self,
        name: str,
        path: str | Path,
        pos: Sequence[float] = (0.0, 0.0, 0.0),
        quat: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        fixed: bool = False,
    ) -> int:
        """Load a URDF (absolute, or relative to pybullet_data) as body ``name``."""
        flags = (pybullet.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
                 | pybullet.URDF_ENABLE_CACHED_GRAPHICS_SHAPES)
        bid = self.client.loadURDF(
            str(path), list(pos), list(quat), useFixedBase=fixed, flags=flags
        )
        return self._register(name, bid)

    def add_box(
        self,
        name: str,
        half_extents: Sequence[float],
        pos: Sequence[float],
        rgba: Sequence[float] = (0.6, 0.6, 0.6, 1.0),
        mass: float = 0.0,
        friction: float = 0.8,
    ) -> int:
        """A single box body (mass 0 = static), e.g. the table."""
        shape = Shape("box", tuple(half_extents), rgba=tuple(rgba))
        return self.add_compound(name, [shape], mass=mass, pos=pos, friction=friction)

    def add_compound(
        self,
        name: str,
        shapes: Sequence[Shape],
        mass: float,
        pos: Sequence[float] = (0.0, 0.0, 0.0),
        quat: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        friction: float = 0.8,
        spinning_friction: float = 0.001,
        rolling_friction: float = 0.0005,
    ) -> int:
        """One rigid body from primitives, each with its own colour.

        Primitives form compound shapes (a collision and a multi-colour visual
        shape array: 5-20x cheaper to simulate than a link per part); pybullet
        takes at most ``SHAPES_PER_ARRAY`` shapes per array (it truncates
        collision arrays and crashes on visual ones beyond), so the first 16
        make the base and each further 16 a fixed link. Mesh shapes, which
        shape arrays cannot take from vertices, become fixed links with their
        own collision hull. The body frame is the frame the
        shapes are given in; ``mass`` [kg] is shared by volume (0 = static) among the
        shapes that collide; felt-only and seen-only primitives fill their own arrays.
        """
        if not shapes:
            raise SimError(f"body {name!r} needs at least one shape")
        if any(not (s.collide or s.visible) for s in shapes):
            raise SimError(f"body {name!r}: a shape must collide, be visible or both")
        prims = [s for s in shapes if s.kind not in ("mesh", "file")]
        meshes = [s for s in shapes if s.kind in ("mesh", "file")]
        if any(not (m.collide and m.visible) for m in meshes):
            raise SimError(f"body {name!r}: mesh shapes always collide and show")
        solid = [s for s in prims if s.collide]
        if prims and not solid:
            raise SimError(f"body {name!r}: its primitives are all visual-only")
        c = self.client
        zero, ident = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]
        links: list[tuple[float, int, int, Sequence[float], Sequence[float]]] = []
        vols = np.array([s.volume() for s in solid + meshes])  # mass goes where contacts are
        density = mass / vols.sum() if mass > 0 else 0.0
        if prims:
            def chunked(part: list[Shape]) -> list[list[Shape]]:
                return [part[i:i + SHAPES_PER_ARRAY] for i in range(0, len(part), SHAPES_PER_ARRAY)]

            cols, viss = chunked(solid), chunked([s for s in prims if s.visible])

            def part(k: int) -> tuple[int, int]:  # k-th collision / visual array, -1: none
                return (self._collision_array(cols[k]) if k < len(cols) else -1,
                        self._visual_array(viss[k]) if k < len(viss) else -1)

            col, vis = part(0)
            for k in range(1, max(len(cols), len(viss))):  # further parts: fixed links
                felt = np.array([s.volume() for s in cols[k]]) if k < len(cols) else np.zeros(1)
                links.append((density * felt.sum(), *part(k), zero, ident))
            pv = np.array([s.volume() for s in cols[0]])
            base_mass = density * pv.sum()
            centroid = (pv[:, None] * np.array([s.pos for s in cols[0]])).sum(0) / pv.sum()
        else:
            first, meshes = meshes[0], meshes[1:]
            col = self._collision_shape(first, first.pos, first.quat)
            vis = self._visual_shape(first, first.pos, first.quat)
            base_mass = density * first.volume()
            centroid = np.array(first.pos)
            if first.centroid is not None:  # a file mesh's centre of mass, in the body frame
                centroid = np.array(c.multiplyTransforms(first.pos, first.quat,
                                                         first.centroid, ident)[0])
        for m in meshes:
            links.append((density * m.volume(), self._collision_shape(m, zero, ident),
                          self._visual_shape(m, zero, ident), m.pos, m.quat))
        n = len(links)
        bid = c.createMultiBody(
            baseMass=float(base_mass),
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=list(pos),
            baseOrientation=list(quat),
            baseInertialFramePosition=centroid.tolist(),
            baseInertialFrameOrientation=ident,
            linkMasses=[float(link[0]) for link in links],
            linkCollisionShapeIndices=[link[1] for link in links],
            linkVisualShapeIndices=[link[2] for link in links],
            linkPositions=[list(link[3]) for link in links],
            linkOrientations=[list(link[4]) for link in links],
            linkInertialFramePositions=[zero] * n,
            linkInertialFrameOrientations=[ident] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[pybullet.JOINT_FIXED] * n,
            linkJointAxis=[[0.0, 0.0, 1.0]] * n,
        )
        self._register(name, bid)
        for link in range(-1, n):
            c.changeDynamics(
                bid,
                link,
                lateralFriction=friction,
                spinningFriction=spinning_friction,
                rollingFriction=rolling_friction,
                restitution=0.0,
                linearDamping=0.04,
                angularDamping=0.04,
            )
        return bid

    _GEOMS = {"box": pybullet.GEOM_BOX, "cylinder": pybullet.GEOM_CYLINDER,
              "capsule": pybullet.GEOM_CAPSULE, "sphere": pybullet.GEOM_SPHERE}

    def _array_args(self, prims: Sequence[Shape], frame: str) -> dict:
        kinds, half, radii, lengths = [], [], [], []
        for s in prims:
            kinds.append(self._GEOMS[s.kind])
            half.append(list(s.size) if s.kind == "box" else [0.0, 0.0, 0.0])
            radii.append(0.0 if s.kind == "box" else float(s.size[0]))
            lengths.append(float(s.size[1]) if s.kind in ("cylinder", "capsule") else 0.0)
        return {"shapeTypes": kinds, "halfExtents": half, "radii": radii, "lengths": lengths,
                f"{frame}FramePositions": [list(s.pos) for s in prims],
                f"{frame}FrameOrientations": [list(s.quat) for s in prims]}

    def _collision_array(self, prims: Sequence[Shape]) -> int:
        """One compound collision shape of up to ``SHAPES_PER_ARRAY`` primitives."""
        if len(prims) > SHAPES_PER_ARRAY:
            raise SimError(f"at most {SHAPES_PER_ARRAY} shapes per shape array")
        col = self.client.createCollisionShapeArray(**self._array_args(prims, "collision"))
        if col < 0:
            raise SimError("pybullet could not create the compound collision shape")
        return col

    def _visual_array(self, prims: Sequence[Shape]) -> int:
        """One multi-colour visual shape of up to ``SHAPES_PER_ARRAY`` primitives."""
        vis = self.client.createVisualShapeArray(
            rgbaColors=[list(s.rgba) for s in prims], **self._array_args(prims, "visual"))
        if vis < 0:
            raise SimError("pybullet could not create the compound visual shape")
        return vis

    def _collision_shape(self, s: Shape, pos: Sequence[float], quat: Sequence[float]) -> int:
        frame = {"collisionFramePosition": list(pos), "collisionFrameOrientation": list(quat)}
        return self._make_shape(self.client.createCollisionShape, s, frame, "height")

    def _visual_shape(self, s: Shape, pos: Sequence[float], quat: Sequence[float]) -> int:
        frame: dict = {
            "visualFramePosition": list(pos),
            "visualFrameOrientation": list(quat),
            "rgbaColor": list(s.rgba),
        }
        return self._make_shape(self.client.createVisualShape, s, frame, "length")

    @staticmethod
    def _make_shape(create, s: Shape, frame: dict, length_key: str) -> int:  # noqa: ANN001
        if s.kind == "box":
            return create(pybullet.GEOM_BOX, halfExtents=list(s.size), **frame)
        if s.kind == "sphere":
            return create(pybullet.GEOM_SPHERE, radius=s.size[0], **frame)
        if s.kind in ("cylinder", "capsule"):
            geom = pybullet.GEOM_CYLINDER if s.kind == "cylinder" else pybullet.GEOM_CAPSULE
            return create(geom, radius=s.size[0], **{length_key: s.size[1]}, **frame)
        if s.kind == "mesh":
            if s.mesh is None:
                raise SimError("a mesh shape needs vertices and indices")
            verts, idx = s.mesh
            # Collision: the convex hull of the vertices (given triangle indices, pybullet
            # makes a mesh that sinks into what it touches); visuals keep the triangles.
            tris = {} if length_key == "height" else {"indices": list(idx)}
            return create(pybullet.GEOM_MESH, vertices=[list(v) for v in verts], **tris, **frame)
        if s.kind == "file":
            if s.files is None:
                raise SimError("a file shape needs its visual and collision files")
            path = s.files[0] if length_key == "length" else s.files[1]
            if not Path(path).is_file():
                raise SimError(f"mesh file {path} does not exist")
            shape = create(pybullet.GEOM_MESH, fileName=str(path), **frame)
            if shape < 0:
                raise SimError(f"pybullet could not load the mesh file {path}")
            return shape
        raise SimError(f"unknown shape kind {s.kind!r}; use {', '.join(SHAPE_KINDS)}")

    def remove(self, name: str) -> None:
        self.client.removeBody(self.body_id(name))
        del self._bodies[name]

    # ------------------------------------------------------------ state
    def pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] and quaternion (x, y, z, w) of the body frame (the frame its
        shapes were given in, not pybullet's centre-of-mass frame) in the world."""
        c = self.client
        bid = self.body_id(name)
        com_pos, com_quat = c.getBasePositionAndOrientation(bid)
        local_pos, local_quat = c.getDynamicsInfo(bid, -1)[3:5]
        inv_pos, inv_quat = c.invertTransform(local_pos, local_quat)
        pos, quat = c.multiplyTransforms(com_pos, com_quat, inv_pos, inv_quat)
        return np.array(pos), np.array(quat)

    def set_pose(self, name: str, pos: Sequence[float], quat: Sequence[float]) -> None:
        """Place the body frame at ``pos``, ``quat`` (x, y, z, w) and stop the body."""
        c = self.client
        bid = self.body_id(name)
        local_pos, local_quat = c.getDynamicsInfo(bid, -1)[3:5]
        com_pos, com_quat = c.multiplyTransforms(list(pos), list(quat), local_pos, local_quat)
        c.resetBasePositionAndOrientation(bid, com_pos, com_quat)
        c.resetBaseVelocity(bid, [0, 0, 0], [0, 0, 0])
        c.changeDynamics(bid, -1, activationState=pybullet.ACTIVATION_STATE_WAKE_UP)

    def velocity(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Linear [m/s] and angular [rad/s] base velocity."""
        lin, ang = self.client.getBaseVelocity(self.body_id(name))
        return np.array(lin), np.array(ang)

    def aabb(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World axis-aligned bounds (min, max) over all links of the body."""
        bid = self.body_id(name)
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for link in range(-1, self.client.getNumJoints(bid)):
            a, b = self.client.getAABB(bid, link)
            lo, hi = np.minimum(lo, a), np.maximum(hi, b)
        return lo, hi

    def contacts(self, name_a: str, name_b: str | None = None) -> list[Contact]:
        """Contact points of body ``name_a`` (with ``name_b`` only, if given)."""
        kwargs = {"bodyA": self.body_id(name_a)}
        if name_b is not None:
            kwargs["bodyB"] = self.body_id(name_b)
        return [
            Contact(pt[3], pt[4], tuple(pt[6]), pt[9], pt[8])
            for pt in self.client.getContactPoints(**kwargs)
        ]

    def forget_contacts(self, name: str, links: Sequence[int]) -> None:
        """Drop the contact points cached between ``links`` of body ``name`` and every other
        body, so the next step finds them afresh from the geometry.

        Bullet keeps a contact point, with the normal it was found with, while the
        bodies stay in touch. Where a fingertip meets the seam of two boxes (the ring
        of a roll of tape) such a point can keep a normal that pushes the finger
        towards the other one, and the fingers cannot open at any force
        (docs/decisions.md, "Forgetting cached contacts when letting go"). One
        collision pass with the pairs filtered out drops the points; the pairs are
        then filtered back in. pybullet keeps that as an explicit "collide" for each
        pair, which would override collision groups and masks (this project sets
        none), so the pairs collide as before."""
        bid = self.body_id(name)
        others = [(other, link) for other in (self.client.getBodyUniqueId(i)
                                              for i in range(self.client.getNumBodies()))
                  if other != bid for link in range(-1, self.client.getNumJoints(other))]
        for enable in (0, 1):
            for other, other_link in others:
                for link in links:
                    self.client.setCollisionFilterPair(bid, other, link, other_link, enable)
            if not enable:
                self.client.performCollisionDetection()

    def closest_distance(self, name_a: str, name_b: str, max_distance: float = 0.05) -> float:
        """Smallest signed distance between two bodies [m] (negative = penetration),
        or ``max_distance`` when farther apart."""
        pts = self.client.getClosestPoints(self.body_id(name_a), self.body_id(name_b), max_distance)
        return min((pt[8] for pt in pts), default=max_distance)

    def allow_sleep(self, name: str, now: bool = False) -> None:
        """Let body ``name`` sleep: once it has rested a while (Bullet's deactivation
        time, 2 s), or at once with ``now`` (a body known to be at rest), the solver
        skips it until something touches it or it is moved. A body at rest among others
        then costs nothing a step; the gripper, or a body it pushes, wakes what it
        reaches."""
        body = self.body_id(name)
        state = pybullet.ACTIVATION_STATE_ENABLE_SLEEPING
        if now:
            state |= pybullet.ACTIVATION_STATE_SLEEP
        for link in range(-1, self.client.getNumJoints(body)):
            self.client.changeDynamics(body, link, activationState=state)

    def set_friction(self, name: str, link: int, lateral: float, spinning: float = 0.001) -> None:
        self.client.changeDynamics(
            self.body_id(name), link, lateralFriction=lateral, spinningFriction=spinning
        )

    def set_contact(self, name: str, link: int, friction_anchor: bool | None = None,
                    stiffness: float | None = None, damping: float | None = None) -> None:
        """Contact model of one link: pybullet's friction anchors (sticky lateral
        contacts) on or off, and/or a compliant contact of ``stiffness`` [N/m] with
        ``damping`` [N s/m] (both needed together)."""
        kwargs: dict[str, float] = {}
        if friction_anchor is not None:
            kwargs["frictionAnchor"] = int(friction_anchor)
        if (stiffness is None) != (damping is None):
            raise SimError("contact stiffness and damping are set together")
        if stiffness is not None:
            kwargs.update(contactStiffness=float(stiffness), contactDamping=float(damping))
        self.client.changeDynamics(self.body_id(name), link, **kwargs)

    # ------------------------------------------------------------ joints
    def joints(self, name: str) -> list[JointInfo]:
        bid = self.body_id(name)
        out = []
        for j in range(self.client.getNumJoints(bid)):
            info = self.client.getJointInfo(bid, j)
            out.append(
                JointInfo(
                    index=j,
                    name=info[1].decode(),
                    kind=_JOINT_KINDS.get(info[2], "other"),
                    lower=info[8],
                    upper=info[9],
                    max_force=info[10],
                    max_velocity=info[11],
                    link_name=info[12].decode(),
                )
            )
        return out

    def joint_positions(self, name: str, indices: Sequence[int]) -> np.ndarray:
        states = self.client.getJointStates(self.body_id(name), list(indices))
        return np.array([s[0] for s in states])

    def joint_velocities(self, name: str, indices: Sequence[int]) -> np.ndarray:
        states = self.client.getJointStates(self.body_id(name), list(indices))
        return np.array([s[1] for s in states])

    def reset_joints(self, name: str, indices: Sequence[int], positions: Sequence[float]) -> None:
        bid = self.body_id(name)
        for j, q in zip(indices, positions, strict=True):
            self.client.resetJointState(bid, j, float(q), 0.0)

    def set_joint_targets(
        self,
        name: str,
        indices: Sequence[int],
        positions: Sequence[float],
        forces: Sequence[float],
        velocities: Sequence[float] | None = None,
        position_gain: float = 0.3,
        velocity_gain: float = 1.0,
    ) -> None:
        """Position control of the given joints towards ``positions``."""
        n = len(indices)
        self.client.setJointMotorControlArray(
            self.body_id(name),
            list(indices),
            pybullet.POSITION_CONTROL,
            targetPositions=list(positions),
            targetVelocities=list(velocities) if velocities is not None else [0.0] * n,
            forces=list(forces),
            positionGains=[position_gain] * n,
            velocityGains=[velocity_gain] * n,
        )

    def link_pose(self, name: str, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World pose of a link frame (forward kinematics of the current state)."""
        st = self.client.getLinkState(self.body_id(name), link, computeForwardKinematics=True)
        return np.array(st[4]), np.array(st[5])

    def add_gear(self, name: str, link_a: int, link_b: int, ratio: float = -1.0,
                 max_force: float = 50.0, erp: float = 0.1) -> int:
        """Couple two joints of body ``name`` (by their child links) with a gear
        constraint, as a mechanical linkage would: ``ratio`` = -1 for the Panda's
        fingers makes them move symmetrically. ``max_force`` [N]. Returns the id."""
        bid = self.body_id(name)
        c = self.client.createConstraint(bid, link_a, bid, link_b, jointType=pybullet.JOINT_GEAR,
                                         jointAxis=[1, 0, 0], parentFramePosition=[0, 0, 0],
                                         childFramePosition=[0, 0, 0])
        self.client.changeConstraint(c, gearRatio=ratio, erp=erp, maxForce=max_force)
        return c

    def inverse_kinematics(
        self,
        name: str,
        link: int,
        pos: Sequence[float],
        quat: Sequence[float],
        lower: Sequence[float],
        upper: Sequence[float],
        ranges: Sequence[float],
        rest: Sequence[float],
        damping: Sequence[float],
        max_iterations: int = 200,
        threshold: float = 1e-5,
    ) -> np.ndarray:
        """pybullet's damped IK with joint limits and a rest pose; all movable joints."""
        q = self.client.calculateInverseKinematics(
            self.body_id(name),
            link,
            list(pos),
            list(quat),
            lowerLimits=list(lower),
            upperLimits=list(upper),
            jointRanges=list(ranges),
            restPoses=list(rest),
            jointDamping=list(damping),
            maxNumIterations=max_iterations,
            residualThreshold=threshold,
        )
        return np.array(q)

    # ------------------------------------------------------------ rendering
    def render(
        self,
        width: int,
        height: int,
        view_matrix: np.ndarray,
        projection_matrix: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Render with TinyRenderer (works headless).

        ``view_matrix`` and ``projection_matrix`` are 4x4 OpenGL matrices
        (row-major numpy; transposed here to pybullet's column-major lists).
        Returns RGB uint8 [H, W, 3], the raw z-buffer float [H, W] in [0, 1]
        and the segmentation int [H, W] of body ids (-1 = nothing).
        """
        _, _, rgba, zbuf, seg = self.client.getCameraImage(
            width,
            height,
            viewMatrix=np.asarray(view_matrix, dtype=float).T.reshape(-1).tolist(),
            projectionMatrix=np.asarray(projection_matrix, dtype=float).T.reshape(-1).tolist(),
            renderer=pybullet.ER_TINY_RENDERER,
            shadow=0,
            lightDirection=[0.3, 0.2, 1.0],
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(height, width)
        seg = np.asarray(seg, dtype=np.int64).reshape(height, width)
        seg = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
        return rgba[..., :3].copy(), zbuf, seg

    def body_ids(self) -> Iterator[tuple[str, int]]:
        yield from self._bodies.items()


def convex_decomposition(source: str | Path, target: str | Path, resolution: int = 200_000
                         ) -> int:
    """Decompose the mesh ``source`` (OBJ) into convex parts with pybullet's V-HACD and
    write them to ``target`` (OBJ, one object per part, as pybullet's mesh collision shapes
    read it); the number of parts (0: it would not decompose). ``resolution``: voxels of
    the decomposition (twice V-HACD's default of 100,000, for thin parts)."""
    with _stdout_silenced():
        pybullet.vhacd(str(source), str(target), os.devnull, resolution=resolution)
    if not Path(target).is_file():
        return 0
    return sum(1 for line in Path(target).read_text().splitlines() if line.startswith("o "))
