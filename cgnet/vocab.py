"""Tokenizer and word vocabulary of the command encoder (pure Python + numpy).

Tokens: the text is lower-cased, curly apostrophes become ``'``, and a token
is a run of letters or digits, optionally joined by inner apostrophes. So
``"I'd"`` -> ``"i'd"`` and ``"What's"`` -> ``"what's"`` stay one token (as a
speech recogniser writes them), apostrophes at a word's edge are dropped
(``"'pliers'"`` -> ``"pliers"``) and every other character (punctuation,
hyphens) separates tokens (``"t-shirt"`` -> ``"t"``, ``"shirt"``).

Ids: ``<pad>`` = 0, ``<unk>`` = 1 (every word not in the vocabulary), then the
words in sorted order. ``to_dict`` / ``from_dict`` use plain JSON types only,
so a checkpoint loaded with ``torch.load(weights_only=True)`` can hold one.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

import numpy as np

PAD = "<pad>"
UNK = "<unk>"
PAD_ID = 0
UNK_ID = 1
_TOKEN = re.compile(r"[^\W_]+(?:'[^\W_]+)*")
_APOSTROPHES = str.maketrans({"\u2019": "'", "\u2018": "'", "\u02bc": "'", "`": "'"})


class VocabularyError(ValueError):
    """A vocabulary that cannot be built or loaded as given."""


def tokenize(text: str) -> list[str]:
    """Lower-case word tokens of ``text`` (see the module docstring for the rules)."""
    return _TOKEN.findall(text.translate(_APOSTROPHES).lower())


class Vocabulary:
    """Word <-> id map with ``<pad>`` = 0 and ``<unk>`` = 1."""

    def __init__(self, words: Iterable[str]) -> None:
        uniq = sorted(set(words))
        bad = [w for w in uniq if w in (PAD, UNK) or tokenize(w) != [w]]
        if bad:
            raise VocabularyError(f"not single lower-case tokens (or reserved): {bad[:10]}")
        self._itos = [PAD, UNK, *uniq]
        self._stoi = {w: i for i, w in enumerate(self._itos)}

    @classmethod
    def from_texts(cls, texts: Iterable[str]) -> Vocabulary:
        """The vocabulary of every token of ``texts``."""
        return cls(w for t in texts for w in tokenize(t))

    tokenize = staticmethod(tokenize)

    @property
    def words(self) -> list[str]:
        """The known words without ``<pad>``/``<unk>`` (a speech recogniser's grammar)."""
        return self._itos[2:]

    def __len__(self) -> int:
        return len(self._itos)

    def __contains__(self, word: str) -> bool:
        return word in self._stoi and word not in (PAD, UNK)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Vocabulary) and self._itos == other._itos

    def __hash__(self) -> int:
        return hash(tuple(self._itos))

    def __repr__(self) -> str:
        return f"Vocabulary({len(self)} ids)"

    def encode(self, text: str) -> list[int]:
        """Token ids of ``text``; unknown words -> ``UNK_ID``; no padding."""
        return [self._stoi.get(w, UNK_ID) for w in tokenize(text)]

    def decode(self, ids: Iterable[int]) -> str:
        """Space-joined words of ``ids``, ``<pad>`` dropped, unknown ids as ``<unk>``."""
        n = len(self._itos)
        return " ".join(self._itos[i] if 0 <= i < n else UNK for i in map(int, ids) if i != PAD_ID)

    def encode_batch(self, texts: Sequence[str],
                     max_len: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """int64 ids [C, L] padded with 0 and lengths [C] (at least 1 column; ``max_len``
        truncates)."""
        seqs = [self.encode(t)[:max_len] for t in texts]
        lengths = np.array([len(s) for s in seqs], dtype=np.int64)
        ids = np.zeros((len(seqs), max(1, int(lengths.max(initial=0)))), dtype=np.int64)
        for i, s in enumerate(seqs):
            ids[i, : len(s)] = s
        return ids, lengths

    def to_dict(self) -> dict[str, list[str]]:
        """Plain JSON-able form: ``{"itos": [...]}`` (id order, specials first)."""
        return {"itos": list(self._itos)}

    @classmethod
    def from_dict(cls, d: dict) -> Vocabulary:
        itos = list(d.get("itos", ()))
        if itos[:2] != [PAD, UNK]:
            raise VocabularyError(f"a vocabulary dict starts with {PAD!r}, {UNK!r}; got {itos[:2]}")
        vocab = cls(itos[2:])
        if vocab._itos != itos:
            raise VocabularyError("vocabulary words must be unique and sorted")
        return vocab
