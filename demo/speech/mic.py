"""Microphone input through sounddevice (PortAudio)."""

from __future__ import annotations

from types import ModuleType

import numpy as np

from demo.speech.errors import AudioDeviceError, EngineUnavailableError, SpeechError
from demo.speech.vad import EnergyEndpointer

_NO_MIC = "connect a microphone, or give a recording with --voice FILE.wav"


def _sounddevice() -> ModuleType:
    try:
        import sounddevice
    except ImportError:
        raise EngineUnavailableError(
            "microphone input needs sounddevice: pip install sounddevice"
        ) from None
    except OSError as err:  # sounddevice raises OSError when libportaudio is missing
        raise AudioDeviceError(
            f"PortAudio is not installed ({err}): apt-get install libportaudio2"
        ) from None
    return sounddevice


def record(
    seconds: float | None = None,
    rate: int = 16000,
    *,
    max_seconds: float = 10.0,
    silence_seconds: float = 0.8,
    block_seconds: float = 0.03,
) -> np.ndarray:
    """Record mono float32 audio at `rate` [Hz] from the default input device.

    seconds: record exactly this long; None: until `silence_seconds` of silence
    follow speech (energy endpointing, EnergyEndpointer), at most `max_seconds`.
    Raises AudioDeviceError without a usable microphone and SpeechError when no
    speech is heard within `max_seconds`.
    """
    sd = _sounddevice()
    try:
        sd.check_input_settings(samplerate=rate, channels=1, dtype="float32")
    except Exception as err:  # PortAudioError or ValueError, depending on the failure
        raise AudioDeviceError(f"no usable microphone ({err}): {_NO_MIC}") from None
    try:
        if seconds is not None:
            audio = sd.rec(int(seconds * rate), samplerate=rate, channels=1, dtype="float32")
            sd.wait()
            return np.asarray(audio[:, 0], dtype=np.float32)
        return _record_utterance(sd, rate, max_seconds, silence_seconds, block_seconds)
    except sd.PortAudioError as err:
        raise AudioDeviceError(f"recording failed ({err}): {_NO_MIC}") from None


def _record_utterance(
    sd: ModuleType, rate: int, max_seconds: float, silence_seconds: float, block_seconds: float
) -> np.ndarray:
    endpointer = EnergyEndpointer(rate, silence_seconds=silence_seconds, max_seconds=max_seconds)
    block = max(1, int(block_seconds * rate))
    with sd.InputStream(samplerate=rate, channels=1, dtype="float32", blocksize=block) as stream:
        while not endpointer.push(stream.read(block)[0][:, 0]):
            pass
    if not endpointer.heard_speech:
        raise SpeechError(
            f"heard no speech in {max_seconds:g} s (RMS threshold {endpointer.threshold:.3f}): "
            "speak louder or closer, or check the input level"
        )
    return endpointer.audio()
