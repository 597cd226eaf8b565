"""One-sided amplitude spectrum of a steady response, and time-history plots.

The spectrum is taken over a whole number of forcing periods (so that the exciter harmonics
fall exactly on bins and a periodic response has no leakage without a window); its axis is
given in Hz and in multiples of the exciter frequency (order = f / f_exciter). For
non-periodic (quasi-periodic or chaotic) signals a window reduces leakage; amplitudes are
corrected by the window's coherent gain, so a sinusoid on a bin reads its amplitude.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvsym.errors import InputError

__all__ = ["Spectrum", "amplitude_spectrum", "spectrum_peaks"]

_WINDOWS = ("none", "hann", "hamming", "blackman", "flattop")


@dataclass(frozen=True)
class Spectrum:
    """One-sided amplitude spectrum.

    frequency (F,) Hz; order (F,) multiples of the exciter frequency; amplitude (..., F) in
    the units of the signal (k = 0 is |mean|); omega (rad/s); periods (whole forcing periods
    used); window (name).
    """

    frequency: np.ndarray
    order: np.ndarray
    amplitude: np.ndarray
    omega: float
    periods: int
    window: str


def _window(name, N):
    if name == "none":
        return np.ones(N)
    if name == "hann":
        return np.hanning(N + 1)[:-1]
    if name == "hamming":
        return np.hamming(N + 1)[:-1]
    if name == "blackman":
        return np.blackman(N + 1)[:-1]
    if name == "flattop":
        a = (0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368)
        x = 2 * np.pi * np.arange(N) / N
        return sum((-1) ** i * ai * np.cos(i * x) for i, ai in enumerate(a))
    raise InputError(f"unknown window {name!r}: use one of {', '.join(_WINDOWS)}")


def amplitude_spectrum(x, dt, omega, window="none", periods=None):
    """One-sided amplitude spectrum of ``x`` over a whole number of forcing periods.

    Parameters
    ----------
    x : array (..., S)
        Uniformly sampled signal (last axis is time), e.g. ``Simulation.q[i, :, b]``.
    dt : float
        Sampling step, s.
    omega : float
        Exciter frequency, rad/s.
    window : str
        "none" (default; exact for periodic responses), "hann", "hamming", "blackman" or
        "flattop" (best amplitude accuracy off-bin).
    periods : int, optional
        Number of forcing periods to use (the last ones of the signal); default: as many
        whole periods as the signal holds.

    Returns
    -------
    Spectrum
    """
    x = np.asarray(x, dtype=float)
    dt, omega = float(dt), float(omega)
    if dt <= 0 or omega <= 0:
        raise InputError("dt and omega must be positive")
    T = 2 * np.pi / omega
    spp = T / dt
    avail = int(np.floor(x.shape[-1] / spp + 1e-9))
    periods = avail if periods is None else int(periods)
    if periods < 1 or periods > avail:
        raise InputError(f"the signal holds {avail} whole forcing periods; asked for {periods}")
    # with a non-integer number of samples per period the nearest count is used (slight leakage)
    N = int(round(periods * spp))
    seg = x[..., x.shape[-1] - N:]
    w = _window(window, N)
    X = np.fft.rfft(seg * w, axis=-1)
    amp = np.abs(X) * 2.0 / np.sum(w)
    amp[..., 0] /= 2.0
    if N % 2 == 0:
        amp[..., -1] /= 2.0
    freq = np.fft.rfftfreq(N, dt)
    return Spectrum(frequency=freq, order=freq / (omega / (2 * np.pi)), amplitude=amp,
                    omega=omega, periods=periods, window=window)


def spectrum_peaks(spectrum, count=5, threshold=1e-3):
    """The ``count`` largest local maxima of a 1-D spectrum above ``threshold`` times its maximum.

    Returns a list of dicts {order, frequency (Hz), amplitude}, largest first.
    """
    a = np.asarray(spectrum.amplitude, dtype=float)
    if a.ndim != 1:
        raise InputError("spectrum_peaks needs the spectrum of one signal")
    if a.size < 3 or not np.any(a > 0):
        return []
    left = np.concatenate([[-np.inf], a[:-1]])
    right = np.concatenate([a[1:], [-np.inf]])
    idx = np.nonzero((a >= left) & (a > right) & (a >= threshold * np.max(a)))[0]
    idx = idx[np.argsort(-a[idx])][: int(count)]
    return [{"order": float(spectrum.order[i]), "frequency": float(spectrum.frequency[i]),
             "amplitude": float(a[i])} for i in idx]


