"""Ride comfort and road holding from a periodic response: RMS, ISO 2631-1 frequency-weighted
RMS (Wk for a vertical acceleration, Wd for a horizontal one) and the dynamic tire load ratio,
exact from the harmonics.

**Frequency weightings** (ISO 2631-1:1997, annex A; the same definitions are in ISO 8041).
With p = i 2 pi f and w_j = 2 pi f_j, a weighting is the product of

- band limiting, a second-order Butterworth high pass and low pass (Q1 = Q2 = 1/sqrt 2)::

      H_h(p) = 1 / (1 + sqrt2 w1 / p + (w1 / p)^2),   H_l(p) = 1 / (1 + sqrt2 p / w2 + (p / w2)^2)

- the acceleration-velocity transition::

      H_t(p) = (1 + p / w3) / (1 + p / (Q4 w4) + (p / w4)^2)

- the upward step (Wk only; a 6 dB rise between f5 and f6)::

      H_s(p) = (1 + p / (Q5 w5) + (p / w5)^2) / (1 + p / (Q6 w6) + (p / w6)^2) (w5 / w6)^2

and the gain K. Wk (vertical, z axis, seated, standing or recumbent): f1 = 0.4 Hz,
f2 = 100 Hz, f3 = f4 = 12.5 Hz, Q4 = 0.63, f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91,
K = 1. Wd (horizontal, x and y axes): f1 = 0.4 Hz, f2 = 100 Hz, f3 = f4 = 2 Hz, Q4 = 0.63, no
step, K = 1.

**From harmonics, exactly.** A periodic acceleration a(t) = a0 + sum_k ac_k cos(k theta) +
as_k sin(k theta), theta = w t / v, has its components at f_k = k w / (2 pi v); the weighted
signal has amplitudes |W(f_k)| sqrt(ac_k^2 + as_k^2) (the mean is removed by the high pass,
W(0) = 0), so by Parseval

    a_w = sqrt( sum_k |W(f_k)|^2 (ac_k^2 + as_k^2) / 2 ).

No filter is run in time and no one-third-octave band is approximated: a_w is the
frequency-weighted RMS of the periodic steady state, with the weighting evaluated at the
exact frequencies of its harmonics.

**Dynamic tire load ratio**: the RMS of the dynamic tire force over the static wheel load,
a road-holding measure (near 1/sqrt 2, a sinusoidal tire load reaches the static load and
a real tire would leave the road). The road presets declare it as the output
``tire_load_ratio`` (``tire_load_ratio_f``, ``_r`` on the half car); any model can declare
its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.results import COMPLETE, StatusMixin, status_fields

__all__ = ["Weighting", "WK", "WD", "WEIGHTINGS", "AXIS_WEIGHTING", "weighted_rms", "RideComfort", "ride_comfort"]


@dataclass(frozen=True)
class Weighting:
    """A frequency weighting of ISO 2631-1 annex A (frequencies in Hz).

    ``f5 = f6 = inf`` means no upward step. Call it with frequencies (Hz) for the modulus
    |W(f)|; :meth:`transfer` gives the complex value.
    """

    name: str
    f1: float
    f2: float
    f3: float
    f4: float
    Q4: float
    f5: float = math.inf
    Q5: float = 1.0
    f6: float = math.inf
    Q6: float = 1.0
    K: float = 1.0
    Q1: float = 1 / math.sqrt(2)
    Q2: float = 1 / math.sqrt(2)

    def transfer(self, f):
        """W(i 2 pi f), complex, the shape of ``f`` (Hz). W(0) = 0."""
        f = np.asarray(f, dtype=float)
        p = 2j * np.pi * np.where(f > 0, f, 1.0)
        w1, w2, w3, w4 = (2 * np.pi * x for x in (self.f1, self.f2, self.f3, self.f4))
        H = 1 / (1 + w1 / (self.Q1 * p) + (w1 / p) ** 2)
        H = H / (1 + p / (self.Q2 * w2) + (p / w2) ** 2)
        H = H * (1 + p / w3) / (1 + p / (self.Q4 * w4) + (p / w4) ** 2)
        if math.isfinite(self.f5) and math.isfinite(self.f6):
            w5, w6 = 2 * np.pi * self.f5, 2 * np.pi * self.f6
            H = H * (1 + p / (self.Q5 * w5) + (p / w5) ** 2) / (1 + p / (self.Q6 * w6) + (p / w6) ** 2) * (w5 / w6) ** 2
        return np.where(f > 0, self.K * H, 0.0)

    def __call__(self, f):
        """|W(f)| at frequencies ``f`` (Hz)."""
        return np.abs(self.transfer(f))


#: ISO 2631-1 Wk: vertical (z-axis) vibration, seated, standing, recumbent (health, comfort)
WK = Weighting("Wk", 0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91)
#: ISO 2631-1 Wd: horizontal (x-, y-axis) vibration
WD = Weighting("Wd", 0.4, 100.0, 2.0, 2.0, 0.63)
WEIGHTINGS = {"Wk": WK, "Wd": WD}


def weighted_rms(response, weighting=WK):
    """Frequency-weighted RMS of an acceleration :class:`~qvsym.hb.response.Response`
    (m/s^2), exact from its harmonics (module docstring), shape (M,)."""
    weighting = WEIGHTINGS.get(weighting, weighting) if isinstance(weighting, str) else weighting
    if not isinstance(weighting, Weighting):
        raise InputError(f"unknown weighting {weighting!r}; use one of {', '.join(WEIGHTINGS)}")
    amp = response.amplitudes().T[1:]                    # (H, M)
    gain = weighting(response.frequencies()[1:])          # (H, M)
    return np.sqrt(0.5 * np.sum((gain * amp) ** 2, axis=0))


@dataclass(frozen=True)
class RideComfort(StatusMixin):
    """Ride comfort and road holding along a result, at every point.

    Attributes
    ----------
    model : Model
    omega : ndarray, shape (M,)
        Exciter (road) frequency (rad/s).
    stable : ndarray of bool, shape (M,), or None
        Stability of the periodic solution at each point (curves); None for Newmark runs.
    acceleration : str
        The output weighted as an acceleration along ``axis``.
    rms : dict name -> ndarray (M,)
        Plain RMS of every output, in its unit.
    wk, wd : ndarray, shape (M,), or None
        ISO 2631-1 weighted RMS of ``acceleration`` (m/s^2): Wk for a vertical acceleration
        (``axis`` "z"; ``wd`` None), Wd for a horizontal one ("x", "y"; ``wk`` None), as
        ISO 2631-1 table 1 assigns them (seated, health and comfort).
    axis : str
        "z" (vertical, default), "x" or "y".
    tire_load_ratio : dict name -> ndarray (M,)
        RMS of each tire-load-ratio output (dynamic tire load / static wheel load).
    units : dict name -> str
    """

    model: object = field(repr=False)
    omega: np.ndarray
    stable: np.ndarray | None
    acceleration: str
    rms: dict = field(repr=False)
    wk: np.ndarray | None = field(repr=False)
    wd: np.ndarray | None = field(repr=False)
    tire_load_ratio: dict = field(repr=False)
    units: dict = field(default_factory=dict, repr=False)
    status: int = COMPLETE
    message: str = "complete"
    axis: str = "z"

    def columns(self) -> dict:
        """The per-point columns by name: ``omega``, ``rms_<output>``, ``wk_<acc>`` (vertical)
        or ``wd_<acc>`` (horizontal) and the tire load ratios (lists of floats)."""
        out = {"omega": np.asarray(self.omega).tolist()}
        out.update({f"rms_{n}": v.tolist() for n, v in self.rms.items()})
        for name, values in (("wk", self.wk), ("wd", self.wd)):
            if values is not None:
                out[f"{name}_{self.acceleration}"] = values.tolist()
        out.update({n: v.tolist() for n, v in self.tire_load_ratio.items()})
        return out

    def worst(self) -> dict:
        """Largest value of each column and the frequency (rad/s) where it occurs (stable points only
        when stability is known)."""
        keep = np.ones(len(self.omega), bool) if self.stable is None else np.asarray(self.stable, bool)
        out = {}
        for name, values in self.columns().items():
            if name == "omega" or not keep.any():
                continue
            v = np.where(keep, np.asarray(values, dtype=float), -np.inf)
            j = int(np.argmax(v))
            out[name] = (float(v[j]), float(self.omega[j]))
        return out

    def to_json(self):
        return {**self.columns(), "acceleration": self.acceleration, "axis": self.axis, "units": dict(self.units),
                **status_fields(self)}

    def plot(self, hz=False, fig=None):
        """Weighted and plain RMS acceleration, tire load ratio (and travel) against the
        frequency; stable solid, unstable dashed. Returns the Figure."""
        from qvsym.plotting.response import plot_comfort

        return plot_comfort(self, hz=hz, fig=fig)


#: the weighting of an acceleration along each axis (ISO 2631-1 table 1: Wk for z, Wd for x and y)
AXIS_WEIGHTING = {"z": "Wk", "x": "Wd", "y": "Wd"}


def ride_comfort(result, *, acceleration="body_acc", tire_load=None, axis="z") -> RideComfort:
    """Ride comfort along a frequency-response :class:`~qvsym.hb.curve.Curve` or for the
    trajectories of a Newmark :class:`~qvsym.time.newmark.Simulation`.

    Parameters
    ----------
    result : Curve or Simulation
        Anything with ``model`` and ``output(name)`` returning a Response.
    acceleration : str
        Output weighted (default ``body_acc``), in m/s^2.
    axis : {"z", "x", "y"}
        Its direction: "z" (vertical, default) is weighted by Wk, "x" and "y" (horizontal)
        by Wd (ISO 2631-1 table 1).
    tire_load : sequence of str, optional
        Outputs whose RMS is a dynamic tire load ratio (default: every output whose name
        starts with ``tire_load_ratio``).
    """
    if axis not in AXIS_WEIGHTING:
        raise InputError(f"axis={axis!r}: use 'z' (vertical, Wk) or 'x', 'y' (horizontal, Wd)")
    model = result.model
    names = tuple(model.output_names)
    if acceleration not in names:
        raise InputError(f"the model {model.name!r} has no output {acceleration!r} to weight; declare the body "
                         f"acceleration in [outputs] (for example body_acc = \"zs_ddot\") or pass acceleration=NAME"
                         + (f" (outputs: {', '.join(names)})" if names else ""))
    tire_load = tuple(n for n in names if n.startswith("tire_load_ratio")) if tire_load is None else tuple(tire_load)
    unknown = [n for n in tire_load if n not in names]
    if unknown:
        raise InputError(f"unknown tire load output {unknown[0]!r}; the model's outputs are {', '.join(names)}")
    if getattr(result, "parameter", None) is not None:
        raise InputError("ride comfort is computed along frequency responses; this curve continues "
                         f"{result.parameter!r} at fixed frequency")
    responses = {n: result.output(n) for n in names}
    acc = responses[acceleration]
    stable = getattr(result, "stable", None)
    return RideComfort(model=model, omega=np.asarray(acc.omega, dtype=float),
                       stable=None if stable is None else np.asarray(stable, dtype=bool),
                       acceleration=acceleration, rms={n: r.rms() for n, r in responses.items()},
                       wk=weighted_rms(acc, WK) if axis == "z" else None,
                       wd=None if axis == "z" else weighted_rms(acc, WD),
                       tire_load_ratio={n: responses[n].rms() for n in tire_load},
                       units={n: model.unit_of(n) for n in names}, axis=axis)
