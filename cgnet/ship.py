"""Ship a trained checkpoint as the default weights, with the figures its model card quotes.

The baselines' networks (``cgnet.baselines``) ship the same way, ``--out
cgnet/weights/agnostic.pt`` / ``retrieval.pt``; the retrieval network's figures are on the
objects' boxes.

    python -m cgnet.ship --checkpoint runs/RUN/last.pt [--data data/cgnet]
                         [--out cgnet/weights/cgnet_small.pt]
                         [--test-flips LIST] [--accept-mass M] [--view-rois N]
                         [--calibrate DATA --calibration-scenes 32] [--precision int8]

Writes the weights as float16 with their config and vocabulary
(``save_checkpoint(..., half=True)``), then evaluates *the written file* on the
whole test split of ``--data`` and on the 20-sample fixture the tests use
(``tests/data/cgnet_test20``: the first test scenes of the default dataset), and
writes both sets of metrics next to the weights (``cgnet_small.json``).
``--test-flips`` / ``--accept-mass`` / ``--view-rois`` write those test-time settings into
the shipped file (``cgnet.settings.InferenceSettings``; default: the checkpoint's).
``--calibrate DATA`` measures the int8 ranges (``cgnet.model.int8``) of the written weights
on evenly spaced scenes of DATA's train split (``--calibration-split``), seen as the
settings see them (views included), and writes them into the file; ``--precision int8``
then ships int8 answers.
``tests/test_cgnet_shipped.py`` checks that the shipped file still scores its
fixture figures, so weights and card cannot drift apart.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

from cgnet.checkpoint import DEFAULT_WEIGHTS, CheckpointError, load_checkpoint, save_checkpoint
from cgnet.evaluate import DEFAULT_DATA_DIR, failure_breakdown, predict_scenes, record_metrics
from cgnet.model import CGNet
from cgnet.model.int8 import CalibrationError, calibrate
from cgnet.model.threads import torch_threads
from cgnet.settings import SettingsError, add_inference_options, inference_options
from cgnet.vocab import Vocabulary

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "data" / "cgnet_test20"


def card_path(weights: Path) -> Path:
    """The JSON of figures that belongs to a weights file."""
    return weights.with_suffix(".json")


def evaluate_dir(model: CGNet, vocab: Vocabulary, data: Path) -> dict:
    """Metrics and the top-1 breakdown of ``model`` on the test split of ``data``; an
    object-retrieval network (``box_task="retrieval"``) is measured on the objects' boxes,
    a task-agnostic one on the commanded object's grasps as CGNet is (its ranking is the
    command's whatever it says)."""
    from cgnet.data.dataset import CommandGraspDataset

    ds = CommandGraspDataset(data, "test", vocab=vocab, augment=False,
                             object_targets=model.config.box_task == "retrieval")
    records = predict_scenes(model, (ds[i] for i in range(len(ds))))
    return {"metrics": record_metrics(records), "top1": failure_breakdown(records)}


def calibration_scenes(data: Path, vocab: Vocabulary, n: int, split: str = "train"
                       ) -> list[tuple]:
    """``n`` evenly spaced scenes of ``data``'s ``split`` as ``calibrate`` takes them."""
    from cgnet.data.dataset import CommandGraspDataset
    from cgnet.data.records import DataError

    ds = CommandGraspDataset(data, split, vocab=vocab, augment=False)
    if len(ds) == 0:
        raise DataError(f"no {split} scenes in {data} to calibrate int8 ranges on")
    picks = sorted({round(i * (len(ds) - 1) / max(1, n - 1)) for i in range(n)})
    items = (ds[i] for i in picks)  # each read from disk once
    return [(it["image"], it["commands"], it["lengths"]) for it in items]


def ship(checkpoint: Path, data: Path, out: Path = DEFAULT_WEIGHTS, threads: int = 2,
         calibrate_on: Path | None = None, n_calibration: int = 32,
         calibration_split: str = "train", **settings: str | None) -> dict:
    """Write ``checkpoint`` as float16 weights at ``out`` and its figures beside it;
    ``settings``: test-time settings as text (``InferenceSettings.with_text``: as
    ``--test-flips``), written into the file; None or absent = the checkpoint's.
    ``calibrate_on``: a dataset whose ``calibration_split`` calibrates the int8 ranges of
    the written weights (``n_calibration`` scenes); None keeps the checkpoint's ranges."""
    source = load_checkpoint(checkpoint)
    precision = settings.pop("precision", None)
    source.model.settings = source.model.settings.with_text(**settings)
    if (precision == "int8" and calibrate_on is None
            and source.model.int8_ranges is None):
        raise SettingsError(f"{checkpoint} has no int8 ranges: give --calibrate DATA to "
                            "measure them, or --precision float32")
    # everything is written and measured beside ``out`` first: a failure leaves it as it was
    staged = out.with_name(f".{out.name}.shipping")
    try:
        n_used = None
        if calibrate_on is not None:  # the ranges of the weights as float16 stores them
            source.model.load_state_dict({k: v.half().float() if v.is_floating_point() else v
                                          for k, v in source.model.state_dict().items()})
            scenes = calibration_scenes(calibrate_on, source.vocab, n_calibration,
                                        calibration_split)
            with torch_threads(threads):
                source.model.int8_ranges = calibrate(source.model, scenes)
            n_used = len(scenes)
        source.model.settings = source.model.settings.with_text(precision=precision)
        save_checkpoint(staged, source.model, source.vocab, half=True,
                        categories=source.categories)
        shipped = load_checkpoint(staged)  # measure what is shipped, float16 included
        with torch_threads(threads):
            test = evaluate_dir(shipped.model, shipped.vocab, data)
            fixture = evaluate_dir(shipped.model, shipped.vocab, FIXTURE)
        card = {"weights": out.name, "sha256": hashlib.sha256(staged.read_bytes()).hexdigest(),
                "source": str(checkpoint), "step": source.train.get("step"),
                "data": str(data), "settings": shipped.model.settings.to_dict(),
                "int8_calibration": None if calibrate_on is None else {
                    "data": str(calibrate_on), "split": calibration_split,
                    "scenes": n_used},
                "test": test, "fixture": {"path": str(FIXTURE.relative_to(ROOT)), **fixture}}
        staged.replace(out)
    finally:
        staged.unlink(missing_ok=True)
    card_path(out).write_text(json.dumps(card, indent=1) + "\n")
    return card


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", type=Path, required=True, help="trained checkpoint")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR, help="dataset directory")
    p.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS, help="weights file to write")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--calibrate", type=Path, default=None, metavar="DATA",
                   help="measure the int8 ranges on DATA's train split and write them "
                        "(default: keep the checkpoint's)")
    p.add_argument("--calibration-scenes", type=int, default=32,
                   help="scenes the int8 ranges are measured on")
    p.add_argument("--calibration-split", default="train",
                   help="the split of --calibrate's dataset they come from")
    add_inference_options(p)
    args = p.parse_args(argv)
    if args.calibration_scenes < 1:
        p.error(f"--calibration-scenes must be >= 1, got {args.calibration_scenes}")
    from cgnet.data.records import DataError
    from cgnet.model.config import ConfigError

    try:
        card = ship(args.checkpoint, args.data, args.out, args.threads, args.calibrate,
                    args.calibration_scenes, args.calibration_split,
                    **inference_options(args))
    except (CheckpointError, DataError, ConfigError, SettingsError, CalibrationError) as e:
        print(f"cgnet.ship: {e}", file=sys.stderr)
        return 2
    m = card["test"]["metrics"]
    print(f"{args.out}: step {card['step']}, test R@1 {m['R@1']:.3f} P@1 {m['P@1']:.3f} "
          f"no-target {m['no_target_success']:.3f} ({m['n_samples']} samples); "
          f"figures in {card_path(args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
