"""Trial batches: many commands, one record each, resumable; the paper's experiments.

    python -m demo.trials --experiment {single,multi,voice} --out DIR [--seed N]
        [--detector cgnet|oracle|ret-gr|obj-gr] [--checkpoint PATH] [--workers N]
        [--stt auto|whisper|sphinx|vosk] [--limit K] [--retry-errors] [--ray [ADDRESS]]
    python -m demo.trials --spec FILE.jsonl --out DIR [same options]
    python -m demo.trials --summarize DIR
    python -m demo.trials --compare DIR [DIR ...] --out DIR

A batch is a list of spec lines (``demo.experiments``: the line format and
the experiments, generated from ``--seed``). Every trial builds its own scene
(``DemoSession``) from its spec; a spoken trial synthesizes its text with
the spec's voice, transcribes it (``--stt``) and serves the transcript.

Writes into DIR: ``spec.jsonl`` (the batch, so a run can be repeated),
``trials.jsonl`` (one record per trial, appended and flushed as each ends,
with its ``trial_id`` and spec ``index``), ``frames/ID.png`` (the annotated
camera frame), ``logs/ID.log`` (the trial's stage report) and, at the end,
``summary.md`` + ``summary.png`` (``demo.summary``). Run again with the same
DIR and it resumes: trials already in ``trials.jsonl`` are not redone
(``--retry-errors`` reruns those whose record is an ``error``); a line of it torn by a
kill mid-write is dropped (and said), so its trial runs again. Ctrl-C or SIGTERM stops
the batch between records (exit status 130 / 143) and says to run the same command
again to resume. A bad spec line or an exception anywhere in a trial becomes an
``error`` record; the batch goes on, and ends with exit status 1 when any trial of it
errored (after the summary, which lists them). ``--workers N`` runs trials in N
spawned processes; ``--ray [ADDRESS]`` runs them on Ray (``cgnet.cluster``: a local Ray,
or the cluster at ADDRESS, as many workers as its CPUs or ``--workers``), with the same
records and files. ``--detector ret-gr|obj-gr`` runs the paper's baselines
(``demo.detectors.BaselineDetector``: the cascade, whose records also say which object its
retrieval box found, and grasp detection told the category).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import dataclasses
import functools
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from cgnet.cluster import (
    LOCAL,
    cluster_cpus,
    map_actors,
    remote_path,
    start_ray,
    write_files,
)
from cgnet.settings import add_inference_options, check_inference_options, inference_options
from demo import cli
from demo.detectors import ROBOT_BASELINES, BaselineDetector, CGNetDetector, OracleDetector
from demo.experiments import (
    EXPERIMENTS,
    SpecEntry,
    SpecError,
    TrialSpec,
    parse_lines,
    spec_lines,
)
from demo.hearing import hear, transcriber
from demo.record import OUTCOMES, TrialRecord
from demo.run import STT_ENGINES, command_phrases, save_frame
from demo.session import NUDGE_TOP, DemoSession, Detector, Heard
from demo.summary import comparison, read_records, write_summary
from objects.meshes import MeshObject

DETECTORS = ("cgnet", "oracle", *ROBOT_BASELINES)
RECORDS = "trials.jsonl"
SPEC = "spec.jsonl"


@dataclass(frozen=True)
class RunOptions:
    """How a batch's trials run: where to write, the detector, the speech recogniser.

    threads: torch threads of the CGNet detector (per process); nudge_top: ranked grasps
    the robot may nudge when none comes down clear (``demo.session.choose_grasp``);
    settings: CGNet's test-time settings by option keyword (``cgnet.settings``);
    registered: the batch's mesh objects, whose looks CGNet's detector learns
    (``CGNetDetector.register``)."""

    out: Path
    detector: str = "cgnet"
    checkpoint: Path | None = None
    stt: str = "auto"
    vosk_model: str | None = None
    threads: int = 2
    nudge_top: int = NUDGE_TOP
    settings: Mapping[str, str | None] = field(default_factory=dict)
    registered: tuple[MeshObject, ...] = ()


def make_detector(options: RunOptions) -> Detector:
    """The batch's detector: CGNet (the shipped or ``checkpoint`` weights), the oracle or a
    baseline (the shipped baseline networks)."""
    if options.detector == "oracle":
        return OracleDetector()
    if options.detector in ROBOT_BASELINES:
        return BaselineDetector(options.detector, threads=options.threads)
    if options.detector == "cgnet":
        detector = CGNetDetector(options.checkpoint, threads=options.threads,
                                 **options.settings)
        detector.register(options.registered, report=None)
        return detector
    raise SpecError(f"unknown detector {options.detector!r}; use one of {DETECTORS}")


@functools.lru_cache(maxsize=1)
def phrases() -> tuple[str, ...]:
    """The recognisers' phrase list: the demo's command vocabulary (``demo.run``)."""
    return tuple(command_phrases())


# ---------------------------------------------------------------- one trial
def error_record(entry: SpecEntry, message: str, heard: Heard | None = None,
                 tool: str | None = None) -> TrialRecord:
    """The ``error`` record of a trial that could not run (or broke while running)."""
    spec, raw = entry.spec, entry.raw or {}
    text = spec.text if spec else raw.get("text")
    seed = spec.seed if spec else raw.get("seed")
    heard = heard or Heard()
    return TrialRecord(
        command=text if isinstance(text, str) else "", transcript=heard.transcript,
        target=spec.target if spec else None,
        seed=seed if isinstance(seed, int) and not isinstance(seed, bool) else 0,
        objects=(spec.objects or ()) if spec else (), grasps=(), stages={"voice": heard.exact},
        outcome="error", error=message, tool=tool,
        scene=spec.scene if spec else None, arrangement=spec.arrangement if spec else None,
        unseen=spec.unseen if spec else None)


def spoken_audio(spec: TrialSpec) -> tuple[np.ndarray, int]:
    """What a spoken trial hears: ``spec.text`` in ``spec.voice``, with white noise at
    ``spec.snr_db`` seeded by the trial's seed (float32 mono, its rate [Hz])."""
    from demo.speech import synthesize

    if spec.voice is None:
        raise SpecError(f"trial {spec.id!r} is typed, not spoken: it has no 'voice'")
    rng = np.random.default_rng((spec.seed, 1)) if spec.snr_db is not None else None
    return synthesize(spec.text, spec.voice, snr_db=spec.snr_db, rng=rng)


def run_trial(entry: SpecEntry, options: RunOptions, detector: Detector) -> TrialRecord:
    """Run one batch entry; never raises (a failure is an ``error`` record)."""
    t0 = time.perf_counter()
    lines: list[str] = []
    heard, timings = Heard(), {}
    frame_path = options.out / "frames" / f"{entry.id}.png"
    frame_path.unlink(missing_ok=True)  # a retried trial's old frame
    try:
        if entry.spec is None:
            raise SpecError(entry.error)
        spec = entry.spec
        if spec.voice is not None:
            t = time.perf_counter()
            audio, rate = spoken_audio(spec)
            timings["tts"] = round(time.perf_counter() - t, 4)
            lines.append(f"voice {spec.voice}: {spec.text!r}"
                         + (f" at {spec.snr_db:g} dB SNR" if spec.snr_db is not None else ""))
            heard = hear(audio, rate, options.stt, options.vosk_model, phrases(),
                         said=spec.text, report=lines.append,
                         vocab=getattr(detector, "vocab", None))
        with DemoSession(spec.scene_config(), spec.seed, report=lines.append,
                         nudge_top=options.nudge_top) as session:
            frame = session.capture()
            record = session.serve(spec.text, detector, target=spec.target, heard=heard)
        save_frame(frame_path, frame.rgb, record)
    except Exception as e:  # noqa: BLE001 - one trial never takes the batch down
        message = str(e) if isinstance(e, SpecError) else f"{type(e).__name__}: {e}"
        lines.append(f"error: {message}")
        record = error_record(entry, message, heard, tool=detector.name)
    timings["trial"] = round(time.perf_counter() - t0, 4)
    _write_log(options.out / "logs" / f"{entry.id}.log", entry, lines)
    extras: dict[str, Any] = {
        "trial_id": entry.id, "index": entry.index,
        "experiment": entry.spec.experiment if entry.spec else None,
        "voice": entry.spec.voice if entry.spec else None,
        "snr_db": entry.spec.snr_db if entry.spec else None, "stt": heard.engine,
        "frame": str(frame_path.relative_to(options.out)) if frame_path.is_file() else None,
        "nudge_top": options.nudge_top}
    if entry.spec is None:
        extras["bad_spec"] = True
    if isinstance(detector, CGNetDetector):
        extras["checkpoint"] = str(detector.checkpoint or "shipped")
        extras.update(detector.settings)
    if isinstance(detector, BaselineDetector):
        extras["checkpoint"] = detector.weights
    return with_extras(record, extras, timings)


def with_extras(record: TrialRecord, extras: dict[str, Any],
                timings: dict[str, float]) -> TrialRecord:
    """``record`` with batch keys added and ``timings`` merged into its own."""
    d = record.to_dict()
    d.update(extras)
    d["timings"] = {**d.get("timings", {}), **timings}
    return TrialRecord.from_dict(d)


def _write_log(path: Path, entry: SpecEntry, lines: Sequence[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    head = entry.spec.to_json() if entry.spec else f"bad spec: {entry.error}"
    path.write_text("\n".join([f"trial {entry.id} (index {entry.index}): {head}", *lines]) + "\n")


# ---------------------------------------------------------------- workers
_WORKER: dict[str, Any] = {}


def _init_worker(options: RunOptions) -> None:
    # Ctrl-C and SIGTERM reach the whole process group: the batch process decides (it
    # stops the pool and writes no record for the trials it stopped)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _WORKER["options"] = options
    _WORKER["detector"] = make_detector(options)


def _run_in_worker(entry: SpecEntry) -> TrialRecord:
    return run_trial(entry, _WORKER["options"], _WORKER["detector"])


# ---------------------------------------------------------------- the batch
def prepare(out: Path, lines: Sequence[str], source: str,
            meshes: Mapping[str, MeshObject] | None = None) -> list[SpecEntry]:
    """The batch's entries (``meshes``: its mesh objects by name); writes
    ``out/spec.jsonl``. Refuses a DIR whose records belong to another batch (its
    spec.jsonl is not the start of this one)."""
    lines = [line.rstrip("\n") for line in lines if line.strip()]
    out.mkdir(parents=True, exist_ok=True)
    spec_path = out / SPEC
    if spec_path.is_file() and read_records(out / RECORDS):
        old = [line for line in spec_path.read_text().splitlines() if line.strip()]
        if lines[:len(old)] != old:
            first = next((i for i, (a, b) in enumerate(zip(old, lines, strict=False)) if a != b),
                         min(len(old), len(lines)))
            raise SpecError(f"{out} holds the records of another batch: its {SPEC} differs "
                            f"from this batch at line {first + 1}; use a new --out (or the "
                            f"same --experiment and --seed to resume)")
    spec_path.write_text("".join(f"{line}\n" for line in lines))
    return parse_lines(lines, source, meshes)


def pending(entries: Sequence[SpecEntry], out: Path, retry_errors: bool = False
            ) -> list[SpecEntry]:
    """The entries without a record in ``out/trials.jsonl`` (or with an ``error`` one,
    when ``retry_errors``)."""
    done = {r.get("trial_id") for r in read_records(out / RECORDS)
            if not (retry_errors and r.get("outcome") == "error")}
    return [e for e in entries if e.id not in done]


class Terminated(KeyboardInterrupt):
    """SIGTERM during a batch, raised as Ctrl-C is: the batch stops between records, the
    same way, and resumes when run again."""


_STOP = {"writing": False, "asked": False}  # a record being written; SIGTERM meanwhile


def _on_sigterm(signum: int, frame: object) -> None:
    if _STOP["writing"]:  # never tear a record: stop once it is written
        _STOP["asked"] = True
        return
    raise Terminated


@contextlib.contextmanager
def stop_on_sigterm() -> Iterator[None]:
    """SIGTERM raises ``Terminated`` in the main thread (between records) while inside;
    the handler before is put back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)
        _STOP["asked"] = False


def append_record(path: Path, record: TrialRecord) -> None:
    """One JSON line at the end of ``path``, flushed to disk before returning (a SIGTERM
    meanwhile takes effect after). A line torn by a kill (no newline at the end) is
    closed first, so it spoils only itself."""
    path.parent.mkdir(parents=True, exist_ok=True)
    _STOP["writing"] = True
    try:
        with path.open("ab+") as f:
            end = f.seek(0, os.SEEK_END)
            torn = False
            if end:
                f.seek(end - 1)
                torn = f.read(1) != b"\n"
            f.write((("\n" if torn else "") + record.to_json() + "\n").encode())
            f.flush()
            os.fsync(f.fileno())
    finally:
        _STOP["writing"] = False
    if _STOP["asked"]:
        _STOP["asked"] = False
        raise Terminated


def repair_journal(path: Path) -> list[int]:
    """Drop the lines of ``path`` (a batch's ``trials.jsonl``) that are not a JSON record,
    as a batch killed mid-write leaves its last one; their trials have no record, so they
    run again. The file is rewritten whole (atomically) only when a line is dropped. The
    numbers (from 1) of the lines dropped."""
    if not path.is_file():
        return []
    lines = path.read_bytes().splitlines(keepends=True)
    keep, dropped = [], []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            ok = isinstance(json.loads(line), dict)
        except ValueError:  # JSONDecodeError, UnicodeDecodeError
            ok = False
        if ok:
            keep.append(line if line.endswith(b"\n") else line + b"\n")
        else:
            dropped.append(n)
    if dropped:
        tmp = path.with_name(f".{path.name}.tmp")
        with tmp.open("wb") as f:
            f.write(b"".join(keep))
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(path)
    return dropped


def run_batch(entries: Sequence[SpecEntry], options: RunOptions, workers: int = 1,
              limit: int | None = None, retry_errors: bool = False,
              progress: bool = True, ray_address: str | None = None,
              ray_workers: int | None = None) -> list[TrialRecord]:
    """Run the batch's first ``limit`` entries (all when None) that have no record yet,
    appending each record to ``options.out/trials.jsonl`` as it ends (in completion
    order with ``workers`` > 1 or on Ray); the records of this run. ``ray_address``
    (``cgnet.cluster.LOCAL`` for a local Ray) runs them on Ray workers instead, as many
    as ``ray_workers`` (default: the cluster's CPUs)."""
    chosen = list(entries[:limit] if limit is not None else entries)
    path = options.out / RECORDS
    dropped = repair_journal(path)
    if dropped:
        which = ", ".join(map(str, dropped))
        print(f"{path}: dropped line{'s' if len(dropped) > 1 else ''} {which}, not a whole "
              "record (a batch killed while writing it); its trial runs again",
              file=sys.stderr)
    todo = pending(chosen, options.out, retry_errors)
    records: list[TrialRecord] = []
    outcomes: Counter[str] = Counter()
    bar = tqdm(total=len(chosen), initial=len(chosen) - len(todo), unit="trial",
               disable=not progress, dynamic_ncols=True)

    def done(record: TrialRecord) -> None:
        append_record(path, record)
        records.append(record)
        outcomes[record.outcome] += 1
        bar.set_postfix_str(", ".join(f"{k} {outcomes[k]}" for k in OUTCOMES if outcomes[k]))
        bar.update()

    try:
        if not todo:
            return records
        if any(e.spec is not None and e.spec.voice is not None for e in todo):
            transcriber(options.stt, options.vosk_model, phrases())  # fail early, not per trial
        detector = make_detector(options)  # also checks the weights before any trial runs
        if ray_address is not None:
            _run_on_ray(todo, options, ray_address, ray_workers, detector.name, done)
        elif workers <= 1:
            for entry in todo:
                done(run_trial(entry, options, detector))
        else:
            _run_parallel(todo, options, workers, detector.name, done)
    finally:
        bar.close()
    return records


def _run_parallel(todo: Sequence[SpecEntry], options: RunOptions, workers: int, tool: str,
                  done: Any) -> None:
    context = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                initializer=_init_worker, initargs=(options,)) as pool:
        futures = {pool.submit(_run_in_worker, e): e for e in todo}
        try:
            for future in cf.as_completed(futures):
                try:
                    record = future.result()
                except Exception as e:  # noqa: BLE001 - a worker that died mid-trial
                    record = with_extras(
                        error_record(futures[future], f"{type(e).__name__}: {e}", tool=tool),
                        {"trial_id": futures[future].id, "index": futures[future].index}, {})
                done(record)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            # the workers ignore SIGINT and SIGTERM: stop their trials now (no record is
            # written for them, so they run again on resume)
            for process in list((getattr(pool, "_processes", None) or {}).values()):
                process.kill()
            raise


class RayTrials:
    """A Ray worker's trials (``cgnet.cluster.map_actors``): its detector, loaded once,
    and a scratch directory of its own; each trial returns its record and the bytes of
    the files it wrote (frame, log), which the driver writes into the batch's DIR."""

    def __init__(self, options: RunOptions) -> None:
        import tempfile

        self.scratch = Path(tempfile.mkdtemp(prefix="trials-"))
        self.options = dataclasses.replace(options, out=self.scratch, threads=1)
        self.detector = make_detector(self.options)

    def run(self, entry: SpecEntry) -> tuple[dict, dict[str, bytes]]:
        record = run_trial(entry, self.options, self.detector)
        files = {}
        for rel in (f"frames/{entry.id}.png", f"logs/{entry.id}.log"):
            path = self.scratch / rel
            if path.is_file():
                files[rel] = path.read_bytes()
                path.unlink()
        return record.to_dict(), files


def _run_on_ray(todo: Sequence[SpecEntry], options: RunOptions, address: str,
                workers: int | None, tool: str, done: Any) -> None:
    ray = start_ray(address)
    actors = workers or cluster_cpus(ray)
    remote_options = options
    if options.checkpoint is not None:  # a worker's working directory is not ours
        remote_options = dataclasses.replace(
            options, checkpoint=remote_path(options.checkpoint, address))
    make = functools.partial(RayTrials, remote_options)
    for entry, result, error in map_actors(ray, make, "run", todo, actors):
        if error is not None:
            done(with_extras(error_record(entry, f"{type(error).__name__}: {error}",
                                          tool=tool),
                             {"trial_id": entry.id, "index": entry.index}, {}))
            continue
        record, files = result
        write_files(options.out, files)
        if options.checkpoint is not None:
            record["checkpoint"] = str(options.checkpoint)
        done(TrialRecord.from_dict(record))


# ---------------------------------------------------------------- CLI
def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m demo.trials",
                                description=__doc__.split("\n")[0])
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--experiment", choices=list(EXPERIMENTS),
                      help="one of the paper's experiments, generated from --seed")
    what.add_argument("--spec", type=cli.input_file, help="a JSONL file of spec lines")
    what.add_argument("--summarize", type=Path, metavar="DIR",
                      help="only rewrite DIR/summary.md from DIR/trials.jsonl")
    what.add_argument("--compare", type=Path, nargs="+", metavar="DIR",
                      help="batches of the same experiments run with different detectors: "
                           "write the paper's tables with a column group per detector "
                           "(Cascade Obj / Grp / Exe, Obj-Gr, CGNet) to --out/comparison.md")
    p.add_argument("--out", type=cli.output_dir,
                   help="the batch's directory (records, frames, summary)")
    p.add_argument("--seed", type=cli.seed, default=0,
                   help="seed of the experiment's specs (>= 0)")
    p.add_argument("--detector", choices=DETECTORS, default="cgnet")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="CGNet weights (default: the shipped ones)")
    add_inference_options(p, shape=True)
    p.add_argument("--workers", type=cli.positive, default=None,
                   help="trials in parallel processes (>= 1; default 1), or with --ray the "
                        "Ray workers (default: the cluster's CPUs)")
    p.add_argument("--ray", nargs="?", const=LOCAL, default=None, metavar="ADDRESS",
                   help="run the trials as Ray tasks: on the Ray cluster at ADDRESS, or a "
                        "local Ray when no address is given (pip install -e '.[ray]')")
    p.add_argument("--stt", choices=STT_ENGINES, default="auto", help="speech recogniser")
    p.add_argument("--vosk-model", default=None, help="vosk model directory")
    p.add_argument("--limit", type=cli.count, default=None,
                   help="only the batch's first K trials")
    p.add_argument("--nudge-top", type=cli.count, default=NUDGE_TOP, metavar="K",
                   help="when no ranked grasp comes down clear, search nudges of the first K "
                        f"(default {NUDGE_TOP}; 0: execute the first as it is)")
    cli.add_object_dirs(p)
    p.add_argument("--retry-errors", action="store_true",
                   help="rerun the trials whose record is an error")
    args = p.parse_args(argv)
    if args.summarize is None and args.out is None:
        p.error("--out DIR is needed with --experiment, --spec or --compare")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Exit status: 0 when every trial of the batch has a record that is not an error, 1
    when some errored (the summary lists them), 2 for bad input (before any trial), 130
    after Ctrl-C and 143 after SIGTERM (the records so far kept: run the same command
    again to resume)."""
    args = parse_args(argv)
    try:
        with stop_on_sigterm():
            check_inference_options(args)
            return _main(args)
    except KeyboardInterrupt as e:
        why = "terminated (SIGTERM)" if isinstance(e, Terminated) else "interrupted"
        kept = ""
        if args.out is not None and (args.out / RECORDS).is_file():
            kept = (f"; {len(read_records(args.out / RECORDS))} trial record(s) kept in "
                    f"{args.out / RECORDS}")
        print(f"{why}{kept}: run the same command again to resume", file=sys.stderr)
        return 143 if isinstance(e, Terminated) else 130
    except Exception as e:  # bad input, missing weights or recogniser: a message
        if isinstance(e, (SpecError, OSError, *cli.user_errors())):
            print(f"error: {e}", file=sys.stderr)
            return 2
        raise


def _main(args: argparse.Namespace) -> int:
    if args.summarize is not None:
        if not (args.summarize / RECORDS).is_file():
            raise SpecError(f"no {RECORDS} in {args.summarize}")
        print(write_summary(args.summarize))
        return 0
    if args.compare is not None:
        missing = [str(d) for d in args.compare if not (d / RECORDS).is_file()]
        if missing:
            raise SpecError(f"no {RECORDS} in {', '.join(missing)}")
        text = comparison([read_records(d / RECORDS) for d in args.compare])
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "comparison.md").write_text(text)
        print(text, end="")
        return 0
    if args.experiment is not None:
        lines = spec_lines(EXPERIMENTS[args.experiment](args.seed))
        source = f"{args.experiment} (seed {args.seed})"
    else:
        lines = args.spec.read_text().splitlines()
        source = str(args.spec)
    meshes = {m.name: m for m in cli.load_objects(args.object_dir)}  # labelled once, here
    if args.detector == "cgnet" and meshes:  # and their looks learned once, here
        from objects.views import Registry

        Registry(list(meshes.values()), report=print)
    entries = prepare(args.out, lines, source, meshes)
    for entry in entries:
        if entry.error:
            print(f"error: {entry.error} (recorded as an error trial)", file=sys.stderr)
    if args.detector in ROBOT_BASELINES and (args.checkpoint is not None or any(
            v is not None for v in inference_options(args).values())):
        raise SpecError(f"--checkpoint and the inference and shape options are CGNet's; "
                        f"--detector {args.detector} runs the shipped baselines' networks")
    options = RunOptions(out=args.out, detector=args.detector, checkpoint=args.checkpoint,
                         stt=args.stt, vosk_model=args.vosk_model,
                         threads=max(1, (os.cpu_count() or 2) // (args.workers or 1)),
                         nudge_top=args.nudge_top, settings=inference_options(args),
                         registered=tuple(meshes.values()))
    records = run_batch(entries, options, args.workers or 1, args.limit, args.retry_errors,
                        ray_address=args.ray, ray_workers=args.workers)
    summary = write_summary(args.out)
    errors = sum(r.outcome == "error" for r in records)
    print(f"{len(records)} trial(s) run ({errors} error(s)); records in "
          f"{args.out / RECORDS}; summary in {summary}")
    chosen = {e.id for e in (entries[:args.limit] if args.limit is not None else entries)}
    errored = [r for r in read_records(args.out / RECORDS)
               if r.get("trial_id") in chosen and r.get("outcome") == "error"]
    if errored:
        print(f"error: {len(errored)} of the batch's {len(chosen)} trial(s) errored (the "
              f"summary lists them, {args.out / 'logs'} has their logs); fix the cause and "
              "rerun them with the same command and --retry-errors", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
