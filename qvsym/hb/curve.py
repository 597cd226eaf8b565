"""The result of a continuation: a branch of periodic solutions with stability and
bifurcations (amplitude-frequency curve, or amplitude versus a model parameter)."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field, replace

import numpy as np

from qvsym.hb.layout import Layout
from qvsym.results import (
    COMPLETE,
    FAILED,
    MESSAGES,
    STOPPED,
    StatusMixin,
    dumps,
    status_fields,
)

__all__ = ["Curve", "Bifurcation", "Peak", "BIFURCATION_KINDS", "TRUNCATION_LIMIT"]

log = logging.getLogger(__name__)

BIFURCATION_KINDS = ("fold", "period-doubling", "neimark-sacker", "branch-point")

#: A bifurcation where the harmonics above H are estimated above this share of the response is
#: marked unconverged (the same 1 % at which ``frc`` warns about the whole curve).
TRUNCATION_LIMIT = 1e-2


@dataclass(frozen=True, eq=False)
class Bifurcation:
    """A located bifurcation of a branch.

    Attributes
    ----------
    kind : str
        ``"fold"`` (saddle-node, a jump point), ``"period-doubling"`` (a multiplier at -1),
        ``"neimark-sacker"`` (a complex pair on the unit circle) or ``"branch-point"``.
    omega : float
        Excitation frequency (rad/s).
    amplitude : float
        max |q(t)| of the curve's DOF at the point (units of that coordinate).
    index : int
        The bifurcation lies between curve points ``index`` and ``index + 1``.
    Q : ndarray, shape (N,)
        Harmonic coefficients at the bifurcation.
    value : float
        Continuation variable at the bifurcation (= omega for a frequency response).
    multipliers : ndarray, shape (2n,), complex, optional
        Floquet multipliers at the bifurcation (Hill's method).
    truncation : float or None
        Estimated size of the harmonics above H at the bifurcation and its two neighbouring
        curve points, relative to the response (see :meth:`Curve.truncation`); None if not
        assessed. The :class:`Curve` fills it in.
    """

    kind: str
    omega: float
    amplitude: float
    index: int
    Q: np.ndarray = field(repr=False)
    value: float
    multipliers: np.ndarray = field(default=None, repr=False)
    truncation: float | None = None

    def __post_init__(self):   # plain Python numbers, so lists of them print as numbers
        for name in ("omega", "amplitude", "value"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "index", int(self.index))
        if self.truncation is not None:
            object.__setattr__(self, "truncation", float(self.truncation))

    @property
    def converged(self) -> bool | None:
        """False when the neglected harmonics are estimated above :data:`TRUNCATION_LIMIT` of the
        response here: the bifurcation may be an artefact of too few harmonics (raise H, or
        the AFT samples for a non-smooth term, and check that it stays). None if not assessed."""
        if self.truncation is None:
            return None
        return bool(self.truncation <= TRUNCATION_LIMIT)

    def __repr__(self):
        flag = "" if self.converged is not False else f", unconverged (truncation {self.truncation:.1e})"
        return f"Bifurcation({self.kind!r}, omega={self.omega:.6g}, amplitude={self.amplitude:.6g}{flag})"

    def as_dict(self):
        return {"type": self.kind, "omega": float(self.omega), "amplitude": float(self.amplitude),
                "value": float(self.value), "index": int(self.index),
                "truncation": None if self.truncation is None else float(self.truncation),
                "converged": self.converged}


@dataclass(frozen=True, eq=False)
class Peak:
    """A located local maximum of the amplitude of one harmonic along a branch (d a / ds = 0).

    Attributes
    ----------
    omega : float
        Excitation frequency (rad/s).
    value : float
        Continuation variable (= omega for a frequency response).
    harmonic : int
        The harmonic k whose amplitude sqrt(Qc_k^2 + Qs_k^2) peaks (1: "a1").
    amplitude : float
        That amplitude at the peak (units of the coordinate).
    max_abs : float
        max |q(t)| of the DOF at the peak.
    index : int
        The peak lies between curve points ``index`` and ``index + 1``.
    Q : ndarray, shape (N,)
    """

    omega: float
    value: float
    harmonic: int
    amplitude: float
    max_abs: float
    index: int
    Q: np.ndarray = field(repr=False)

    def __post_init__(self):
        for name in ("omega", "value", "amplitude", "max_abs"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "harmonic", int(self.harmonic))
        object.__setattr__(self, "index", int(self.index))


@dataclass(frozen=True, eq=False)
class Curve(StatusMixin):
    """A branch of periodic solutions.

    Attributes
    ----------
    model : Model
        The model (with the parameter values of the start of the branch).
    harmonics, subharmonic : int
        H and v of the ansatz, theta = w t / v.
    omega : ndarray, shape (M,)
        Excitation frequency at each point (rad/s).
    parameter : str or None
        Name of the continued model parameter; None for a frequency response.
    values : ndarray, shape (M,)
        The continuation variable at each point (= omega when ``parameter`` is None).
    Q : ndarray, shape (N, M)
        Harmonic coefficients, N = n (2H + 1), layout of docs/design.md section 4.
    stable : ndarray, shape (M,), bool
        Asymptotic stability (all Floquet multipliers inside the unit circle).
    multipliers : ndarray, shape (M, 2n), complex
        Floquet multipliers by Hill's method, by decreasing modulus (nan if not computed).
    bifurcations : list of Bifurcation
    layout : Layout
    status : int
        :data:`qvsym.results.COMPLETE` (0), ``STOPPED`` (1, at ``max_points``) or ``FAILED``
        (-1, the corrector gave up: the curve is the part traced before).
    message : str
        What happened, in one line (why the continuation stopped).
    method : str
        ``"closed-form"``, ``"piecewise"`` (exact projection of a switched force) or ``"aft"``.
    dof : int
        The DOF used for amplitudes by default (plots, bifurcation amplitudes).
    newton_iterations : int
        Total Newton iterations spent on the curve.
    peaks : list of Peak
        Located local maxima of the amplitudes of harmonics 1, 2, 3 of ``dof`` (the
        primary resonance in harmonic 1, super-harmonic resonances in 2 and 3).
    stability_fallbacks : int
        Points whose Hill multipliers failed the Liouville check and were replaced (by
        the |Im s| selection or the monodromy matrix); many of them mean H is too small.
    """

    model: object
    harmonics: int
    subharmonic: int
    omega: np.ndarray
    parameter: str | None
    values: np.ndarray
    Q: np.ndarray = field(repr=False)
    stable: np.ndarray = field(repr=False)
    multipliers: np.ndarray = field(repr=False)
    bifurcations: list = field(default_factory=list)
    layout: Layout = field(default=None, repr=False)
    status: int = COMPLETE
    method: str = "closed-form"
    dof: int = 0
    newton_iterations: int = 0
    peaks: list = field(default_factory=list)
    stability_fallbacks: int = 0
    message: str = "complete"

    def __post_init__(self):
        if self.layout is None:
            object.__setattr__(self, "layout", Layout(tuple(self.model.coordinates), self.harmonics,
                                                      self.subharmonic))
        if any(b.truncation is None for b in self.bifurcations):
            object.__setattr__(self, "bifurcations", self._assessed(self.bifurcations))

    def __len__(self):
        return int(np.size(self.omega))

    def __repr__(self):
        bifs = ", ".join(f"{b.kind} {b.value:.4g}" + ("?" if b.converged is False else "") for b in self.bifurcations)
        var = "omega" if self.parameter is None else self.parameter
        return (f"Curve({self.model.name!r}, H={self.harmonics}" + (f", v={self.subharmonic}" if self.subharmonic > 1
                else "") + f", {self.method}, {len(self)} points in {var} {_span(self.values)}, "
                f"bifurcations [{bifs}], {self.message!r})")

    @property
    def size(self) -> int:
        """Number of points M."""
        return len(self)

    @property
    def coefficients(self) -> np.ndarray:
        """Harmonic coefficients, points first: shape (M, N) (the transpose of ``Q``, which
        holds one point per column as the solvers use it)."""
        return np.asarray(self.Q).T

    def peak(self, harmonic=1):
        """The highest located peak of the amplitude of ``harmonic`` (a Peak), or None."""
        cand = [p for p in self.peaks if p.harmonic == harmonic]
        return max(cand, key=lambda p: p.amplitude) if cand else None

    def params_at(self, index):
        """Parameter vector (P,) at point ``index`` (differs from the model's only for a
        parameter continuation)."""
        return self._params(self.values[index])

    def _params(self, value):
        p = np.array(self.model.parameter_vector(), dtype=float)
        if self.parameter is not None:
            p[list(self.model.parameter_names).index(self.parameter)] = value
        return p

    def amplitudes(self, dof=None):
        """Amplitudes of harmonics k = 0..H of ``dof`` at every point, shape (M, H + 1),
        points first (k = 0 is |Q0|)."""
        return self.layout.amplitudes(self.Q, self.dof if dof is None else dof).T

    def truncation(self, chunk=64):
        """First-order estimate of what the harmonics above H would be, relative to the
        response: max over points of max_{k>H} |dQ_k| / max_{1<=k<=H} |Q_k|, where dQ solves
        the neglected part of the residual, J_hh dQ_h = -R_h, in an AFT system with 3H + 2
        harmonics. Above about 1e-2 the harmonic count is too small for the response.
        """
        worst = 0.0
        for a in range(0, self.Q.shape[1], chunk):
            b = min(a + chunk, self.Q.shape[1])
            P = np.array([self.params_at(k) for k in range(a, b)]).T
            est = self.truncation_at(self.Q[:, a:b], self.omega[a:b], P)
            if not np.all(np.isfinite(est)):
                return float("inf")
            worst = max(worst, float(np.max(est, initial=0.0)))
        return worst

    def output(self, name):
        """Harmonics of the output, input or coordinate ``name`` at every point, as a
        :class:`~qvsym.hb.response.Response` (closed form next to the residual, exact for
        polynomial outputs; AFT otherwise): ``curve.output("tire_force").rms()``."""
        from qvsym.hb.response import curve_response

        return curve_response(self, name)

    def truncation_at(self, Q, omega, params=None):
        """The estimate of :meth:`truncation` at given points: Q (N, K), omega (K,) rad/s,
        params (P, K) (default the model's); returns shape (K,), inf where it cannot be formed."""
        from qvsym.hb.system import harmonic_system

        Q = np.asarray(Q, dtype=float).reshape(self.layout.size, -1)
        K = Q.shape[1]
        P = np.array(self.model.parameter_vector(), dtype=float)[:, None].repeat(K, 1) if params is None \
            else np.asarray(params, dtype=float)
        H = self.harmonics
        hs = harmonic_system(self.model, 3 * H + 2, self.subharmonic, method="aft")
        n, N = hs.layout.n_dof, Q.shape[0]
        Qx = np.zeros((hs.size, K))
        Qx[:N] = Q
        R, J, _ = hs.residual_jacobian(Qx, np.asarray(omega, dtype=float).reshape(K), P)
        try:
            dQ = np.linalg.solve(np.moveaxis(J[N:, N:], -1, 0), np.moveaxis(R[N:], -1, 0)[..., None])[..., 0]
        except np.linalg.LinAlgError:  # fallback: an estimate that cannot be formed is inf (never 'converged')
            return np.full(K, np.inf)
        Qx[N:] = -dQ.T
        amp = np.array([hs.layout.amplitudes(Qx, i) for i in range(n)])   # (n, 3H + 3, K)
        top = np.max(amp[:, 1:H + 1], axis=(0, 1))
        est = np.max(amp[:, H + 1:], axis=(0, 1))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(top > 0, est / np.where(top > 0, top, 1.0), 0.0)

    def _fast_truncation(self, Q, omega, params):
        """:meth:`truncation_at` from the Fourier coefficients along the orbits
        (:func:`qvsym.hb.aft.truncation_ratio`: the same value without building the
        (3H + 2)-harmonic AFT system, which costs more than the estimate itself)."""
        from qvsym.codegen.loader import time_domain
        from qvsym.hb.aft import truncation_ratio

        est = truncation_ratio(time_domain(self.model), self.layout, Q, omega, params, per_point=True)
        return np.where(np.isnan(est), 0.0, est)

    def _assessed(self, bifurcations):
        """``bifurcations`` with ``truncation`` filled in: the estimate at the located point
        and at the curve points on either side."""
        todo = [b for b in bifurcations if b.truncation is None]
        if not todo or self.Q.shape[1] == 0:
            return list(bifurcations)
        M = self.Q.shape[1]
        cols, omegas, params = [], [], []
        for b in todo:
            near = [min(max(b.index, 0), M - 1), min(max(b.index + 1, 0), M - 1)]
            cols += [np.asarray(b.Q, dtype=float)] + [self.Q[:, k] for k in near]
            omegas += [b.omega] + [self.omega[k] for k in near]
            params += [self._params(b.value)] + [self.params_at(k) for k in near]
        try:
            est = self._fast_truncation(np.column_stack(cols), np.array(omegas), np.array(params).T).reshape(-1, 3)
        except Exception as exc:  # fallback: an estimate that cannot be formed leaves the points unassessed
            log.debug("no truncation estimate at the bifurcations: %s", exc)
            return list(bifurcations)
        found = {id(b): float(np.max(e)) for b, e in zip(todo, est)}
        return [replace(b, truncation=found[id(b)]) if id(b) in found else b for b in bifurcations]

    def max_abs_of(self, Q, dof=None, samples=256):
        """max over one period of |q_dof(t)| for coefficients Q (N,) or (N, M) of this layout."""
        return max_abs(self.layout, Q, self.dof if dof is None else dof, samples)

    def max_abs(self, dof=None, samples=256):
        """max over one period of |q_dof(t)| at every point, shape (M,)."""
        return max_abs(self.layout, self.Q, self.dof if dof is None else dof, samples)

    # -- data ----------------------------------------------------------------------------
    def to_json(self, dof=None):
        """Every field of the curve as plain data (``frc --json``, docs/design.md section 12);
        :meth:`load` reads it back into an equal Curve. Arrays are points first:
        ``harmonics`` (M, H + 1) amplitudes and ``max_abs`` (M,) of ``dof``, ``coefficients``
        (M, N) of all DOFs in the order ``unknowns``, ``multipliers`` (M, 2n) as [re, im]."""
        from qvsym.model.toml_format import model_to_toml

        dof = self.dof if dof is None else dof
        return {
            "model": self.model.name,
            "model_toml": model_to_toml(self.model),
            "params": dict(self.model.params),
            "coordinates": list(self.layout.coordinates),
            "harmonics_order": self.harmonics,
            "subharmonic": self.subharmonic,
            "dof": self.layout.coordinates[self.layout.dof(dof)],
            "curve_dof": self.layout.coordinates[self.dof],
            "parameter": self.parameter,
            "values": np.asarray(self.values),
            "omega": np.asarray(self.omega),
            "unknowns": list(self.layout.names),
            "coefficients": self.coefficients,
            "harmonics": self.amplitudes(dof),
            "max_abs": self.max_abs(dof),
            "stable": [bool(s) for s in self.stable],
            "multipliers": _complex_rows(self.multipliers),
            "bifurcations": [dict(b.as_dict(), amplitude=float(self.max_abs_of(b.Q, dof)),
                                  curve_amplitude=float(b.amplitude), Q=np.asarray(b.Q),
                                  multipliers=None if b.multipliers is None else _complex_rows([b.multipliers])[0])
                             for b in self.bifurcations],
            "peaks": [{"harmonic": int(p.harmonic), "omega": float(p.omega), "value": float(p.value),
                       "amplitude": float(p.amplitude), "max_abs": float(p.max_abs), "index": int(p.index),
                       "Q": np.asarray(p.Q)} for p in self.peaks],
            **status_fields(self),
            "method": self.method,
            "newton_iterations": int(self.newton_iterations),
            "stability_fallbacks": int(self.stability_fallbacks),
        }

    def to_dataframe(self, dof=None):
        """The points as a pandas DataFrame (pandas is imported only here): one row per point
        with the continuation variable, omega, stable, max |q| of every DOF, the harmonic
        amplitudes ``<q>_a<k>`` of every DOF and the coefficients ``<q>__c<k>``, ``<q>__s<k>``.
        ``dof`` is accepted for symmetry with :meth:`to_json` (every DOF is included)."""
        try:
            import pandas as pd
        except ImportError:
            from qvsym.errors import InputError

            raise InputError("to_dataframe needs pandas: pip install pandas") from None
        return pd.DataFrame(self.table_columns())

    def table_columns(self) -> dict:
        """Ordered columns of :meth:`to_dataframe` and ``frc --csv``: name -> array (M,)."""
        cols = {}
        if self.parameter is not None:
            cols[self.parameter] = np.asarray(self.values)
        cols["omega"] = np.asarray(self.omega)
        cols["stable"] = np.asarray(self.stable, dtype=bool)
        for i, c in enumerate(self.layout.coordinates):
            cols[f"{c}_max_abs"] = self.max_abs(i)
            for k, a in enumerate(self.amplitudes(i).T):
                cols[f"{c}_a{k}"] = a
        for name, column in zip(self.layout.names, np.asarray(self.Q)):
            cols[name] = column
        return cols

    def to_xarray(self):
        """The curve as an ``xarray.Dataset`` (:mod:`qvsym.hb.curve_labelled`); needs ``qvsym[xarray]``."""
        from qvsym.hb.curve_labelled import curve_dataset

        return curve_dataset(self)

    # -- persistence -------------------------------------------------------------------
    def save(self, path):
        """Write the curve to ``path`` (.json: :meth:`to_json`; .npz: arrays and that JSON
        without them; .nc / .zarr: :meth:`to_xarray`); :meth:`load` reads each back."""
        from qvsym.atomic import write_bytes_atomic, write_text_atomic

        path = str(path)
        if path.endswith((".nc", ".zarr")):
            from qvsym.labelled import save_dataset

            return save_dataset(self.to_xarray(), path)
        data = self.to_json()
        if path.endswith(".json"):
            write_text_atomic(path, dumps(data, indent=None))
            return path
        import io

        arrays = {k: data.pop(k) for k in ("coefficients", "values", "omega")}
        for k in ("multipliers", "stable", "harmonics", "max_abs"):   # stored as arrays, or derived
            data.pop(k)
        buf = io.BytesIO()
        np.savez_compressed(buf, multipliers=self.multipliers, stable=self.stable,
                            meta=np.array(dumps(data, indent=None)), **arrays)
        if not path.endswith(".npz"):
            path += ".npz"
        write_bytes_atomic(path, buf.getvalue())
        return path

    @classmethod
    def load(cls, path):
        """Read a curve written by :meth:`save` or by ``qvsym frc --json``."""
        path = str(path)
        if path.endswith((".nc", ".zarr")):
            from qvsym.hb.curve_labelled import curve_from_dataset
            from qvsym.labelled import load_dataset

            return curve_from_dataset(load_dataset(path), cls, source=path)
        if path.endswith(".json"):
            with open(path) as fh:
                data = json.load(fh)
            if "_meta" in data:
                return _load_v0(cls, data, path)
            return cls.from_json(data, source=path)
        with np.load(path, allow_pickle=False) as z:
            data = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in ("coefficients", "values", "omega", "stable", "multipliers")}
        data.update(coefficients=arrays["coefficients"], values=arrays["values"], omega=arrays["omega"])
        return cls.from_json(data, source=path, stable=arrays["stable"], multipliers=arrays["multipliers"])

    @classmethod
    def from_json(cls, data, source="<json>", stable=None, multipliers=None):
        """The Curve of :meth:`to_json` data (``stable`` and ``multipliers`` arrays may be
        given instead of their JSON lists)."""
        from qvsym.model.toml_format import model_from_toml

        model = model_from_toml(data["model_toml"], source=source)
        n = model.n_dof
        Q = np.array(data["coefficients"], dtype=float).reshape(-1, n * (2 * data["harmonics_order"] + 1)).T
        omega = np.array(data["omega"], dtype=float)
        mult = _complex_array(data["multipliers"], 2 * n) if multipliers is None else np.asarray(multipliers)
        bifs = [Bifurcation(b["type"], b["omega"], b.get("curve_amplitude", b["amplitude"]), b["index"],
                            np.array(b["Q"], dtype=float), b["value"],
                            None if b.get("multipliers") is None else _complex_array([b["multipliers"]], 2 * n)[0],
                            b.get("truncation"))
                for b in data["bifurcations"]]
        peaks = [Peak(p["omega"], p["value"], p["harmonic"], p["amplitude"], p["max_abs"], p["index"],
                      np.array(p["Q"], dtype=float)) for p in data.get("peaks", [])]
        coords = list(model.coordinates)
        return cls(model=model, harmonics=data["harmonics_order"], subharmonic=data["subharmonic"], omega=omega,
                   parameter=data["parameter"], values=np.array(data["values"], dtype=float), Q=Q,
                   stable=np.array(data["stable"] if stable is None else stable, dtype=bool), multipliers=mult,
                   bifurcations=bifs, status=int(data["status"]), message=data["message"], method=data["method"],
                   dof=coords.index(data.get("curve_dof", data["dof"])),
                   newton_iterations=int(data["newton_iterations"]), peaks=peaks,
                   stability_fallbacks=int(data.get("stability_fallbacks", 0)))

    # -- figure ------------------------------------------------------------------------
    def plot(self, ax=None, dof=None, harmonic=None, *, hz=False, **line):
        """Draw the branch: max |q| (or the amplitude of ``harmonic``) of ``dof`` versus the
        continuation variable (the frequency in Hz with ``hz``); stable parts solid, unstable
        dashed, bifurcations marked. Returns the matplotlib Axes."""
        from qvsym.plotting.curve import plot_curve

        return plot_curve(self, ax=ax, dof=dof, harmonic=harmonic, hz=hz, **line)


def _span(values):
    v = np.asarray(values, dtype=float)
    return f"[{v.min():.4g}, {v.max():.4g}]" if v.size else "[]"


def _complex_rows(rows):
    """(M, k) complex -> nested lists of [re, im] (None where not computed)."""
    return [[[float(m.real), float(m.imag)] if np.isfinite(m) else None for m in row] for row in np.asarray(rows)]


def _complex_array(rows, width):
    """Inverse of :func:`_complex_rows`: shape (M, width) complex, nan for None."""
    out = np.full((len(rows), width), np.nan + 0j)
    for i, row in enumerate(rows):
        for j, m in enumerate(row or []):
            if m is not None and m[0] is not None:
                out[i, j] = complex(m[0], m[1])
    return out


def _load_v0(cls, data, path):
    """A curve saved as JSON by qvsym 0.1 (``_meta`` block, Q as (N, M))."""
    meta = data["_meta"]
    status = meta["status"]
    if isinstance(status, str):
        status = COMPLETE if status.startswith("complete") else STOPPED if status.startswith(("stopped", "running")) \
            else FAILED
    new = dict(data, model_toml=meta["model_toml"], harmonics_order=meta["harmonics"],
               coefficients=np.array(data["Q"], dtype=float).T, status=int(status),
               message=meta.get("message", MESSAGES.get(int(status), "")), method=meta["method"],
               newton_iterations=meta["newton_iterations"], stability_fallbacks=meta.get("stability_fallbacks", 0),
               curve_dof=None, peaks=meta.get("peaks", []),
               bifurcations=[dict(b, Q=q, multipliers=m) for b, q, m in
                             zip(meta["bifurcations"], data["bifurcation_Q"], data["bifurcation_multipliers"])])
    from qvsym.model.toml_format import model_from_toml

    new["curve_dof"] = list(model_from_toml(meta["model_toml"], source=path).coordinates)[meta["dof"]]
    return cls.from_json(new, source=path)


def max_abs(layout, Q, dof=0, samples=256):
    """max over theta of |q_dof(theta)| for Q of shape (N,) or (N, M): the largest of
    ``samples`` equispaced values, refined by Newton on dq/dtheta = 0 (exact to round-off).
    Returns a float or an array of shape (M,)."""
    Q = np.asarray(Q, dtype=float)
    one = Q.ndim == 1
    Q2 = Q[:, None] if one else Q
    i = layout.dof(dof)
    theta = 2 * np.pi * np.arange(samples) / samples
    q = layout.synthesize(Q2, theta)[i]
    j = np.argmax(np.abs(q), axis=0)
    best = np.abs(q[j, np.arange(q.shape[1])])
    c = layout.blocks(Q2)[:, i, :]  # (2H + 1, M)
    th = theta[j]
    for _ in range(4):
        E, dE, ddE = layout.basis(th)
        d1 = np.einsum("mk,km->m", dE, c)
        d2 = np.einsum("mk,km->m", ddE, c)
        ok = np.abs(d2) > 0
        th = np.where(ok, th - np.where(ok, d1 / np.where(ok, d2, 1.0), 0.0), th)
    E = layout.basis(th)[0]
    refined = np.abs(np.einsum("mk,km->m", E, c))
    out = np.maximum(best, np.where(np.isfinite(refined), refined, 0.0))
    return float(out[0]) if one else out
