"""Text normalisation shared by transcripts, grammars and exact-match scoring.

`normalize_text` lower-cases, writes numbers as words ("2" -> "two",
"3.5" -> "three point five"), turns hyphens, slashes and underscores into
spaces, drops every other punctuation mark except apostrophes inside words
("it's", "i'd": recognisers' dictionaries spell them so) and collapses
whitespace. Letters of any script are kept, so Korean survives.

`only_filler` tells a transcript with no command in it: empty, or only the words a
recogniser writes for silence or noise ("you", "you you", "Thank you.").
"""

from __future__ import annotations

import re
from collections.abc import Sequence

_ONES = (
    "zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen "
    "fifteen sixteen seventeen eighteen nineteen"
).split()
_TENS = "_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()
_SCALES = ((10**9, "billion"), (10**6, "million"), (1000, "thousand"), (100, "hundred"))

_NUMBER = re.compile(r"\d+(?:\.\d+)?")
_SEPARATORS = re.compile(r"[-/_]")
_NOT_WORD = re.compile(r"[^\w\s']|(?<!\w)'|'(?!\w)")
_APOSTROPHES = str.maketrans({"\u2019": "'", "\u2018": "'", "`": "'"})


def number_to_words(n: int) -> str:
    """English words for a non-negative integer: 42 -> "forty two"."""
    if n < 0:
        raise ValueError(f"number_to_words takes n >= 0, got {n}")
    if n < 20:
        return _ONES[n]
    if n < 100:
        tens, ones = divmod(n, 10)
        return _TENS[tens] + (f" {_ONES[ones]}" if ones else "")
    for scale, name in _SCALES:
        if n >= scale:
            head, rest = divmod(n, scale)
            tail = f" {number_to_words(rest)}" if rest else ""
            return f"{number_to_words(head)} {name}{tail}"
    raise AssertionError("unreachable")


def _spell_number(match: re.Match[str]) -> str:
    whole, _, fraction = match.group(0).partition(".")
    words = number_to_words(int(whole))
    if fraction:
        words += " point " + " ".join(_ONES[int(d)] for d in fraction)
    return f" {words} "


def normalize_text(text: str) -> str:
    """Canonical form of an utterance for grammars and exact-match comparison."""
    text = _NUMBER.sub(_spell_number, text.lower().translate(_APOSTROPHES))
    text = _SEPARATORS.sub(" ", text)
    text = _NOT_WORD.sub("", text)
    return " ".join(text.split())


def same_words(heard: str, said: str) -> bool:
    """Whether a transcript says what was said: equal after ``normalize_text``, ignoring
    where words are split ("screw driver" = "screwdriver", "cell phone" = "cellphone")."""
    return normalize_text(heard).replace(" ", "") == normalize_text(said).replace(" ", "")


def vocabulary(phrases: Sequence[str]) -> list[str]:
    """The distinct normalised words of `phrases`, in order of first use."""
    return list(dict.fromkeys(word for p in phrases for word in normalize_text(p).split()))


FILLER_WORDS = frozenset(
    "you thank thanks bye uh um umm hmm mm mhm ah oh so okay ok for watching".split()
)
"""Words a recogniser writes for a recording with no speech in it (whisper: "you", "Thank
you.", "Thanks for watching!") or a speaker writes before a command; no command is made
of them alone."""


def only_filler(text: str) -> bool:
    """Whether `text` holds no word but `FILLER_WORDS` (an empty text included)."""
    return all(word in FILLER_WORDS for word in normalize_text(text).split())
