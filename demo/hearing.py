"""The speech stage of a trial: audio -> a cached recogniser -> ``Heard``.

Shared by the single-trial CLI (``demo.run``: a WAV file or the microphone)
and the trial batches (``demo.trials``: synthesized speech). A recogniser
loads its model once per process and is kept for the next utterance.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cgnet.vocab import Vocabulary, tokenize
from demo.session import Heard

if TYPE_CHECKING:  # the speech engines load on first use, not on import
    from demo.speech import Transcriber

_TRANSCRIBERS: dict[tuple[str, str | None, tuple[str, ...]], Transcriber] = {}


def transcriber(engine: str = "auto", vosk_model: str | Path | None = None,
                phrases: Sequence[str] = ()) -> Transcriber:
    """The recogniser for ``engine`` ("auto", "vosk", "whisper", "sphinx") biased to
    ``phrases``, built on first use and kept for this process."""
    from demo.speech import make_transcriber

    key = (engine, None if vosk_model is None else str(vosk_model), tuple(phrases))
    if key not in _TRANSCRIBERS:
        _TRANSCRIBERS[key] = make_transcriber(engine, vosk_model=vosk_model,
                                              phrases=list(phrases))
    return _TRANSCRIBERS[key]


def hear(audio: np.ndarray, rate: int, engine: str = "auto",
         vosk_model: str | Path | None = None, phrases: Sequence[str] = (),
         said: str | None = None, report: Callable[[str], None] | None = print,
         vocab: Vocabulary | None = None) -> Heard:
    """Transcribe one utterance (float32 mono ``audio`` at ``rate`` [Hz]).

    A transcript that names no object but holds a word ``vocab`` (the network's; default:
    the train commands') does not know, or a piece of an object name, is listened to
    again for an object name (``relisten``); the sentence it takes is the transcript, and
    ``Heard.relisten`` says what was heard first. A transcript that names one object is
    asked whether another object's look-alike name was said (``look_alike``: "stapler"
    -> "spanner") and which of its own names was said (``rename``: "the toothpaste to" ->
    "the toothpaste tube"); ``Heard.look_alike`` and ``Heard.renamed`` say what was heard
    when one is taken.
    ``said``: the words actually spoken, when known (synthesized speech); then
    ``Heard.exact`` says whether the transcript says them (``same_words``: equal after
    ``normalize_text``, wherever words are split), else it is None.
    """
    from demo.speech import same_words

    recogniser = transcriber(engine, vosk_model, phrases)
    heard = recogniser.transcribe(audio, rate)
    if report is not None:
        report(f"speech ({heard.engine}, {heard.seconds:.2f} s): heard {heard.text!r}")
    t0 = time.perf_counter()
    text, again, alike, named = second_opinions(recogniser, audio, rate, heard.text, vocab,
                                                report)
    seconds = heard.seconds
    if again is not None or alike is not None or named is not None:
        seconds += time.perf_counter() - t0
    exact = None if said is None else same_words(text, said)
    return Heard(transcript=text, exact=exact, engine=heard.engine, seconds=seconds,
                 relisten=None if again is None else again.to_dict(),
                 look_alike=None if alike is None or not alike.taken else alike.to_dict(),
                 renamed=None if named is None or not named.taken else named.to_dict())


def second_opinions(recogniser: Transcriber, audio: np.ndarray, rate: int, text: str,
                    vocab: Vocabulary | None = None,
                    report: Callable[[str], None] | None = None,
                    ) -> tuple[str, Relistened | None, Renamed | None, Renamed | None]:
    """The transcript the speech stage takes for whisper's ``text``: a transcript naming
    no object listened to again for one (``relisten``), then the object's name checked
    against other objects' look-alike names (``look_alike``) and against its own other
    names (``rename``). (the transcript, and what each of the three found)."""
    t0 = time.perf_counter()
    again = relisten(recogniser, audio, rate, text, vocab, report=report)
    if again is not None:
        if report is not None:
            report(f"speech ({time.perf_counter() - t0:.2f} s): {again.describe()}")
        text = again.text if again.taken else text
    text, alike, named = name_checks(recogniser, audio, rate, text, report)
    return text, again, alike, named


def name_checks(recogniser: Transcriber, audio: np.ndarray, rate: int, text: str,
                report: Callable[[str], None] | None = None
                ) -> tuple[str, Renamed | None, Renamed | None]:
    """The object name of a transcript checked against other objects' look-alike names
    (``look_alike``), then against its own other names (``rename``): (the transcript
    taken, what each found)."""
    found: list[Renamed | None] = []
    for second in (look_alike, rename):
        t1 = time.perf_counter()
        found.append(second(recogniser, audio, rate, text))
        if found[-1] is not None and found[-1].taken:
            if report is not None:
                report(f"speech ({time.perf_counter() - t1:.2f} s): {found[-1].describe()}")
            text = found[-1].text
    return text, found[0], found[1]


RELISTEN_MARGIN = 3.0  # [log-prob] the best object name's lead over every other category's
RELISTEN_SLACK = 4.0  # [log-prob] how much better the heard words may explain the audio


@dataclass(frozen=True)
class Relistened:
    """An object name listened for again (``relisten``).

    heard: the transcript; text: the best sentence, which replaces it when ``taken``;
    alias / category: the object name it puts in place of the unknown words; margin: its
    score's lead over the best sentence naming another category; gap: how much better the
    heard words scored (negative: worse) [summed log-probability]."""

    heard: str
    text: str
    alias: str
    category: str
    margin: float
    gap: float
    taken: bool

    def describe(self) -> str:
        """The speech stage's line about it."""
        if self.taken:
            return (f"listened again for an object name: {self.text!r} ({self.alias!r} "
                    f"leads every other object by {self.margin:.1f})")
        why = (f"it leads the next object by only {self.margin:.1f}"
               if self.margin < RELISTEN_MARGIN else
               f"the heard words explain the audio better by {self.gap:.1f}")
        return f"listened again for an object name: none taken (best {self.alias!r}: {why})"

    def to_dict(self) -> dict[str, object]:
        return {"heard": self.heard, "text": self.text, "alias": self.alias,
                "category": self.category, "margin": round(self.margin, 3),
                "gap": round(self.gap, 3), "taken": self.taken}


def _sentence(words: Sequence[str]) -> str:
    text = " ".join(words)
    return text[:1].upper() + text[1:] + "."


RELISTEN_SPELLED = 5  # names most like the heard words in spelling, in the first pass
RELISTEN_SHORTLIST = 3  # categories whose every name is then listened for
RELISTEN_WIDEN = 5  # categories whose best name is then tried in the widened run


def relisten(transcriber: Transcriber, audio: np.ndarray, rate: int, text: str,
             vocab: Vocabulary | None = None,
             report: Callable[[str], None] | None = None) -> Relistened | None:
    """The object name of a command whose transcript names none, listened for again.

    Only for a transcript that names no object (no alias: ``cgnet.commands.mentions``) and
    holds a word ``vocab`` (default: the train commands') does not know or a word of an
    object name ("could you pass me the stanner", "the grip strength in her": the network
    would only guess at the first and reads the second in pieces), and only with a
    recogniser that can score sentences (whisper: ``WhisperTranscriber.sentence_scores``).
    Object names are put in place of the first run of such words and each sentence is
    scored on the audio without the prompt, as are the heard words, in three passes: each
    category's first name and the ``RELISTEN_SPELLED`` names spelled most like the run
    (``difflib``); every name of the ``RELISTEN_SHORTLIST`` categories that scored best;
    the best name of each of the ``RELISTEN_WIDEN`` best categories in place of the run
    widened by up to one word on either side ("hand grippa" -> "hand gripper"). The best
    sentence is taken when it leads every scored sentence naming another category by
    ``RELISTEN_MARGIN`` and the heard words do not explain the audio better by more than
    ``RELISTEN_SLACK`` (a word heard far more clearly than any object name, "hammer",
    stays unknown): ``taken``. None when not asked. ``report`` is told before the scoring
    starts (40-65 sentences, about 1 s on one thread). docs/decisions.md has how often
    each happens."""
    import difflib

    from cgnet.commands import mentions, registry_aliases, training_vocabulary
    from demo.detectors import object_words
    from demo.speech import normalize_text

    scorer = getattr(transcriber, "sentence_scores", None)
    if scorer is None or mentions(text, registry_aliases()):
        return None
    vocab = training_vocabulary() if vocab is None else vocab
    words = normalize_text(text).split()

    def odd(word: str) -> bool:  # unknown to the network, or a piece of an object name
        return any(t not in vocab or t in object_words() for t in tokenize(word))

    odd_at = [i for i, w in enumerate(words) if odd(w)]
    if not odd_at:
        return None
    first = last = odd_at[0]
    while last + 1 < len(words) and last + 1 in odd_at:
        last += 1
    if report is not None:
        report(f"speech: {text!r} names no object the model knows; listening again for "
               "an object name")
    aliases = registry_aliases()
    names = {a: c for c, group in aliases.items() for a in group}
    candidates: dict[str, tuple[str, str]] = {}  # sentence -> (alias, category)
    own = _sentence(words)
    scores: dict[str, float] = {}

    def listen(pairs: Iterable[tuple[str, int, int]], also: Sequence[str] = ()) -> None:
        """Score the sentences with each alias in place of words[lo:hi] (and ``also``)."""
        new: dict[str, tuple[str, str]] = {}
        for alias, lo, hi in pairs:
            if 0 <= lo and hi <= len(words):
                sentence = _sentence([*words[:lo], *normalize_text(alias).split(),
                                      *words[hi:]])
                if sentence not in candidates:
                    new.setdefault(sentence, (alias, names[alias]))
        texts = [*also, *new]
        scores.update(zip(texts, scorer(audio, rate, texts), strict=True))
        candidates.update(new)

    def best_first(by: str) -> list[str]:  # categories or aliases, best scored first
        best: dict[str, float] = {}
        for sentence, (alias, category) in candidates.items():
            key = category if by == "category" else alias
            best[key] = max(best.get(key, -math.inf), scores[sentence])
        return sorted(best, key=best.__getitem__, reverse=True)

    run = " ".join(words[first:last + 1])
    spelled = sorted(names, key=lambda a: -difflib.SequenceMatcher(
        None, run, normalize_text(a)).ratio())[:RELISTEN_SPELLED]
    listen(((a, first, last + 1) for a in [*(group[0] for group in aliases.values()),
                                           *spelled]), also=[own])
    listen((a, first, last + 1) for c in best_first("category")[:RELISTEN_SHORTLIST]
           for a in aliases[c])
    by_alias = best_first("alias")
    leaders = [next(a for a in by_alias if names[a] == c)
               for c in best_first("category")[:RELISTEN_WIDEN]]
    listen((a, lo, hi) for a in leaders for lo in (first, first - 1)
           for hi in (last + 1, last + 2))
    best = max(candidates, key=scores.__getitem__)
    alias, category = candidates[best]
    rival = max((scores[t] for t, (_, c) in candidates.items() if c != category),
                default=-math.inf)
    margin, gap = scores[best] - rival, scores[own] - scores[best]
    return Relistened(heard=text, text=best, alias=alias, category=category, margin=margin,
                      gap=gap, taken=margin >= RELISTEN_MARGIN and gap <= RELISTEN_SLACK)


RENAME_GAIN = 1.0  # [log-prob] how much better another name of the object must explain the audio
RENAME_WIDEN = 2  # words on either side of the heard name that another name may take in


@dataclass(frozen=True)
class Renamed:
    """Another name for the object a transcript names, listened for: one of its own
    (``rename``) or another object's look-alike name (``look_alike``; ``replaces`` set).

    heard: the transcript; text: the best sentence with that name, which replaces it when
    ``taken``; alias / category: the name and its object; gain: how much better it explains
    the audio than the heard words [summed log-probability]; replaces: the heard name, for
    a look-alike."""

    heard: str
    text: str
    alias: str
    category: str
    gain: float
    taken: bool
    replaces: str | None = None  # the heard name, when ``alias`` is another object's

    def describe(self) -> str:
        """The speech stage's line about it."""
        if self.taken and self.replaces is not None:
            return (f"listened again for a look-alike object name: {self.text!r} "
                    f"({self.alias!r} explains the audio {self.gain:.1f} better than "
                    f"{self.replaces!r})")
        if self.taken:
            return (f"listened again for which name of the {self.category} was said: "
                    f"{self.text!r} ({self.alias!r} better by {self.gain:.1f})")
        return f"kept the name heard (best other: {self.alias!r}, {self.gain:+.1f})"

    def to_dict(self) -> dict[str, object]:
        out = {"heard": self.heard, "text": self.text, "alias": self.alias,
               "category": self.category, "gain": round(self.gain, 3), "taken": self.taken}
        return out if self.replaces is None else {**out, "replaces": self.replaces}


def rename(transcriber: Transcriber, audio: np.ndarray, rate: int,
           text: str) -> Renamed | None:
    """Which name of the object ``text`` names was said ("Give me the toothpaste to
    please." -> "Give me the toothpaste tube please.").

    Only for a transcript naming exactly one object (one alias, ``mention_spans``) and a
    recogniser that scores sentences (whisper). Every alias of that object is put in place
    of the heard one, widened by up to ``RENAME_WIDEN`` words on either side ("roller
    tape" -> "roll of tape", "the toothpaste" -> "the tube of toothpaste"), never with
    fewer words than it replaces (a sentence missing a word said scores almost as well as
    the whole, so candidates that drop words are not asked). Each candidate and the heard
    words are scored on the audio without the prompt; the best is ``taken`` when it is
    ``RENAME_GAIN`` better. The object never changes, only its name: the network is asked
    about the same object either way. About 1 s on two cores (~20 sentences; none for a
    one-name object such as "apple"). docs/decisions.md has how often each
    happens. None when not asked."""
    from cgnet.commands import registry_aliases

    named = _named_once(transcriber, text)
    if named is None:
        return None
    scorer, words, start, end, category = named
    candidates: dict[str, str] = {}
    for lo in range(start, max(start - RENAME_WIDEN, 0) - 1, -1):
        for hi in range(end, min(end + RENAME_WIDEN, len(words)) + 1):
            for alias in registry_aliases()[category]:
                name = tokenize(alias)
                if len(name) >= hi - lo:
                    candidates.setdefault(_sentence([*words[:lo], *name, *words[hi:]]), alias)
    candidates.pop(_sentence(words), None)
    if not candidates:
        return None
    best, gain = _best_over_heard(scorer, audio, rate, words, candidates)
    return Renamed(heard=text, text=best, alias=candidates[best], category=category,
                   gain=gain, taken=gain >= RENAME_GAIN)


def _named_once(transcriber: Transcriber, text: str
                ) -> tuple[Callable[..., list[float]], list[str], int, int, str] | None:
    """(the recogniser's sentence scorer, the transcript's tokens, the first and end token
    of the object name, its category) for a transcript that names exactly one object and a
    recogniser that scores sentences; else None."""
    from cgnet.commands import mention_spans, registry_aliases

    scorer = getattr(transcriber, "sentence_scores", None)
    spans = mention_spans(text, registry_aliases()) if scorer is not None else []
    if len(spans) != 1 or len(spans[0][2]) != 1:
        return None
    start, end, (category,) = spans[0]
    return scorer, tokenize(text), start, end, category


def _best_over_heard(scorer: Callable[..., list[float]], audio: np.ndarray, rate: int,
                     words: Sequence[str], candidates: Iterable[str]) -> tuple[str, float]:
    """The best of ``candidates`` on the audio and its lead over the heard ``words``."""
    own = _sentence(words)
    texts = [own, *candidates]
    scores = dict(zip(texts, scorer(audio, rate, texts), strict=True))
    best = max(texts[1:], key=scores.__getitem__)
    return best, scores[best] - scores[own]


LOOK_ALIKE_RATIO = 0.4  # difflib ratio of another object's name to the heard one to be asked


def look_alike(transcriber: Transcriber, audio: np.ndarray, rate: int,
               text: str) -> Renamed | None:
    """Whether another object's look-alike name was said in place of the one heard ("Could
    you give me the stapler?" for "... the spanner?").

    Only for a transcript naming exactly one object and a recogniser that scores sentences
    (whisper). The other objects' names that look like the heard name (``difflib`` ratio
    at least ``LOOK_ALIKE_RATIO`` on the normalised words: about 12 a name) are put in its
    place, and each sentence and the heard one are scored on the audio without the prompt
    (which holds one name per object, so it pulls the beam towards those: "stapler" is in
    it, "spanner" is not). The best is ``taken`` only when it beats the heard words by
    ``RELISTEN_MARGIN``: another object is fetched, so the audio must say so clearly.
    About 1 s on two cores (~13 sentences). None when not asked."""
    import difflib

    from cgnet.commands import registry_aliases
    from demo.speech import normalize_text

    named = _named_once(transcriber, text)
    if named is None:
        return None
    scorer, words, start, end, category = named
    heard_name = " ".join(words[start:end])
    candidates: dict[str, tuple[str, str]] = {}
    for other, names in registry_aliases().items():
        for alias in names if other != category else ():
            if len(tokenize(alias)) >= end - start and difflib.SequenceMatcher(
                    None, heard_name, normalize_text(alias)).ratio() >= LOOK_ALIKE_RATIO:
                sentence = _sentence([*words[:start], *tokenize(alias), *words[end:]])
                candidates.setdefault(sentence, (alias, other))
    if not candidates:
        return None
    best, gain = _best_over_heard(scorer, audio, rate, words, candidates)
    alias, other = candidates[best]
    return Renamed(heard=text, text=best, alias=alias, category=other, gain=gain,
                   taken=gain >= RELISTEN_MARGIN, replaces=heard_name)
