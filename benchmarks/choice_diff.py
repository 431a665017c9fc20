"""Which trials of finished batches would the robot side now execute differently?

    python -m benchmarks.choice_diff DIR [DIR ...] [--spec-out FILE]

For each record of each batch directory (``demo.trials --out DIR``: its ``spec.jsonl``
and ``trials.jsonl``) that has ranked grasps, the trial's scene is built again, and the
current ``demo.session.choose_grasp`` runs on the record's ranked grasps (as the network
gave them; no network runs) with the record's ``nudge_top``; the new choice's
``gripper_pose`` (``demo.session.pose_record``) is compared with the record's. A trial
runs the same way each time (a replayed trial reproduces its record), so its outcome
can change only where its choice does: a change to the grasp choice or the gripper pose
is judged by replaying just the trials listed here (``--spec-out FILE`` writes their
spec lines, ids prefixed with the batch directory's name, for ``python -m demo.trials
--spec FILE``). Prints JSON: per batch the records compared and the changed ones, each
with its outcome and the old and new choice. About 1-15 s a trial (building the scene,
and the nudge search where no grasp comes down clear).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from demo.experiments import parse_lines
from demo.session import NUDGE_TOP, DemoSession, choose_grasp, pose_record
from demo.summary import read_records
from objects.grasps import Grasp

COMPARED = ("position", "opening", "top", "clear", "nudge", "executed")  # not the yaw as run


def same_choice(record: dict[str, Any], index: int, pose: dict[str, Any]) -> bool:
    """Whether a choice (``index``, ``pose_record``) is the record's (positions to its
    rounding; the executed yaw, which the robot may turn by pi, is not compared)."""
    old = record["gripper_pose"]
    return index == record["chosen_grasp"] and all(old.get(k) == pose[k] for k in COMPARED)


def diff_batch(out: Path, ids: set[str] | None = None, progress: bool = True
               ) -> dict[str, Any]:
    """The records of batch directory ``out`` compared with the current choice (see the
    module docstring); ``ids``: only those trials."""
    entries = {e.id: e for e in parse_lines((out / "spec.jsonl").read_text().splitlines())}
    records = [r for r in read_records(out / "trials.jsonl")
               if r.get("grasps") and r.get("chosen_grasp") is not None
               and (ids is None or r["trial_id"] in ids)]
    changed = []
    for r in tqdm(records, desc=out.name, unit="trial", file=sys.stderr, disable=not progress):
        spec = entries[r["trial_id"]].spec
        grasps = [Grasp.from_dict(g) for g in r["grasps"]]
        with contextlib.redirect_stdout(io.StringIO()), \
                DemoSession(spec.scene_config(), spec.seed) as session:
            frame = session.capture()
            choice = choose_grasp(grasps, frame.depth, session.camera,
                                  r.get("nudge_top", NUDGE_TOP))
        pose = pose_record(choice)
        if not same_choice(r, choice.index, pose):
            changed.append({"id": r["trial_id"], "outcome": r["outcome"],
                            "old": {"chosen_grasp": r["chosen_grasp"], **r["gripper_pose"]},
                            "new": {"chosen_grasp": choice.index, **pose}})
    return {"batch": str(out), "compared": len(records), "changed": changed}


def spec_lines(out: Path, ids: Sequence[str]) -> list[str]:
    """The spec lines of trials ``ids`` of batch ``out``, ids prefixed with its name."""
    lines = []
    for line in (out / "spec.jsonl").read_text().splitlines():
        if line.strip():
            d = json.loads(line)
            if d.get("id") in ids:
                lines.append(json.dumps({**d, "id": f"{out.name}-{d['id']}"}))
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("batches", nargs="+", type=Path, help="batch directories (demo.trials --out)")
    p.add_argument("--ids", default=None, help="comma-separated trial ids (default: all)")
    p.add_argument("--spec-out", type=Path, default=None,
                   help="write the changed trials' spec lines here (for demo.trials --spec)")
    args = p.parse_args(argv)
    for out in args.batches:
        if not (out / "spec.jsonl").is_file() or not (out / "trials.jsonl").is_file():
            print(f"error: {out} is not a batch directory (no spec.jsonl / trials.jsonl)",
                  file=sys.stderr)
            return 2
    ids = set(args.ids.split(",")) if args.ids else None
    results = [diff_batch(out, ids) for out in args.batches]
    if args.spec_out is not None:
        lines = [line for res, out in zip(results, args.batches, strict=True)
                 for line in spec_lines(out, [c["id"] for c in res["changed"]])]
        args.spec_out.write_text("".join(f"{line}\n" for line in lines))
    print(json.dumps({"batches": results,
                      "compared": sum(r["compared"] for r in results),
                      "changed": sum(len(r["changed"]) for r in results)}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
