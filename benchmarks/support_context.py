"""Does CGNet miss a target lying on another object because of what it lies on?

    python -m benchmarks.support_context [--checkpoint CKPT] [--seed 0] [--limit K]

The on-top trials of the ``multi`` experiment (``demo.experiments.multi_specs``;
the target lies on another object among 4 distractors, unseen instances): each
scene is built, CGNet runs on its top-down frame as rendered and on the same
frame with the support's pixels (``objects.ground_truth.supports_of``) repainted
in the table's median colour, the target and everything else untouched. A
trial counts as found when the top-ranked grasp lies on the target
(``DemoSession.body_under``). Prints JSON: found as rendered and repainted,
overall and per target object, and the scenes where no support was found.
No robot motion; about 1 s per scene.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import sys
from collections import Counter
from collections.abc import Sequence

import numpy as np
from tqdm import tqdm

from demo.detectors import CGNetDetector
from demo.experiments import multi_specs
from demo.session import DemoSession
from objects.ground_truth import supports_of
from objects.scene import TABLE_NAME
from robots.camera import Frame


def repaint_supports(frame: Frame, supports: Sequence[int], table_id: int) -> Frame:
    """``frame`` with the pixels of the bodies ``supports`` in the table's median colour."""
    rgb = frame.rgb.copy()
    table = np.median(frame.rgb[frame.seg == table_id], axis=0)
    rgb[np.isin(frame.seg, np.asarray(list(supports), int))] = table.astype(rgb.dtype)
    return dataclasses.replace(frame, rgb=rgb)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", default=None, help="CGNet weights (default: the shipped)")
    p.add_argument("--seed", type=int, default=0, help="seed of the multi experiment's specs")
    p.add_argument("--limit", type=int, default=None, help="only the first K on-top trials")
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args(argv)

    specs = [s for s in multi_specs(args.seed) if s.arrangement == "on_top"][:args.limit]
    detector = CGNetDetector(args.checkpoint, threads=args.threads)
    found, repainted, total = Counter(), Counter(), Counter()
    no_support = []
    for spec in tqdm(specs, desc="on-top scenes", unit="scene", file=sys.stderr):
        with contextlib.redirect_stdout(io.StringIO()), \
                DemoSession(spec.scene_config(), spec.seed) as session:
            frame = session.capture()
            target = session.scene.target.name
            supports = supports_of(session.sim, target)
            if not supports:
                no_support.append(spec.id)
            painted = repaint_supports(frame, supports, session.sim.body_id(TABLE_NAME))
            for counter, f in ((found, frame), (repainted, painted)):
                grasps = detector.detect(f, spec.text, session)
                counter[spec.target] += bool(grasps) and session.body_under(f, grasps[0]) == target
            total[spec.target] += 1
    n = sum(total.values())
    print(json.dumps({
        "checkpoint": args.checkpoint or "shipped",
        "scenes": n,
        "found_as_rendered": sum(found.values()),
        "found_support_repainted": sum(repainted.values()),
        "per_object": {k: {"scenes": total[k], "as_rendered": found[k],
                           "support_repainted": repainted[k]} for k in total},
        "no_support_found": no_support,
    }, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
