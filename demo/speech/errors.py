"""Exceptions of the speech package; every message says what to do about it."""

from __future__ import annotations

from pathlib import Path


class SpeechError(Exception):
    """Base class: speech input or output failed for a reason the user can fix."""


class WavError(SpeechError):
    """A WAV file is missing, unreadable or not audio this package can decode."""

    def __init__(self, path: str | Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)
        self.problem = problem


class EngineUnavailableError(SpeechError):
    """A speech engine (a Python package or a system program) is not installed."""


class ModelNotFoundError(SpeechError):
    """An engine is installed but its model is missing or not a model directory."""


class AudioDeviceError(SpeechError):
    """No usable microphone (or PortAudio itself is missing)."""


class UnknownVoiceError(SpeechError):
    """A TTS voice name is not in the registry."""


class NothingHeardError(SpeechError):
    """A recording with no speech in it (silence, or only what a recogniser writes for
    silence: "you you"): nothing to serve."""
