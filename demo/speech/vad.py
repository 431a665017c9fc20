"""Energy-based endpointing: decides when a spoken command has ended."""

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
