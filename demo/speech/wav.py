"""WAV files in and out: any sample rate and channel count; 8/16/24/32-bit PCM or float.

The RIFF chunks are parsed here rather than with the standard `wave` module, which
(before Python 3.12) rejects WAVE_FORMAT_EXTENSIBLE and float files, both common
output of recorders and sox. Streamed WAVs whose data size is wrong are read up to
the last whole frame.
"""

from __future__ import annotations

import struct
import wave
from pathlib import Path

import numpy as np

from demo.speech.audio import as_mono, resample, to_pcm16
from demo.speech.errors import WavError

_PCM = 1
_FLOAT = 3
_EXTENSIBLE = 0xFFFE


def _chunks(data: bytes, path: Path) -> dict[bytes, bytes]:
    if len(data) < 12 or data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        raise WavError(path, "not a WAV file (no RIFF/WAVE header)")
    chunks: dict[bytes, bytes] = {}
    pos = 12
    while pos + 8 <= len(data):
        chunk_id, size = struct.unpack_from("<4sI", data, pos)
        body = data[pos + 8 : pos + 8 + size]
        chunks.setdefault(chunk_id, body)
        pos += 8 + size + (size & 1)
    return chunks


def _format(fmt: bytes, path: Path) -> tuple[int, int, int, int]:
    """(format code, channels, rate [Hz], bits per sample) of a fmt chunk."""
    if len(fmt) < 16:
        raise WavError(path, "truncated or missing 'fmt ' chunk")
    code, channels, rate, _, _, bits = struct.unpack_from("<HHIIHH", fmt)
    if code == _EXTENSIBLE:
        if len(fmt) < 26:
            raise WavError(path, "WAVE_FORMAT_EXTENSIBLE header without a sub-format")
        code = struct.unpack_from("<H", fmt, 24)[0]
    if channels == 0 or rate == 0:
        raise WavError(path, f"invalid header: {channels} channels at {rate} Hz")
    return code, channels, rate, bits


def _decode(raw: bytes, code: int, bits: int, path: Path) -> np.ndarray:
    """Samples of any supported encoding as float32 in [-1, 1]."""
    if code == _FLOAT and bits in (32, 64):
        return np.frombuffer(raw, dtype=f"<f{bits // 8}").astype(np.float32)
    if code != _PCM or bits not in (8, 16, 24, 32):
        raise WavError(
            path,
            f"unsupported encoding (format code {code}, {bits} bits); "
            "supported: 8/16/24/32-bit PCM and 32/64-bit float "
            "(convert with: sox IN.wav -b 16 OUT.wav)",
        )
    if bits == 8:
        return (np.frombuffer(raw, dtype=np.uint8).astype(np.float32) - 128.0) / 128.0
    if bits == 24:
        b = np.frombuffer(raw, dtype=np.uint8).reshape(-1, 3).astype(np.int32)
        ints = (b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)) << 8 >> 8
        return ints.astype(np.float32) / 2.0**23
    ints = np.frombuffer(raw, dtype=f"<i{bits // 8}")
    return (ints.astype(np.float64) / 2.0 ** (bits - 1)).astype(np.float32)


def load_wav(path: str | Path, rate: int | None = None) -> tuple[np.ndarray, int]:
    """Read a WAV file as (float32 mono samples in [-1, 1], sample rate [Hz]).

    Channels are averaged. With `rate` the audio is resampled to it (e.g. 16000 for
    the recognisers, which also resample on their own). Raises WavError naming the
    file and the problem when it is missing, empty, truncated or not decodable.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise WavError(path, "no such file") from None
    except OSError as err:
        raise WavError(path, f"cannot read it ({err.strerror})") from None
    chunks = _chunks(data, path)
    if b"fmt " not in chunks:
        raise WavError(path, "no 'fmt ' chunk: the header is damaged")
    code, channels, file_rate, bits = _format(chunks[b"fmt "], path)
    if b"data" not in chunks:
        raise WavError(path, "no 'data' chunk: the file holds no audio")
    frame_bytes = channels * (bits // 8)
    if frame_bytes == 0:
        raise WavError(path, f"invalid sample size of {bits} bits")
    raw = chunks[b"data"]
    raw = raw[: len(raw) - len(raw) % frame_bytes]
    if not raw:
        raise WavError(path, "the data chunk holds no complete sample frame")
    samples = _decode(raw, code, bits, path).reshape(-1, channels).mean(axis=1)
    if rate is not None and rate != file_rate:
        return resample(samples, file_rate, rate), rate
    return samples.astype(np.float32), file_rate


def save_wav(path: str | Path, audio: np.ndarray, rate: int) -> Path:
    """Write mono float audio as a 16-bit PCM WAV (samples clipped to [-1, 1])."""
    path = Path(path)
    pcm = to_pcm16(as_mono(audio))
    try:
        with path.open("wb") as file, wave.open(file, "wb") as out:
            out.setnchannels(1)
            out.setsampwidth(2)
            out.setframerate(int(rate))
            out.writeframes(pcm)
    except OSError as err:
        raise WavError(path, f"cannot write it ({err.strerror})") from None
    return path
