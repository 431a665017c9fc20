"""Energy-based voice activity: when a spoken command has ended (``EnergyEndpointer``), and
whether a recording holds any speech at all (``holds_speech``)."""

from __future__ import annotations

import numpy as np

from demo.speech.audio import as_mono


class EnergyEndpointer:
    """Collects audio blocks and says when the utterance is over.

    The first `calibration_seconds` set the noise floor; a block is speech when its
    RMS exceeds max(min_rms, noise_factor * floor). The utterance ends after
    `silence_seconds` of non-speech following speech, or at `max_seconds` in total.
    `audio()` returns the recording from `pre_roll_seconds` before the first speech.
    """

    def __init__(
        self,
        rate: int,
        silence_seconds: float = 0.8,
        max_seconds: float = 10.0,
        min_rms: float = 0.01,
        noise_factor: float = 3.0,
        calibration_seconds: float = 0.3,
        pre_roll_seconds: float = 0.3,
    ) -> None:
        self.rate = rate
        self.silence_seconds = silence_seconds
        self.max_seconds = max_seconds
        self.min_rms = min_rms
        self.noise_factor = noise_factor
        self.calibration_seconds = calibration_seconds
        self.pre_roll_seconds = pre_roll_seconds
        self._blocks: list[np.ndarray] = []
        self._samples = 0
        self._calibration: list[float] = []
        self._speech_start: int | None = None
        self._silence = 0

    @property
    def threshold(self) -> float:
        """Current RMS threshold between silence and speech."""
        floor = float(np.median(self._calibration)) if self._calibration else 0.0
        return max(self.min_rms, self.noise_factor * floor)

    @property
    def heard_speech(self) -> bool:
        """Whether a block above the threshold has come in."""
        return self._speech_start is not None

    def push(self, block: np.ndarray) -> bool:
        """Add one block of float samples; True once the utterance is complete."""
        block = as_mono(block)
        rms = float(np.sqrt(np.mean(block.astype(np.float64) ** 2))) if len(block) else 0.0
        if self._speech_start is None and self._samples < self.calibration_seconds * self.rate:
            self._calibration.append(rms)
        elif rms > self.threshold:
            if self._speech_start is None:
                self._speech_start = self._samples
            self._silence = 0
        elif self._speech_start is not None:
            self._silence += len(block)
        self._blocks.append(block)
        self._samples += len(block)
        if self._samples >= self.max_seconds * self.rate:
            return True
        return self.heard_speech and self._silence >= self.silence_seconds * self.rate

    def audio(self) -> np.ndarray:
        """The recording from shortly before the speech began to now."""
        audio = np.concatenate(self._blocks) if self._blocks else np.zeros(0, np.float32)
        if self._speech_start is None:
            return audio
        return audio[max(0, self._speech_start - int(self.pre_roll_seconds * self.rate)) :]


SPEECH_RMS = 0.003  # spread (RMS about the mean) of a 30-ms frame above which it may be
# speech, full scale 1 (-50 dBFS): piper's "Pass me the apple." (RMS 0.09) keeps 0.18 s of
# frames above it at a fiftieth of its level, hiss of RMS 0.002 none. Below it whisper
# writes "you" or "thank you" for what it does not hear.
SPEECH_SECONDS = 0.1  # [s] of such frames a recording needs to hold speech
FRAME_SECONDS = 0.03


def speech_seconds(audio: np.ndarray, rate: int, min_rms: float = SPEECH_RMS,
                   frame_seconds: float = FRAME_SECONDS) -> float:
    """Seconds of ``audio`` (float mono at ``rate`` [Hz]) in ``frame_seconds`` frames whose
    spread about their mean (a DC offset is not sound) is above ``min_rms``."""
    audio = as_mono(audio)
    n = max(1, int(frame_seconds * rate))
    frames = len(audio) // n
    if frames == 0:
        return 0.0
    blocks = audio[: frames * n].astype(np.float64).reshape(frames, n)
    return float(np.count_nonzero(blocks.std(axis=1) > min_rms)) * n / rate


def holds_speech(audio: np.ndarray, rate: int, min_rms: float = SPEECH_RMS,
                 min_seconds: float = SPEECH_SECONDS) -> bool:
    """Whether ``audio`` has ``min_seconds`` of frames loud enough to be speech
    (``speech_seconds``): an all-silent or near-silent recording has none."""
    return speech_seconds(audio, rate, min_rms) >= min_seconds
