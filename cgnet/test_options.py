"""CGNet's test-time settings overridden from a command line: ``--test-flips``,
``--accept-mass``, ``--category-agree`` and ``--probe-margin`` (``CGNetConfig.test_flips``,
``box_accept_mass``, ``box_category_agree``, ``box_probe_margin``), one definition for
demo.run, demo.trials, cgnet.evaluate, cgnet.ship, cgnet.mine and the benchmarks.
The demo's detector also takes ``--shape-check`` and ``--shape-weights`` (the height-map
check of ``cgnet.shape``, run after the network; ``add_test_options(p, shape=True)``).

Importing this module does not import torch (demo.run parses its arguments first).
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cgnet.model import CGNet


def add_test_options(p: argparse.ArgumentParser, accept_mass: bool = True,
                     shape: bool = False) -> None:
    """``--test-flips``, ``--category-agree``, ``--probe-margin`` (and ``--accept-mass``);
    ``apply_test_options`` sets what they say. ``shape``: also ``--shape-check`` and
    ``--shape-weights``, the height-map check of ``cgnet.shape`` that the demo's detector
    (``demo.detectors.CGNetDetector``) runs after the network."""
    p.add_argument("--test-flips", default=None, metavar="LIST",
                   help="views of the frame whose class probabilities CGNet averages, "
                        "of hflip,vflip,rot180,rot90,rot270,transpose,antitranspose (the "
                        "last four need a square frame); 'none' = one view (default: the "
                        "weights' setting, CGNetConfig.test_flips)")
    if accept_mass:
        p.add_argument("--accept-mass", default=None, metavar="M",
                       help="also answer with ROIs whose on-target mass is above M (0-1; "
                            "'none' = the paper's rule alone; default: the weights' "
                            "setting, CGNetConfig.box_accept_mass)")
    p.add_argument("--category-agree", default=None, metavar="A",
                   help="drop grasps whose object the network finds of another category "
                        "than the command names: agreement above A (0-1) kept; 'none' = "
                        "no check; needs weights with the command-category layer "
                        "(python -m cgnet.agree; default: the weights' setting, "
                        "CGNetConfig.box_category_agree)")
    p.add_argument("--probe-margin", default=None, metavar="D",
                   help="drop grasps that a plain command naming another object ('Pass me "
                        "the X.', every alias) explains better than the command by more "
                        "than D (0-1); 'none' = no check (default: the weights' setting, "
                        "CGNetConfig.box_probe_margin)")
    if shape:
        p.add_argument("--shape-check", default=None, metavar="T",
                       help="drop grasps whose object the height-map check (cgnet.shape) "
                            "finds of another category than the command names: its "
                            "probability of the named one below T (0-1) dropped; 'none' = "
                            "no check (default: the shape weights' own threshold; no check "
                            "where no shape weights are shipped)")
        p.add_argument("--shape-weights", default=None, metavar="FILE",
                       help="shape-check weights (python -m cgnet.shape; default: "
                            "cgnet/weights/shape_check.pt where it is shipped)")


# option keyword (``apply_test_options``, ``CGNetDetector``) -> the CGNetConfig field it sets
CONFIG_FIELDS = {"test_flips": "test_flips", "accept_mass": "box_accept_mass",
                 "category_agree": "box_category_agree", "probe_margin": "box_probe_margin"}
SETTINGS = tuple(CONFIG_FIELDS)
SHAPE_SETTINGS = ("shape_check", "shape_weights")  # the detector's, not the network's


def test_settings(args: argparse.Namespace) -> dict[str, str | None]:
    """The test-time options ``add_test_options`` put on ``args``, by their keyword in
    ``apply_test_options`` / ``CGNetDetector`` (one place that lists them)."""
    return {k: getattr(args, k) for k in SETTINGS + SHAPE_SETTINGS if hasattr(args, k)}


def current_settings(config: object) -> dict[str, object]:
    """The test-time settings a ``CGNetConfig`` holds, by option keyword (flips as a list):
    what trial records and benchmark reports carry."""
    values = {k: getattr(config, f) for k, f in CONFIG_FIELDS.items()}
    return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}


def apply_test_options(model: CGNet, test_flips: str | None = None,
                       accept_mass: str | None = None, category_agree: str | None = None,
                       probe_margin: str | None = None) -> None:
    """Set the test-time settings given as text ("hflip,rot180" / "0.6" / "0.3" / "0.2";
    "none" = off; None keeps the weights' own); a bad one is a ``ConfigError``."""
    from cgnet.model.config import (
        parse_accept_mass,
        parse_category_agree,
        parse_flips,
        parse_probe_margin,
    )

    if test_flips is not None:
        model.set_test_flips(parse_flips(test_flips))
    if accept_mass is not None:
        model.set_accept_mass(parse_accept_mass(accept_mass))
    if category_agree is not None:
        model.set_category_agree(parse_category_agree(category_agree))
    if probe_margin is not None:
        model.set_probe_margin(parse_probe_margin(probe_margin))
