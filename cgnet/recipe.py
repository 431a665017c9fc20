"""Rebuild the shipped weights from nothing: the data sets, the training stages, the shape
check and the shipping step of a recipe file, one command each, in order.

    python -m cgnet.recipe [--recipe cgnet/recipe.json] [--work runs/weights] [--mini]
                           [--dry-run] [--install] [--install-dir cgnet/weights]
                           [--report-every SECONDS]

``make weights`` runs it with the committed recipe (``cgnet/recipe.json``). A recipe
holds four lists of stages, run in this order: ``data`` (each a ``python -m
cgnet.data.generate`` argument list), ``train`` (``python -m cgnet.train``), ``shape``
(``python -m cgnet.shape``) and ``ship`` (``python -m cgnet.ship``); a stage is
``{"name", "args", "history"}``. In an argument ``{NAME}`` is the output of the stage
NAME (a data set or run directory, a weights file), ``{out}`` the stage's own and
``{work}`` the work directory. Outputs: ``data/NAME/``, ``train/NAME/``,
``shape/NAME.pt``, ``ship/NAME.pt`` (with ``ship/NAME.json``, the figures cgnet.ship
writes) under the work directory; every command's output goes to ``logs/NAME.log``.
Each stage runs as a subprocess (``sys.executable -m MODULE ARGS...``, an argument list,
never a shell string) from the repository root.

Resumable: a stage is complete when it exited 0, its outputs exist, and it was made by
the same arguments from the same inputs (its record in ``.recipe/NAME.json`` holds the
arguments and the digest of every stage it read; a stage that is run again and comes
out different makes the stages after it that read it run again). Complete stages are
skipped. A stopped stage starts again where it can: a data set is finished by the
generator (its journal), a training run is given ``--resume`` when its ``last.pt`` is
there (the same data order, augmentation and random state as an unstopped run); a stage
whose leftover output came from other arguments or inputs starts over.

Progress: a line per stage (what it makes, the estimate, the time elapsed and the
estimated time left in all), and every ``--report-every`` seconds (default 600) the
step or scene a long stage has reached. The estimates come from the recipe's ``speed``
(measured on the project's 2-core machine) and are rescaled by each finished stage's
measured time. ``--dry-run`` prints the commands and the estimates and runs nothing.

``--mini`` is the same recipe in miniature (the recipe's ``mini`` section: per module,
options that replace or are added to every stage's, e.g. 2 scenes a data set, 2 steps a
training stage) into its own work directory; the tests run it end to end, so the recipe
cannot rot. ``--install`` copies what the recipe's ``install`` stages wrote over
``--install-dir`` (default ``cgnet/weights/``) once every stage is complete; nothing is
installed without it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from cgnet.data.records import read_jsonl, write_atomic

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_RECIPE = Path(__file__).with_name("recipe.json")
DEFAULT_INSTALL = Path(__file__).with_name("weights")
RECORDS = ".recipe"
PLACEHOLDER = re.compile(r"\{([A-Za-z0-9_]+)\}")

Launch = Callable[[list[str], Path, Callable[[], None], float], int]


class RecipeError(ValueError):
    """A recipe file that cannot be run (the message names the stage and what is wrong)."""


@dataclass(frozen=True)
class Kind:
    """How the recipe runs one module: where a stage's output goes (a directory or a
    ``.pt`` file), which of its files must exist once it is done, and which are hashed
    for the stages that read it."""

    section: str
    module: str
    is_dir: bool
    outputs: tuple[str, ...]  # relative to a directory output; suffixes of a file output
    digest: tuple[str, ...]


KINDS = (Kind("data", "cgnet.data.generate", True, ("index.jsonl", "meta.json", "vocab.json"),
              ("index.jsonl", "meta.json")),
         Kind("train", "cgnet.train", True, ("last.pt", "model.pt"), ("last.pt",)),
         Kind("shape", "cgnet.shape", False, (".pt",), (".pt",)),
         Kind("ship", "cgnet.ship", False, (".pt", ".json"), (".pt",)))
BY_SECTION = {k.section: k for k in KINDS}


@dataclass(frozen=True)
class Stage:
    """One command of the recipe: ``args`` with the placeholders filled in."""

    name: str
    kind: Kind
    args: tuple[str, ...]
    out: Path
    inputs: tuple[str, ...]  # names of the stages it reads
    history: str = ""

    @property
    def argv(self) -> list[str]:
        return [sys.executable, "-m", self.kind.module, *self.args]

    def output_files(self) -> list[Path]:
        if self.kind.is_dir:
            return [self.out / f for f in self.kind.outputs]
        return [self.out.with_suffix(s) for s in self.kind.outputs]

    def digest_files(self) -> list[Path]:
        if self.kind.is_dir:
            return [self.out / f for f in self.kind.digest]
        return [self.out.with_suffix(s) for s in self.kind.digest]

    def option(self, name: str, default: str | None = None) -> str | None:
        """The value of ``name`` in the arguments (the last one given), else ``default``."""
        value = default
        for a, b in zip(self.args, self.args[1:], strict=False):
            if a == name:
                value = b
        return value


@dataclass
class Recipe:
    """A loaded recipe: its stages in run order, its notes, speeds and install list."""

    stages: list[Stage]
    speed: dict[str, float]
    install: list[str]
    work: Path
    notes: list[str] = field(default_factory=list)


def with_options(args: Sequence[str], changes: dict[str, str | None]) -> list[str]:
    """``args`` with each option of ``changes`` set: its value replaced where it is given
    (every time it is given), else the option and its value added; a None value is a flag
    (added where it is missing)."""
    out = list(args)
    for opt, value in changes.items():
        if value is None:
            if opt not in out:
                out.append(opt)
            continue
        where = [i for i, a in enumerate(out[:-1]) if a == opt]
        for i in where:
            out[i + 1] = str(value)
        if not where:
            out += [opt, str(value)]
    return out


def load_recipe(path: str | Path, work: str | Path | None = None, mini: bool = False
                ) -> Recipe:
    """The recipe in ``path`` with its placeholders resolved under ``work`` (default the
    recipe's ``work``, or ``mini.work`` with ``mini``); ``mini`` applies the ``mini``
    section's options to every stage."""
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise RecipeError(f"recipe {path}: {e}") from e
    mini_part = raw.get("mini", {}) if mini else {}
    if mini and not mini_part:
        raise RecipeError(f"recipe {path} has no 'mini' section for --mini")
    if work is None:
        work = mini_part.get("work") or raw.get("work") or "runs/weights"
    work = Path(work).resolve()
    entries: list[tuple[Kind, dict]] = []
    for section in raw:
        if section not in BY_SECTION and section not in ("notes", "work", "speed", "mini",
                                                         "install", "history"):
            raise RecipeError(f"recipe {path}: unknown section {section!r}; sections are "
                              f"{', '.join(BY_SECTION)} and notes, work, speed, mini, "
                              "install, history")
    for kind in KINDS:
        for entry in raw.get(kind.section, []):
            entries.append((kind, entry))
    outs: dict[str, Path] = {}
    for kind, entry in entries:
        name = entry.get("name", "")
        if not re.fullmatch(r"[A-Za-z0-9_]+", name) or name in ("out", "work"):
            raise RecipeError(f"recipe {path}: stage name {name!r} (letters, digits, _; "
                              "not 'out' or 'work')")
        if name in outs:
            raise RecipeError(f"recipe {path}: two stages named {name!r}")
        outs[name] = work / kind.section / (name if kind.is_dir else f"{name}.pt")
    stages = []
    for kind, entry in entries:
        name = entry["name"]
        args = entry.get("args", [])
        if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
            raise RecipeError(f"recipe {path}: stage {name}: args must be a list of strings")
        if mini:
            args = with_options(args, mini_part.get(kind.module, {}))
        done = {s.name for s in stages}
        inputs: list[str] = []

        def fill(m: re.Match, name: str = name, done: set[str] = done,
                 inputs: list[str] = inputs) -> str:
            key = m.group(1)
            if key == "out":
                return str(outs[name])
            if key == "work":
                return str(work)
            if key not in done:
                raise RecipeError(f"recipe {path}: stage {name} reads {{{key}}}, which is not "
                                  "an earlier stage")
            if key not in inputs:
                inputs.append(key)
            return str(outs[key])

        filled = tuple(PLACEHOLDER.sub(fill, a) for a in args)
        stages.append(Stage(name, kind, filled, outs[name], tuple(inputs),
                            entry.get("history", "")))
    install = list(raw.get("install", []))
    files = {s.name for s in stages if not s.kind.is_dir}
    for name in install:
        if name not in files:
            raise RecipeError(f"recipe {path}: install names {name!r}, not a shape or ship "
                              "stage (a weights file)")
    notes = raw.get("notes", [])
    return Recipe(stages, {k: float(v) for k, v in raw.get("speed", {}).items()}, install,
                  work, [notes] if isinstance(notes, str) else list(notes))


def sha256_files(paths: Sequence[Path]) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode() + b"\0")
        with p.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def estimate_s(stage: Stage, speed: dict[str, float]) -> float:
    """Seconds ``stage`` should take on the machine ``speed`` was measured on."""
    if stage.kind.section == "data":
        scenes = int(stage.option("--scenes", "4800"))
        stacked = float(stage.option("--stacked-share", "0.4")) >= 1.0
        rate = speed.get("generate_stacked_scenes_per_s" if stacked
                         else "generate_scenes_per_s", 5.0)
        workers = int(stage.option("--workers", "1"))
        return scenes / rate * 2 / max(1, min(2, workers)) + speed.get("start_s", 5)
    if stage.kind.section == "train":
        steps = int(stage.option("--steps", "20000"))
        every = int(stage.option("--val-every", "1000"))
        samples = int(stage.option("--val-samples", "300"))
        val = (steps // max(1, every) + 1) * samples / speed.get("eval_samples_per_s", 20)
        return steps / speed.get("train_steps_per_s", 3.0) + val + speed.get("start_s", 5)
    if stage.kind.section == "shape":
        return (int(stage.option("--epochs", "12")) * speed.get("shape_epoch_s", 60)
                + speed.get("shape_extra_s", 60))
    return speed.get("ship_s", 300)


def clock(seconds: float) -> str:
    """``1 h 04 min``, ``12 min 5 s``, ``7 s``."""
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60} s"
    return f"{s} s"


def what(stage: Stage) -> str:
    """What a stage makes, in a few words, for the progress line."""
    if stage.kind.section == "data":
        split = stage.option("--split", "both")
        return f"{int(stage.option('--scenes', '4800')):,} scenes ({split})"
    if stage.kind.section == "train":
        init = " from " + Path(stage.option("--init", "")).parent.name if stage.option(
            "--init") else " from scratch"
        return f"{int(stage.option('--steps', '20000')):,} steps{init}"
    if stage.kind.section == "shape":
        return f"{stage.option('--epochs', '12')} epochs"
    return f"{Path(stage.option('--checkpoint', '?')).parent.name} -> {stage.out.name}"


def reached(stage: Stage) -> str | None:
    """How far a running stage is, read from its files (a training run's log, a data
    set's journal), or None."""
    try:
        if stage.kind.section == "train":
            recs = [r for r in read_jsonl(stage.out / "log.jsonl") if "steps_per_s" in r]
            if recs:
                r = recs[-1]
                steps = int(stage.option("--steps", "20000"))
                left = (steps - r["step"]) / max(1e-9, r["steps_per_s"])
                return (f"step {r['step']:,}/{steps:,}, {r['steps_per_s']:.2f} steps/s, "
                        f"~{clock(left)} left in the stage")
        if stage.kind.section == "data":
            n = sum(1 for _ in (stage.out / "journal.jsonl").open())
            return f"{n:,} of {int(stage.option('--scenes', '4800')):,} scenes"
    except (OSError, ValueError, KeyError):
        return None
    return None


def run_subprocess(argv: list[str], log: Path, tick: Callable[[], None],
                   every: float) -> int:
    """Run ``argv`` (a list, no shell) from the repository root, its output appended to
    ``log``; ``tick`` is called every ``every`` seconds while it runs. A Ctrl-C stops the
    child as well."""
    with log.open("a") as out:
        out.write(f"$ {shlex.join(argv)}\n")
        out.flush()
        child = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT)
        try:
            while True:
                try:
                    return child.wait(timeout=every)
                except subprocess.TimeoutExpired:
                    tick()
        except BaseException:
            child.terminate()
            try:
                child.wait(timeout=30)
            except subprocess.TimeoutExpired:
                child.kill()
            raise


class Runner:
    """Runs a recipe's stages in order into its work directory (module docstring)."""

    def __init__(self, recipe: Recipe, launch: Launch = run_subprocess,
                 report_every: float = 600.0,
                 echo: Callable[[str], None] = lambda s: print(s, flush=True)) -> None:
        self.recipe, self.launch, self.report_every, self.echo = (recipe, launch,
                                                                  report_every, echo)
        self.records = recipe.work / RECORDS
        self.speedup: dict[str, float] = {}  # measured / estimated, per section

    def record(self, stage: Stage, started: bool = False) -> dict | None:
        path = self.records / f"{stage.name}{'.started' if started else ''}.json"
        try:
            return json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            return None

    def _write(self, stage: Stage, payload: dict, started: bool = False) -> None:
        self.records.mkdir(parents=True, exist_ok=True)
        path = self.records / f"{stage.name}{'.started' if started else ''}.json"
        write_atomic(path, (json.dumps(payload, indent=1) + "\n").encode())

    def made_by(self, stage: Stage) -> dict:
        """What a stage's record must say for its output to count: its arguments and
        the digests of the stages it reads (None for one not complete)."""
        inputs = {}
        for name in stage.inputs:
            rec = self.record(next(s for s in self.recipe.stages if s.name == name))
            inputs[name] = None if rec is None else rec.get("digest")
        return {"args": list(stage.args), "inputs": inputs}

    def complete(self, stage: Stage) -> bool:
        """Exited 0 with these arguments from these inputs, and its outputs are there."""
        rec = self.record(stage)
        if rec is None or not all(p.exists() for p in stage.output_files()):
            return False
        made = self.made_by(stage)
        return rec.get("args") == made["args"] and rec.get("inputs") == made["inputs"]

    def estimate(self, stage: Stage) -> float:
        return estimate_s(stage, self.recipe.speed) * self.speedup.get(stage.kind.section, 1.0)

    def plan(self) -> list[tuple[Stage, bool]]:
        """(stage, complete now) in run order; a stage after one that will run and that
        reads it counts as not complete."""
        out: list[tuple[Stage, bool]] = []
        rerun: set[str] = set()
        for s in self.recipe.stages:
            done = self.complete(s) and not rerun.intersection(s.inputs)
            if not done:
                rerun.add(s.name)
            out.append((s, done))
        return out

    def dry_run(self) -> float:
        """Print every stage's command and estimate; the estimated seconds left."""
        left = 0.0
        for i, (s, done) in enumerate(self.plan(), 1):
            est = 0.0 if done else self.estimate(s)
            left += est
            state = "complete" if done else f"est {clock(est)}"
            self.echo(f"[{i:2d}/{len(self.recipe.stages)}] {s.kind.section} {s.name}: "
                      f"{what(s)}; {state}\n    {shlex.join(s.argv)}")
        self.echo(f"estimated time left: {clock(left)} (speeds measured on the project's "
                  "2-core machine; the recipe's 'speed')")
        return left

    def prepare(self, stage: Stage) -> list[str]:
        """The arguments to run ``stage`` with now: a leftover output of other arguments
        or inputs removed (a data set is left to the generator, which finishes or refuses
        it), ``--resume`` for a training run stopped after a checkpoint."""
        made = self.made_by(stage)
        began = self.record(stage, started=True)
        same = began is not None and {k: began.get(k) for k in made} == made
        args = list(stage.args)
        if not same and stage.kind.section != "data" and stage.out.exists():
            self.echo(f"    {stage.name}: its leftover output came from other arguments or "
                      "inputs; starting it over")
            for p in [stage.out] if stage.kind.is_dir else stage.output_files():
                if p.is_dir():
                    shutil.rmtree(p)
                elif p.exists():
                    p.unlink()
        elif same and stage.kind.section == "train" and (stage.out / "last.pt").exists():
            args.append("--resume")
            self.echo(f"    {stage.name}: resuming from its last.pt")
        if not stage.kind.is_dir:  # a weights file: its module writes no directory
            stage.out.parent.mkdir(parents=True, exist_ok=True)
        self._write(stage, made, started=True)
        return args

    def run(self) -> int:
        """Run every stage that is not complete; 0 when all are, 1 when one failed."""
        stages = self.recipe.stages
        n = len(stages)
        todo = [s for s, done in self.plan() if not done]
        self.echo(f"recipe: {n} stages into {self.recipe.work}, {len(todo)} to run, "
                  f"estimated {clock(sum(map(self.estimate, todo)))}")
        t0 = time.perf_counter()
        logs = self.recipe.work / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        for i, stage in enumerate(stages, 1):
            head = f"[{i:2d}/{n}] {stage.kind.section} {stage.name}"
            if self.complete(stage):
                self.echo(f"{head}: complete, skipped")
                continue
            est = self.estimate(stage)
            left = sum(self.estimate(s) for s, done in self.plan()[i - 1:] if not done)
            self.echo(f"{head}: {what(stage)}; est {clock(est)} | elapsed "
                      f"{clock(time.perf_counter() - t0)}, est left {clock(left)}")
            args = self.prepare(stage)
            log = logs / f"{stage.name}.log"
            begun = time.perf_counter()

            def tick(stage: Stage = stage, begun: float = begun) -> None:
                where = reached(stage)
                self.echo(f"    {stage.name}: {clock(time.perf_counter() - begun)} in"
                          + (f", {where}" if where else ""))

            argv = [sys.executable, "-m", stage.kind.module, *args]
            rc = self.launch(argv, log, tick, self.report_every)
            took = time.perf_counter() - begun
            missing = [str(p) for p in stage.output_files() if not p.exists()]
            if rc != 0 or missing:
                why = f"exit {rc}" if rc != 0 else f"no {', '.join(missing)}"
                self.echo(f"{head}: FAILED ({why}) after {clock(took)}; the last lines of "
                          f"{log}:")
                try:
                    tail = log.read_text(errors="replace").splitlines()[-20:]
                except OSError:
                    tail = []
                for line in tail:
                    self.echo(f"    {line}")
                return 1
            self._write(stage, {**self.made_by(stage),
                                "digest": sha256_files(stage.digest_files()),
                                "seconds": round(took, 1)})
            (self.records / f"{stage.name}.started.json").unlink(missing_ok=True)
            if est > 0 and took > 30:  # rescale this kind's later estimates
                self.speedup[stage.kind.section] = took / estimate_s(stage, self.recipe.speed)
            self.echo(f"{head}: done in {clock(took)}")
        self.echo(f"recipe: every stage complete ({clock(time.perf_counter() - t0)} this "
                  "run)")
        return 0

    def install(self, into: Path) -> list[Path]:
        """Copy the install stages' files into ``into`` (every stage must be complete)."""
        pending = [s.name for s, done in self.plan() if not done]
        if pending:
            raise RecipeError(f"not installing: stages {', '.join(pending)} are not complete")
        into.mkdir(parents=True, exist_ok=True)
        copied = []
        for name in self.recipe.install:
            stage = next(s for s in self.recipe.stages if s.name == name)
            for src in stage.output_files():
                dst = into / src.name
                write_atomic(dst, src.read_bytes())
                copied.append(dst)
        return copied


def main(argv: Sequence[str] | None = None, launch: Launch = run_subprocess) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--recipe", type=Path, default=DEFAULT_RECIPE, help="recipe JSON file")
    p.add_argument("--work", type=Path, default=None,
                   help="work directory (default: the recipe's 'work', runs/weights; with "
                        "--mini its mini 'work')")
    p.add_argument("--mini", action="store_true",
                   help="the recipe in miniature (its 'mini' section; the tests run it)")
    p.add_argument("--dry-run", action="store_true",
                   help="print the commands and estimates, run nothing")
    p.add_argument("--install", action="store_true",
                   help="when every stage is complete, copy the shipped files into "
                        "--install-dir")
    p.add_argument("--install-dir", type=Path, default=DEFAULT_INSTALL,
                   help=f"where --install copies to (default {DEFAULT_INSTALL})")
    p.add_argument("--report-every", type=float, default=600.0,
                   help="seconds between the progress lines of a running stage (default 600)")
    args = p.parse_args(argv)
    try:
        recipe = load_recipe(args.recipe, args.work, args.mini)
    except RecipeError as e:
        print(f"cgnet.recipe: {e}", file=sys.stderr)
        return 2
    runner = Runner(recipe, launch, args.report_every)
    if args.dry_run:
        runner.dry_run()
        return 0
    try:
        rc = runner.run()
    except KeyboardInterrupt:
        print("cgnet.recipe: stopped; run it again to go on from here", file=sys.stderr)
        return 130
    if rc != 0:
        return rc
    if args.install:
        try:
            for path in runner.install(args.install_dir):
                print(f"installed {path}")
        except RecipeError as e:
            print(f"cgnet.recipe: {e}", file=sys.stderr)
            return 2
    else:
        files = [f for n in recipe.install
                 for f in next(s for s in recipe.stages if s.name == n).output_files()]
        print("built " + ", ".join(str(f) for f in files) + "; --install copies them to "
              f"{args.install_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
