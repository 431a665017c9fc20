"""Sample-level helpers: mono checks, resampling, PCM conversion, noise at an SNR."""

from __future__ import annotations

import numpy as np

from demo.speech.errors import SpeechError

ENGINE_RATE = 16000
"""Sample rate [Hz] every recogniser here is fed."""


def as_mono(audio: np.ndarray) -> np.ndarray:
    """`audio` as a float32 vector; a 1-D array or a (samples, 1) column is accepted."""
    audio = np.asarray(audio)
    if audio.ndim == 2 and audio.shape[1] == 1:
        audio = audio[:, 0]
    if audio.ndim != 1:
        raise SpeechError(
            f"expected mono audio (a 1-D array of samples), got shape {audio.shape}; "
            "average the channels first (load_wav does)"
        )
    if not np.issubdtype(audio.dtype, np.floating):
        raise SpeechError(f"expected float samples in [-1, 1], got dtype {audio.dtype}")
    return audio.astype(np.float32, copy=False)


def resample(audio: np.ndarray, rate_in: int, rate_out: int) -> np.ndarray:
    """Band-limited resampling of a mono float signal from `rate_in` to `rate_out` [Hz].

    Done in the frequency domain (real FFT, spectrum truncated or zero-padded), which
    is an ideal low-pass at the lower of the two Nyquist frequencies. The output has
    round(len * rate_out / rate_in) samples.
    """
    if rate_in <= 0 or rate_out <= 0:
        raise SpeechError(f"sample rates must be positive, got {rate_in} -> {rate_out}")
    audio = as_mono(audio)
    if rate_in == rate_out:
        return audio
    n_in = len(audio)
    n_out = int(round(n_in * rate_out / rate_in))
    if n_in == 0 or n_out == 0:
        return np.zeros(n_out, dtype=np.float32)
    spectrum = np.fft.rfft(audio.astype(np.float64))
    kept = min(len(spectrum), n_out // 2 + 1)
    out = np.zeros(n_out // 2 + 1, dtype=np.complex128)
    out[:kept] = spectrum[:kept]
    return (np.fft.irfft(out, n_out) * (n_out / n_in)).astype(np.float32)


def to_pcm16(audio: np.ndarray) -> bytes:
    """Little-endian signed 16-bit PCM bytes of a float signal, clipped to [-1, 1]."""
    clipped = np.clip(as_mono(audio), -1.0, 1.0)
    return (clipped * 32767.0).round().astype("<i2").tobytes()


def power(audio: np.ndarray) -> float:
    """Mean square of the samples (silence included)."""
    audio = as_mono(audio).astype(np.float64)
    return float(np.mean(audio**2)) if len(audio) else 0.0


def add_noise(audio: np.ndarray, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    """`audio` plus white Gaussian noise at exactly `snr_db` [dB].

    SNR = 10 log10(power(audio) / power(noise)), powers over the whole clip; the
    drawn noise is rescaled to the exact power. The result is not clipped.
    """
    audio = as_mono(audio)
    signal_power = power(audio)
    if signal_power == 0.0:
        raise SpeechError("cannot add noise at an SNR to silent audio (its power is 0)")
    noise = rng.standard_normal(len(audio))
    noise *= np.sqrt(signal_power / 10.0 ** (snr_db / 10.0) / np.mean(noise**2))
    return (audio + noise).astype(np.float32)
