"""Probe (not shipped): would views of each resting pose tilted about horizontal axes find
registered objects that lie on another?

    python -m benchmarks.tilted_views_probe benchmarks/novel 15 4   # tilt [deg], axes
    python -m benchmarks.tilted_views_probe benchmarks/novel 0      # the views as shipped

Registers the directory's objects with ``objects.views._poses`` extended by tilted
copies of each pose (lowest point on the table), then counts, per held-out object over
seeds 0-5, the scenes where the object is recognised on top of another (``on_top``), and
regions recognised as the wrong object: on the project's own instance on top
(``own_on_top``) and in clutter.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

import objects.views as views_module
from demo.session import DemoSession
from objects.ground_truth import rotate
from objects.meshes import load_dir
from objects.model import quat_mul
from objects.scene import SceneConfig

SHIPPED_POSES = views_module._poses


def tilted_poses(angle: float, axes: int):  # noqa: ANN201
    def poses(obj, rng):  # noqa: ANN001, ANN202
        out = SHIPPED_POSES(obj, rng)
        extra = []
        for k, q, _ in out:
            pts = np.asarray(trimesh.load(obj.poses[k].visual, force="mesh").vertices)
            pts = pts[:: max(1, len(pts) // 400)]
            for a in range(axes):
                th, h = 2 * np.pi * a / axes, np.radians(angle) / 2
                tilt = np.array([np.cos(th) * np.sin(h), np.sin(th) * np.sin(h), 0.0, np.cos(h)])
                qt = np.asarray(quat_mul(tilt, q), float)
                low = min(float(rotate(qt, p)[2]) for p in pts)
                extra.append((k, qt, -low))
        return out + extra
    return poses


def main() -> None:
    angle = float(sys.argv[2]) if len(sys.argv) > 2 else 0.0
    axes = int(sys.argv[3]) if len(sys.argv) > 3 else 4
    if angle:
        views_module._poses = tilted_poses(angle, axes)
    objs = load_dir(sys.argv[1], report=None)
    registry = views_module.Registry(objs, cache=Path(tempfile.mkdtemp()))
    print("views", len(registry.views))
    res: dict[str, list[tuple[bool, int]]] = {}
    for o in (o for o in objs if o.category):
        for seed in range(6):
            for setting in ("on_top", "own_on_top", "clutter"):
                if setting == "clutter":
                    cfg = SceneConfig("clutter", n_objects=6, meshes=(o,), split="unseen")
                else:
                    cfg = SceneConfig("multi", target=o.category, arrangement="on_top",
                                      meshes=(o,) if setting == "on_top" else (),
                                      split="unseen")
                with DemoSession(cfg, seed, report=None) as s:
                    f = s.capture()
                    ok, wrong = False, 0
                    for r in registry.recognise(f):
                        vals, cnt = np.unique(f.seg[r.mask], return_counts=True)
                        body = s.sim.name_of(int(vals[np.argmax(cnt)]))
                        under = next((x for x in s.scene.objects if x.name == body), None)
                        if under is not None and under.mesh == r.name:
                            ok = ok or r.name == o.name
                        else:
                            wrong += 1
                    res.setdefault(setting, []).append((ok, wrong))
        print(o.name, {k: (sum(a for a, _ in v), sum(b for _, b in v), len(v))
                       for k, v in res.items()}, flush=True)


if __name__ == "__main__":
    main()
