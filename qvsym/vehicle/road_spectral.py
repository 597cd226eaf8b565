"""The exact linear random response of a car on a road: ``road_spectral(model, road_class, speed)``.

The car is linearised at its static equilibrium (:func:`~qvsym.vehicle.road_model.linearize`:
M, K, C and the input matrices exact from the generated module). With Y_i the road under
wheel i (track a_i, d_i m behind the front axle), the outputs' transfer functions are::

    Q(iw) = -(K - w^2 M + i w C)^-1 (Fy + i w Fyd) Y
    O(iw) = (Dq + i w Dv) Q + (Dy + i w Dyd - w^2 Dydd) Y

and the wheels' one-sided cross-PSD at speed V, f = w / (2 pi) in Hz, is::

    S_ij(f) = (1 / V) G_ab(f / V) exp(-i 2 pi f (d_i - d_j) / V)

with G_aa = Gd the road's PSD and G_ab = coh Gd between the tracks
(:mod:`qvsym.road.iso8608`). Two routes give each output's variance:

- **spectral integral** (default): sigma^2 = integral of diag(H S H^*) over the band's
  frequencies n_min V .. n_max V (adaptive Gauss-Kronrod quadrature in ln f, scipy
  ``quad_vec``, relative tolerance 1e-11, the natural frequencies as break points); with the
  ISO 2631-1 weighting |W(f)|^2 in the integrand for the weighted RMS;
- **Lyapunov covariance** (``method="lyapunov"``, rational PSDs of :meth:`RoadPSD.filtered`,
  wheels on one axle): the road as white noise through its shaping filter, x' = A x + B w with
  E[w(t) w(s)] = Wn delta(t - s); the stationary covariance solves A P + P A^T + B Wn B^T = 0
  (scipy ``solve_continuous_lyapunov``) and sigma^2 = C P C^T. For Gd = Gd(n0) n0^2 / (n^2 + nc^2)
  the filter is z' = -2 pi nc V z + w with Wn = 2 pi^2 Gd(n0) n0^2 V; a second pole nh adds
  z2' = 2 pi nh V (z - z2). An output that white noise reaches directly has infinite variance
  (reported as inf).

For a nonlinear car, ``method="equivalent"`` iterates the Gaussian equivalent linearisation
(:mod:`qvsym.vehicle.equivalent`) per speed and integrates with it: a fast estimate, labelled
approximate in the message.

RMS values include the mean (the outputs at the static equilibrium): rms^2 = o0^2 + sigma^2;
a weighted RMS has no mean (W(0) = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.results import COMPLETE, StatusMixin, status_fields
from qvsym.road.iso8608 import RoadPSD
from qvsym.vehicle.road_transfer import EPSREL, input_cross_psd, output_transfer, spectral_variance  # noqa: F401

__all__ = ["road_spectral", "RoadSpectrum", "METHODS", "output_transfer", "input_cross_psd", "spectral_variance",
           "lyapunov_variance"]

METHODS = ("integral", "lyapunov", "equivalent")


def _shaping_filter(psd, speed):
    """(Af, Bf, Cf, Wn) of the road's shaping filter at ``speed``: y = Cf x, x' = Af x + Bf w."""
    if psd.kind != "filtered" or psd.band != (0.0, math.inf):
        raise InputError("the Lyapunov route needs a rational road PSD on all frequencies: "
                         "RoadPSD.filtered(...) without a band (or use method='integral')")
    a = 2 * np.pi * psd.cut_on * speed
    Wn = 2 * np.pi ** 2 * psd.gd0 * 0.1 ** 2 * speed
    if psd.cut_off is None:
        return np.array([[-a]]), np.array([[1.0]]), np.array([[1.0]]), Wn
    b = 2 * np.pi * psd.cut_off * speed
    return np.array([[-a, 0.0], [b, -b]]), np.array([[1.0], [0.0]]), np.array([[0.0, 1.0]]), Wn


# long: assembling the augmented state space (car + one shaping filter per track) in one place
def lyapunov_variance(lin, psd, wheels, speed, coherence_model="identical"):
    """Variance of every output (NO,) from the stationary Lyapunov covariance of the car and
    the road's shaping filter (module docstring); inf where white noise reaches an output."""
    from scipy.linalg import solve_continuous_lyapunov

    if any(abs(w.offset) > 0 for w in wheels):
        raise InputError("the Lyapunov route needs every wheel on one axle (a wheelbase delay is not a finite "
                         "state); use method='integral'")
    tracks = sorted({w.track for w in wheels})
    if len(tracks) > 1 and coherence_model not in ("independent", "identical"):
        raise InputError("the Lyapunov route takes left and right tracks independent or identical, not "
                         f"{coherence_model!r}; use method='integral'")
    if coherence_model == "identical":
        tracks = tracks[:1]
    Af, Bf, Cf, Wn = _shaping_filter(psd, speed)
    nf, nt = Af.shape[0], len(tracks)
    n = lin.M.shape[0]
    NI = len(wheels)
    of = {t: 2 * n + k * nf for k, t in enumerate(tracks)}
    N = 2 * n + nf * nt
    # y = Gy x, y' = Gyd x + Hyd w, y'' = Gydd x + Hydd w + Jydd w'
    Gy, Gyd, Gydd = np.zeros((NI, N)), np.zeros((NI, N)), np.zeros((NI, N))
    Hyd, Hydd, Jydd = np.zeros((NI, nt)), np.zeros((NI, nt)), np.zeros((NI, nt))
    for i, w in enumerate(wheels):
        t = w.track if w.track in of else tracks[0]
        k, c = tracks.index(t), of[t]
        Gy[i, c:c + nf] = Cf[0]
        Gyd[i, c:c + nf] = Cf[0] @ Af
        Gydd[i, c:c + nf] = Cf[0] @ Af @ Af
        Hyd[i, k] = float(Cf[0] @ Bf[:, 0])
        Hydd[i, k] = float(Cf[0] @ Af @ Bf[:, 0])
        Jydd[i, k] = Hyd[i, k]
    Minv = np.linalg.inv(lin.M)
    A = np.zeros((N, N))
    Bw = np.zeros((N, nt))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n, :n] = -Minv @ lin.K
    A[n:2 * n, n:2 * n] = -Minv @ lin.C
    A[n:2 * n] -= Minv @ (lin.Fy @ Gy + lin.Fyd @ Gyd)
    Bw[n:2 * n] = -Minv @ lin.Fyd @ Hyd
    for k, t in enumerate(tracks):
        c = of[t]
        A[c:c + nf, c:c + nf] = Af
        Bw[c:c + nf, k] = Bf[:, 0]
    P = solve_continuous_lyapunov(A, -Wn * Bw @ Bw.T)
    # outputs: o = Dq q + Dv v + Dy y + Dyd y' + Dydd y''
    Co = np.zeros((lin.Dq.shape[0], N))
    Co[:, :n] = lin.Dq
    Co[:, n:2 * n] = lin.Dv
    Co += lin.Dy @ Gy + lin.Dyd @ Gyd + lin.Dydd @ Gydd
    Do = lin.Dyd @ Hyd + lin.Dydd @ Hydd
    direct = np.any(np.abs(Do) > 0, axis=1) | np.any(np.abs(lin.Dydd @ Jydd) > 0, axis=1)
    var = np.einsum("ij,jk,ik->i", Co, P, Co)
    return np.where(direct, np.inf, var)


@dataclass(frozen=True)
class RoadSpectrum(StatusMixin):
    """Result of :func:`road_spectral`: exact linear statistics at each speed.

    Attributes
    ----------
    model : Model
    psd : RoadPSD
    speed : ndarray (M,)
        Speeds (m/s).
    outputs : tuple of str
        Every output of the model (the statistics cover all of them).
    reported : tuple of str
        The outputs asked for (what :meth:`to_json` writes).
    mean : ndarray (NO,)
        Outputs at the static equilibrium.
    variance : ndarray (NO, M)
        Variance of every output about its mean (inf where it diverges).
    weighted_variance : ndarray (NO, M)
        Variance of the ISO 2631-1 ``weighting``-weighted outputs (integral route only; NaN
        for the Lyapunov route).
    weighting : str
    method : str
    lin : Linearization
    wheels : tuple of Wheel
    """

    model: object = field(repr=False)
    psd: RoadPSD
    speed: np.ndarray
    outputs: tuple
    reported: tuple = ()
    mean: np.ndarray = field(repr=False, default=None)
    variance: np.ndarray = field(repr=False, default=None)
    weighted_variance: np.ndarray = field(repr=False, default=None)
    weighting: str = "Wk"
    method: str = "integral"
    lin: object = field(default=None, repr=False)
    lins: tuple = field(default=(), repr=False)
    iterations: tuple = ()
    wheels: tuple = ()
    track_width: float | None = None
    coherence_model: str = "identical"
    status: int = COMPLETE
    message: str = "complete (exact linear answer at the static equilibrium)"

    def _index(self, name):
        if name not in self.outputs:
            raise InputError(f"unknown output {name!r}; the model's outputs are {', '.join(self.outputs)}")
        return self.outputs.index(name)

    def _shape(self, values):
        values = np.asarray(values, dtype=float)
        return float(values[0]) if values.size == 1 else values

    def std(self, name):
        """Standard deviation of an output, (M,) or a float for one speed."""
        return self._shape(np.sqrt(self.variance[self._index(name)]))

    def rms(self, name):
        """RMS of an output with its mean, sqrt(o0^2 + sigma^2), (M,) or a float."""
        i = self._index(name)
        return self._shape(np.sqrt(self.mean[i] ** 2 + self.variance[i]))

    def weighted_rms(self, name, weighting=None):
        """ISO 2631-1 weighted RMS of an acceleration output (default the result's weighting, Wk)."""
        from qvsym.vehicle.iso2631 import weighting as get_weighting

        i = self._index(name)
        if weighting is None or get_weighting(weighting).name == self.weighting:
            if self.method == "lyapunov":
                raise InputError("weighted RMS values come from the spectral integral: use method='integral'")
            return self._shape(np.sqrt(self.weighted_variance[i]))
        W = get_weighting(weighting)
        return self._shape([np.sqrt(spectral_variance(self._lin_at(V), self.psd, self.wheels, V, W, self.track_width,
                                                      self.coherence_model)[0][i]) for V in self.speed])

    def _lin_at(self, V):
        """The linear car at speed ``V`` (the equivalent linearisation depends on the speed)."""
        if not self.lins:
            return self.lin
        k = int(np.argmin(np.abs(self.speed - V)))
        if not math.isclose(self.speed[k], V, rel_tol=1e-12):
            raise InputError(f"the equivalent linearisation was made at {', '.join(f'{v:g}' for v in self.speed)} "
                             f"m/s, not {V:g} m/s")
        return self.lins[k]

    def psd_of(self, name, f, speed=None):
        """One-sided PSD of an output at frequencies ``f`` (Hz), unit^2/Hz, at ``speed`` (default the first)."""
        V = float(self.speed[0] if speed is None else speed)
        O, _ = output_transfer(self._lin_at(V), f)
        S = input_cross_psd(self.psd, self.wheels, V, f, self.track_width, self.coherence_model)
        i = self._index(name)
        return np.real(np.einsum("ki,kij,kj->k", O[:, i], S, np.conj(O[:, i])))

    def to_json(self):
        rows = {name: {"mean": float(self.mean[i]), "rms": np.sqrt(self.mean[i] ** 2 + self.variance[i]).tolist(),
                       "std": np.sqrt(self.variance[i]).tolist(),
                       "weighted_rms": np.sqrt(self.weighted_variance[i]).tolist()}
                for i, name in enumerate(self.outputs) if name in (self.reported or self.outputs)}
        return {"model": self.model.name, "psd": self.psd.to_json(), "speed": self.speed.tolist(),
                "method": self.method, "weighting": self.weighting, "outputs": rows, **status_fields(self)}


def road_spectral(model, road_class="C", speed=20.0, outputs=None, *, psd=None, method="integral", weighting="Wk",
                  wheels=None, params=None, track_width=None, coherence="isotropic", waviness=2.0,
                  band=None) -> RoadSpectrum:
    """Exact linear RMS of the outputs of ``model`` on a random road (module docstring).

    Parameters
    ----------
    model : Model or str
    road_class : str
        ISO 8608 class letter (ignored when ``psd`` is given).
    speed : float or sequence of float
        Speed(s) (m/s).
    outputs : sequence of str, optional
        Outputs to report (default all).
    psd : RoadPSD, optional
        The road PSD (default ISO 8608 of ``road_class``, ``waviness``, ``band``).
    method : {"integral", "lyapunov", "equivalent"}
        The exact routes for the car linearised at rest, or ``"equivalent"``: the approximate
        Gaussian equivalent linearisation of the nonlinear car (:mod:`qvsym.vehicle.equivalent`).
    weighting : str
        ISO 2631-1 weighting of :meth:`RoadSpectrum.weighted_rms` ("Wk", "Wd", "We").
    wheels, params, track_width, coherence :
        As for :func:`~qvsym.vehicle.road_response.road_response`.
    """
    from qvsym.vehicle.iso2631 import weighting as get_weighting
    from qvsym.road.iso8608 import DEFAULT_BAND
    from qvsym.vehicle.road_model import linearize, road_model

    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")
    rm = road_model(model, wheels)
    p = rm.parameters(params)
    lin = linearize(rm, p)
    if psd is None:
        psd = RoadPSD.iso8608(road_class, waviness=waviness, band=DEFAULT_BAND if band is None else band)
    elif not isinstance(psd, RoadPSD):
        raise InputError(f"psd must be a RoadPSD, got {type(psd).__name__}")
    speeds = np.atleast_1d(np.asarray(speed, dtype=float))
    if speeds.ndim != 1 or not np.all(np.isfinite(speeds)) or np.any(speeds <= 0):
        raise InputError(f"speed must be a positive number or a list of them (m/s), got {speed!r}")
    names = tuple(rm.model.output_names)
    chosen = names if outputs is None else tuple(outputs)
    for o in chosen:
        if o not in names:
            raise InputError(f"unknown output {o!r}; the model's outputs are {', '.join(names) or 'none'}")
    two = len({w.track for w in rm.wheels}) > 1
    tw = None
    if two and coherence == "isotropic":
        tw = float(track_width if track_width is not None else rm.model.params.get("tw", math.nan))
        if not (math.isfinite(tw) and tw > 0):
            raise InputError("correlated tracks need the track width: pass track_width=... (m) or declare tw")
    W = get_weighting(weighting)
    var, wvar, notes, lins, iterations = [], [], [], [], []
    for V in speeds:
        if method == "equivalent":
            from qvsym.vehicle.equivalent import equivalent_linearization

            lin_v, count = equivalent_linearization(rm, p, psd, V, track_width=tw,
                                                    coherence_model=coherence if two else "identical")
            lins.append(lin_v)
            iterations.append(count)
            v, _ = spectral_variance(lin_v, psd, rm.wheels, V, None, tw, coherence)
            wv, _ = spectral_variance(lin_v, psd, rm.wheels, V, W, tw, coherence)
        elif method == "integral":
            v, ok = spectral_variance(lin, psd, rm.wheels, V, None, tw, coherence)
            v = np.where(ok, v, np.inf)
            wv, _ = spectral_variance(lin, psd, rm.wheels, V, W, tw, coherence)
        else:
            v, wv = lyapunov_variance(lin, psd, rm.wheels, V, coherence), np.full(len(names), np.nan)
        var.append(v)
        wvar.append(np.asarray(wv))
    var, wvar = np.array(var).T, np.array(wvar).T
    if np.any(np.isinf(var[[names.index(o) for o in chosen]])):
        bad = [names[i] for i in np.flatnonzero(np.any(np.isinf(var), axis=1)) if names[i] in chosen]
        notes.append(f"infinite variance of {', '.join(bad)}: white road noise reaches them directly")
    msg = "complete (exact linear answer at the static equilibrium)" + (f"; {notes[0]}" if notes else "")
    if method == "equivalent":
        msg = (f"complete (approximate: Gaussian equivalent linearisation, {', '.join(map(str, iterations))} "
               "iteration(s); compare with road_response)")
    return RoadSpectrum(model=rm.model, psd=psd, speed=speeds, outputs=names, reported=chosen, mean=lin.o0,
                        variance=var,
                        weighted_variance=wvar, weighting=W.name, method=method, lin=lin, wheels=rm.wheels,
                        track_width=tw, coherence_model=coherence if two else "identical", message=msg,
                        lins=tuple(lins), iterations=tuple(iterations))
