"""Wall time per trial of ``demo.trials``: typed and spoken commands, oracle and CGNet.

    python -m benchmarks.trial_time [--trials 2] [--experiment single|multi]
        [--detectors oracle,cgnet] [--stt auto] [--checkpoint PATH]

Runs the first ``--trials`` commands that name their object of the chosen
experiment (unseen instances) through ``demo.trials.run_trial``, once typed
and once spoken (the same text synthesized, piper and espeak alternating,
at the voice experiment's SNR), for each detector (CGNet only when the shipped
weights, or ``--checkpoint``, exist). Prints JSON: mean wall and CPU seconds
per trial (CPU: this process, all its threads; the figure to plan with on a
shared machine), wall seconds per stage, the outcomes, and the one-off load
times (recogniser, weights + one warm-up inference) that the per-trial figures
leave out.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from benchmarks.oracle_success import _quiet_stdout
from cgnet.checkpoint import DEFAULT_WEIGHTS
from demo.detectors import CGNetDetector
from demo.experiments import (
    ESPEAK_VOICES,
    PIPER_VOICES,
    VOICE_SNR_DB,
    experiment_specs,
    parse_lines,
    spec_lines,
)
from demo.hearing import transcriber
from demo.run import STT_ENGINES
from demo.trials import RunOptions, make_detector, phrases, run_trial


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.trial_time",
                                description=__doc__.split("\n")[0])
    p.add_argument("--trials", type=int, default=2, help="trials per condition")
    p.add_argument("--experiment", choices=("single", "multi"), default="single")
    p.add_argument("--detectors", default="oracle,cgnet")
    p.add_argument("--checkpoint", type=Path, default=None)
    p.add_argument("--stt", choices=STT_ENGINES, default="auto")
    return p.parse_args(argv)


def conditions(experiment: str, n: int) -> dict[str, list[str]]:
    """Spec lines per condition: "typed" and "spoken" (the same commands spoken)."""
    named = [s for s in experiment_specs(experiment) if s.target is not None]
    typed = [named[i * len(named) // n] for i in range(n)]  # spread over the objects
    voices = [PIPER_VOICES[0], ESPEAK_VOICES[0]]
    spoken = [dataclasses.replace(s, id=f"{s.id}-spoken", voice=voices[i % 2],
                                  snr_db=VOICE_SNR_DB) for i, s in enumerate(typed)]
    return {"typed": spec_lines(typed), "spoken": spec_lines(spoken)}


def mean(values: Sequence[float]) -> float | None:
    return round(sum(values) / len(values), 3) if values else None


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    detectors = [d.strip() for d in args.detectors.split(",") if d.strip()]
    report: dict = {"cpus": os.cpu_count(), "experiment": args.experiment,
                    "trials_per_condition": args.trials, "results": {}, "load_s": {}}
    weights = args.checkpoint or DEFAULT_WEIGHTS
    with tempfile.TemporaryDirectory(prefix="trial-time-") as tmp:
        t = time.perf_counter()
        with _quiet_stdout():
            transcriber(args.stt, None, phrases())
        report["load_s"]["stt"] = round(time.perf_counter() - t, 3)
        for name in detectors:
            if name == "cgnet" and not Path(weights).is_file():
                report["results"][name] = {"skipped": f"no weights at {weights}"}
                continue
            options = RunOptions(out=Path(tmp) / name, detector=name,
                                 checkpoint=args.checkpoint, stt=args.stt)
            t = time.perf_counter()
            detector = make_detector(options)
            if isinstance(detector, CGNetDetector):  # torch's first call is slow: warm up
                detector.model.predict(np.zeros((320, 320, 3), np.uint8), "pass me the pliers",
                                       detector.vocab)
            report["load_s"][name] = round(time.perf_counter() - t, 3)
            report["results"][name] = {c: measure(lines, options, detector)
                                       for c, lines in conditions(args.experiment,
                                                                  args.trials).items()}
    print(json.dumps(report, indent=2))
    return 0


def measure(lines: Sequence[str], options: RunOptions, detector: object) -> dict:
    records, cpu = [], []
    for entry in parse_lines(lines):
        c = time.process_time()
        with _quiet_stdout():
            records.append(run_trial(entry, options, detector))
        cpu.append(time.process_time() - c)
    stages = sorted({k for r in records for k in r.timings})
    return {
        "wall_s_per_trial": mean([r.timings["trial"] for r in records]),
        "cpu_s_per_trial": mean(cpu),
        "stage_s": {k: mean([r.timings[k] for r in records if k in r.timings]) for k in stages},
        "outcomes": dict(Counter(r.outcome for r in records)),
        "speech_exact": [r.stages["voice"] for r in records if r.stages["voice"] is not None],
        "sim_s_per_trial": mean([r.sim_time or 0.0 for r in records]),
    }


if __name__ == "__main__":
    sys.exit(main())
