"""Command templates and the commands built from them ("Pass me the pliers.").

The templates live in ``templates.json`` next to this file: each has an id,
a grammatical ``structure`` (one of ``STRUCTURES``), a ``split`` ("train" or
"test": test templates are held out, only test scenes use them) and a text
with placeholders: ``{obj}`` (a category alias), ``{be}`` ("is"/"are") and
``{it}`` ("it"/"them"), the last two agreeing with the alias in number.

Aliases come from the object registry (``objects.model.categories()``:
category name -> aliases, the name first) or from any mapping of the same
shape, so tests can pass a fake one. Both splits draw from all aliases.

A command names exactly one category: ``mentions`` spots category aliases
(the longest alias wins, so "phone charger" names the charger, and the modal
verb in "can you ..." is not the noun "can"), and ``ambiguities`` lists every
template + alias combination that would name another category as well.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from cgnet.vocab import Vocabulary, tokenize

TEMPLATES_FILE = Path(__file__).with_name("templates.json")
TEMPLATE_SPLITS = ("train", "test")
STRUCTURES = (
    "verb_object",  # Pass me the {obj}.
    "subject_verb_object",  # I need the {obj}.
    "polite",  # Please hand me the {obj}.
    "for_me",  # Fetch that {obj} for me.
    "question",  # Can you hand me the {obj}?
    "object_first",  # The {obj} is the one I need.
    "indirect",  # It would be great if you could pass me the {obj}.
)
PLACEHOLDERS = ("{obj}", "{be}", "{it}")
# Words that are both a category alias and a modal verb: a modal use stands next to a
# pronoun and not after a determiner ("can you", "you can"; but "the can I need").
MODAL_WORDS = frozenset({"can"})
PRONOUNS = frozenset({"i", "you", "we", "u"})
DETERMINERS = frozenset({"the", "that", "this", "a", "my", "your", "one"})

Aliases = Mapping[str, Sequence[str]]  # category name -> aliases (the name first)


class TemplateError(ValueError):
    """Bad template file, unknown split or category, or no category to choose from."""


@dataclass(frozen=True)
class Template:
    id: str
    structure: str
    split: str
    text: str

    def fill(self, alias: str) -> str:
        """The command text for ``alias``, with ``{be}`` / ``{it}`` in agreement."""
        plural = is_plural(alias)
        return (self.text.replace("{obj}", alias).replace("{be}", "are" if plural else "is")
                .replace("{it}", "them" if plural else "it"))


@dataclass(frozen=True)
class Command:
    text: str
    category: str
    alias: str
    template_id: str


def is_plural(alias: str) -> bool:
    """Whether an alias reads as plural ("pliers", "glasses", "cans"; not "glass", "bus")."""
    last = alias.split()[-1].lower() if alias.strip() else ""
    return last.endswith("s") and not last.endswith(("ss", "us", "is"))


@lru_cache(maxsize=4)
def load_templates(path: Path = TEMPLATES_FILE) -> tuple[Template, ...]:
    """All templates of the file, checked (ids unique, known structures and splits)."""
    rows = json.loads(Path(path).read_text())["templates"]
    out = tuple(Template(r["id"], r["structure"], r["split"], r["text"]) for r in rows)
    problems = []
    ids = [t.id for t in out]
    if len(set(ids)) != len(ids):
        problems.append("duplicate template ids")
    if len({t.text for t in out}) != len(out):
        problems.append("duplicate template texts")
    for t in out:
        if t.structure not in STRUCTURES:
            problems.append(f"{t.id}: structure {t.structure!r} not in {STRUCTURES}")
        if t.split not in TEMPLATE_SPLITS:
            problems.append(f"{t.id}: split {t.split!r} not in {TEMPLATE_SPLITS}")
        if t.text.count("{obj}") != 1:
            problems.append(f"{t.id}: needs exactly one {{obj}}")
        rest = t.text
        for p in PLACEHOLDERS:
            rest = rest.replace(p, "")
        if "{" in rest or "}" in rest:
            problems.append(f"{t.id}: unknown placeholder in {t.text!r}; use {PLACEHOLDERS}")
    if problems:
        raise TemplateError(f"{path}: " + "; ".join(problems))
    return out


def templates(split: str | None = None) -> tuple[Template, ...]:
    """The templates of one split ("train" or "test"), or all with ``split=None``."""
    if split is not None and split not in TEMPLATE_SPLITS:
        raise TemplateError(f"unknown template split {split!r}; use one of {TEMPLATE_SPLITS}")
    return tuple(t for t in load_templates() if split is None or t.split == split)


def template_by_id(template_id: str) -> Template:
    for t in load_templates():
        if t.id == template_id:
            return t
    raise TemplateError(f"unknown template id {template_id!r}")


def registry_aliases() -> dict[str, tuple[str, ...]]:
    """Category name -> aliases of the object registry."""
    from objects.model import categories

    return {name: tuple(cat.aliases) for name, cat in sorted(categories().items())}


def sample_command(rng: np.random.Generator, category: str, aliases: Aliases,
                   split: str = "train") -> Command:
    """A command naming ``category``: a random template of ``split`` and a random alias."""
    if category not in aliases:
        raise TemplateError(f"unknown category {category!r}; known: {', '.join(sorted(aliases))}")
    pool = templates(split)
    template = pool[int(rng.integers(len(pool)))]
    names = aliases[category]
    alias = names[int(rng.integers(len(names)))]
    return Command(template.fill(alias), category, alias, template.id)


def sample_absent(rng: np.random.Generator, present: Sequence[str], aliases: Aliases) -> str:
    """A category of ``aliases`` that is not in ``present``."""
    pool = sorted(set(aliases) - set(present))
    if not pool:
        raise TemplateError("every category is present; no absent one to name")
    return pool[int(rng.integers(len(pool)))]


def _phrases(aliases: Aliases) -> dict[tuple[str, ...], set[str]]:
    table: dict[tuple[str, ...], set[str]] = {}
    for cat, names in aliases.items():
        for name in names:
            table.setdefault(tuple(tokenize(name)), set()).add(cat)
    return table


def mentions(text: str, aliases: Aliases) -> list[str]:
    """Categories named in ``text``, in order, by greedy longest alias match on tokens.

    An alias shared by two categories yields both (that is an ambiguity). A
    modal word (``MODAL_WORDS``) next to a pronoun, not after a determiner, is a
    verb, not a name.
    """
    return _spot(tokenize(text), _phrases(aliases))


def mention_spans(text: str, aliases: Aliases) -> list[tuple[int, int, list[str]]]:
    """Where ``mentions`` finds its names: (first token, end token, categories) on
    ``tokenize(text)``, in order."""
    return _spans(tokenize(text), _phrases(aliases))


def _spot(tokens: Sequence[str], table: dict[tuple[str, ...], set[str]]) -> list[str]:
    return [cat for _, _, cats in _spans(tokens, table) for cat in cats]


def _spans(tokens: Sequence[str],
           table: dict[tuple[str, ...], set[str]]) -> list[tuple[int, int, list[str]]]:
    longest = max((len(p) for p in table), default=0)
    found: list[tuple[int, int, list[str]]] = []
    i = 0
    while i < len(tokens):
        for n in range(min(longest, len(tokens) - i), 0, -1):
            phrase = tuple(tokens[i:i + n])
            if phrase in table and not _modal_use(tokens, i, n):
                found.append((i, i + n, sorted(table[phrase])))
                i += n
                break
        else:
            i += 1
    return found


def _modal_use(tokens: Sequence[str], i: int, n: int) -> bool:
    if n != 1 or tokens[i] not in MODAL_WORDS:
        return False
    before = tokens[i - 1] if i > 0 else ""
    after = tokens[i + 1] if i + 1 < len(tokens) else ""
    return before not in DETERMINERS and (before in PRONOUNS or after in PRONOUNS)


def ambiguities(aliases: Aliases, temps: Sequence[Template] | None = None) -> list[str]:
    """Every template + alias whose command does not name exactly its own category."""
    problems = []
    table = _phrases(aliases)
    for t in templates() if temps is None else temps:
        for cat, names in aliases.items():
            for name in names:
                text = t.fill(name)
                named = _spot(tokenize(text), table)
                if named != [cat]:
                    problems.append(f"{t.id} + {name!r}: {text!r} names {named}, not [{cat!r}]")
    return problems


def training_vocabulary(aliases: Aliases | None = None) -> Vocabulary:
    """The vocabulary of the train templates (both number forms) and all aliases."""
    aliases = registry_aliases() if aliases is None else aliases
    both_forms = {"{obj}": " ", "{be}": " is are ", "{it}": " it them "}
    texts = []
    for t in templates("train"):
        text = t.text
        for placeholder, words in both_forms.items():
            text = text.replace(placeholder, words)
        texts.append(text)
    texts += [a for names in aliases.values() for a in names]
    return Vocabulary.from_texts(texts)
