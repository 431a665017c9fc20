"""The speech stage's relisten on spoken commands: how often it is asked, what it takes, how
long it takes. Prints JSON; progress on stderr.

    python -m benchmarks.relisten [--voices piper-joe,espeak-en-us,espeak-en-gb] [--snr 30]
                                  [--threads 1] [--limit N]

Utterances: every registry alias of every category in a spoken command
(``demo.experiments.spoken_command``, seeded per alias and voice), and commands naming
household objects the registry does not have (``UNKNOWN``: nothing may be taken for
them), each said by every voice over white noise at ``--snr`` dB (the voice experiment's
30). Whisper transcribes each with the demo's phrases as its prompt (as ``demo.trials``
does), on ``--threads`` threads; ``demo.hearing.relisten`` is run on every transcript and
timed where it is asked (a transcript naming no object with an odd word). Reported:
utterances, asked, taken with the said object (right), taken with another (wrong), taken
for an unknown object (wrong too), the seconds of relisten (median, max) and of the whole
speech stage where it was asked (transcript + second opinions, median, max), and each
asked utterance. Compare revisions with ``python -m benchmarks.against REV --
benchmarks.relisten``.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import numpy as np

from benchmarks.report import emit
from cgnet.commands import registry_aliases
from demo.experiments import spoken_command
from demo.hearing import name_checks, relisten
from demo.speech import synthesize
from demo.speech.errors import SpeechError
from demo.speech.stt import WhisperTranscriber
from demo.trials import phrases

UNKNOWN = ("hammer", "kettle", "spoon", "ladle", "candle", "teapot", "sponge", "lamp",
           "fork", "whisk", "ruler", "eraser", "clock", "paintbrush", "calculator",
           "frying pan", "light bulb", "padlock", "flashlight", "comb")
VOICES = ("piper-joe", "espeak-en-us", "espeak-en-gb")


def utterances(voices: tuple[str, ...]) -> list[dict]:
    """(text said, the category it names or None, voice, seed) for every alias and voice."""
    items = [(alias, category) for category, aliases in sorted(registry_aliases().items())
             for alias in aliases] + [(name, None) for name in UNKNOWN]
    out = []
    for i, (name, category) in enumerate(items):
        for j, voice in enumerate(voices):
            rng = np.random.default_rng((i, j, 7))
            out.append({"text": spoken_command(rng, name), "category": category,
                        "voice": voice, "seed": i * len(voices) + j})
    return out


def median(values: list[float]) -> float | None:
    return round(float(np.median(values)), 3) if values else None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--voices", default=",".join(VOICES))
    p.add_argument("--snr", type=float, default=30.0, help="white noise [dB]")
    p.add_argument("--threads", type=int, default=1, help="whisper's CPU threads")
    p.add_argument("--limit", type=int, default=None, help="the first N utterances only")
    args = p.parse_args(argv)
    voices = tuple(v for v in args.voices.split(",") if v)
    try:  # every voice speaks and whisper loads, before any work
        for voice in voices:
            synthesize("pass me the pliers", voice)
        recogniser = WhisperTranscriber(phrases=list(phrases()), cpu_threads=args.threads)
    except SpeechError as e:
        p.error(str(e))
    items = utterances(voices)[: args.limit]
    asked: list[dict] = []
    for n, item in enumerate(items, 1):
        audio, rate = synthesize(item["text"], item["voice"], snr_db=args.snr,
                                 rng=np.random.default_rng(item["seed"]))
        heard = recogniser.transcribe(audio, rate)
        t0 = time.perf_counter()
        found = relisten(recogniser, audio, rate, heard.text)
        seconds = time.perf_counter() - t0
        if found is not None:  # the rest of the speech stage: the name checks
            t1 = time.perf_counter()
            name_checks(recogniser, audio, rate, found.text if found.taken else heard.text)
            stage = heard.seconds + seconds + time.perf_counter() - t1
            asked.append({**item, "heard": heard.text, "taken": found.taken,
                          "took": found.category if found.taken else None,
                          "text_taken": found.text if found.taken else None,
                          "margin": round(found.margin, 2), "gap": round(found.gap, 2),
                          "seconds": round(seconds, 3), "stage_seconds": round(stage, 3)})
        if n % 25 == 0 or n == len(items):
            print(f"relisten: {n}/{len(items)} utterances, {len(asked)} asked",
                  file=sys.stderr, flush=True)
    taken = [a for a in asked if a["taken"]]
    report = {
        "utterances": len(items), "asked": len(asked), "taken": len(taken),
        "taken_right": sum(a["took"] == a["category"] for a in taken),
        "taken_wrong": sum(a["category"] is not None and a["took"] != a["category"]
                           for a in taken),
        "taken_unknown": sum(a["category"] is None for a in taken),
        "relisten_s": {"median": median([a["seconds"] for a in asked]),
                       "max": max((a["seconds"] for a in asked), default=None)},
        "stage_s": {"median": median([a["stage_seconds"] for a in asked]),
                    "max": max((a["stage_seconds"] for a in asked), default=None)},
        "threads": args.threads, "snr_db": args.snr, "machine": platform.machine(),
        "cases": asked,
    }
    emit(report, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
