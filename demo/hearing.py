"""The speech stage of a trial: audio -> a cached recogniser -> ``Heard``.

Shared by the single-trial CLI (``demo.run``: a WAV file or the microphone)
and the trial batches (``demo.trials``: synthesized speech). A recogniser
loads its model once per process and is kept for the next utterance.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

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
         said: str | None = None, report: Callable[[str], None] | None = print) -> Heard:
    """Transcribe one utterance (float32 mono ``audio`` at ``rate`` [Hz]).

    ``said``: the words actually spoken, when known (synthesized speech); then
    ``Heard.exact`` says whether the transcript says them (``same_words``: equal after
    ``normalize_text``, wherever words are split), else it is None.
    """
    from demo.speech import same_words

    heard = transcriber(engine, vosk_model, phrases).transcribe(audio, rate)
    if report is not None:
        report(f"speech ({heard.engine}, {heard.seconds:.2f} s): heard {heard.text!r}")
    exact = None if said is None else same_words(heard.text, said)
    return Heard(transcript=heard.text, exact=exact, engine=heard.engine, seconds=heard.seconds)
