"""ISO 2631-1 figures of merit of a sampled acceleration: the We weighting, the frequency-
weighted signal, a_w, VDV, MTVV, crest factor, the point vibration total value with its axis
factors and the comfort reaction scale of annex C.

**Weightings.** Wk (vertical) and Wd (horizontal) are those of :mod:`qvsym.vehicle.comfort`
(annex A of ISO 2631-1:1997, the same definitions as in ISO 8041). We, for rotational
vibration (roll, pitch, yaw of a seated person, rad/s^2), is the band limiting of the others
(f1 = 0.4 Hz, f2 = 100 Hz) with the acceleration-velocity transition f3 = f4 = 1 Hz,
Q4 = 0.63, no upward step, K = 1; Wc (backrest, x axis) has f3 = f4 = 8 Hz, Q4 = 0.63.

**Weighted signal.** The record a(t_j), j = 0..N-1, step dt, is zero-padded to at least 2N
samples and multiplied by W(i 2 pi f) at every FFT bin; the inverse FFT gives a_w. Because W
is the transfer function of a causal filter and the padding is longer than the record, this is
the weighting filter run from rest at t = 0 with its exact (not bilinear-warped) frequency
response; the first seconds carry the filter's start-up like a measuring instrument's.

**Values** (ISO 2631-1 sections 6.1 and 6.3), over a record of duration T = N dt:

- a_w = (1/T integral a_w^2 dt)^(1/2), the weighted RMS;
- crest factor = max |a_w| / a_w (above 9 the standard asks for VDV as well);
- MTVV = max over t0 of the running RMS (1/tau integral_{t0 - tau}^{t0} a_w^2 dt)^(1/2),
  linear integration, tau = 1 s;
- VDV = (integral_0^T a_w^4 dt)^(1/4) (m/s^1.75), by the rectangle rule (exact for a sampled
  sine over whole periods: a (3T/8)^(1/4));
- the point vibration total value a_v = (sum_axes k^2 a_w,axis^2)^(1/2) with the axis factors
  k of section 8.2 (:data:`AXIS_FACTORS`);
- the comfort reaction of annex C (:func:`comfort_reaction`), whose bands overlap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qvsym.errors import InputError
from qvsym.vehicle.comfort import WD, WK, Weighting

__all__ = ["WE", "WC", "WEIGHTINGS", "weighting", "weighted_signal", "vdv", "mtvv", "crest_factor", "running_rms",
           "comfort_reaction", "REACTIONS", "AXIS_FACTORS", "point_total_value", "ComfortValues", "comfort_values"]

#: ISO 2631-1 We: rotational vibration (roll, pitch, yaw) of a seated person, comfort
WE = Weighting("We", 0.4, 100.0, 1.0, 1.0, 0.63)
#: ISO 2631-1 Wc: x-axis vibration at the backrest of a seated person (f3 = f4 = 8 Hz, Q4 = 0.63)
WC = Weighting("Wc", 0.4, 100.0, 8.0, 8.0, 0.63)
WEIGHTINGS = {"Wk": WK, "Wd": WD, "We": WE, "Wc": WC}

#: Annex C of ISO 2631-1 (public transport, comfort): the likely reaction to a weighted
#: acceleration (m/s^2). The bands overlap; (low, high, reaction) with high = inf for the last.
REACTIONS = ((0.0, 0.315, "not uncomfortable"), (0.315, 0.63, "a little uncomfortable"),
             (0.5, 1.0, "fairly uncomfortable"), (0.8, 1.6, "uncomfortable"),
             (1.25, 2.5, "very uncomfortable"), (2.0, math.inf, "extremely uncomfortable"))

#: Axis factors k of the point vibration total value (ISO 2631-1 section 8.2.3, comfort of a
#: seated person, and section 7.2.3, health): location -> axis -> (weighting, k). Translational
#: axes x, y, z in m/s^2, rotational axes rx (roll), ry (pitch), rz (yaw) in rad/s^2 with k in m/rad.
AXIS_FACTORS = {
    "seat": {"x": ("Wd", 1.0), "y": ("Wd", 1.0), "z": ("Wk", 1.0),
             "rx": ("We", 0.63), "ry": ("We", 0.4), "rz": ("We", 0.2)},
    "backrest": {"x": ("Wc", 0.8), "y": ("Wd", 0.5), "z": ("Wd", 0.4)},
    "feet": {"x": ("Wk", 0.25), "y": ("Wk", 0.25), "z": ("Wk", 0.4)},
    "health": {"x": ("Wd", 1.4), "y": ("Wd", 1.4), "z": ("Wk", 1.0)},
}

#: MTVV integration time (s), ISO 2631-1 section 6.3.1
MTVV_TAU = 1.0


def weighting(w) -> Weighting:
    """The :class:`Weighting` named ``w`` ("Wk", "Wd", "We") or ``w`` itself."""
    if isinstance(w, Weighting):
        return w
    if isinstance(w, str) and w in WEIGHTINGS:
        return WEIGHTINGS[w]
    raise InputError(f"unknown weighting {w!r}; use one of {', '.join(WEIGHTINGS)}")


def _signal(a, dt):
    a = np.asarray(a, dtype=float)
    if a.ndim == 0 or a.shape[-1] < 2:
        raise InputError("an acceleration record needs at least two samples")
    if not np.all(np.isfinite(a)):
        raise InputError("the acceleration record has NaN or infinite samples")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"the sample step must be positive, got {dt}")
    return a, dt


def weighted_signal(a, dt, w="Wk"):
    """The frequency-weighted acceleration a_w(t_j), the shape of ``a`` (..., N).

    ``a`` is sampled at the step ``dt`` (s), its last axis is time; the weighting ``w`` (a
    name or a :class:`Weighting`) is applied in the frequency domain over the zero-padded
    record (module docstring)."""
    a, dt = _signal(a, dt)
    W = weighting(w)
    n = a.shape[-1]
    size = 1 << int(math.ceil(math.log2(2 * n)))
    spectrum = np.fft.rfft(a, n=size, axis=-1)
    f = np.fft.rfftfreq(size, dt)
    return np.fft.irfft(spectrum * W.transfer(f), n=size, axis=-1)[..., :n]


def vdv(aw, dt):
    """Vibration dose value (integral a_w^4 dt)^(1/4) (m/s^1.75) of a weighted record (..., N)."""
    aw, dt = _signal(aw, dt)
    return np.sum(aw ** 4, axis=-1) ** 0.25 * dt ** 0.25


def running_rms(aw, dt, tau=MTVV_TAU):
    """Running RMS with linear integration over ``tau`` seconds, (..., N - m + 1) for the
    m = round(tau / dt) samples of a window (ISO 2631-1 equation 4)."""
    aw, dt = _signal(aw, dt)
    m = int(round(float(tau) / dt))
    if m < 1 or m > aw.shape[-1]:
        raise InputError(f"the running-RMS window of {tau} s needs between 1 and {aw.shape[-1]} samples at "
                         f"dt = {dt} s; the record is {aw.shape[-1] * dt:.3g} s long")
    c = np.cumsum(np.concatenate([np.zeros(aw.shape[:-1] + (1,)), aw ** 2], axis=-1), axis=-1)
    return np.sqrt(np.maximum(c[..., m:] - c[..., :-m], 0.0) / m)


def mtvv(aw, dt, tau=MTVV_TAU):
    """Maximum transient vibration value: the largest running RMS over ``tau`` (m/s^2)."""
    return np.max(running_rms(aw, dt, tau), axis=-1)


def crest_factor(aw):
    """max |a_w| / RMS(a_w) of a weighted record (..., N); NaN for a zero record."""
    aw = np.asarray(aw, dtype=float)
    rms = np.sqrt(np.mean(aw ** 2, axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(rms > 0, np.max(np.abs(aw), axis=-1) / np.where(rms > 0, rms, 1.0), np.nan)


def comfort_reaction(aw) -> str:
    """The likely reaction of annex C to the weighted acceleration ``aw`` (m/s^2): one band, or
    two joined by " to " where the bands overlap (for example "a little uncomfortable to fairly
    uncomfortable" at 0.55 m/s^2)."""
    aw = float(aw)
    if not (math.isfinite(aw) and aw >= 0):
        raise InputError(f"a weighted acceleration is a finite value >= 0, got {aw}")
    names = [name for lo, hi, name in REACTIONS if lo <= aw < hi]
    return " to ".join(names)


def point_total_value(values, location="seat"):
    """Point vibration total value a_v = sqrt(sum k^2 a_w^2) (ISO 2631-1 sections 6.5, 8.2).

    ``values`` maps axes ("x", "y", "z", "rx", "ry", "rz") to weighted RMS values (each
    weighted with the weighting of :data:`AXIS_FACTORS` for that axis); ``location`` is
    "seat", "backrest", "feet" or "health". Rotational values (rad/s^2) count with k in m/rad."""
    factors = AXIS_FACTORS.get(location)
    if factors is None:
        raise InputError(f"unknown location {location!r}; use one of {', '.join(AXIS_FACTORS)}")
    total = 0.0
    for axis, value in values.items():
        if axis not in factors:
            raise InputError(f"axis {axis!r} has no factor at the {location}; axes are {', '.join(factors)}")
        total = total + (factors[axis][1] * np.asarray(value, dtype=float)) ** 2
    return np.sqrt(total)


@dataclass(frozen=True)
class ComfortValues:
    """ISO 2631-1 values of one weighted acceleration record.

    Attributes
    ----------
    weighting : str
        "Wk", "Wd" or "We".
    aw : float
        Weighted RMS (m/s^2; rad/s^2 for We).
    vdv : float
        Vibration dose value (m/s^1.75).
    mtvv : float
        Maximum transient vibration value over 1 s (m/s^2).
    crest_factor : float
        Peak over RMS of the weighted signal.
    duration : float
        Length of the record (s).
    reaction : str
        Annex C comfort reaction to ``aw``.
    """

    weighting: str
    aw: float
    vdv: float
    mtvv: float
    crest_factor: float
    duration: float
    reaction: str

    @property
    def basic_method_suffices(self) -> bool:
        """True when the basic method (a_w) is enough by section 6.2 and 6.3.3: crest factor at
        most 9, MTVV / a_w below 1.5 and VDV / (a_w T^(1/4)) below 1.75."""
        return bool(self.crest_factor <= 9 and self.mtvv < 1.5 * self.aw
                    and self.vdv < 1.75 * self.aw * self.duration ** 0.25)

    def to_json(self):
        return {"weighting": self.weighting, "aw": self.aw, "vdv": self.vdv, "mtvv": self.mtvv,
                "crest_factor": self.crest_factor, "duration": self.duration, "reaction": self.reaction,
                "basic_method_suffices": self.basic_method_suffices}


def comfort_values(a, dt, w="Wk", *, weighted=False):
    """:class:`ComfortValues` of an acceleration record ``a`` (N,) sampled at ``dt`` (s),
    weighted by ``w`` (or already weighted when ``weighted``); for records (B, N) a list of B
    (one weighting pass for all)."""
    a, dt = _signal(a, dt)
    if a.ndim not in (1, 2):
        raise InputError(f"comfort_values takes records (N,) or (B, N), got shape {a.shape}")
    W = weighting(w)
    aw = np.atleast_2d(a if weighted else weighted_signal(a, dt, W))
    rms = np.sqrt(np.mean(aw ** 2, axis=-1))
    duration = a.shape[-1] * dt
    m = mtvv(aw, dt) if duration >= MTVV_TAU else np.full(aw.shape[0], np.nan)
    v, cf = vdv(aw, dt), crest_factor(aw)
    out = [ComfortValues(weighting=W.name, aw=float(rms[b]), vdv=float(v[b]), mtvv=float(m[b]),
                         crest_factor=float(cf[b]), duration=float(duration), reaction=comfort_reaction(rms[b]))
           for b in range(aw.shape[0])]
    return out[0] if a.ndim == 1 else out
