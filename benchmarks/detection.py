"""The grasp-detection stage of a trial batch, without the robot: which trials CGNet
finds its target in, refuses, or points at another object.

    python -m benchmarks.detection --experiment multi|single [--seed S] [--checkpoint CKPT]
                                   [--test-flips LIST] [--accept-mass M] [--view-rois N]
                                   [--shape-check T] [--shape-weights FILE]
                                   [--limit K] [--nudge-top K] [--compare BATCH_DIR]
                                   [--json FILE]
    python -m benchmarks.detection --experiment voice --transcripts BATCH_DIR [...]

Each trial's scene is built as ``demo.trials`` builds it (``DemoSession`` from the
spec's scene config and seed), CGNet runs once on its top-down frame with the
spec's typed text, and the grasp the robot would run (``DemoSession.choose``: the
top-ranked one unless it does not come down clear) is judged as a record's
``grasp_detection`` stage is (``DemoSession.judge_grasp``): on the target, on
another object, or no grasp (``not_found``; right when the target is absent).
No arm motion, so a network's end-target detection is measured in 3-4 s a
trial instead of the 25-60 s a batch trial takes. The ``voice`` experiment's detection
depends on what the recogniser heard: ``--transcripts DIR`` takes each trial's text from
the transcript in a finished voice batch's records (a trial without one is left out), so
a network or setting is judged on the words that batch's recogniser heard.
``--compare DIR`` checks the verdicts against a finished batch of the same specs (the
records' stage): every trial should agree, which is what makes the figure stand for the
batch's.
Prints JSON: counts per object and arrangement, and each trial's verdict.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from benchmarks.report import emit
from cgnet.settings import add_inference_options, inference_options, parse_checked
from demo.detectors import CGNetDetector
from demo.experiments import TrialSpec, experiment_specs
from demo.session import NUDGE_TOP, DemoSession, Detector
from demo.summary import read_records

EXPERIMENTS = ("multi", "single", "voice")


def verdict(spec: TrialSpec, detector: Detector, nudge_top: int = NUDGE_TOP) -> dict[str, Any]:
    """One trial's detection: ``found`` (the chosen grasp on the target), ``refused`` (no
    grasp, target absent), ``not_found`` (no grasp, target present), ``wrong`` (the chosen
    grasp on another object or on nothing, ``on`` says which) or ``accepted`` (a grasp
    though the target is absent). ``nudge_top``: as ``demo.trials --nudge-top``."""
    with contextlib.redirect_stdout(io.StringIO()), \
            DemoSession(spec.scene_config(), spec.seed, nudge_top=nudge_top) as session:
        frame = session.capture()
        grasps = detector.detect(frame, spec.text, session).grasps
        target_body = session.target_body(spec.target)
        if not grasps:
            kind = "refused" if target_body is None else "not_found"
            return {"id": spec.id, "verdict": kind, "detected": target_body is None}
        chosen = session.choose(grasps, frame).index
        body, on_target, _ = session.judge_grasp(frame, grasps[chosen], target_body)
        kind = "found" if on_target else ("wrong" if target_body is not None else "accepted")
        return {"id": spec.id, "verdict": kind, "detected": on_target, "chosen": chosen,
                "on": session.category_of(body), "score": grasps[chosen].score}


def compare(verdicts: Sequence[dict[str, Any]], batch: Path) -> dict[str, Any]:
    """How many verdicts agree with the ``grasp_detection`` stage of ``batch``'s records."""
    stages = {r.get("trial_id"): (r.get("stages") or {}).get("grasp_detection")
              for r in read_records(batch / "trials.jsonl")}
    common = [v for v in verdicts if v["id"] in stages]
    differ = [v["id"] for v in common if bool(stages[v["id"]]) != v["detected"]]
    return {"batch": str(batch), "trials": len(common), "agree": len(common) - len(differ),
            "differ": differ}


def heard(specs: Sequence[TrialSpec], batch: Path) -> list[TrialSpec]:
    """``specs`` with the text each trial's recogniser heard in ``batch`` (its records'
    ``transcript``); trials the batch has no transcript for are left out."""
    said = {r.get("trial_id"): r.get("transcript") for r in read_records(batch / "trials.jsonl")}
    return [dataclasses.replace(s, text=said[s.id]) for s in specs if said.get(s.id)]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--experiment", choices=EXPERIMENTS, default="multi")
    p.add_argument("--seed", type=int, default=0, help="seed of the experiment's specs")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="CGNet weights (default: the shipped)")
    p.add_argument("--limit", type=int, default=None, help="only the first K trials")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--nudge-top", type=int, default=NUDGE_TOP,
                   help="as demo.trials --nudge-top (which grasp the robot would run)")
    p.add_argument("--compare", type=Path, default=None,
                   help="a finished batch dir of the same specs to check the verdicts against")
    p.add_argument("--json", type=Path, default=None, help="also write the JSON here")
    p.add_argument("--transcripts", type=Path, default=None, metavar="BATCH_DIR",
                   help="voice only (and needed there): a finished voice batch whose "
                        "records' transcripts are the trials' texts")
    add_inference_options(p, shape=True)
    args = parse_checked(p, argv)
    for batch in (args.compare, args.transcripts):
        if batch is not None and not (batch / "trials.jsonl").is_file():
            p.error(f"{batch}: no trials.jsonl there (not a batch dir)")
    if (args.experiment == "voice") != (args.transcripts is not None):
        p.error("--transcripts BATCH_DIR goes with --experiment voice, and voice needs it")

    specs = experiment_specs(args.experiment, args.seed)
    if args.transcripts is not None:
        specs = heard(specs, args.transcripts)
    specs = specs[:args.limit]
    detector = CGNetDetector(args.checkpoint, threads=args.threads, **inference_options(args))
    verdicts = [verdict(s, detector, args.nudge_top)
                for s in tqdm(specs, desc=f"{args.experiment} seed {args.seed}", unit="trial",
                              file=sys.stderr)]
    per: dict[str, Counter] = {}
    for s, v in zip(specs, verdicts, strict=True):
        key = s.target if s.target is not None else "absent"
        per.setdefault(f"{key}/{s.arrangement}", Counter())[v["verdict"]] += 1
    out: dict[str, Any] = {
        "experiment": args.experiment, "seed": args.seed,
        "checkpoint": str(args.checkpoint or "shipped"), **detector.settings,
        "nudge_top": args.nudge_top,
        "trials": len(verdicts),
        "detected": sum(v["detected"] for v in verdicts),
        "verdicts": dict(Counter(v["verdict"] for v in verdicts)),
        "per_target": {k: dict(c) for k, c in sorted(per.items())},
        "trial_verdicts": verdicts,
    }
    if args.compare is not None:
        out["compare"] = compare(verdicts, args.compare)
    emit(out, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
