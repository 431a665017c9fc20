"""Grasp detectors a ``DemoSession`` can serve commands with.

- ``CGNetDetector``: the network (the shipped weights by default) on the RGB
  frame and the command text, then the height-map shape check (``cgnet.shape``)
  where its weights are shipped or given.
- ``OracleDetector``: the best visible ground-truth grasps on the target
  object, as if the detector were perfect; it proves the robot side.
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from cgnet.vocab import UNK_ID, Vocabulary, tokenize
from objects.grasps import Grasp
from robots.camera import Frame

if TYPE_CHECKING:
    from demo.session import DemoSession


class CommandError(ValueError):
    """A command the detector cannot act on (empty, or no word it knows)."""


HINT_CUTOFF = 0.75  # difflib ratio an object word needs to be offered for an unknown word
HINT_MIN_LETTERS = 4  # shorter unknown words get no hint ("in" is not "tin")


def unknown_words(text: str, vocab: Vocabulary, names: Iterable[str]) -> dict[str, str | None]:
    """The words of ``text`` that ``vocab`` does not know (the network reads each as
    ``<unk>``), in order, each with the closest known word of the object ``names``
    ("stanner" -> "spanner"; ``difflib``, at least ``HINT_CUTOFF``), or None."""
    words = sorted({w for n in names for w in tokenize(n) if w in vocab})
    out: dict[str, str | None] = {}
    for w in tokenize(text):
        if w in vocab or w in out:
            continue
        close = (difflib.get_close_matches(w, words, n=1, cutoff=HINT_CUTOFF)
                 if len(w) >= HINT_MIN_LETTERS else [])
        out[w] = close[0] if close else None
    return out


@functools.cache
def alias_words() -> frozenset[str]:
    """Every word of the registry's aliases ("pair", "of", "pliers", ...)."""
    from cgnet.commands import registry_aliases

    return frozenset(w for aliases in registry_aliases().values() for a in aliases
                     for w in tokenize(a))


@functools.cache
def object_words() -> frozenset[str]:
    """The words that name objects: those of the registry's aliases ("spanner", "roll",
    "tube", "combination") that no command template uses besides the name ("can", "hand",
    "table", "of" are both)."""
    from cgnet.commands import templates

    around = {w for t in templates() for w in tokenize(t.fill(""))}
    return alias_words() - around


def describe_unknown(unknown: dict[str, str | None]) -> str:
    """What the user is told: "the model does not know 'stanner' (did you mean
    'spanner'?)"."""
    parts = [f"{w!r}" + (f" (did you mean {hint!r}?)" if hint else "")
             for w, hint in unknown.items()]
    return f"the model does not know {', '.join(parts)}"


class CGNetDetector:
    """CGNet on the frame's RGB image and the command."""

    name = "cgnet"

    def __init__(self, checkpoint: str | Path | None = None, threads: int = 2,
                 shape_check: str | None = None, shape_weights: str | Path | None = None,
                 **settings: str | None) -> None:
        """``settings``: the test-time settings of ``cgnet.test_options.apply_test_options``
        (``test_flips``, ``accept_mass``, ``category_agree``, ``probe_margin``) as text
        ("hflip,rot180", "none"; "0.6", "none"; ...), None or absent = the checkpoint's; a
        bad one is a ``ConfigError``. ``shape_check`` ("0.05", "none") and
        ``shape_weights``: the height-map check run after the network (``cgnet.shape``; by
        default the shipped ``cgnet/weights/shape_check.pt`` with its own threshold, none
        where that file is not shipped); a bad one is a ``cgnet.shape.ShapeError``."""
        import torch

        from cgnet import shape
        from cgnet.checkpoint import load_model
        from cgnet.test_options import apply_test_options

        torch.set_num_threads(threads)
        self.model, self.vocab = load_model(checkpoint)
        self.checkpoint = checkpoint
        apply_test_options(self.model, **settings)
        threshold = None if shape_check is None else shape.parse_threshold(shape_check)
        off = shape_check is not None and threshold is None  # "none"
        path = Path(shape_weights) if shape_weights is not None else shape.SHIPPED
        self.shape: shape.ShapeCheck | None = None
        if not off and (shape_weights is not None or path.is_file()):
            self.shape = shape.load(path, threshold)
        self.shape_weights = (None if self.shape is None else
                              "shipped" if shape_weights is None else str(path))
        # what the check did on the last ``detect``: {"dropped": n, "seen": the category
        # it names under the first dropped grasp}, or None (nothing dropped or no check)
        self.shape_note: dict[str, object] | None = None

    @property
    def settings(self) -> dict[str, object]:
        """The test-time settings detections are made with (for trial records)."""
        from cgnet.test_options import current_settings

        return {**current_settings(self.model.config),
                "shape_check": None if self.shape is None else self.shape.threshold,
                "shape_weights": self.shape_weights}

    def check(self, text: str) -> None:
        """Raise ``CommandError`` for a command the network cannot read: empty, or made
        only of words outside its vocabulary (which all read as ``<unk>``)."""
        words = self.vocab.tokenize(text)
        if not words:
            raise CommandError("the command is empty: say or type what to pass, "
                               "e.g. 'pass me the pliers'")
        ids = self.vocab.encode(text)
        if all(i == UNK_ID for i in ids):
            raise CommandError(f"no word of {text!r} is known to the model; name an object, "
                               f"e.g. 'pass me the pliers'")

    def unknown_words(self, text: str) -> dict[str, str | None]:
        """The words of ``text`` the network does not know, each with the closest object
        word it knows or None (``unknown_words``)."""
        return unknown_words(text, self.vocab, alias_words())

    def names_no_object(self, text: str) -> bool:
        """Whether ``text`` has a word the network does not know and names no object: no
        alias (``cgnet.commands.mentions``: "the can" is one, "can you" is not) and no word
        of one (``object_words``: "combination mange" keeps "combination"). The unknown
        word is then the object asked for ("pass me the spander"). Every command the
        network was trained on names an object, so on such a one it would guess (it handed
        over an apple for "spander" in a ``voice`` batch, docs/results.md "Session 25");
        ``detect`` answers no grasp instead."""
        from cgnet.commands import mentions, registry_aliases

        words = tokenize(text)
        return (any(w not in self.vocab for w in words)
                and not any(w in object_words() for w in words)
                and not mentions(text, registry_aliases()))

    def detect(self, frame: Frame, text: str, session: DemoSession | None = None) -> list[Grasp]:
        self.check(text)
        if self.names_no_object(text):
            return []
        return self._shape_keep(frame, [text], [self.model.predict(frame.rgb, text, self.vocab)],
                                note=True)[0]

    def detect_many(self, frame: Frame, texts: list[str]) -> list[list[Grasp]]:
        """``detect`` of several commands on one frame, the image encoded once and every
        distinct grasp shape-checked once (commands are not checked: see ``check``)."""
        answers = [[] if self.names_no_object(t) else g for t, g in
                   zip(texts, self.model.predict_many(frame.rgb, texts, self.vocab),
                       strict=True)]
        return self._shape_keep(frame, texts, answers)

    def _shape_keep(self, frame: Frame, texts: list[str], answers: list[list[Grasp]],
                    note: bool = False) -> list[list[Grasp]]:
        """``answers`` without the grasps the shape check (``cgnet.shape``) finds on an
        object of another category than their text names (all of them without the check,
        or where a text names no category it knows), in their order; ``note``: keep what
        was dropped in ``shape_note``."""
        if note:
            self.shape_note = None
        if self.shape is None:
            return answers
        import numpy as np

        from cgnet.commands import mentions, registry_aliases

        aliases = registry_aliases()
        named = [mentions(t, aliases) for t in texts]
        todo = [k for k, g in enumerate(answers) if g and self.shape.columns(named[k])]
        if not todo:
            return answers
        spots = sorted({(g.x, g.y, g.theta) for k in todo for g in answers[k]})
        where = {s: i for i, s in enumerate(spots)}
        arr = np.array(spots)
        p = self.shape.probabilities(frame.config.heights(frame.depth), arr[:, :2], arr[:, 2])
        out = list(answers)
        for k in todo:
            rows = p[[where[(g.x, g.y, g.theta)] for g in answers[k]]]
            keep = self.shape.agrees(rows, named[k])
            out[k] = [g for g, yes in zip(answers[k], keep, strict=True) if yes]
            if note and not keep.all():
                first = int(np.flatnonzero(~keep)[0])
                self.shape_note = {"dropped": int((~keep).sum()),
                                   "seen": self.shape.categories[int(rows[first].argmax())]}
        return out


class OracleDetector:
    """The visible ground-truth grasps on the commanded object, best first; none when it
    is not on the table. The object is ``target`` when given, else the first category
    the command names that is on the table."""

    name = "oracle"

    def __init__(self, target: str | None = None) -> None:
        self.target = target

    def detect(self, frame: Frame, text: str, session: DemoSession) -> list[Grasp]:
        from cgnet.commands import mentions, registry_aliases

        wanted = [self.target] if self.target else mentions(text, registry_aliases())
        gts = session.ground_truth(frame)
        for category in wanted:
            for obj in session.scene.objects:
                if obj.category == category and obj.name in gts:
                    return gts[obj.name]
        return []


class FixedDetector:
    """Always the given grasps, whatever the command (for tests and replays)."""

    name = "fixed"

    def __init__(self, grasps: list[Grasp]) -> None:
        self.grasps = list(grasps)

    def detect(self, frame: Frame, text: str, session: DemoSession | None = None) -> list[Grasp]:
        return list(self.grasps)
