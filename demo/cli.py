"""Checks of the demo's command lines (``demo.run``, ``demo.oracle``, ``demo.trials``):
argparse ``type=`` validators for numbers, object names and paths, so that bad input is a
clear message and exit status 2 before any work, and never a traceback.

Output paths are checked up front, so that a trial's result is never lost at the end:
an output directory must be one that exists and can be written, or one that can be
made (its nearest existing ancestor a writable directory); an output file must not be a
directory, and its directory must pass the same check (``check_output_dir``,
``check_output_file``). Each check writes and removes a probe file: permission bits
alone do not say whether a directory can be written (a read-only file system, root).
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from objects.meshes import Entry, MeshObject


class OutputError(ValueError):
    """An output path that cannot be written; the message says why."""


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{text} is below {low}: give a whole number "
                                             f">= {low}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


seed = int_at_least(0)  # numpy seeds are >= 0
count = int_at_least(0)
positive = int_at_least(1)


def positive_seconds(text: str) -> float:
    """An argparse type: a duration above 0 [s]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not 0.0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"{text} s: give a number of seconds above 0")
    return value


def category(text: str) -> str:
    """An argparse type: an object category, by its name or one of its aliases."""
    from objects.model import ObjectError, get_category

    try:
        return get_category(text).name
    except ObjectError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def categories(text: str) -> tuple[str, ...]:
    """An argparse type: comma-separated object categories ("pliers,apple,tape"), at least
    one, none of them empty ("apple,,cup" is a typing slip, not two objects)."""
    names = [n.strip() for n in text.split(",")]
    if not any(names):
        raise argparse.ArgumentTypeError(
            f"{text!r} names no object: give categories separated by commas, "
            "e.g. pliers,apple,tape")
    if not all(names):
        raise argparse.ArgumentTypeError(
            f"{text!r} has an empty name between commas: give categories separated by "
            "commas, e.g. pliers,apple,tape")
    return tuple(category(n) for n in names)


def _probe(directory: Path, path: Path) -> None:
    """Raise ``OutputError`` unless a file can be made in the existing ``directory``."""
    try:
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".write-check-"):
            pass
    except OSError as e:
        raise OutputError(f"{path} cannot be written: {directory}: "
                          f"{e.strerror or e}") from None


def check_output_dir(path: Path) -> Path:
    """``path`` if it is a writable directory or can be made one, else ``OutputError``."""
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path} is a file, not a directory: give a directory to write "
                          "into (it is made if missing)")
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{path} cannot be made: {existing} is a file, not a directory")
    _probe(existing, path)
    return path


def check_output_file(path: Path) -> Path:
    """``path`` if a file can be written there (it is not a directory, its directory is
    writable or can be made, and an existing file can be opened to write), else
    ``OutputError``."""
    if path.is_dir():
        raise OutputError(f"{path} is a directory: give a file name to write")
    if path.name in ("", ".", ".."):
        raise OutputError(f"{path} is not a file name")
    try:
        check_output_dir(path.parent)
    except OutputError as e:
        raise OutputError(f"{path} cannot be written: {e}") from None
    if path.exists():
        try:
            with path.open("ab"):
                pass
        except OSError as e:
            raise OutputError(f"{path} cannot be written: {e.strerror or e}") from None
    return path


def _as_type(check: Callable[[Path], Path]) -> Callable[[str], Path]:
    def parse(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError("an empty path")
        try:
            return check(Path(os.path.expanduser(text)))
        except OutputError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    parse.__name__ = check.__name__
    return parse


output_dir = _as_type(check_output_dir)  # argparse types of the two checks
output_file = _as_type(check_output_file)


def input_file(text: str) -> Path:
    """An argparse type: a file that exists and can be read."""
    path = Path(os.path.expanduser(text))
    if not path.exists():
        raise argparse.ArgumentTypeError(f"no such file: {path}")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a directory, not a file")
    try:
        with path.open("rb"):
            pass
    except OSError as e:
        raise argparse.ArgumentTypeError(f"{path} cannot be read: {e.strerror or e}") from None
    return path


def user_errors() -> tuple[type[Exception], ...]:
    """The errors that say what was wrong with the input (a command, an object, a
    setting, a checkpoint or a baseline's weights, a recording, a speech model, a Ray
    address): an entry point prints ``error: MESSAGE`` and exits 2 for them, never a
    traceback. Imported when asked, so that the entry points parse their arguments before
    torch loads."""
    from cgnet.baselines import BaselineError
    from cgnet.checkpoint import CheckpointError
    from cgnet.cluster import ClusterError
    from cgnet.settings import SettingsError
    from cgnet.shape import ShapeError
    from demo.detectors import CommandError
    from demo.speech.errors import SpeechError
    from objects.model import ObjectError

    return (CommandError, ObjectError, SettingsError, ShapeError, CheckpointError,
            SpeechError, ClusterError, BaselineError)


def object_dir(text: str) -> list[Entry]:
    """An argparse type: a directory of objects with its manifest (``objects.meshes``), its
    checked entries (files there, known categories, numbers that make sense)."""
    from objects.meshes import MeshError, read_manifest

    try:
        return read_manifest(Path(os.path.expanduser(text)))
    except MeshError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_object_dirs(p: argparse.ArgumentParser) -> None:
    """``--object-dir DIR`` (repeatable): the user's own objects (``objects.meshes``)."""
    p.add_argument("--object-dir", type=object_dir, action="append", default=[], metavar="DIR",
                   help="a directory of your own objects with its objects.toml (repeatable); "
                        "the first use of a mesh decomposes and labels it (seconds), then "
                        "it is cached")


def load_objects(manifests: list[list[Entry]]) -> list[MeshObject]:
    """The mesh objects of ``--object-dir`` directories (their entries, as ``object_dir``
    read them), prepared (a ``MeshError`` says what is wrong with one)."""
    from objects.meshes import load_entries

    return load_entries([e for entries in manifests for e in entries]) if manifests else []
