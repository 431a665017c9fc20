"""Offline speech benchmark: every installed recogniser on TTS-spoken commands.

For each STT engine (vosk only with an English model: --vosk-model or
$VOSK_MODEL_PATH), each vocabulary condition, each TTS voice and each noise level
(clean and white noise at --snr dB), it transcribes the 20 commands below and
reports the exact-match rate (demo.speech.same_words: equal after normalize_text,
i.e. lower case, punctuation stripped, numbers as words, wherever words are split),
the rate at which the object name was heard, and the transcription time per utterance
[s]. Prints JSON; progress on stderr.

Vocabulary conditions (the `phrases` given to the recogniser):
  open            none: the engine's own language model
  cgnet-words     the words of cgnet's training vocabulary (Vocabulary.words)
  cgnet-commands  every cgnet template filled with every category alias
  closed          exactly the 20 benchmark commands (an upper bound)

    python -m benchmarks.speech [--engines whisper,sphinx] [--vocabularies open,closed]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Sequence

import numpy as np

from cgnet.commands import registry_aliases, templates, training_vocabulary
from demo.speech import make_transcriber, normalize_text, same_words, synthesize
from demo.speech.audio import add_noise
from demo.speech.errors import SpeechError
from demo.speech.stt import VOSK_MODEL_ENV, Transcriber, installed_engines

COMMANDS: tuple[tuple[str, str], ...] = (  # (what is said, the object it names)
    ("Pass me the pliers.", "pliers"),
    ("Could you give me the banana, please?", "banana"),
    ("Hand me the roll of tape.", "tape"),
    ("Give me the screwdriver.", "screwdriver"),
    ("I need the wrench.", "wrench"),
    ("Please pass me the apple.", "apple"),
    ("Can you hand me the toothpaste?", "toothpaste"),
    ("Fetch the stapler for me.", "stapler"),
    ("Bring me the mobile phone.", "mobile phone"),
    ("Pass me the bottle.", "bottle"),
    ("Give me the pen, please.", "pen"),
    ("Hand me the mouse.", "mouse"),
    ("Could you pass me the umbrella?", "umbrella"),
    ("I would like the remote controller.", "remote controller"),
    ("Get me the cup.", "cup"),
    ("Pass me the knife.", "knife"),
    ("Hand me the headset.", "headset"),
    ("Give me the glasses.", "glasses"),
    ("Can you pass me the toothbrush?", "toothbrush"),
    ("Please give me the wallet.", "wallet"),
)
VOICES = ("piper-joe", "espeak-en-us", "espeak-en-gb")
VOCABULARIES = ("open", "cgnet-words", "cgnet-commands", "closed")
MISHEARD_SHOWN = 3


def vocabulary(name: str) -> list[str] | None:
    """The phrase list of a vocabulary condition (None: unconstrained)."""
    if name == "open":
        return None
    if name == "closed":
        return [text for text, _ in COMMANDS]
    if name == "cgnet-words":
        return training_vocabulary().words
    return [t.fill(alias) for t in templates() for names in registry_aliases().values()
            for alias in names]


def speak(voices: Sequence[str], snrs: Sequence[float | None], seed: int) -> list[dict]:
    """Every command in every voice at every noise level, audio at the voice's rate."""
    clips = []
    for v, voice in enumerate(voices):
        for i, (text, obj) in enumerate(COMMANDS):
            clean, rate = synthesize(text, voice)
            for snr in snrs:
                rng = np.random.default_rng([seed, v, i])
                audio = clean if snr is None else add_noise(clean, snr, rng)
                noise = "clean" if snr is None else f"{snr:g} dB"
                clips.append(dict(text=text, object=obj, voice=voice, noise=noise,
                                  audio=audio, rate=rate))
    return clips


def score(transcriber: Transcriber, clips: list[dict]) -> list[dict]:
    """One row per (voice, noise): n, exact-match and object rates, timing."""
    groups: dict[tuple[str, str], list[tuple[dict, str, float]]] = {}
    for n, clip in enumerate(clips, 1):
        print(f"\r{transcriber.engine}: {n}/{len(clips)}", end="", file=sys.stderr, flush=True)
        heard = transcriber.transcribe(clip["audio"], clip["rate"])
        key = (clip["voice"], clip["noise"])
        groups.setdefault(key, []).append((clip, heard.text, heard.seconds))
    rows = []
    for (voice, noise), items in groups.items():
        exact = [same_words(c["text"], t) for c, t, _ in items]
        found = [f" {c['object']} " in f" {normalize_text(t)} " for c, t, _ in items]
        seconds = np.array([s for _, _, s in items])
        pairs = zip(items, exact, strict=True)
        misheard = [dict(said=c["text"], heard=t) for (c, t, _), ok in pairs if not ok]
        rows.append(dict(voice=voice, noise=noise, n=len(items),
                         exact=round(float(np.mean(exact)), 3),
                         object_heard=round(float(np.mean(found)), 3),
                         seconds_mean=round(float(seconds.mean()), 3),
                         seconds_max=round(float(seconds.max()), 3),
                         misheard=misheard[:MISHEARD_SHOWN]))
    return rows


def run(args: argparse.Namespace) -> dict:
    snrs = [None, *args.snr]
    started = time.perf_counter()
    clips = speak(args.voices, snrs, args.seed)
    report = dict(
        command="python -m benchmarks.speech " + " ".join(sys.argv[1:]),
        machine=platform.processor() or platform.machine(),
        seed=args.seed, commands=len(COMMANDS), voices=list(args.voices),
        noise=["clean", *[f"{s:g} dB" for s in args.snr]],
        normalisation="lower case, punctuation stripped, hyphens as spaces, numbers as words",
        tts_seconds=round(time.perf_counter() - started, 2), results=[], skipped=[],
    )
    for engine in args.engines:
        if engine == "vosk" and not args.vosk_model:
            report["skipped"].append(f"vosk: no English model (--vosk-model or ${VOSK_MODEL_ENV})")
            continue
        for vocab_name in args.vocabularies:
            loading = time.perf_counter()
            try:
                transcriber = make_transcriber(engine, vosk_model=args.vosk_model,
                                               phrases=vocabulary(vocab_name))
            except (SpeechError, ImportError) as err:
                report["skipped"].append(f"{engine}/{vocab_name}: {err}")
                continue
            load_seconds = time.perf_counter() - loading
            print(f"\n{engine}/{vocab_name}", file=sys.stderr)
            rows = score(transcriber, clips)
            report["results"].append(dict(
                engine=engine, vocabulary=vocab_name, load_seconds=round(load_seconds, 2),
                exact=round(float(np.mean([r["exact"] for r in rows])), 3),
                object_heard=round(float(np.mean([r["object_heard"] for r in rows])), 3),
                seconds_mean=round(float(np.mean([r["seconds_mean"] for r in rows])), 3),
                by_condition=rows,
            ))
    return report


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engines", type=lambda s: s.split(","),
                        default=[e for e in ("vosk", "whisper", "sphinx")
                                 if e in installed_engines()])
    parser.add_argument("--vocabularies", type=lambda s: s.split(","),
                        default=list(VOCABULARIES), help=f"from {VOCABULARIES}")
    parser.add_argument("--voices", type=lambda s: s.split(","), default=list(VOICES))
    parser.add_argument("--snr", type=float, nargs="*", default=[20.0], help="noise SNRs [dB]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--vosk-model", default=None, help=f"default: ${VOSK_MODEL_ENV}")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.vocabularies) - set(VOCABULARIES))
    if unknown:
        parser.error(f"unknown vocabularies {unknown}; choose from {VOCABULARIES}")
    if args.vosk_model is None:
        args.vosk_model = os.environ.get(VOSK_MODEL_ENV)
    return args


def main(argv: Sequence[str] | None = None) -> None:
    print(json.dumps(run(parse_args(argv)), indent=2, ensure_ascii=False))


if __name__ == "__main__":
    main()
