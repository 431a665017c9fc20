"""Grasp detectors a ``DemoSession`` can serve commands with.

Every detector returns a ``Detection``: the ranked grasps and, stage by stage, what each
stage of the detector did (``Stage``: how many grasps it passed on, the line the user is
told, the fields the trial record keeps).

- ``CGNetDetector``: the stages of ``CGNET_STAGES``, in order:

  1. ``read``: the words of the command the network does not know are named, each with
     the object word closest to it ("stanner" -> "spanner"); a command with such a word
     and no object name ("pass me the spander") stops here with no grasp: the network
     was trained only on commands naming an object and would guess.
  2. ``network``: CGNet on the RGB frame and the command at the weights' inference
     settings (``cgnet.settings``: the frame's eight views, acceptance mass 0.55).
  3. ``shape_check``: the height-map check (``cgnet.shape``) drops grasps whose object
     reads as another category than the command names (on where its weights are shipped
     or given).
  4. ``registered``: only with registered objects (``CGNetDetector.register``: the
     user's own mesh objects, ``objects.views``): grasps on a region recognised as a
     registered object of another category, or a nameless one, are dropped; where a
     region is recognised as one of the category the command names, the answer is the
     grasps on it alone: the object's own verified grasp labels placed by the view it
     matched, else CGNet's grasps on it, else grasps from the region's own height map.

- ``BaselineDetector``: the paper's baselines on the robot (``cgnet.baselines``): ``ret-gr``
  (the cascade: the object retrieval network's box for the command, then the
  task-agnostic grasps in it, nearest its centre first; its ``object_retrieval`` stage
  keeps the box for the record) and ``obj-gr`` (the task-agnostic grasps whose object
  reads as the category the command names, told it by the registry's aliases).
- ``OracleDetector``: the best visible ground-truth grasps on the target object, as if
  the detector were perfect; it proves the robot side.
- ``FixedDetector``: given grasps whatever the command (tests, replays).

An empty command, or one with no word the network knows, is a ``CommandError`` from
``CGNetDetector.check`` before any work.
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cgnet.vocab import UNK_ID, Vocabulary, tokenize
from objects.grasps import Grasp
from robots.camera import Frame

if TYPE_CHECKING:
    from demo.session import DemoSession
    from objects.meshes import MeshObject
    from objects.views import Registry


class CommandError(ValueError):
    """A command that cannot be acted on: empty, no word the network knows, or (in
    ``demo.run``) naming no object on the table; the message says what to do."""


@dataclass(frozen=True)
class Stage:
    """What one stage of a detector did: the ``grasps`` it passed on, the ``note`` the user
    is told (None: nothing worth saying) and the ``fields`` the trial record keeps."""

    name: str
    grasps: int
    note: str | None = None
    fields: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Detection:
    """A detector's answer to one command: ranked ``grasps`` (empty: the object was not
    found) and its ``stages`` in the order they ran."""

    grasps: list[Grasp]
    stages: tuple[Stage, ...] = ()

    @property
    def fields(self) -> dict[str, Any]:
        """Every stage's record fields (``unknown_words``, ``shape_dropped``)."""
        out: dict[str, Any] = {}
        for stage in self.stages:
            out.update(stage.fields)
        return out

    @property
    def notes(self) -> list[str]:
        """The stages' lines for the user, in order."""
        return [s.note for s in self.stages if s.note]


CGNET_STAGES = ("read", "network", "shape_check", "registered")  # CGNetDetector's, in order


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
    """CGNet on the frame's RGB image and the command, then the shape check
    (``CGNET_STAGES``; the module docstring says what each does)."""

    name = "cgnet"

    def __init__(self, checkpoint: str | Path | None = None, threads: int = 2,
                 shape_check: str | None = None, shape_weights: str | Path | None = None,
                 test_flips: str | None = None, accept_mass: str | None = None,
                 view_rois: str | None = None, precision: str | None = None) -> None:
        """``test_flips`` / ``accept_mass`` / ``view_rois`` / ``precision``: the network's
        inference settings as text ("hflip,rot180", "none"; "0.6", "none"; "64", "none";
        "int8", "float32"; ``cgnet.settings``),
        None = the checkpoint's; a bad one is a ``SettingsError``. ``shape_check`` ("0.05", "none")
        and ``shape_weights``: the height-map check run after the network (by default the
        shipped ``cgnet/weights/shape_check.pt`` with its own threshold, none where that
        file is not shipped); a bad one is a ``cgnet.shape.ShapeError``."""
        import torch

        from cgnet import shape
        from cgnet.checkpoint import load_model

        torch.set_num_threads(threads)
        self.model, self.vocab = load_model(checkpoint)
        self.checkpoint = checkpoint
        self.model.settings = self.model.settings.with_text(
            test_flips=test_flips, accept_mass=accept_mass, view_rois=view_rois,
            precision=precision)
        threshold = None if shape_check is None else shape.parse_threshold(shape_check)
        off = shape_check is not None and threshold is None  # "none"
        path = Path(shape_weights) if shape_weights is not None else shape.SHIPPED
        self.shape: shape.ShapeCheck | None = None
        if not off and (shape_weights is not None or path.is_file()):
            self.shape = shape.load(path, threshold)
        self.shape_weights = (None if self.shape is None else
                              "shipped" if shape_weights is None else str(path))
        self.registry: Registry | None = None

    def register(self, objects: Sequence[MeshObject],
                 report: Callable[[str], None] | None = print) -> None:
        """Learn the looks of ``objects`` (``objects.views``: rendered once, then cached;
        ``report`` is told of each rendered) for the ``registered`` stage; none: the stage
        does not run."""
        from objects.views import Registry

        self.registry = Registry(objects, report=report) if objects else None

    @property
    def settings(self) -> dict[str, object]:
        """The settings detections are made with (for trial records)."""
        return {**self.model.settings.to_dict(),
                "shape_check": None if self.shape is None else self.shape.threshold,
                "shape_weights": self.shape_weights,
                "registered_objects": [] if self.registry is None else
                [o.name for o in self.registry.objects]}

    def check(self, text: str) -> None:
        """Raise ``CommandError`` for a command the network cannot read (``check_command``)."""
        check_command(text, self.vocab)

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
        over an apple for "spander"); ``detect`` answers no grasp instead."""
        from cgnet.commands import mentions, registry_aliases

        words = tokenize(text)
        return (any(w not in self.vocab for w in words)
                and not any(w in object_words() for w in words)
                and not mentions(text, registry_aliases()))

    # ------------------------------------------------------------------ the stages
    def read(self, text: str) -> tuple[Stage, bool]:
        """Stage 1: (what reading ``text`` found, whether detection goes on)."""
        self.check(text)
        unknown = self.unknown_words(text)
        if not unknown:
            return Stage("read", 0, None, {"unknown_words": []}), True
        go_on = not self.names_no_object(text)
        note = f"command: {describe_unknown(unknown)}" + (
            "" if go_on else ", and it names no object the model knows: none is looked for")
        return Stage("read", 0, note, {"unknown_words": list(unknown)}), go_on

    def network(self, frame: Frame, texts: list[str]) -> list[list[Grasp]]:
        """Stage 2: CGNet's ranked grasps per command (the image encoded once)."""
        return self.model.predict_many(frame.rgb, texts, self.vocab)

    def shape_keep(self, frame: Frame, texts: list[str], answers: list[list[Grasp]]
                   ) -> tuple[list[list[Grasp]], list[dict[str, Any] | None]]:
        """Stage 3: ``answers`` without the grasps the shape check (``cgnet.shape``) finds
        on an object of another category than their text names (all of them without the
        check, or where a text names no category it knows), in their order; per text what
        was dropped ({"dropped": n, "seen": the category read under the first}) or None.
        Every distinct grasp is checked once."""
        dropped: list[dict[str, Any] | None] = [None] * len(texts)
        if self.shape is None:
            return answers, dropped
        import numpy as np

        from cgnet.commands import mentions, registry_aliases

        aliases = registry_aliases()
        named = [mentions(t, aliases) for t in texts]
        todo = [k for k, g in enumerate(answers) if g and self.shape.columns(named[k])]
        if not todo:
            return answers, dropped
        spots = sorted({(g.x, g.y, g.theta) for k in todo for g in answers[k]})
        where = {s: i for i, s in enumerate(spots)}
        arr = np.array(spots)
        p = self.shape.probabilities(frame.config.heights(frame.depth), arr[:, :2], arr[:, 2])
        out = list(answers)
        for k in todo:
            rows = p[[where[(g.x, g.y, g.theta)] for g in answers[k]]]
            keep = self.shape.agrees(rows, named[k])
            out[k] = [g for g, yes in zip(answers[k], keep, strict=True) if yes]
            if not keep.all():
                first = int(np.flatnonzero(~keep)[0])
                dropped[k] = {"dropped": int((~keep).sum()),
                              "seen": self.shape.categories[int(rows[first].argmax())]}
        return out, dropped

    def registered_keep(self, frame: Frame, texts: list[str], answers: list[list[Grasp]]
                        ) -> tuple[list[list[Grasp]], list[dict[str, Any] | None]]:
        """Stage 4: ``answers`` with the registered objects recognised in ``frame``
        (``objects.views.Registry.recognise``, once for all texts): per text, the grasps
        on a registered object of another category (or a nameless one) dropped; where one
        of the category it names is found, the grasps on it alone: the object's verified
        labels where they fit the region (``objects.views.verified_grasps``, as the
        oracle's ground truth), else CGNet's there, else grasps from the region's height
        map. Per text what changed ({"found": object or None, "dropped": n, "labelled":
        how many of its labels it answers with}) or None."""
        changed: list[dict[str, Any] | None] = [None] * len(texts)
        if self.registry is None:
            return answers, changed
        from cgnet.commands import mentions, registry_aliases
        from objects.views import grasps_on, verified_grasps

        found = self.registry.recognise(frame)
        if not found:
            return answers, changed
        aliases = registry_aliases()
        out = list(answers)
        for k, text in enumerate(texts):
            named = mentions(text, aliases)
            if not named:
                continue
            wanted = [r for r in found if r.category in named]
            other = [r for r in found if r.category not in named]

            kept = [g for g in answers[k] if not _on(g, other)]
            labelled = [g for r in wanted for g in verified_grasps(frame, r)]
            first = labelled or [g for g in kept if _on(g, wanted)] or [
                g for r in wanted for g in grasps_on(frame, r.mask)]
            out[k] = first or kept
            dropped = len(answers[k]) - len(kept)
            if dropped or wanted:
                changed[k] = {"found": wanted[0].name if wanted else None, "dropped": dropped,
                              "labelled": len(labelled)}
        return out, changed

    # ------------------------------------------------------------------ the pipeline
    def detect(self, frame: Frame, text: str, session: DemoSession | None = None
               ) -> Detection:
        """The stages of ``CGNET_STAGES`` on one command; a ``CommandError`` for a command
        the network cannot read (``check``)."""
        read, go_on = self.read(text)
        if not go_on:
            return Detection([], (read,))
        found = self.network(frame, [text])
        net = Stage("network", len(found[0]))
        stages = [read, net]
        kept, dropped = self.shape_keep(frame, [text], found)
        if self.shape is not None:
            note = fields = None
            if dropped[0] is not None:
                d = dropped[0]
                note = (f"shape check: dropped {d['dropped']} grasp(s) on what the height map "
                        f"reads as {d['seen']!r}, not what {text!r} names")
                fields = {"shape_dropped": d}
            stages.append(Stage("shape_check", len(kept[0]), note, fields or {}))
        if self.registry is not None:
            kept, changed = self.registered_keep(frame, [text], kept)
            c = changed[0]
            note = None
            if c is not None:
                parts = []
                if c["found"]:
                    parts.append(f"found {c['found']!r}, answered with {c['labelled']} of "
                                 "its verified grasps")
                if c["dropped"]:
                    parts.append(f"dropped {c['dropped']} grasp(s) on registered objects "
                                 f"that {text!r} does not name")
                note = "registered objects: " + "; ".join(parts)
            stages.append(Stage("registered", len(kept[0]), note,
                                {"registered": c} if c is not None else {}))
        return Detection(kept[0], tuple(stages))

    def detect_many(self, frame: Frame, texts: list[str]) -> list[list[Grasp]]:
        """The grasps ``detect`` gives each of several commands on one frame, the image
        encoded once and every distinct grasp shape-checked once (commands are not
        checked: see ``check``)."""
        answers = [[] if self.names_no_object(t) else g
                   for t, g in zip(texts, self.network(frame, texts), strict=True)]
        kept = self.shape_keep(frame, texts, answers)[0]
        return self.registered_keep(frame, texts, kept)[0]


def _on(g: Grasp, regions: Sequence[Any]) -> bool:
    """Whether the centre of ``g`` lies on one of the ``regions`` (``objects.views.Region``)."""
    return any(r.mask[int(np.clip(g.y, 0, r.mask.shape[0] - 1)),
                      int(np.clip(g.x, 0, r.mask.shape[1] - 1))] for r in regions)


def check_command(text: str, vocab: Vocabulary) -> None:
    """Raise ``CommandError`` for a command a network cannot read: empty, or made only of
    words outside its vocabulary (which all read as ``<unk>``)."""
    words = vocab.tokenize(text)
    if not words:
        raise CommandError("the command is empty: say or type what to pass, "
                           "e.g. 'pass me the pliers'")
    if all(i == UNK_ID for i in vocab.encode(text)):
        raise CommandError(f"no word of {text!r} is known to the model; name an object, "
                           f"e.g. 'pass me the pliers'")


class BaselineDetector:
    """One of the paper's baselines (``ROBOT_BASELINES``) on the frame and the command."""

    def __init__(self, method: str, threads: int = 2, agnostic: str | Path | None = None,
                 retrieval: str | Path | None = None) -> None:
        """``method``: "ret-gr" or "obj-gr"; ``agnostic`` / ``retrieval``: the networks'
        weights (default the shipped ``cgnet/weights/agnostic.pt`` / ``retrieval.pt``);
        missing or wrong weights are a ``CheckpointError`` / ``BaselineError`` here."""
        import torch

        from cgnet.baselines import BaselineError, Networks

        if method not in ROBOT_BASELINES:
            raise BaselineError(f"baseline {method!r} unknown on the robot; use one of "
                                f"{', '.join(ROBOT_BASELINES)}")
        torch.set_num_threads(threads)
        self.name = method
        self.networks = Networks.load([method], agnostic=agnostic, retrieval=retrieval)
        self.vocab = self.networks.vocab
        self.weights = {"agnostic": "shipped" if agnostic is None else str(agnostic),
                        "retrieval": "shipped" if retrieval is None else str(retrieval)}

    def check(self, text: str) -> None:
        """``check_command`` with the networks' vocabulary."""
        check_command(text, self.vocab)

    def detect(self, frame: Frame, text: str, session: DemoSession | None = None
               ) -> Detection:
        import numpy as np

        from cgnet.baselines import box_of
        from cgnet.commands import mentions, registry_aliases

        self.check(text)
        named = mentions(text, registry_aliases())
        category = named[0] if named else None
        if self.name == "obj-gr" and category not in self.networks.categories:
            return Detection([], (Stage("obj_gr", 0, f"Obj-Gr is told the category the "
                                        f"command names; {text!r} names none it knows"),))
        out = self.networks.run_texts(frame.rgb, [text])
        rows = self.networks.answer(self.name, out, 0, category, np.random.default_rng(0))
        grasps = [Grasp(*map(float, r[:5]), score=float(r[5])) for r in rows]
        if self.name == "obj-gr":
            return Detection(grasps, (Stage("obj_gr", len(grasps), None,
                                            {"told_category": category}),))
        box = box_of(out.rows["retrieval"][0])
        box_list = None if box is None else [round(float(v), 2) for v in box]
        retrieval = Stage("object_retrieval", 0 if box is None else 1,
                          None if box is not None else "object retrieval: no box for "
                          f"{text!r}: the object is not there",
                          {"retrieval_box": box_list})
        return Detection(grasps, (retrieval, Stage("grasps_in_box", len(grasps))))


ROBOT_BASELINES = ("ret-gr", "obj-gr")  # BaselineDetector's methods


class OracleDetector:
    """The visible ground-truth grasps on the commanded object, best first; none when it
    is not on the table. The object is ``target`` when given, else the first category
    the command names that is on the table."""

    name = "oracle"

    def __init__(self, target: str | None = None) -> None:
        self.target = target

    def detect(self, frame: Frame, text: str, session: DemoSession) -> Detection:
        from cgnet.commands import mentions, registry_aliases

        wanted = [self.target] if self.target else mentions(text, registry_aliases())
        gts = session.ground_truth(frame)
        for category in wanted:
            for obj in session.scene.objects:
                if obj.category == category and obj.name in gts:
                    return Detection(gts[obj.name], (Stage("oracle", len(gts[obj.name])),))
        return Detection([], (Stage("oracle", 0),))


class FixedDetector:
    """Always the given grasps, whatever the command (for tests and replays)."""

    name = "fixed"

    def __init__(self, grasps: list[Grasp]) -> None:
        self.grasps = list(grasps)

    def detect(self, frame: Frame, text: str, session: DemoSession | None = None
               ) -> Detection:
        return Detection(list(self.grasps), (Stage("fixed", len(self.grasps)),))
