"""Whisper on the voice experiment's own utterances, for prompts of several sizes.

    python -m benchmarks.voice_stt --seeds 4,5,6,7 [--max-words 150,190] [--jsonl FILE]

For every spec of ``demo.experiments.voice_specs(seed)`` the audio the voice trial
would hear (``demo.trials.spoken_audio``: the same TTS voice and seeded noise) goes through
whisper (the bundled tiny.en, 1 thread) once per prompt: ``whisper_prompt`` over the
demo's ``command_phrases()`` cut at each ``--max-words``. No scene, no robot. Prints
JSON: per prompt, exact transcripts (``same_words``) and "object heard" (an alias of
the target in the transcript), in all, per seed and per target; ``--jsonl`` also writes
one line per utterance with every transcript.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from cgnet.commands import mentions, registry_aliases
from demo.experiments import voice_specs
from demo.run import command_phrases
from demo.speech import same_words
from demo.speech.stt import WhisperTranscriber, whisper_prompt
from demo.trials import spoken_audio


def _ints(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}") from None


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.voice_stt",
                                description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=_ints, default=[0], help="voice experiment seeds, e.g. 4,5")
    p.add_argument("--max-words", type=_ints, default=[150, 190],
                   help="prompt sizes to compare [words of command_phrases()]")
    p.add_argument("--jsonl", type=Path, default=None, help="one line per utterance")
    return p.parse_args(argv)


@functools.lru_cache(maxsize=1)
def _aliases() -> dict[str, tuple[str, ...]]:
    return registry_aliases()


def heard_target(transcript: str, target: str) -> bool:
    """Whether the transcript names ``target`` (``cgnet.commands.mentions``, as the
    demo reads commands)."""
    return target in mentions(transcript, _aliases())


def run(args: argparse.Namespace) -> dict:
    phrases = command_phrases()
    transcriber = WhisperTranscriber(phrases=phrases, cpu_threads=1)
    prompts = {str(w): whisper_prompt(phrases, w) for w in args.max_words}
    specs = [(seed, s) for seed in args.seeds for s in voice_specs(seed)]
    counts = {k: {"exact": 0, "heard": 0, "exact_per_seed": Counter(),
                  "heard_per_target": Counter()} for k in prompts}
    out = args.jsonl.open("w") if args.jsonl else None
    try:
        for seed, spec in tqdm(specs, desc="utterances", file=sys.stderr):
            audio, rate = spoken_audio(spec)
            row = {"seed": seed, "id": spec.id, "voice": spec.voice, "said": spec.text}
            for key, prompt in prompts.items():
                transcriber.prompt = prompt
                text = transcriber.transcribe(audio, rate).text
                exact, heard = same_words(text, spec.text), heard_target(text, spec.target)
                c = counts[key]
                c["exact"] += exact
                c["heard"] += heard
                c["exact_per_seed"][str(seed)] += exact
                c["heard_per_target"][spec.target] += heard
                row[key] = {"heard": text, "exact": exact, "object_heard": heard}
            if out:
                out.write(json.dumps(row) + "\n")
                out.flush()
    finally:
        if out:
            out.close()
    return {"seeds": args.seeds, "utterances": len(specs),
            "prompt_words": {k: len(p.split()) if p else 0 for k, p in prompts.items()},
            "results": {k: {**v, "exact_per_seed": dict(v["exact_per_seed"]),
                            "heard_per_target": dict(v["heard_per_target"])}
                        for k, v in counts.items()}}


def main(argv: Sequence[str] | None = None) -> None:
    print(json.dumps(run(parse_args(argv)), indent=2))


if __name__ == "__main__":
    main()
