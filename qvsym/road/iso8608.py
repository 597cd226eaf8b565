"""ISO 8608 road roughness: the classes A-H, the displacement PSD of a road and the coherence
of two parallel wheel tracks.

**Classes.** ISO 8608 gives the displacement power spectral density of a road profile as a
function of the spatial frequency n (cycles/m)::

    Gd(n) = Gd(n0) (n / n0)^-w,   n0 = 0.1 cycles/m,   waviness w = 2

and sorts roads into classes by Gd(n0). The class means (geometric means of the class
bounds) are Gd(n0) = 16e-6 * 4^(k - 1) m^3 for A (k = 1), B, ..., H (k = 8); each class
spans a factor 4, from half to twice its mean. (Some tools use the upper bound of the class,
twice the mean; qvsym uses the mean, as the standard's tables.) The default band of a
synthesised profile is 0.011-2.83 cycles/m, the standard's range of wavelengths 90 m to 0.35 m.

**Rational road PSD.** :meth:`RoadPSD.filtered` is the first-order shaped form
Gd(n) = Gd(n0) n0^2 / (n^2 + nc^2) (white-noise road velocity through a first-order filter of
cut-on nc; equal to the ISO form with w = 2 for n >> nc), optionally times
1 / (1 + (n / nh)^2) (a second pole nh). At speed V its time PSD is rational, which gives the
shaping filter of the exact Lyapunov covariance (:mod:`qvsym.vehicle.road_spectral`).

**Two tracks.** For a full car, the left and right tracks B apart are independent, identical,
or correlated as the two parallel lines of an *isotropic* random surface (Dodds and Robson,
J. Sound Vib. 31 (1973) 175-183; Robson, J. Sound Vib. 65 (1979) 141-151): a surface whose
two-dimensional PSD depends on |k| only, so that each line sees Gd(n) and the two lines'
cross-PSD is real, coh(n) Gd(n). For Gd ~ n^-w the surface PSD goes as |k|^-(w + 1) and the
integral across the track gives the Matern form::

    coh(n) = 2^(1 - v) x^v K_v(x) / Gamma(v),   x = 2 pi n B,   v = w / 2

(for w = 2: coh = x K1(x)); K_v is the modified Bessel function of the second kind. coh
falls from 1 at long wavelengths to 0 at wavelengths short against the track width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qvsym.errors import InputError
from qvsym.road.checks import positive

__all__ = ["CLASSES", "N0", "DEFAULT_BAND", "class_gd0", "class_of", "RoadPSD", "coherence", "COHERENCE_MODELS"]

#: ISO 8608 class letters, roughest last
CLASSES = "ABCDEFGH"
#: reference spatial frequency (cycles/m)
N0 = 0.1
#: default band of a synthesised profile (cycles/m): wavelengths 90.9 m to 0.353 m
DEFAULT_BAND = (0.011, 2.83)
COHERENCE_MODELS = ("isotropic", "independent", "identical")


def class_gd0(road_class) -> float:
    """The geometric-mean displacement PSD Gd(n0) (m^3) of an ISO 8608 class "A".."H"."""
    if not isinstance(road_class, str) or len(road_class.strip()) != 1 or road_class.strip().upper() not in CLASSES:
        raise InputError(f"unknown road class {road_class!r}; ISO 8608 classes are {', '.join(CLASSES)}")
    k = CLASSES.index(road_class.strip().upper()) + 1
    return 16e-6 * 4.0 ** (k - 1)


def class_of(gd0) -> str:
    """The ISO 8608 class whose span (half to twice its mean) holds Gd(n0) = ``gd0`` (m^3);
    below class A is "A", above H is "H"."""
    gd0 = float(gd0)
    if not (math.isfinite(gd0) and gd0 > 0):
        raise InputError(f"Gd(n0) must be a positive number (m^3), got {gd0}")
    k = int(math.floor(math.log(gd0 / 16e-6, 4) + 0.5))  # nearest class in log scale
    return CLASSES[min(max(k, 0), len(CLASSES) - 1)]


def _band(band):
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise InputError(f"band must be (n_min, n_max) in cycles/m, got {band!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise InputError(f"band must satisfy 0 < n_min < n_max (cycles/m), got {band!r}")
    return lo, hi


@dataclass(frozen=True)
class RoadPSD:
    """A one-sided displacement PSD Gd(n) of a road (m^3 = m^2 per cycle/m) on a band.

    Attributes
    ----------
    kind : {"iso8608", "filtered"}
        The power law of ISO 8608, or the rational shaped form (module docstring).
    gd0 : float
        Gd(n0) at n0 = 0.1 cycles/m (m^3) of the power law (for "filtered": of its w = 2
        asymptote).
    waviness : float
        w of the power law (2 for "filtered").
    band : (float, float)
        (n_min, n_max), cycles/m: the PSD is zero outside (the synthesis and the spectral
        integral use this band); for "filtered" the default band is (0, inf).
    cut_on, cut_off : float
        nc and nh (cycles/m) of "filtered"; cut_off None is no second pole.
    road_class : str
        The ISO class letter when the PSD was made from one, else "".
    """

    kind: str
    gd0: float
    waviness: float = 2.0
    band: tuple = DEFAULT_BAND
    cut_on: float = 0.0
    cut_off: float | None = None
    road_class: str = ""

    @classmethod
    def iso8608(cls, road_class="C", *, waviness=2.0, band=DEFAULT_BAND, gd0=None) -> "RoadPSD":
        """The ISO 8608 PSD of a class (or of an explicit ``gd0`` in m^3) on ``band``."""
        value = class_gd0(road_class) if gd0 is None else positive(gd0, "gd0")
        w = float(waviness)
        if not (math.isfinite(w) and 0.5 <= w <= 4):
            raise InputError(f"waviness must lie between 0.5 and 4 (ISO 8608: 2), got {waviness}")
        return cls("iso8608", value, w, _band(band), road_class=road_class.strip().upper() if gd0 is None else "")

    @classmethod
    def filtered(cls, road_class="C", *, cut_on=0.01, cut_off=None, gd0=None, band=None) -> "RoadPSD":
        """Gd(n) = Gd(n0) n0^2 / (n^2 + nc^2) [/ (1 + (n / nh)^2)]: white road velocity through
        one (or two) first-order filters. ``band`` defaults to all frequencies (0, inf)."""
        value = class_gd0(road_class) if gd0 is None else positive(gd0, "gd0")
        nc = positive(cut_on, "cut_on")
        nh = None if cut_off is None else positive(cut_off, "cut_off")
        if nh is not None and nh <= nc:
            raise InputError(f"cut_off ({nh}) must exceed cut_on ({nc}) cycles/m")
        lo_hi = (0.0, math.inf) if band is None else _band(band)
        return cls("filtered", value, 2.0, lo_hi, nc, nh, road_class.strip().upper() if gd0 is None else "")

    def __call__(self, n):
        """Gd(n) (m^3) at spatial frequencies ``n`` (cycles/m), zero outside the band."""
        n = np.asarray(n, dtype=float)
        inside = (n >= self.band[0]) & (n <= self.band[1]) & (n > 0)
        safe = np.where(inside, n, 1.0)
        if self.kind == "iso8608":
            g = self.gd0 * (safe / N0) ** (-self.waviness)
        else:
            g = self.gd0 * N0 ** 2 / (safe ** 2 + self.cut_on ** 2)
            if self.cut_off is not None:
                g = g / (1 + (safe / self.cut_off) ** 2)
        return np.where(inside, g, 0.0)

    def temporal(self, f, speed):
        """One-sided time PSD S(f) = Gd(f / V) / V (m^2/Hz) of the elevation under a wheel at
        ``speed`` V (m/s), at frequencies ``f`` (Hz)."""
        V = positive(speed, "speed")
        return self(np.asarray(f, dtype=float) / V) / V

    def variance(self) -> float:
        """Elevation variance (m^2): the integral of Gd over the band (closed form)."""
        lo, hi = self.band
        if self.kind == "iso8608":
            w = self.waviness
            c = self.gd0 * N0 ** w
            if abs(w - 1) < 1e-12:
                return c * math.log(hi / lo)
            return c * (lo ** (1 - w) - hi ** (1 - w)) / (w - 1)
        nc, c = self.cut_on, self.gd0 * N0 ** 2
        if self.cut_off is None:
            prim = lambda n: math.atan(n / nc) / nc if math.isfinite(n) else math.pi / (2 * nc)  # noqa: E731
        else:
            nh = self.cut_off
            # 1 / ((n^2 + nc^2)(1 + n^2/nh^2)) = nh^2 / (nh^2 - nc^2) (1/(n^2 + nc^2) - 1/(n^2 + nh^2))
            def at(n, m):
                return math.atan(n / m) / m if math.isfinite(n) else math.pi / (2 * m)

            prim = lambda n: nh ** 2 / (nh ** 2 - nc ** 2) * (at(n, nc) - at(n, nh))  # noqa: E731
        return c * (prim(hi) - prim(lo))

    def to_json(self):
        return {"kind": self.kind, "gd0": self.gd0, "waviness": self.waviness, "band": list(self.band),
                "cut_on": self.cut_on, "cut_off": self.cut_off, "road_class": self.road_class}


def coherence(n, track_width, model="isotropic", waviness=2.0):
    """Coherence coh(n) (real, 0..1) of the left and right tracks ``track_width`` (m) apart at
    spatial frequencies ``n`` (cycles/m): "isotropic" (module docstring), "independent" (0)
    or "identical" (1)."""
    from scipy.special import gamma, kv

    n = np.asarray(n, dtype=float)
    if model == "independent":
        return np.zeros_like(n)
    if model == "identical":
        return np.ones_like(n)
    if model != "isotropic":
        raise InputError(f"unknown coherence model {model!r}; use one of {', '.join(COHERENCE_MODELS)}")
    B = positive(track_width, "track_width")
    v = float(waviness) / 2
    x = 2 * np.pi * np.abs(n) * B
    with np.errstate(invalid="ignore", over="ignore"):
        c = 2 ** (1 - v) * x ** v * kv(v, x) / gamma(v)
    return np.where(x > 0, np.nan_to_num(c, nan=0.0), 1.0)
