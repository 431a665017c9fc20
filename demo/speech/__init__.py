"""Offline speech for the demo: WAV I/O, microphone, speech-to-text, text-to-speech."""

from demo.speech.audio import ENGINE_RATE, add_noise, resample
from demo.speech.errors import (
    AudioDeviceError,
    EngineUnavailableError,
    ModelNotFoundError,
    NothingHeardError,
    SpeechError,
    UnknownVoiceError,
    WavError,
)
from demo.speech.mic import record
from demo.speech.stt import (
    ENGINES,
    SphinxTranscriber,
    Transcriber,
    Transcript,
    VoskTranscriber,
    WhisperTranscriber,
    installed_engines,
    make_transcriber,
)
from demo.speech.text import normalize_text, only_filler, same_words
from demo.speech.tts import VOICES, Voice, synthesize
from demo.speech.wav import load_wav, save_wav

__all__ = [
    "ENGINES",
    "ENGINE_RATE",
    "VOICES",
    "AudioDeviceError",
    "EngineUnavailableError",
    "ModelNotFoundError",
    "NothingHeardError",
    "SpeechError",
    "SphinxTranscriber",
    "Transcriber",
    "Transcript",
    "UnknownVoiceError",
    "Voice",
    "VoskTranscriber",
    "WavError",
    "WhisperTranscriber",
    "add_noise",
    "installed_engines",
    "load_wav",
    "make_transcriber",
    "normalize_text",
    "only_filler",
    "same_words",
    "record",
    "resample",
    "save_wav",
    "synthesize",
]
