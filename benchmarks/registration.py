"""How long registering a user's objects takes: each object's views rendered afresh.

    python -m benchmarks.registration [--object-dir tests/data/objects] [--only NAME ...]
    python -m benchmarks.against REV -- benchmarks.registration   # old code against new

For every object of the directories (prepared first, from the mesh cache or now; not
timed), ``objects.views.views`` renders its views into an empty temporary cache, as
``CGNetDetector.register`` does the first time an object is seen: its resting poses,
then ``len(SPOTS) * YAWS`` views of each. Prints JSON: per object the seconds, the number
of views and a digest of the view arrays (equal digests: the same views to the bit),
and the total seconds.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from objects.meshes import MeshError, load_dir
from objects.views import views

DEFAULT_DIR = Path(__file__).resolve().parents[1] / "tests" / "data" / "objects"


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.registration",
                                description=__doc__.split("\n")[0])
    p.add_argument("--object-dir", action="append", type=Path,
                   help="a directory of objects (objects.toml; repeatable; default: the "
                        "test objects)")
    p.add_argument("--only", action="append", help="just this object (repeatable)")
    args = p.parse_args(argv)
    try:
        objs = [o for d in (args.object_dir or [DEFAULT_DIR]) for o in load_dir(d)]
    except MeshError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.only:
        missing = sorted(set(args.only) - {o.name for o in objs})
        if missing:
            print(f"error: no object named {missing} in those directories", file=sys.stderr)
            return 2
        objs = [o for o in objs if o.name in args.only]
    per = {}
    with tempfile.TemporaryDirectory(prefix="views-") as tmp:
        for obj in objs:
            t0 = time.perf_counter()
            vectors, poses = views(obj, cache=Path(tmp))
            seconds = time.perf_counter() - t0
            digest = hashlib.sha256(vectors.tobytes() + poses.tobytes()).hexdigest()[:16]
            per[obj.name] = {"seconds": round(seconds, 2), "views": len(vectors),
                             "digest": digest}
            print(f"{obj.name}: {len(vectors)} views in {seconds:.1f} s", file=sys.stderr)
    print(json.dumps({"objects": per,
                      "total_seconds": round(sum(v["seconds"] for v in per.values()), 1)},
                     indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
