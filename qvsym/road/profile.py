"""Road profiles: a road elevation z(s) (m) along the distance s (m) under a wheel.

A :class:`RoadProfile` holds samples z_j and exact slopes dz/ds at s_j = j ds and is a cubic
Hermite spline between them (continuous in z and dz/ds; second derivative piecewise linear).
The same interpolation runs inside the compiled road kernel (:mod:`qvsym.vehicle.road_kernel`),
so the simulated input is exactly the profile evaluated here. A profile is either periodic
(period N ds; synthesised random roads) or finite, 0 <= s <= (N - 1) ds.

**ISO 8608 synthesis** (:meth:`RoadProfile.iso8608`, :meth:`RoadProfile.synthesize`): a sum
of cosines at the spatial frequencies n_k = k / L of the band, L the period::

    z(s) = sum_k A_k cos(2 pi n_k s + phi_k),   A_k = sqrt(2 Gd(n_k) wt_k / L),

phases phi_k uniform on [0, 2 pi) from ``numpy.random.default_rng(seed)``, amplitudes
deterministic (Shinozuka's spectral representation) with the trapezoid weights wt_k (1/2 at
the two end frequencies of the band, else 1), so the mean square of the profile, and of any
linear response over a whole period, is sum A_k^2 |H_k|^2 / 2 whatever the phases: the
trapezoid rule (error O(1/L^2)) of the spectral integral over the band. The
sum is evaluated exactly at the grid points by one inverse real FFT, the slopes by a second.
Default grid: 16 points per shortest wavelength (ds = 1 / (16 n_max)).

**Two tracks** (:meth:`RoadProfile.iso8608_tracks`): the right track's component k is
coh_k times the left one plus sqrt(1 - coh_k^2) times an independent one, which gives both
tracks the PSD Gd and the cross-PSD coh Gd (:func:`qvsym.road.iso8608.coherence`).

**Measured profiles** (:meth:`RoadProfile.from_csv`, :meth:`RoadProfile.from_samples`): a
not-a-knot cubic spline through the samples, resampled on a uniform grid of the median
spacing when the spacing is not uniform (recorded in ``meta``).

**Obstacles** (:mod:`qvsym.road.obstacles`): humps, speed tables, potholes, steps and trains
of humps, sampled with their exact elevations and slopes. Profiles add (``a + b``) on a common
grid. :meth:`RoadProfile.psd` is Welch's estimate of Gd(n); :meth:`RoadProfile.fit_class` fits the
ISO 8608 form in one-third-octave bands and names the class.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.road.checks import positive
from qvsym.road.iso8608 import COHERENCE_MODELS, DEFAULT_BAND, N0, RoadPSD, class_of, coherence
from qvsym.road.obstacles import footprint, obstacle_shape, step_shape

__all__ = ["RoadProfile", "ClassFit", "hermite", "POINTS_PER_WAVELENGTH"]

#: grid points per shortest wavelength of a synthesised profile
POINTS_PER_WAVELENGTH = 16
#: largest grid of a profile (samples), about 130 MB of z and slopes
MAX_POINTS = 8_000_000


def hermite(z, m, ds, s, periodic, derivative=0):
    """Cubic Hermite spline through (j ds, z_j) with slopes m_j, and its derivatives, at ``s``.

    ``derivative`` 0, 1 or 2 gives z, dz/ds or d2z/ds2, the shape of ``s``. A periodic
    spline wraps around N ds; a finite one is clamped at its ends (callers check the range).
    """
    z, m = np.asarray(z, dtype=float), np.asarray(m, dtype=float)
    n = z.shape[0]
    u = np.asarray(s, dtype=float) / ds
    if periodic:
        u = np.mod(u, n)
        j = np.minimum(np.floor(u).astype(np.int64), n - 1)
        j1 = (j + 1) % n
    else:
        u = np.clip(u, 0.0, n - 1)
        j = np.minimum(np.floor(u).astype(np.int64), n - 2)
        j1 = j + 1
    x = u - j
    z0, z1, m0, m1 = z[j], z[j1], m[j] * ds, m[j1] * ds
    if derivative == 0:
        x2 = x * x
        x3 = x2 * x
        return (2 * x3 - 3 * x2 + 1) * z0 + (x3 - 2 * x2 + x) * m0 + (3 * x2 - 2 * x3) * z1 + (x3 - x2) * m1
    if derivative == 1:
        x2 = x * x
        return ((6 * x2 - 6 * x) * z0 + (3 * x2 - 4 * x + 1) * m0 + (6 * x - 6 * x2) * z1 + (3 * x2 - 2 * x) * m1) / ds
    if derivative == 2:
        return ((12 * x - 6) * z0 + (6 * x - 4) * m0 + (6 - 12 * x) * z1 + (6 * x - 2) * m1) / ds ** 2
    raise InputError(f"derivative must be 0, 1 or 2, got {derivative!r}")


@dataclass(frozen=True)
class ClassFit:
    """ISO 8608 fit of a profile's PSD (:meth:`RoadProfile.fit_class`).

    Attributes
    ----------
    gd0 : float
        Fitted Gd(n0) (m^3), n0 = 0.1 cycles/m.
    waviness : float
        w (fixed at 2 unless fitted).
    road_class : str
        The ISO class whose span holds ``gd0``.
    n, gd : ndarray
        One-third-octave band centres (cycles/m) and the band means of Welch's PSD (m^3) used.
    """

    gd0: float
    waviness: float
    road_class: str
    n: np.ndarray = field(repr=False)
    gd: np.ndarray = field(repr=False)

    def to_json(self):
        return {"gd0": self.gd0, "waviness": self.waviness, "road_class": self.road_class,
                "n": self.n.tolist(), "gd": self.gd.tolist()}


@dataclass(frozen=True, eq=False)
class RoadProfile:
    """A road elevation z(s) (m) along the distance s (m) (module docstring).

    Attributes
    ----------
    ds : float
        Grid step (m).
    z, slope : ndarray, shape (N,)
        Elevations (m) and slopes dz/ds at s_j = j ds.
    periodic : bool
        z(s + N ds) = z(s) (synthesised roads); else the profile ends at (N - 1) ds.
    band : (float, float)
        Spatial frequencies (cycles/m) the profile carries, (n_min, n_max): the synthesis band,
        or what the sampling and the shapes resolve.
    name : str
    meta : dict
        How the profile was made (kind, class, Gd(n0), seed, source file, ...).
    """

    ds: float
    z: np.ndarray = field(repr=False)
    slope: np.ndarray = field(repr=False)
    periodic: bool = False
    band: tuple = DEFAULT_BAND
    name: str = "profile"
    meta: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        z = np.ascontiguousarray(self.z, dtype=float)
        m = np.ascontiguousarray(self.slope, dtype=float)
        if z.ndim != 1 or z.shape != m.shape or z.shape[0] < 2:
            raise InputError(f"a profile needs matching 1-D elevations and slopes of at least 2 points, got "
                             f"{z.shape} and {m.shape}")
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(m))):
            raise InputError("the profile has NaN or infinite elevations or slopes")
        ds = float(self.ds)
        if not (math.isfinite(ds) and ds > 0):
            raise InputError(f"the profile's grid step must be positive, got {self.ds}")
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "slope", m)
        object.__setattr__(self, "ds", ds)
        object.__setattr__(self, "band", (float(self.band[0]), float(self.band[1])))

    # ------------------------------------------------------------------ views
    @property
    def length(self) -> float:
        """Length of the profile (m): the period N ds, or (N - 1) ds of a finite profile."""
        n = self.z.shape[0]
        return n * self.ds if self.periodic else (n - 1) * self.ds

    @property
    def distance(self) -> np.ndarray:
        """The grid s_j = j ds (m), shape (N,)."""
        return np.arange(self.z.shape[0]) * self.ds

    def elevation(self, s):
        """z(s) (m) at distances ``s`` (m)."""
        return hermite(self.z, self.slope, self.ds, self._inside(s), self.periodic, 0)

    def grade(self, s):
        """dz/ds at ``s`` (the slope; the vertical wheel velocity at speed V is V dz/ds)."""
        return hermite(self.z, self.slope, self.ds, self._inside(s), self.periodic, 1)

    def curvature(self, s):
        """d2z/ds2 at ``s`` (1/m; the wheel's input acceleration is V^2 d2z/ds2)."""
        return hermite(self.z, self.slope, self.ds, self._inside(s), self.periodic, 2)

    def _inside(self, s):
        s = np.asarray(s, dtype=float)
        if not self.periodic and s.size and (np.min(s) < -1e-9 * self.length or
                                             np.max(s) > self.length * (1 + 1e-12)):
            raise InputError(f"the profile {self.name!r} covers 0..{self.length:g} m; asked at "
                             f"{np.min(s):g}..{np.max(s):g} m")
        return s

    def rms(self) -> float:
        """Elevation RMS of the grid samples (m; about the mean)."""
        return float(np.std(self.z))

    # ------------------------------------------------------------------ synthesis
    @classmethod
    def iso8608(cls, road_class="C", length=1000.0, *, seed=0, waviness=2.0, band=DEFAULT_BAND, ds=None):
        """A periodic random profile of ISO 8608 class ``road_class`` and period ``length`` (m)
        (module docstring); ``seed`` (int) makes it reproducible."""
        psd = RoadPSD.iso8608(road_class, waviness=waviness, band=band)
        return cls.synthesize(psd, length, seed=seed, ds=ds, name=f"ISO 8608 class {psd.road_class}")

    @classmethod
    def synthesize(cls, psd, length, *, seed=0, ds=None, name=None):
        """A periodic random profile with the PSD ``psd`` (:class:`RoadPSD`) on its band."""
        grid = _synthesis_grid(psd, length, ds)
        A, k = _amplitudes(psd, grid)
        phases = _phases(seed, grid["k_max"] + 1)[k]
        z, m = _cosine_sum(grid, k, A * np.exp(1j * phases))
        return cls(grid["ds"], z, m, periodic=True, band=grid["band"], name=name or f"{psd.kind} road",
                   meta={"kind": "random", **psd.to_json(), "seed": _seed(seed), "length": grid["length"]})

    @classmethod
    def iso8608_tracks(cls, road_class="C", length=1000.0, *, track_width=1.5, seed=0, coherence_model="isotropic",
                       waviness=2.0, band=DEFAULT_BAND, ds=None):
        """(left, right): two parallel tracks ``track_width`` m apart (module docstring); the
        left one equals :meth:`iso8608` with the same seed."""
        if coherence_model not in COHERENCE_MODELS:
            raise InputError(f"unknown coherence model {coherence_model!r}; use one of {', '.join(COHERENCE_MODELS)}")
        psd = RoadPSD.iso8608(road_class, waviness=waviness, band=band)
        grid = _synthesis_grid(psd, length, ds)
        A, k = _amplitudes(psd, grid)
        phases = _phases(seed, grid["k_max"] + 1)[k]
        other = _phases((_seed(seed), 1), grid["k_max"] + 1)[k]
        rho = coherence(k / grid["length"], track_width, coherence_model, waviness)
        left = A * np.exp(1j * phases)
        right = rho * left + np.sqrt(np.maximum(1 - rho ** 2, 0.0)) * A * np.exp(1j * other)
        meta = {"kind": "random", **psd.to_json(), "seed": _seed(seed), "length": grid["length"],
                "track_width": float(track_width), "coherence": coherence_model}
        out = []
        for side, c in (("left", left), ("right", right)):
            z, m = _cosine_sum(grid, k, c)
            out.append(cls(grid["ds"], z, m, periodic=True, band=grid["band"],
                           name=f"ISO 8608 class {psd.road_class}, {side} track", meta={**meta, "track": side}))
        return tuple(out)

    @classmethod
    def harmonic(cls, amplitude, wavelength, length, *, phase=0.0, ds=None):
        """z = amplitude cos(2 pi s / wavelength + phase), periodic over ``length``, which must
        hold a whole number of wavelengths."""
        a, lam, L = float(amplitude), positive(wavelength, "wavelength"), positive(length, "length")
        cycles = L / lam
        if abs(cycles - round(cycles)) > 1e-9 * max(cycles, 1) or round(cycles) < 1:
            raise InputError(f"a harmonic profile of period {L} m needs a whole number of wavelengths of {lam} m")
        step = lam / POINTS_PER_WAVELENGTH if ds is None else positive(ds, "ds")
        n = max(int(math.ceil(L / step)), 2)
        s = np.arange(n) * (L / n)
        arg = 2 * math.pi * s / lam + float(phase)
        return cls(L / n, a * np.cos(arg), -a * 2 * math.pi / lam * np.sin(arg), periodic=True,
                   band=(1 / lam, 1 / lam), name=f"harmonic {lam:g} m", meta={"kind": "harmonic", "amplitude": a,
                                                                             "wavelength": lam})

    @classmethod
    def flat(cls, length, *, ds=0.05):
        """A flat road of ``length`` m."""
        n = int(math.ceil(positive(length, "length") / positive(ds, "ds"))) + 1
        return cls(length / (n - 1), np.zeros(n), np.zeros(n), band=(0.0, 0.0), name="flat",
                   meta={"kind": "flat"})

    # ------------------------------------------------------------------ obstacles
    @classmethod
    def hump(cls, height, length, *, at=10.0, total=None, shape="half-cosine", ramp=None, ds=None):
        """One obstacle of ``height`` (m) and ``length`` (m) starting ``at`` m from the start of
        a flat road of ``total`` m (default at + length + 40 m); shapes of
        :mod:`qvsym.road.obstacles` ("half-cosine", "raised-cosine", "table")."""
        return cls.hump_train(height, length, spacing=None, count=1, at=at, total=total, shape=shape, ramp=ramp,
                              ds=ds)

    @classmethod
    def table(cls, height, ramp, plateau, *, at=10.0, total=None, ds=None):
        """A trapezoid speed table: ramps of ``ramp`` m either side of a ``plateau`` m long top."""
        length = 2 * positive(ramp, "ramp length") + positive(plateau, "plateau length")
        return cls.hump(height, length, at=at, total=total, shape="table", ramp=ramp, ds=ds)

    @classmethod
    def pothole(cls, depth, length, *, at=10.0, edge=None, total=None, ds=None):
        """A pothole of ``depth`` (m, > 0) and ``length`` (m), its edges sloping over ``edge`` m
        (default length / 10)."""
        depth, length = positive(depth, "pothole depth"), positive(length, "pothole length")
        edge = length / 10 if edge is None else positive(edge, "pothole edge")
        return cls.hump(-depth, length, at=at, total=total, shape="table", ramp=edge, ds=ds)

    @classmethod
    def step(cls, height, *, at=10.0, ramp=0.05, total=None, ds=None):
        """A step up (``height`` > 0) or down, its transition a raised cosine over ``ramp`` m
        starting ``at`` m."""
        r = positive(ramp, "step ramp length")
        total = at + r + 40.0 if total is None else positive(total, "total length")
        step = min(r / 32, 0.01) if ds is None else positive(ds, "ds")
        n = int(math.ceil(total / step)) + 1
        s = np.linspace(0.0, total, n)
        z, dz = step_shape(s - (float(at) + r / 2), height, r)
        return cls(total / (n - 1), z, dz, band=(0.0, 2.0 / r), name=f"step {float(height):g} m",
                   meta={"kind": "step", "height": float(height), "at": float(at), "ramp": r})

    @classmethod
    def hump_train(cls, height, length, *, spacing, count, at=10.0, total=None, shape="half-cosine", ramp=None,
                   ds=None):
        """``count`` identical obstacles every ``spacing`` m, the first starting ``at`` m."""
        l, p, r = footprint(shape, length, ramp)
        count = int(count)
        if count < 1:
            raise InputError(f"count must be at least 1, got {count}")
        if count > 1 and (spacing is None or positive(spacing, "spacing") < l):
            raise InputError(f"a train of obstacles {l} m long needs a spacing of at least {l} m")
        spacing = 0.0 if spacing is None else float(spacing)
        at = float(at)
        if at < 0:
            raise InputError(f"at must be >= 0 m, got {at}")
        end = at + (count - 1) * spacing + l
        total = end + 40.0 if total is None else positive(total, "total length")
        if total < end:
            raise InputError(f"the road of {total} m ends before the last obstacle ({end} m)")
        feature = min(l, r) if shape == "table" else l
        # the slope of a half-cosine or a table jumps at its corners; the spline smears a jump over
        # one grid step, so those shapes get a finer grid
        step = min(feature / 64, 0.01 if shape == "raised-cosine" else 0.002) if ds is None else positive(ds, "ds")
        n = int(math.ceil(total / step)) + 1
        s = np.linspace(0.0, total, n)
        z, dz = np.zeros(n), np.zeros(n)
        for i in range(count):
            zi, dzi = obstacle_shape(s - (at + i * spacing + l / 2), height, l, shape, r if shape == "table" else None)
            z += zi
            dz += dzi
        kind = "hump" if count == 1 else "hump train"
        return cls(total / (n - 1), z, dz, band=(0.0, 4.0 / feature), name=f"{kind} ({shape})",
                   meta={"kind": kind, "shape": shape, "height": float(height), "length": l, "ramp": r,
                         "plateau": p, "spacing": spacing, "count": count, "at": at})

    # ------------------------------------------------------------------ measured
    @classmethod
    def from_samples(cls, s, z, *, name="measured", meta=None):
        """A profile through measured samples (distance ``s`` m increasing, elevation ``z`` m)."""
        from scipy.interpolate import CubicSpline

        s, z = _checked_samples(s, z)
        s = s - s[0]
        steps = np.diff(s)
        uniform = np.ptp(steps) <= 1e-9 * np.max(steps)
        ds = float(np.median(steps))
        spline = CubicSpline(s, z, bc_type="not-a-knot")
        if uniform:
            grid, values, note = s, z, "uniform"
        else:
            n = int(math.floor(s[-1] / ds)) + 1
            grid = np.arange(n) * ds
            values, note = spline(grid), f"resampled to a uniform step of {ds:g} m (median spacing)"
        info = {"kind": "measured", "points": int(s.size), "sampling": note, **(meta or {})}
        return cls(ds, values, spline(grid, 1), band=(1.0 / max(s[-1], ds), 0.5 / ds), name=name, meta=info)

    @classmethod
    def from_csv(cls, path, *, columns=(0, 1), delimiter=None, scale=1.0):
        """A measured profile from a CSV file of (distance, elevation) rows in m (``scale``
        multiplies both, e.g. 1e-3 for mm). One header line is allowed; every other row must
        hold numbers in the two ``columns``."""
        from qvsym.road.profile_io import read_profile_csv

        s, z = read_profile_csv(path, columns=columns, delimiter=delimiter)
        factor = float(scale)
        if not (math.isfinite(factor) and factor > 0):
            raise InputError(f"scale must be a positive number, got {scale!r}")
        return cls.from_samples(s * factor, z * factor, name=str(path), meta={"source": str(path)})

    def to_csv(self, path):
        """Write the grid as CSV (distance_m, elevation_m), atomically."""
        from qvsym.road.profile_io import write_profile_csv

        write_profile_csv(path, self.distance, self.z)

    # ------------------------------------------------------------------ sums
    def __add__(self, other):
        """The sum of two profiles on a common grid: the finer step, the shorter length (a
        periodic profile repeats under a finite one; two periodic ones need the same period)."""
        if not isinstance(other, RoadProfile):
            return NotImplemented
        if self.periodic and other.periodic:
            if abs(self.length - other.length) > 1e-9 * max(self.length, other.length):
                raise InputError(f"periodic profiles of periods {self.length:g} m and {other.length:g} m "
                                 "cannot be added; give them the same length")
            length, periodic = self.length, True
        else:
            finite = [p.length for p in (self, other) if not p.periodic]
            length, periodic = min(finite), False
        step = min(self.ds, other.ds)
        n = int(math.ceil(length / step - 1e-9)) + (0 if periodic else 1)
        grid = np.arange(n) * (length / (n if periodic else n - 1))
        z = self.elevation(grid) + other.elevation(grid)
        m = self.grade(grid) + other.grade(grid)
        band = (min(self.band[0], other.band[0]), max(self.band[1], other.band[1]))
        return RoadProfile(length / (n if periodic else n - 1), z, m, periodic=periodic, band=band,
                           name=f"{self.name} + {other.name}",
                           meta={"kind": "sum", "parts": [self.meta, other.meta]})

    def scaled(self, factor):
        """The profile times ``factor`` (the same shape on a rougher or smoother road)."""
        f = float(factor)
        return RoadProfile(self.ds, self.z * f, self.slope * f, self.periodic, self.band, self.name,
                           {**self.meta, "scale": f})

    # ------------------------------------------------------------------ spectra
    def psd(self, nperseg=None):
        """Welch's estimate of the one-sided displacement PSD: (n (cycles/m), Gd (m^3)).

        Hann windows of ``nperseg`` samples (default: a power of two giving a resolution of
        a quarter of the band's lowest frequency, at most the whole profile), half overlap."""
        from scipy.signal import welch

        n_pts = self.z.shape[0]
        if nperseg is None:
            lo = self.band[0] if self.band[0] > 0 else 1.0 / self.length
            nperseg = 1 << int(math.ceil(math.log2(max(4.0 / (lo * self.ds), 16))))
        nperseg = int(min(int(nperseg), n_pts))
        if nperseg < 8:
            raise InputError(f"Welch's PSD needs at least 8 samples per segment, got {nperseg}")
        n, g = welch(self.z, fs=1.0 / self.ds, window="hann", nperseg=nperseg, detrend="constant")
        return n, g

    def fit_class(self, band=None, *, waviness=2.0, nperseg=None) -> ClassFit:
        """Fit Gd(n) = Gd(n0) (n / n0)^-w to the Welch PSD averaged in one-third-octave bands
        within ``band`` (default: the profile's band within 0.011-2.83 cycles/m), by least
        squares in log Gd; ``waviness=None`` fits w too. Returns a :class:`ClassFit`."""
        n, g = self.psd(nperseg)
        lo, hi = band if band is not None else (max(self.band[0], DEFAULT_BAND[0]), min(self.band[1], DEFAULT_BAND[1]))
        if not (0 < lo < hi):
            raise InputError(f"the fit band must satisfy 0 < n_min < n_max, got ({lo}, {hi})")
        edges = lo * 2.0 ** (np.arange(0, math.floor(3 * math.log2(hi / lo)) + 1) / 3)
        centres, means = [], []
        for a, b in zip(edges[:-1], edges[1:]):
            inside = (n >= a) & (n < b)
            if np.any(inside):
                centres.append(math.sqrt(a * b))
                means.append(float(np.mean(g[inside])))
        if len(centres) < 2:
            raise InputError(f"too few Welch bins in the band {lo:g}-{hi:g} cycles/m to fit a class; "
                             "use a longer profile or a larger nperseg")
        x, y = np.log10(np.array(centres) / N0), np.log10(np.array(means))
        if waviness is None:
            slope, intercept = np.polyfit(x, y, 1)
            w = -float(slope)
        else:
            w = float(waviness)
            intercept = float(np.mean(y + w * x))
        gd0 = 10.0 ** intercept
        return ClassFit(gd0=float(gd0), waviness=w, road_class=class_of(gd0), n=np.array(centres),
                        gd=np.array(means))

    def to_json(self):
        return {"name": self.name, "length": self.length, "ds": self.ds, "periodic": self.periodic,
                "band": list(self.band), "rms": self.rms(), "meta": self.meta}

    def plot(self, ax=None, span=None):
        """Draw the elevation against distance (``span`` = (s0, s1) m, default all). Returns the Axes."""
        from qvsym.plotting.road import plot_profile

        return plot_profile(self, ax=ax, span=span)


# ----------------------------------------------------------------------------- helpers


def _seed(seed):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a whole number >= 0, got {seed!r}")
    return int(seed)


def _phases(seed, count):
    key = (_seed(seed[0]), int(seed[1])) if isinstance(seed, tuple) else _seed(seed)
    return np.random.default_rng(key).uniform(0.0, 2 * np.pi, size=count)


def _synthesis_grid(psd, length, ds):
    """The periodic grid of a synthesis: N points over the period L, the FFT indices k of the band."""
    L = positive(length, "length")
    lo, hi = psd.band
    if not math.isfinite(hi):
        raise InputError("a synthesised profile needs a finite band: give band=(n_min, n_max) to the PSD")
    step = 1.0 / (POINTS_PER_WAVELENGTH * hi) if ds is None else positive(ds, "ds")
    n = int(math.ceil(L / step))
    n += n % 2
    if n > MAX_POINTS:
        raise InputError(f"a {L:g} m profile at a step of {step:g} m needs {n} points (limit {MAX_POINTS}); "
                         "shorten it or give a coarser ds")
    k_min, k_max = max(int(math.ceil(lo * L - 1e-9)), 1), int(math.floor(hi * L + 1e-9))
    if k_max < k_min:
        raise InputError(f"a profile of {L:g} m holds no wavelength of the band {lo:g}-{hi:g} cycles/m; "
                         f"make it at least {1 / hi:g} m long")
    if 2 * k_max >= n:
        raise InputError(f"the grid step {L / n:g} m cannot carry {hi:g} cycles/m; use ds < {1 / (2 * hi):g} m")
    return {"length": L, "n": n, "ds": L / n, "k_min": k_min, "k_max": k_max, "band": (k_min / L, k_max / L)}


def _amplitudes(psd, grid):
    """A_k = sqrt(2 Gd(n_k) dn wt_k), the trapezoid weights wt_k (1/2 at the band's two end
    frequencies, 1 between): the profile's variance is then the trapezoid rule of the integral
    of Gd over the band, error O(dn^2)."""
    k = np.arange(grid["k_min"], grid["k_max"] + 1)
    weight = np.ones(k.size)
    if k.size > 1:
        weight[[0, -1]] = 0.5
    return np.sqrt(2 * psd(k / grid["length"]) * weight / grid["length"]), k


def _cosine_sum(grid, k, c):
    """z_j = sum_k Re(c_k exp(2 pi i k j / N)) and its slope dz/ds, exactly at the grid points."""
    n, L = grid["n"], grid["length"]
    C = np.zeros(n // 2 + 1, dtype=complex)
    C[k] = 0.5 * n * c
    z = np.fft.irfft(C, n)
    m = np.fft.irfft(C * (2j * np.pi * np.arange(n // 2 + 1) / L), n)
    return z, m


def _checked_samples(s, z):
    s = np.asarray(s, dtype=float)
    z = np.asarray(z, dtype=float)
    if s.ndim != 1 or s.shape != z.shape:
        raise InputError(f"distances and elevations must be 1-D arrays of one length, got {s.shape} and {z.shape}")
    if s.size < 4:
        raise InputError(f"a measured profile needs at least 4 points, got {s.size}")
    bad = np.flatnonzero(~(np.isfinite(s) & np.isfinite(z)))
    if bad.size:
        raise InputError(f"sample {bad[0]} of the profile is NaN or infinite (s = {s[bad[0]]}, z = {z[bad[0]]})")
    back = np.flatnonzero(np.diff(s) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError(f"distances must increase: sample {i} (s = {s[i]:g} m) does not exceed the previous one "
                         f"({s[i - 1]:g} m)")
    return s, z
