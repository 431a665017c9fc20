"""Whisper on the voice experiment's own utterances, for prompts of several sizes.

    python -m benchmarks.voice_stt --seeds 4,5,6,7 [--max-words 150,190] [--margin 0.2]
                                   [--unknown-objects] [--jsonl FILE]

For every spec of ``demo.experiments.voice_specs(seed)`` the audio the voice trial
would hear (``demo.trials.spoken_audio``: the same TTS voice and seeded noise) goes through
whisper (the bundled tiny.en, 1 thread) once per prompt: ``whisper_prompt`` over the
demo's ``command_phrases()`` cut at each ``--max-words``. Three transcripts are scored
from one decoding (``beam_hypotheses``: the beam's final hypotheses, the first of which
is what ``WhisperTranscriber`` returns): ``"<words>"``, the beam's best (the
transcriber's); ``"<words>/vocab"``, what a vocabulary rescoring would take
(``fewest_unknown``: of those within ``--margin`` of the best, the first with the
fewest words outside ``command_phrases()``; a study of session 24, not shipped: it
turns unknown words into the wrong known object, "spanner" heard as "stapler");
``"<words>/relisten"``, with ``demo.hearing.relisten`` (a transcript naming no object,
with a word the network does not know, listened to again for an object name); and
``"<words>/rename"``, what the demo's speech stage takes (``second_opinions``: the
relisten, then ``look_alike`` and ``rename``, whether another object's look-alike name or
another name of the same object was said).
``--unknown-objects``: each command's object name is replaced by a noun the network does
not know (``UNKNOWN_OBJECTS``: "hammer", "plate", ...), spoken by the same voice, to
count how often an object name is put in its place. No scene, no
robot. Prints JSON: per prompt and decoder, exact transcripts (``same_words``), "object
heard" (an alias of the target in the transcript) and transcripts naming any object, in
all, per seed and per target;
``--jsonl`` also writes one line per utterance with every transcript.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cgnet.commands import mentions, registry_aliases
from demo.experiments import TrialSpec, voice_specs
from demo.hearing import second_opinions
from demo.run import command_phrases
from demo.speech import same_words
from demo.speech.audio import ENGINE_RATE, as_mono, resample
from demo.speech.stt import WhisperTranscriber, whisper_prompt
from demo.speech.text import normalize_text, vocabulary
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
    p.add_argument("--margin", type=float, default=0.2,
                   help="how far below the best a rescored hypothesis may score [log-prob/token]")
    p.add_argument("--unknown-objects", action="store_true",
                   help="name objects the network does not know instead (UNKNOWN_OBJECTS)")
    p.add_argument("--jsonl", type=Path, default=None, help="one line per utterance")
    return p.parse_args(argv)


UNKNOWN_OBJECTS = ("hammer", "plate", "spoon", "fork", "bowl", "kettle", "ladle", "sponge",
                   "candle", "pencil", "scissors", "whisk")
"""Nouns that no command the network was trained on uses (none is in its vocabulary)."""


def with_unknown_objects(specs: Sequence[TrialSpec]) -> list[TrialSpec]:
    """``specs`` with the object name in each text (the longest alias of its target
    found) replaced by the next of ``UNKNOWN_OBJECTS`` in turn; a spec whose text names
    no alias of its target is left out."""
    out = []
    for spec in specs:
        low = spec.text.lower()
        said = [a for a in sorted(_aliases()[spec.target], key=len, reverse=True) if a in low]
        if not said:
            continue
        i = low.index(said[0])
        noun = UNKNOWN_OBJECTS[len(out) % len(UNKNOWN_OBJECTS)]
        out.append(dataclasses.replace(spec, text=spec.text[:i] + noun
                                       + spec.text[i + len(said[0]):]))
    return out


@functools.lru_cache(maxsize=1)
def _aliases() -> dict[str, tuple[str, ...]]:
    return registry_aliases()


def heard_target(transcript: str, target: str) -> bool:
    """Whether the transcript names ``target`` (``cgnet.commands.mentions``, as the
    demo reads commands)."""
    return target in mentions(transcript, _aliases())


def beam_hypotheses(transcriber: WhisperTranscriber, audio: np.ndarray
                    ) -> list[tuple[str, float]]:
    """The beam's final hypotheses for one utterance of 16 kHz audio (at most 30 s),
    best first: (text, CTranslate2's score: the mean log-probability per token). The
    decoding of ``transcriber``'s ``transcribe`` (its prompt, beam, suppressed tokens and
    features; the first hypothesis is its transcript, ``test_voice_stt_benchmark``), with
    all ``beam_size`` hypotheses returned; [] when whisper hears no speech (its test:
    p(no speech) > 0.6 and a mean log-probability < -1)."""
    from faster_whisper.transcribe import get_suppressed_tokens

    model, tokenizer = transcriber._model, transcriber.tokenizer
    previous = tokenizer.encode(" " + transcriber.prompt.strip()) if transcriber.prompt else []
    prompt = model.get_prompt(tokenizer, previous, without_timestamps=True)
    encoded, _ = transcriber.encode(audio)
    result = model.model.generate(
        encoded, [prompt], beam_size=transcriber.beam_size,
        num_hypotheses=transcriber.beam_size, return_scores=True, return_no_speech_prob=True,
        suppress_blank=True, suppress_tokens=get_suppressed_tokens(tokenizer, [-1]),
        max_length=model.max_length)[0]
    hyps = [(tokenizer.decode(ids).strip(), float(score))
            for ids, score in zip(result.sequences_ids, result.scores, strict=True)]
    first = result.sequences_ids[0] if hyps else []
    if not hyps or (result.no_speech_prob > 0.6
                    and hyps[0][1] * len(first) / (len(first) + 1) < -1.0):
        return []
    return hyps


def fewest_unknown(hyps: Sequence[tuple[str, float]], words: frozenset[str],
                   margin: float) -> str:
    """Of ``hyps`` (best first) within ``margin`` of the best score, the first with the
    fewest words outside ``words``; "" for none."""
    if not hyps:
        return ""
    close = [h for h in hyps if h[1] >= hyps[0][1] - margin]
    return min(close, key=lambda h: sum(w not in words
                                        for w in normalize_text(h[0]).split()))[0]


def _count(c: dict, row: dict, key: str, seed: int, spec: TrialSpec, text: str) -> None:
    exact, heard = same_words(text, spec.text), heard_target(text, spec.target)
    named = bool(mentions(text, _aliases()))
    c["exact"] += exact
    c["heard"] += heard
    c["names_an_object"] += named
    c["exact_per_seed"][str(seed)] += exact
    c["heard_per_target"][spec.target] += heard
    row[key] = {"heard": text, "exact": exact, "object_heard": heard, "names_an_object": named}


def run(args: argparse.Namespace) -> dict:
    phrases = command_phrases()
    transcriber = WhisperTranscriber(phrases=phrases, cpu_threads=1)
    prompts = {str(w): whisper_prompt(phrases, w) for w in args.max_words}
    specs = [(seed, s) for seed in args.seeds
             for s in (with_unknown_objects if args.unknown_objects else list)(voice_specs(seed))]
    keys = [f"{k}{d}" for k in prompts for d in ("", "/vocab", "/relisten", "/rename")]
    words = frozenset(vocabulary(phrases))
    counts = {k: {"exact": 0, "heard": 0, "names_an_object": 0, "exact_per_seed": Counter(),
                  "heard_per_target": Counter()} for k in keys}
    out = args.jsonl.open("w") if args.jsonl else None
    try:
        for seed, spec in tqdm(specs, desc="utterances", file=sys.stderr):
            audio, rate = spoken_audio(spec)
            row = {"seed": seed, "id": spec.id, "voice": spec.voice, "said": spec.text}
            samples = resample(as_mono(audio), rate, ENGINE_RATE)  # as transcribe does
            for size, prompt in prompts.items():
                transcriber.prompt = prompt
                hyps = beam_hypotheses(transcriber, samples)
                best = hyps[0][0] if hyps else ""
                taken, again, _, _ = second_opinions(transcriber, audio, rate, best)
                texts = {size: best, f"{size}/vocab": fewest_unknown(hyps, words, args.margin),
                         f"{size}/relisten": again.text if again and again.taken else best,
                         f"{size}/rename": taken}
                for key, text in texts.items():
                    _count(counts[key], row, key, seed, spec, text)
            if out:
                out.write(json.dumps(row) + "\n")
                out.flush()
    finally:
        if out:
            out.close()
    return {"seeds": args.seeds, "utterances": len(specs), "margin": args.margin,
            "unknown_objects": args.unknown_objects,
            "prompt_words": {k: len(p.split()) if p else 0 for k, p in prompts.items()},
            "results": {k: {**v, "exact_per_seed": dict(v["exact_per_seed"]),
                            "heard_per_target": dict(v["heard_per_target"])}
                        for k, v in counts.items()}}


def main(argv: Sequence[str] | None = None) -> None:
    print(json.dumps(run(parse_args(argv)), indent=2))


if __name__ == "__main__":
    main()
