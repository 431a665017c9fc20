"""Any benchmark on the old code and the new in one run: the two JSON reports side by side.

    python -m benchmarks.against REV [--sequential] -- MODULE [ARGS...]
    e.g. python -m benchmarks.against 17a65ed -- benchmarks.oracle_success --seeds 30

Runs ``python -m MODULE ARGS...`` in a ``git worktree`` of ``REV`` (the old code) and in
this tree (the new), at the same time (one process each: on a 2-core machine each gets
a core, and the machine's noise falls on both), or one after the other with
``--sequential``. The arguments are passed as a list, never through a shell. Prints
JSON ``{"against": REV, "module", "args", "old": report, "new": report}`` where a report
is the module's JSON output (its last JSON object), or its exit status and the end of
its error output when it wrote none. The worktree is removed after.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def last_json(text: str) -> object | None:
    """The last JSON object in ``text`` (a report printed after other lines), or None."""
    end = text.rstrip().rfind("}")
    start = text.find("{")
    while 0 <= start < end:
        try:
            return json.loads(text[start:end + 1])
        except json.JSONDecodeError:
            start = text.find("{", start + 1)
    return None


def launch(tree: Path, module: str, args: Sequence[str], logs: Path
           ) -> tuple[subprocess.Popen, Path, Path]:
    """``python -m module args`` from ``tree``, its output into files (a pipe left unread
    while the other run goes on would stall it)."""
    out, err = logs.with_suffix(".out"), logs.with_suffix(".err")
    proc = subprocess.Popen([sys.executable, "-m", module, *args], cwd=tree,
                            stdout=out.open("w"), stderr=err.open("w"),
                            env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin",
                                 "HOME": str(Path.home()), "OMP_NUM_THREADS": "1"})
    return proc, out, err


def report(run: tuple[subprocess.Popen, Path, Path]) -> object:
    proc, out, err = run
    proc.wait()
    got = last_json(out.read_text())
    if got is None:
        return {"exit": proc.returncode, "stderr": err.read_text()[-2000:]}
    return got


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--" not in argv:
        print("usage: python -m benchmarks.against REV [--sequential] -- MODULE [ARGS...]",
              file=sys.stderr)
        return 2
    cut = argv.index("--")
    p = argparse.ArgumentParser(prog="python -m benchmarks.against",
                                description=__doc__.split("\n")[0])
    p.add_argument("rev", help="the old code: a git revision of this repository")
    p.add_argument("--sequential", action="store_true")
    args = p.parse_args(argv[:cut])
    rest = argv[cut + 1:]
    if not rest or not rest[0].startswith("benchmarks."):
        p.error("after -- give a benchmark module, e.g. benchmarks.oracle_success")
    module, margs = rest[0], rest[1:]
    with tempfile.TemporaryDirectory(prefix="against-") as tmp:
        old_tree = Path(tmp) / "old"
        made = subprocess.run(["git", "worktree", "add", "--detach", str(old_tree), args.rev],
                              cwd=ROOT, capture_output=True, text=True)
        if made.returncode != 0:
            print(f"error: git worktree add {args.rev}: {made.stderr.strip()}", file=sys.stderr)
            return 2
        try:
            logs = Path(tmp)
            if args.sequential:
                old = report(launch(old_tree, module, margs, logs / "old"))
                new = report(launch(ROOT, module, margs, logs / "new"))
            else:
                runs = [launch(old_tree, module, margs, logs / "old"),
                        launch(ROOT, module, margs, logs / "new")]
                old, new = (report(r) for r in runs)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old_tree)], cwd=ROOT,
                           capture_output=True)
    print(json.dumps({"against": args.rev, "module": module, "args": margs, "old": old,
                      "new": new}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
