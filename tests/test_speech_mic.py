"""demo.speech.vad and demo.speech.mic: endpointing and microphone errors (fake devices)."""

from __future__ import annotations

import builtins
import sys
import types

import numpy as np
import pytest

from demo.speech.errors import AudioDeviceError, EngineUnavailableError, SpeechError
from demo.speech.mic import record
from demo.speech.vad import EnergyEndpointer

RATE = 16000
BLOCK = 480  # 30 ms


def blocks(level: float, seconds: float, rng: np.random.Generator) -> list[np.ndarray]:
    n = int(seconds * RATE / BLOCK)
    return [(level * rng.standard_normal(BLOCK)).astype(np.float32) for _ in range(n)]


def utterance(rng: np.random.Generator) -> list[np.ndarray]:
    """0.5 s room noise, 1 s speech, 2 s room noise."""
    return blocks(0.002, 0.5, rng) + blocks(0.2, 1.0, rng) + blocks(0.002, 2.0, rng)


def test_endpointer_stops_after_the_silence(rng):
    endpointer = EnergyEndpointer(RATE, silence_seconds=0.8)
    stream = utterance(rng)
    pushed = next(i for i, b in enumerate(stream, 1) if endpointer.push(b))
    assert endpointer.heard_speech
    assert abs(pushed * BLOCK / RATE - (1.5 + 0.8)) < 0.05
    audio = endpointer.audio()
    assert abs(len(audio) / RATE - (1.0 + 0.8 + endpointer.pre_roll_seconds)) < 0.05


def test_endpointer_stops_at_the_maximum_without_speech(rng):
    endpointer = EnergyEndpointer(RATE, max_seconds=1.0)
    done = [endpointer.push(b) for b in blocks(0.002, 1.2, rng)]
    assert done.index(True) == int(1.0 * RATE / BLOCK) and not endpointer.heard_speech


def test_endpointer_threshold_follows_the_noise_floor(rng):
    endpointer = EnergyEndpointer(RATE, min_rms=0.01)
    for b in blocks(0.05, 0.3, rng):
        endpointer.push(b)
    assert 0.12 < endpointer.threshold < 0.18


class FakeStream:
    def __init__(self, chunks: list[np.ndarray]) -> None:
        self.chunks = iter(chunks)

    def __enter__(self) -> FakeStream:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def read(self, frames: int) -> tuple[np.ndarray, bool]:
        return next(self.chunks)[:frames, None], False


def fake_sounddevice(monkeypatch, chunks=None, error: Exception | None = None):
    module = types.ModuleType("sounddevice")
    module.PortAudioError = type("PortAudioError", (Exception,), {})

    def check_input_settings(**kwargs):
        if error is not None:
            raise error

    module.check_input_settings = check_input_settings
    module.InputStream = lambda **kwargs: FakeStream(chunks or [])
    module.rec = lambda frames, **kwargs: np.full((frames, 1), 0.1, np.float32)
    module.wait = lambda: None
    monkeypatch.setitem(sys.modules, "sounddevice", module)
    return module


def test_record_until_silence(monkeypatch, rng):
    fake_sounddevice(monkeypatch, utterance(rng))
    audio = record(rate=RATE)
    assert audio.dtype == np.float32 and 1.5 < len(audio) / RATE < 2.5


def test_record_fixed_duration(monkeypatch):
    fake_sounddevice(monkeypatch)
    assert len(record(seconds=0.5, rate=RATE)) == RATE // 2


def test_record_hears_nothing(monkeypatch, rng):
    fake_sounddevice(monkeypatch, blocks(0.002, 2.0, rng))
    with pytest.raises(SpeechError, match="heard no speech"):
        record(rate=RATE, max_seconds=1.0)


def test_record_without_a_microphone(monkeypatch):
    fake_sounddevice(monkeypatch, error=ValueError("No input device matching"))
    with pytest.raises(AudioDeviceError, match="--voice"):
        record(seconds=1.0)


def test_record_without_sounddevice(monkeypatch):
    monkeypatch.setitem(sys.modules, "sounddevice", None)
    with pytest.raises(EngineUnavailableError, match="pip install sounddevice"):
        record(seconds=1.0)


def test_record_without_portaudio(monkeypatch):
    real_import = builtins.__import__

    def no_portaudio(name, *args, **kwargs):
        if name == "sounddevice":
            raise OSError("PortAudio library not found")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "sounddevice", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_portaudio)
    with pytest.raises(AudioDeviceError, match="apt-get install libportaudio2"):
        record(seconds=1.0)
