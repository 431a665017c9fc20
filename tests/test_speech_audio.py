"""demo.speech.audio, demo.speech.wav, demo.speech.text: samples, WAV files, normalisation."""

from __future__ import annotations

import struct
import wave
from pathlib import Path

import numpy as np
import pytest

from demo.speech.audio import add_noise, as_mono, power, resample, to_pcm16
from demo.speech.errors import SpeechError, WavError
from demo.speech.text import normalize_text, number_to_words, vocabulary
from demo.speech.wav import load_wav, save_wav


def tone(rate: int, seconds: float = 0.5, hz: float = 440.0) -> np.ndarray:
    t = np.arange(int(rate * seconds)) / rate
    return (0.5 * np.sin(2 * np.pi * hz * t)).astype(np.float32)


def write_pcm(path: Path, audio: np.ndarray, rate: int, channels: int, width: int) -> Path:
    """A WAV written by the standard library: `channels` copies of `audio`."""
    frames = np.repeat(audio[:, None], channels, axis=1).reshape(-1)
    if width == 1:
        data = (frames * 127 + 128).round().astype(np.uint8).tobytes()
    else:
        data = (frames * (2 ** (8 * width - 1) - 1)).round().astype(f"<i{width}").tobytes()
    with wave.open(str(path), "wb") as out:
        out.setnchannels(channels)
        out.setsampwidth(width)
        out.setframerate(rate)
        out.writeframes(data)
    return path


def write_riff(path: Path, fmt: bytes, data: bytes) -> Path:
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt
    body += b"data" + struct.pack("<I", len(data)) + data
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    return path


@pytest.mark.parametrize("rate", [8000, 16000, 22050, 44100])
@pytest.mark.parametrize("channels", [1, 2])
@pytest.mark.parametrize("width", [1, 2, 4])
def test_load_wav_rates_channels_widths(tmp_path, rate, channels, width):
    audio = tone(rate)
    path = write_pcm(tmp_path / "t.wav", audio, rate, channels, width)
    loaded, loaded_rate = load_wav(path)
    assert loaded_rate == rate
    assert loaded.dtype == np.float32 and loaded.ndim == 1 and len(loaded) == len(audio)
    assert np.max(np.abs(loaded - audio)) < (0.01 if width == 1 else 1e-4)


@pytest.mark.parametrize("rate", [8000, 22050, 44100])
def test_load_wav_resamples_to_16k(tmp_path, rate):
    path = write_pcm(tmp_path / "t.wav", tone(rate), rate, 2, 2)
    loaded, loaded_rate = load_wav(path, rate=16000)
    assert loaded_rate == 16000 and len(loaded) == 8000
    assert np.max(np.abs(loaded[400:-400] - tone(16000)[400:-400])) < 0.01


def test_load_wav_24_bit_and_float_extensible(tmp_path):
    audio = tone(16000)
    ints = (audio * (2**23 - 1)).round().astype("<i4")
    data24 = np.stack([ints & 255, (ints >> 8) & 255, (ints >> 16) & 255], 1).astype(np.uint8)
    fmt24 = struct.pack("<HHIIHH", 1, 1, 16000, 48000, 3, 24)
    loaded, _ = load_wav(write_riff(tmp_path / "a.wav", fmt24, data24.tobytes()))
    assert np.max(np.abs(loaded - audio)) < 1e-5
    guid_float = struct.pack("<H", 3) + bytes(14)
    fmt_ext = struct.pack("<HHIIHHHHI", 0xFFFE, 1, 16000, 64000, 4, 32, 22, 32, 4) + guid_float
    loaded, _ = load_wav(write_riff(tmp_path / "b.wav", fmt_ext, audio.astype("<f4").tobytes()))
    assert np.array_equal(loaded, audio)


def test_load_wav_truncated_data_reads_whole_frames(tmp_path):
    path = write_pcm(tmp_path / "t.wav", tone(16000), 16000, 2, 2)
    path.write_bytes(path.read_bytes()[:-3])
    loaded, _ = load_wav(path)
    assert len(loaded) == 7999


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (None, "no such file"),
        (b"", "not a WAV file"),
        (b"ID3\x03 this is an mp3", "not a WAV file"),
        (b"RIFF\x04\x00\x00\x00WAVE", "no 'fmt ' chunk"),
        (b"RIFF\x1c\x00\x00\x00WAVEfmt \x10\x00\x00\x00" + bytes(16), "invalid header"),
    ],
)
def test_load_wav_broken_files(tmp_path, content, problem):
    path = tmp_path / "broken.wav"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(WavError, match=problem) as err:
        load_wav(path)
    assert str(path) in str(err.value) and err.value.path == path


def test_load_wav_without_data_or_with_odd_encoding(tmp_path):
    fmt = struct.pack("<HHIIHH", 1, 1, 16000, 32000, 2, 16)
    no_data = tmp_path / "n.wav"
    no_data.write_bytes(b"RIFF\x24\x00\x00\x00WAVEfmt \x10\x00\x00\x00" + fmt)
    with pytest.raises(WavError, match="no 'data' chunk"):
        load_wav(no_data)
    with pytest.raises(WavError, match="no complete sample frame"):
        load_wav(write_riff(tmp_path / "e.wav", fmt, b"\x01"))
    alaw = struct.pack("<HHIIHH", 6, 1, 8000, 8000, 1, 8)
    with pytest.raises(WavError, match="unsupported encoding"):
        load_wav(write_riff(tmp_path / "a.wav", alaw, bytes(100)))


def test_save_wav_round_trip_and_unwritable(tmp_path):
    audio = tone(22050)
    loaded, rate = load_wav(save_wav(tmp_path / "s.wav", audio, 22050))
    assert rate == 22050 and np.max(np.abs(loaded - audio)) < 1e-4
    with pytest.raises(WavError, match="cannot write"):
        save_wav(tmp_path / "missing" / "s.wav", audio, 22050)


@pytest.mark.parametrize(("rate_in", "rate_out"), [(44100, 16000), (8000, 16000), (22050, 16000)])
def test_resample_keeps_a_tone(rate_in, rate_out):
    out = resample(tone(rate_in, hz=300.0), rate_in, rate_out)
    expected = tone(rate_out, hz=300.0)
    assert len(out) == len(expected)
    assert np.max(np.abs(out[200:-200] - expected[200:-200])) < 0.01


def test_resample_removes_content_above_the_new_nyquist():
    out = resample(tone(44100, hz=12000.0), 44100, 16000)
    assert np.sqrt(power(out)) < 1e-3


def test_resample_identity_empty_and_bad_rates():
    audio = tone(16000)
    assert resample(audio, 16000, 16000) is audio
    assert len(resample(np.zeros(0, np.float32), 44100, 16000)) == 0
    with pytest.raises(SpeechError, match="positive"):
        resample(audio, 0, 16000)


def test_as_mono_rejects_stereo_and_ints():
    assert as_mono(np.zeros((10, 1))).shape == (10,)
    with pytest.raises(SpeechError, match="mono"):
        as_mono(np.zeros((10, 2), np.float32))
    with pytest.raises(SpeechError, match="float"):
        as_mono(np.zeros(10, np.int16))


def test_to_pcm16_clips():
    pcm = np.frombuffer(to_pcm16(np.array([-2.0, 0.0, 0.5, 2.0], np.float32)), "<i2")
    assert pcm.tolist() == [-32767, 0, 16384, 32767]


@pytest.mark.parametrize("snr_db", [0.0, 10.0, 20.0, 35.0])
def test_add_noise_hits_the_snr(snr_db):
    clean = tone(16000, seconds=1.0)
    noisy = add_noise(clean, snr_db, np.random.default_rng(3))
    measured = 10 * np.log10(power(clean) / power(noisy - clean))
    assert abs(measured - snr_db) < 0.5
    again = add_noise(clean, snr_db, np.random.default_rng(3))
    assert np.array_equal(noisy, again)


def test_add_noise_to_silence_is_an_error():
    with pytest.raises(SpeechError, match="silent"):
        add_noise(np.zeros(100, np.float32), 20.0, np.random.default_rng(0))


@pytest.mark.parametrize(
    ("text", "normal"),
    [
        ("Pass me the pliers.", "pass me the pliers"),
        ("  Could you give me the banana, please?", "could you give me the banana please"),
        ("Hand me the 2 pens!", "hand me the two pens"),
        ("It\u2019s 3.5 cm - the left-hand one", "it's three point five cm the left hand one"),
        ("'Quoted' words, I'd say", "quoted words i'd say"),
        ("I need 21 cans", "i need twenty one cans"),
        ("펜치 좀 주세요.", "펜치 좀 주세요"),
        ("", ""),
    ],
)
def test_normalize_text(text, normal):
    assert normalize_text(text) == normal


@pytest.mark.parametrize(
    ("n", "words"),
    [(0, "zero"), (13, "thirteen"), (40, "forty"), (105, "one hundred five"),
     (2024, "two thousand twenty four"), (1_000_001, "one million one")],
)
def test_number_to_words(n, words):
    assert number_to_words(n) == words


def test_vocabulary_keeps_first_use_order():
    assert vocabulary(["Pass me the pliers", "give me the tape"]) == [
        "pass", "me", "the", "pliers", "give", "tape"]


def test_same_words_ignores_case_punctuation_and_compound_splits():
    from demo.speech import same_words

    assert same_words("Please pass me the screwdriver.", "please pass me the screw driver")
    assert same_words("Give me the cellphone!", "give me the cell phone")
    assert not same_words("Can you pass me the wrench?", "could you pass me the wrench")
    assert not same_words("pass me the roll on tape", "pass me the roll of tape")
