"""How a trained CGNet answers at test time: ``InferenceSettings``, apart from the
architecture (``cgnet.model.config.CGNetConfig``). The weights are the same whatever the
settings; a checkpoint carries the settings it was shipped with.

- ``test_flips``: views of the frame whose class probabilities are averaged with the
  frame's (``FLIPS``: the mirrors, the half turn, and on a square frame the quarter turns
  and transposes, which the training augmentation covers); () = the frame alone, the paper.
- ``accept_mass``: also keep a candidate the paper's rule rejects when its on-target
  probability (the sum of its 19 orientation probabilities) is above it: a round target
  spreads its mass over several angles so that no single one beats NT. None = the paper.
- ``score``: what ranks the kept grasps: ``"target"`` (the on-target probability) or
  ``"orientation"`` (the best class alone, the paper's).
- ``view_rois``: with views, only each command's ``view_rois`` ROIs of most on-target
  probability in the frame are seen again in the views (and only they can answer); None =
  every proposal. The views' backbones still run; their ROI heads shrink to these ROIs.
- ``precision``: ``"float32"``, or ``"int8"``: most convolutions, the ROI head's FC
  layers and the LSTM in int8 with ranges calibrated when the weights were shipped
  (``cgnet.model.int8`` says which); the weights file must carry those ranges.

The shipped weights answer with all eight views, mass 0.55, the target score, 32
view ROIs and int8 (docs/decisions.md says what each bought). ``add_inference_options`` puts the
same settings on a command line (``--test-flips``, ``--accept-mass``, ``--view-rois``)
for every entry point,
with the demo detector's ``--shape-check`` / ``--shape-weights``.

Importing this module does not import torch (demo.run parses its arguments first).
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

# the mirrors and the half turn, and the quarter turns and transposes (square frames only)
FLIPS = ("hflip", "vflip", "rot180", "rot90", "rot270", "transpose", "antitranspose")
SCORES = ("target", "orientation")
PRECISIONS = ("float32", "int8")


class SettingsError(ValueError):
    """An inference setting that cannot be used (the message says what is allowed)."""


@dataclass(frozen=True)
class InferenceSettings:
    """CGNet's test-time settings (module docstring); defaults are the paper's rule with
    the target score."""

    test_flips: tuple[str, ...] = ()
    accept_mass: float | None = None
    score: str = "target"
    view_rois: int | None = None
    precision: str = "float32"

    def __post_init__(self) -> None:
        flips = tuple(self.test_flips)
        if any(f not in FLIPS for f in flips) or len(set(flips)) != len(flips):
            raise SettingsError(f"test flips {flips!r}: each at most once, of "
                                f"{', '.join(FLIPS)}")
        object.__setattr__(self, "test_flips", flips)
        if self.accept_mass is not None and not 0.0 < self.accept_mass < 1.0:
            raise SettingsError(f"accept mass must be in (0, 1) or None, got "
                                f"{self.accept_mass}")
        if self.score not in SCORES:
            raise SettingsError(f"score {self.score!r} unknown; use one of {SCORES}")
        if self.view_rois is not None and (isinstance(self.view_rois, bool)
                                           or not isinstance(self.view_rois, int)
                                           or self.view_rois < 1):
            raise SettingsError(f"view ROIs must be a whole number >= 1 or None, got "
                                f"{self.view_rois!r}")
        if self.precision not in PRECISIONS:
            raise SettingsError(f"precision {self.precision!r} unknown; use one of "
                                f"{', '.join(PRECISIONS)}")

    def to_dict(self) -> dict:
        """Plain values (a list for the flips): what checkpoints and trial records carry."""
        return {"test_flips": list(self.test_flips), "accept_mass": self.accept_mass,
                "score": self.score, "view_rois": self.view_rois,
                "precision": self.precision}

    @classmethod
    def from_dict(cls, d: dict) -> InferenceSettings:
        """Inverse of ``to_dict``; unknown keys are an error."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise SettingsError(f"unknown inference settings {unknown}; known: {sorted(names)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})

    def with_text(self, test_flips: str | None = None, accept_mass: str | None = None,
                  score: str | None = None, view_rois: str | None = None,
                  precision: str | None = None) -> InferenceSettings:
        """These settings with the ones given as text replaced ("hflip,rot180" / "0.6" /
        "orientation" / "64" / "int8"; "none" = off; None keeps the current one)."""
        changes: dict[str, object] = {}
        if precision is not None:
            changes["precision"] = precision
        if view_rois is not None:
            changes["view_rois"] = parse_count(view_rois, "view ROIs", "every proposal")
        if test_flips is not None:
            changes["test_flips"] = parse_flips(test_flips)
        if accept_mass is not None:
            changes["accept_mass"] = parse_fraction(accept_mass, "accept mass",
                                                    "the paper's rule")
        if score is not None:
            changes["score"] = score
        return dataclasses.replace(self, **changes)


def parse_flips(text: str) -> tuple[str, ...]:
    """``test_flips`` from a comma-separated list ("hflip,vflip,rot180"; "none" or "" = ())."""
    flips = tuple(f.strip() for f in text.split(",") if f.strip())
    if flips in ((), ("none",)):
        return ()
    if any(f not in FLIPS for f in flips) or len(set(flips)) != len(flips):
        raise SettingsError(f"test flips {text!r}: each at most once, of {', '.join(FLIPS)} "
                            "(or 'none')")
    return flips


def _parse_number(text: str, kind: Callable[[str], float], valid: Callable[[float], bool],
                  rule: str, what: str, off: str) -> float | None:
    """``kind(text)`` where ``valid``, None for "none"; else a ``SettingsError`` saying
    ``rule`` (``off`` says what none means)."""
    if text.strip().lower() == "none":
        return None
    try:
        value = kind(text)
    except ValueError:
        value = None
    if value is None or not valid(value):
        raise SettingsError(f"{what} {text!r}: {rule}, or 'none' ({off})")
    return value


def parse_fraction(text: str, what: str, off: str) -> float | None:
    """A number in (0, 1) from text, or None for "none" (``off`` says what none means)."""
    return _parse_number(text, float, lambda v: 0.0 < v < 1.0, "a number in (0, 1)", what,
                         off)


def parse_count(text: str, what: str, off: str) -> int | None:
    """A whole number >= 1 from text, or None for "none" (``off`` says what none means)."""
    return _parse_number(text, int, lambda v: v >= 1, "a whole number >= 1", what, off)


# the options' keywords, as ``InferenceSettings.with_text`` and ``CGNetDetector`` take them
NETWORK_OPTIONS = ("test_flips", "accept_mass", "view_rois", "precision")
SHAPE_OPTIONS = ("shape_check", "shape_weights")  # the detector's check after the network


def add_inference_options(p: argparse.ArgumentParser, shape: bool = False) -> None:
    """``--test-flips``, ``--accept-mass``, ``--view-rois`` and ``--precision`` (default:
    the weights' own);
    ``shape``: also ``--shape-check`` and ``--shape-weights``, the height-map check of
    ``cgnet.shape`` that the demo's detector runs after the network."""
    p.add_argument("--test-flips", default=None, metavar="LIST",
                   help="views of the frame whose class probabilities CGNet averages, of "
                        f"{','.join(FLIPS)} (the last four need a square frame); 'none' = "
                        "the frame alone (default: the weights' setting)")
    p.add_argument("--accept-mass", default=None, metavar="M",
                   help="also answer with ROIs whose on-target mass is above M (0-1); "
                        "'none' = the paper's rule alone (default: the weights' setting)")
    p.add_argument("--view-rois", default=None, metavar="N",
                   help="with views, look again only at each command's N most on-target "
                        "ROIs of the frame; 'none' = every proposal (default: the weights' "
                        "setting)")
    p.add_argument("--precision", default=None, metavar="P",
                   help="float32, or int8: most convolutions, the ROI head's FCs and the "
                        "LSTM in int8 (weights shipped with int8 ranges; default: the "
                        "weights' setting)")
    if shape:
        p.add_argument("--shape-check", default=None, metavar="T",
                       help="drop grasps whose object the height-map check (cgnet.shape) "
                            "reads as another category than the command names: its "
                            "probability of the named one below T (0-1); 'none' = no check "
                            "(default: the shape weights' own threshold)")
        p.add_argument("--shape-weights", default=None, metavar="FILE",
                       help="shape-check weights (python -m cgnet.shape; default: "
                            "cgnet/weights/shape_check.pt)")


def inference_options(args: argparse.Namespace) -> dict[str, str | None]:
    """The options ``add_inference_options`` put on ``args``, by keyword."""
    return {k: getattr(args, k) for k in NETWORK_OPTIONS + SHAPE_OPTIONS if hasattr(args, k)}


def check_inference_options(args: argparse.Namespace) -> None:
    """Raise ``SettingsError`` for a bad ``--test-flips`` / ``--accept-mass`` /
    ``--view-rois`` / ``--precision`` / ``--shape-check`` or a ``--shape-weights`` file that
    is not there, before any work (what a weights file holds is checked when
    ``cgnet.shape`` loads it)."""
    InferenceSettings().with_text(**{k: getattr(args, k) for k in NETWORK_OPTIONS
                                     if hasattr(args, k)})
    if getattr(args, "shape_check", None) is not None:
        parse_fraction(args.shape_check, "--shape-check (the shape check's threshold)",
                       "no check")
    weights = getattr(args, "shape_weights", None)
    if weights is not None and not Path(weights).expanduser().is_file():
        raise SettingsError(f"shape-check weights {weights} not found (--shape-weights); "
                            "train them with python -m cgnet.shape --data DIR --out FILE")


def parse_checked(p: argparse.ArgumentParser, argv: Sequence[str] | None = None
                  ) -> argparse.Namespace:
    """``p.parse_args(argv)`` with its inference options checked
    (``check_inference_options``): a bad one is a usage error before any work."""
    args = p.parse_args(argv)
    try:
        check_inference_options(args)
    except SettingsError as e:
        p.error(str(e))
    return args
