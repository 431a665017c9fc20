"""Trial specs: the spec line of ``demo.trials`` and the paper's three experiments.

A spec line is one JSON object (docs/design.md)::

    {"text": "pass me the pliers", "objects": ["pliers", "cup"], "target": "pliers",
     "seed": 3, "scene": "multi", "unseen": true, "voice": "piper-joe",
     "arrangement": "covered", "snr_db": 20, "id": "voice-07", "experiment": "voice"}

Only ``text`` is required. ``objects``: categories the scene must hold (the
rest are drawn from the seed); ``target``: the commanded category, which the
scene then holds; ``null`` = the commanded object is absent (``objects`` must
then say what is on the table), a missing key = the first category the text
names; ``seed`` (0): the scene's seed; ``scene`` ("clutter"): single, multi
or clutter (a clutter scene with ``objects`` holds exactly those);
``unseen`` (false): instances of the unseen split; ``voice`` (null = typed):
a TTS voice of ``demo.speech.VOICES`` speaks the text; ``snr_db``: white
noise at this SNR over the speech; ``arrangement`` ("scatter"), on_top or
covered; ``id``: the trial's id (default: its position, "0007"), unique in
a batch; ``experiment``: the experiment it belongs to (for the summary);
``meshes``: names of the batch's own mesh objects (``demo.trials
--object-dir``) to put on the table, counted among its objects (a target
category may be one of theirs).

The experiments are generated deterministically from a seed, on unseen
instances, after the paper's physical experiments (docs/design.md):

- ``single``: each of the 8 test objects alone, 10 commands naming it (test
  templates, aliases cycled) and 5 naming another category (target null):
  120 trials.
- ``multi``: each test object among 4 distractors, 5 trials lying on top of
  another object and 5 partly covered by one: 80 trials.
- ``voice``: 33 spoken trials among 4 distractors, 17 with the target in the
  open and 16 partly covered; piper and espeak voices alternate and the
  commands carry the words a person adds ("could you", "on the table",
  "please"), over a quiet room's noise (``VOICE_SNR_DB``).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cgnet.commands import registry_aliases, templates
from demo.run import named_categories
from objects.categories.paper_objects import TEST_OBJECTS
from objects.meshes import MeshObject
from objects.model import ObjectError, categories, get_category
from objects.scene import ARRANGEMENTS, KINDS, SceneConfig, flat_lead, needs_target

SPEC_KEYS = ("id", "experiment", "text", "objects", "target", "seed", "scene", "unseen", "voice",
             "arrangement", "snr_db", "meshes")
ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,79}")
SINGLE_NAMED, SINGLE_OTHER = 10, 5  # per test object
MULTI_PER_ARRANGEMENT = 5  # per test object: on_top, covered
VOICE_VISIBLE, VOICE_COVERED = 17, 16
MULTI_DISTRACTORS = 4
VOICE_SNR_DB = 30.0  # [dB] white noise under the speech: a quiet room
SPOKEN_VERBS = ("pass me", "hand me", "give me", "bring me", "get me")
PIPER_VOICES = ("piper-joe",)
ESPEAK_VOICES = ("espeak-en-us", "espeak-en-gb", "espeak-en-us-f")


class SpecError(ValueError):
    """A spec line that cannot run: bad JSON, an unknown key, category or voice..."""


@dataclass(frozen=True)
class TrialSpec:
    """One trial to run (see the module docstring for the fields)."""

    text: str
    objects: tuple[str, ...] | None = None
    target: str | None = None
    seed: int = 0
    scene: str = "clutter"
    unseen: bool = False
    voice: str | None = None
    arrangement: str = "scatter"
    snr_db: float | None = None
    id: str | None = None
    experiment: str | None = None
    meshes: tuple[MeshObject, ...] = ()

    def scene_config(self) -> SceneConfig:
        n_objects = None
        if self.scene == "clutter" and (self.objects or self.meshes):
            n_objects = (len(set(self.objects or ())) + len(self.meshes)
                         + needs_target(self.target, self.objects, self.meshes))
        return SceneConfig(kind=self.scene, objects=self.objects, n_objects=n_objects,
                           target=self.target, split="unseen" if self.unseen else "train",
                           arrangement=self.arrangement, meshes=self.meshes)

    def to_dict(self) -> dict[str, Any]:
        """The spec line's object (every key written, so the line is explicit; the
        ``meshes`` key only when the trial has some)."""
        d = {k: getattr(self, k) for k in SPEC_KEYS}
        d["objects"] = None if self.objects is None else list(self.objects)
        d["meshes"] = [m.name for m in self.meshes]
        if not d["meshes"]:
            del d["meshes"]
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict())


@dataclass(frozen=True)
class SpecEntry:
    """A batch's line: its position, its trial id, and the spec or why it cannot run."""

    index: int  # 0-based position in the batch
    id: str
    spec: TrialSpec | None
    error: str | None = None
    raw: Mapping[str, Any] | None = None  # the line's JSON object, when it parsed


# ---------------------------------------------------------------- validation
_TYPES: dict[str, tuple[tuple[type, ...], str]] = {  # key -> (JSON types, what it must be)
    "objects": ((list,), "a list of categories"), "target": ((str,), "a category or null"),
    "seed": ((int,), "an integer >= 0"), "scene": ((str,), f"one of {KINDS}"),
    "unseen": ((bool,), "true or false"), "voice": ((str,), "a voice name or null"),
    "arrangement": ((str,), f"one of {ARRANGEMENTS}"),
    "snr_db": ((int, float), "a number [dB] or null"), "id": ((str,), "a string"),
    "experiment": ((str,), "an experiment name or null"),
    "meshes": ((list,), "a list of mesh object names (from --object-dir)")}


def _check_types(d: Mapping[str, Any]) -> None:
    """Every present, non-null key has its JSON type (true/false is not a number)."""
    for key, (types, what) in _TYPES.items():
        v = d.get(key)
        if v is not None and (isinstance(v, bool) and bool not in types
                              or not isinstance(v, types)):
            raise SpecError(f"{key!r} must be {what}, got {v!r}")


def _category(name: object, key: str) -> str:
    if not isinstance(name, str):
        raise SpecError(f"{key!r} must hold category names, got {name!r}")
    try:
        return get_category(name).name
    except ObjectError:
        raise SpecError(f"unknown category {name!r} in {key!r}; known: "
                        f"{', '.join(sorted(categories()))}") from None


def _target(d: Mapping[str, Any], text: str, objects: tuple[str, ...] | None,
            meshes: Sequence[MeshObject] = ()) -> str | None:
    """The commanded category on the table (None: absent), checked against the text."""
    named = named_categories(text)
    if "target" in d:
        target = None if d["target"] is None else _category(d["target"], "target")
    else:
        target = named[0] if named else None
    if target is not None and target not in named:
        raise SpecError(f"the text {text!r} does not name the target {target!r} "
                        f"(it names {named or 'nothing'})")
    if target is None:
        if not objects and not meshes:
            raise SpecError("a trial whose commanded object is absent (target null) needs "
                            "'objects': the categories on the table")
        on_table = set(objects or ()) | {m.category for m in meshes}
        present = [c for c in named if c in on_table]
        if present:
            raise SpecError(f"target is null (absent) but the text names {present}, "
                            f"which 'objects' puts on the table")
    return target


def _meshes(names: Sequence[object], known: Mapping[str, MeshObject]) -> tuple[MeshObject, ...]:
    out = []
    for name in names:
        if not isinstance(name, str) or name not in known:
            have = (f"the batch's objects are {sorted(known)}" if known else
                    "give the directory of your objects with --object-dir")
            raise SpecError(f"unknown mesh object {name!r} in 'meshes'; {have}")
        out.append(known[name])
    return tuple(out)


def spec_from_dict(d: Mapping[str, Any], default_id: str | None = None,
                   meshes: Mapping[str, MeshObject] | None = None) -> TrialSpec:
    """A checked spec from a spec line's object (``meshes``: the batch's mesh objects by
    name); ``SpecError`` says what is wrong."""
    from demo.speech import VOICES

    if not isinstance(d, Mapping):
        raise SpecError(f"a spec line is a JSON object, got {type(d).__name__}")
    unknown = sorted(set(d) - set(SPEC_KEYS))
    if unknown:
        raise SpecError(f"unknown keys {unknown}; a spec line has {list(SPEC_KEYS)}")
    if not isinstance(d.get("text"), str) or not d["text"].strip():
        raise SpecError("'text' (the command) is required, a non-empty string")
    _check_types(d)
    text = d["text"]
    objects = None if d.get("objects") is None else tuple(
        _category(o, "objects") for o in d["objects"])
    on_table = _meshes(d.get("meshes") or [], meshes or {})
    target = _target(d, text, objects, on_table)
    seed = d.get("seed") or 0
    if seed < 0:
        raise SpecError(f"'seed' must be an integer >= 0, got {seed}")
    voice = d.get("voice")
    if voice is not None and voice not in VOICES:
        raise SpecError(f"unknown voice {voice!r}; voices: {', '.join(VOICES)}")
    if d.get("snr_db") is not None and voice is None:
        raise SpecError("'snr_db' adds noise to speech: it needs a 'voice'")
    experiment = d.get("experiment")
    if experiment is not None and experiment not in EXPERIMENTS:
        raise SpecError(f"unknown experiment {experiment!r}; use one of {list(EXPERIMENTS)}")
    trial_id = d.get("id", default_id)
    if trial_id is not None and not ID_PATTERN.fullmatch(trial_id):
        raise SpecError(f"id {trial_id!r} must be 1-80 letters, digits, '_', '-' or '.' "
                        "(it names the trial's files)")
    spec = TrialSpec(text=text, objects=objects, target=target, seed=seed,
                     scene=d.get("scene") or "clutter", unseen=bool(d.get("unseen", False)),
                     voice=voice, arrangement=d.get("arrangement") or "scatter",
                     snr_db=None if d.get("snr_db") is None else float(d["snr_db"]),
                     id=trial_id, experiment=experiment, meshes=on_table)
    try:
        spec.scene_config()
    except ObjectError as e:
        raise SpecError(str(e)) from None
    return spec


def parse_lines(lines: Sequence[str], source: str = "spec",
                meshes: Mapping[str, MeshObject] | None = None) -> list[SpecEntry]:
    """The entries of a batch's lines (blank lines skipped; ``meshes``: the batch's mesh
    objects by name). A bad line becomes an entry with ``error`` set ("spec line 3:
    ..."); the other lines are unaffected."""
    entries: list[SpecEntry] = []
    seen: set[str] = set()
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        index = len(entries)
        default_id = f"{index:04d}"
        raw: Any = None
        try:
            try:
                raw = json.loads(line)
            except json.JSONDecodeError as e:
                raise SpecError(f"bad JSON: {e}") from None
            spec = spec_from_dict(raw, default_id, meshes)
            trial_id = spec.id or default_id
            if trial_id in seen:
                raise SpecError(f"duplicate id {trial_id!r}: ids are unique in a batch")
        except SpecError as e:
            trial_id = raw.get("id") if isinstance(raw, dict) else None
            if not isinstance(trial_id, str) or not ID_PATTERN.fullmatch(trial_id) \
                    or trial_id in seen:
                trial_id = default_id
            while trial_id in seen:
                trial_id += "-bad"
            seen.add(trial_id)
            entries.append(SpecEntry(index, trial_id, None, f"{source} line {lineno}: {e}",
                                     raw if isinstance(raw, dict) else None))
            continue
        seen.add(trial_id)
        entries.append(SpecEntry(index, trial_id, spec, None, raw))
    return entries


def spec_lines(specs: Sequence[TrialSpec]) -> list[str]:
    return [s.to_json() for s in specs]


# ---------------------------------------------------------------- experiments
def _slug(category: str) -> str:
    return category.replace(" ", "_")


def _commands(rng: np.random.Generator, category: str, n: int) -> list[str]:
    """``n`` test-split commands naming ``category``: distinct templates, aliases cycled
    from a shuffled list so every alias is used before any repeats."""
    pool = templates("test")
    aliases = registry_aliases()[category]
    order = rng.permutation(len(pool))
    alias_order = rng.permutation(len(aliases))
    return [pool[int(order[i % len(pool)])].fill(aliases[int(alias_order[i % len(aliases)])])
            for i in range(n)]


def _others(rng: np.random.Generator, exclude: Sequence[str], n: int) -> list[str]:
    pool = [c for c in sorted(categories()) if c not in exclude]
    return [pool[int(i)] for i in rng.choice(len(pool), size=n, replace=False)]


def _distractors(rng: np.random.Generator, target: str, arrangement: str) -> list[str]:
    """4 distinct distractors; for on_top / covered the first is a support / cover."""
    if arrangement not in ("on_top", "covered"):
        return _others(rng, [target], MULTI_DISTRACTORS)
    lead = flat_lead(rng, target, arrangement)
    return [lead, *_others(rng, [target, lead], MULTI_DISTRACTORS - 1)]


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(1_000_000))


def single_specs(seed: int = 0) -> list[TrialSpec]:
    """Each test object alone: 10 commands naming it, 5 naming another category."""
    specs = []
    for i, obj in enumerate(TEST_OBJECTS):
        rng = np.random.default_rng((seed, 1, i))
        named = [(f"named-{k:02d}", text, obj)
                 for k, text in enumerate(_commands(rng, obj, SINGLE_NAMED))]
        other = [(f"other-{k:02d}", _commands(rng, c, 1)[0], None)
                 for k, c in enumerate(_others(rng, [obj], SINGLE_OTHER))]
        for suffix, text, target in named + other:
            specs.append(dict(id=f"single-{_slug(obj)}-{suffix}", experiment="single",
                              text=text, target=target, objects=[obj], seed=_seed(rng),
                              scene="single", unseen=True))
    return [spec_from_dict(d) for d in specs]


def multi_specs(seed: int = 0) -> list[TrialSpec]:
    """Each test object among 4 distractors: 5 on top of one, 5 partly covered by one
    (the first distractor is the support or the cover: ``objects.scene.flat_lead``)."""
    specs = []
    for i, obj in enumerate(TEST_OBJECTS):
        rng = np.random.default_rng((seed, 2, i))
        texts = _commands(rng, obj, 2 * MULTI_PER_ARRANGEMENT)
        for k, text in enumerate(texts):
            arrangement = "on_top" if k < MULTI_PER_ARRANGEMENT else "covered"
            specs.append(dict(id=f"multi-{_slug(obj)}-{arrangement}-{k:02d}",
                              experiment="multi", text=text, target=obj,
                              objects=[obj, *_distractors(rng, obj, arrangement)],
                              seed=_seed(rng), scene="multi", unseen=True,
                              arrangement=arrangement))
    return [spec_from_dict(d) for d in specs]


def spoken_command(rng: np.random.Generator, alias: str) -> str:
    """A command as a person says it: a verb phrase with at least one of "could you",
    "on the table" and "please" added ("could you pass me the pliers on the table please")."""
    verb = SPOKEN_VERBS[int(rng.integers(len(SPOKEN_VERBS)))]
    could, table, please = (bool(b) for b in rng.integers(0, 2, size=3))
    if not (could or table or please):
        could, table, please = [(True, False, False), (False, True, False),
                                (False, False, True)][int(rng.integers(3))]
    text = f"{verb} the {alias}" + (" on the table" if table else "")
    if could:
        text = "could you " + text
    if please:
        text = "please " + text if not could and rng.integers(2) else text + " please"
    return text


def voice_specs(seed: int = 0) -> list[TrialSpec]:
    """33 spoken trials among 4 distractors: 17 targets in the open, then 16 partly
    covered; the targets cycle over the test objects; piper and espeak voices alternate."""
    specs = []
    for k in range(VOICE_VISIBLE + VOICE_COVERED):
        rng = np.random.default_rng((seed, 3, k))
        obj = TEST_OBJECTS[k % len(TEST_OBJECTS)]
        aliases = registry_aliases()[obj]
        visible = k < VOICE_VISIBLE
        arrangement = "scatter" if visible else "covered"
        voice = PIPER_VOICES[(k // 2) % len(PIPER_VOICES)] if k % 2 == 0 \
            else ESPEAK_VOICES[(k // 2) % len(ESPEAK_VOICES)]
        specs.append(dict(id=f"voice-{k:02d}-{_slug(obj)}-{'visible' if visible else 'covered'}",
                          experiment="voice",
                          text=spoken_command(rng, aliases[int(rng.integers(len(aliases)))]),
                          target=obj, objects=[obj, *_distractors(rng, obj, arrangement)],
                          seed=_seed(rng), scene="multi", unseen=True, voice=voice,
                          arrangement=arrangement, snr_db=VOICE_SNR_DB))
    return [spec_from_dict(d) for d in specs]


EXPERIMENTS: dict[str, Callable[[int], list[TrialSpec]]] = {
    "single": single_specs, "multi": multi_specs, "voice": voice_specs}


def experiment_specs(name: str, seed: int = 0) -> list[TrialSpec]:
    """The specs of experiment ``name`` ("single", "multi", "voice") from ``seed``."""
    if name not in EXPERIMENTS:
        raise SpecError(f"unknown experiment {name!r}; use one of {list(EXPERIMENTS)}")
    return EXPERIMENTS[name](seed)
