"""Hard-negative mining: the absent objects a trained CGNet wrongly accepts.

Runs the network over a dataset's train scenes with one command for each category
that is *not* in the scene (a train template, a random alias) and writes every
command it answers with grasps (the scene holds no such object, so any grasp is a
false acceptance) as a no-target sample::

    python -m cgnet.mine --data data/cgnet_v3 --out runs/neg19/v3.jsonl

One JSON line per acceptance: ``{"data" (the dataset dir's name), "scene_id",
"category", "alias", "template_id", "text", "target": -1, "score"}``, score the top
grasp's. ``cgnet.train --negatives FILE`` adds the lines to their scenes' samples, so
the network is fine-tuned on the mistakes it makes rather than on one random absent
category a scene. The file is appended scene by scene with a journal line per scene
done, so a stopped run resumes where it stopped (same arguments; a scene cut off
between its lines and its journal line is asked again, and ``read_negatives`` drops the
repeated lines).

Why hand-written: mining against a detector's own false positives is a loop over
our dataset format and our model; no library covers it.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cgnet.commands import Command, registry_aliases, sample_command
from cgnet.data.dataset import read_image
from cgnet.data.records import read_index
from cgnet.test_options import add_test_options, apply_test_options, test_settings

if TYPE_CHECKING:
    from cgnet.model import CGNet
    from cgnet.vocab import Vocabulary

TEMPLATE_SPLIT = "train"  # mining feeds training: never the test templates


def absent_commands(rng: np.random.Generator, present: Sequence[str],
                    aliases: dict[str, tuple[str, ...]]) -> list[Command]:
    """One train-template command for every category of ``aliases`` not in ``present``."""
    here = set(present)
    return [sample_command(rng, c, aliases, TEMPLATE_SPLIT) for c in sorted(aliases)
            if c not in here]


def mine_scene(model: CGNet, vocab: Vocabulary, image: np.ndarray,
               commands: Sequence[Command]) -> list[dict]:
    """The no-target samples among ``commands`` the model accepts on ``image``."""
    found = model.predict_many(image, [c.text for c in commands], vocab)
    return [{"category": c.category, "alias": c.alias, "template_id": c.template_id,
             "text": c.text, "target": -1, "score": round(g[0].score, 4)}
            for c, g in zip(commands, found, strict=True) if g]


def _done(journal: Path) -> set[str]:
    if not journal.exists():
        return set()
    return {json.loads(line)["scene_id"] for line in journal.read_text().splitlines() if line}


def mine(data: str | Path, out: str | Path, checkpoint: str | Path | None = None,
         seed: int = 0, limit: int | None = None, progress: bool = True,
         **settings: str | None) -> dict:
    """Mine ``data``'s train split into ``out`` (resumable); returns a summary.
    ``settings``: the test-time settings of ``apply_test_options``."""
    from tqdm import tqdm

    from cgnet.checkpoint import load_model

    model, vocab = load_model(checkpoint)
    apply_test_options(model, **settings)
    root = Path(data)
    records = read_index(root, "train")[:limit]
    aliases = registry_aliases()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    journal = out.with_suffix(".journal")
    done = _done(journal)
    todo = [r for r in records if r["scene_id"] not in done]
    with out.open("a") as fh, journal.open("a") as jh:
        for r in tqdm(todo, desc=f"mining {root.name}", disable=not progress):
            rng = np.random.default_rng([seed, int(r["index"])])
            present = [o["category"] for o in r["objects"]]
            commands = absent_commands(rng, present, aliases)
            for hit in mine_scene(model, vocab, read_image(root / r["image"]), commands):
                fh.write(json.dumps({"data": root.name, "scene_id": r["scene_id"], **hit}) + "\n")
            fh.flush()
            jh.write(json.dumps({"scene_id": r["scene_id"], "asked": len(commands)}) + "\n")
            jh.flush()
    return summarize(out)


def read_negatives(path: str | Path) -> dict[tuple[str, str], list[dict]]:
    """(dataset dir name, scene_id) -> the mined no-target samples of a ``mine`` file."""
    by_scene: dict[tuple[str, str], list[dict]] = {}
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            sample = {k: rec[k] for k in ("category", "alias", "template_id", "text")}
            samples = by_scene.setdefault((rec["data"], rec["scene_id"]), [])
            if all(s["text"] != sample["text"] for s in samples):  # a resumed scene's repeat
                samples.append({**sample, "target": -1})
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise ValueError(f"{path}:{n}: not a mined negative ({e})") from e
    return by_scene


def summarize(path: str | Path) -> dict:
    """Scenes asked, commands asked and accepted, the most accepted categories."""
    path = Path(path)
    journal = path.with_suffix(".journal")
    jobs = [json.loads(line) for line in journal.read_text().splitlines() if line]
    hits = [json.loads(line) for line in path.read_text().splitlines() if line]
    counts: dict[str, int] = {}
    for h in hits:
        counts[h["category"]] = counts.get(h["category"], 0) + 1
    return {"scenes": len(jobs), "asked": sum(j["asked"] for j in jobs), "accepted": len(hits),
            "scenes_with_one": len({h["scene_id"] for h in hits}),
            "by_category": dict(sorted(counts.items(), key=lambda kv: -kv[1]))}


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True, help="dataset directory (its train split is mined)")
    p.add_argument("--out", required=True, help="JSON-lines file of accepted absent commands")
    p.add_argument("--checkpoint", default=None, help="weights (default: the shipped ones)")
    p.add_argument("--seed", type=int, default=0, help="command sampling seed")
    p.add_argument("--limit", type=int, default=None, help="first N train scenes only")
    p.add_argument("--no-progress", action="store_true")
    add_test_options(p)
    args = p.parse_args(argv)
    try:
        summary = mine(args.data, args.out, args.checkpoint, args.seed, args.limit,
                       progress=not args.no_progress, **test_settings(args))
    except (OSError, ValueError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
