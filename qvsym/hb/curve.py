"""The result of a continuation: a branch of periodic solutions with stability and
bifurcations (amplitude-frequency curve, or amplitude versus a model parameter)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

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

__all__ = ["Curve", "Bifurcation", "Peak", "BIFURCATION_KINDS"]

BIFURCATION_KINDS = ("fold", "period-doubling", "neimark-sacker", "branch-point")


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
    """

    kind: str
    omega: float
    amplitude: float
    index: int
    Q: np.ndarray = field(repr=False)
    value: float
    multipliers: np.ndarray = field(default=None, repr=False)

    def as_dict(self):
        return {"type": self.kind, "omega": float(self.omega), "amplitude": float(self.amplitude),
                "value": float(self.value), "index": int(self.index)}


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
        ``"closed-form"`` or ``"aft"``.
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

    def __len__(self):
        return int(np.size(self.omega))

    @property
    def size(self) -> int:
        """Number of points M."""
        return len(self)

    def peak(self, harmonic=1):
        """The highest located peak of the amplitude of ``harmonic`` (a Peak), or None."""
        cand = [p for p in self.peaks if p.harmonic == harmonic]
        return max(cand, key=lambda p: p.amplitude) if cand else None

    def params_at(self, index):
        """Parameter vector (P,) at point ``index`` (differs from the model's only for a
        parameter continuation)."""
        p = np.array(self.model.parameter_vector(), dtype=float)
        if self.parameter is not None:
            p[list(self.model.parameter_names).index(self.parameter)] = self.values[index]
        return p

    def amplitudes(self, dof=None):
        """Amplitudes of harmonics k = 0..H of ``dof`` at every point, shape (H + 1, M)
        (k = 0 is |Q0|)."""
        return self.layout.amplitudes(self.Q, self.dof if dof is None else dof)

    def truncation(self, chunk=64):
        """First-order estimate of what the harmonics above H would be, relative to the
        response: max over points of max_{k>H} |dQ_k| / max_{1<=k<=H} |Q_k|, where dQ solves
        the neglected part of the residual, J_hh dQ_h = -R_h, in an AFT system with 3H + 2
        harmonics. Above about 1e-2 the harmonic count is too small for the response.
        """
        from qvsym.hb.system import harmonic_system

        H = self.harmonics
        hs = harmonic_system(self.model, 3 * H + 2, self.subharmonic, method="aft")
        n, N = hs.layout.n_dof, self.Q.shape[0]
        worst = 0.0
        for a in range(0, self.Q.shape[1], chunk):
            Q = np.zeros((hs.size, min(chunk, self.Q.shape[1] - a)))
            Q[:N] = self.Q[:, a:a + chunk]
            w = self.omega[a:a + chunk]
            P = np.array([self.params_at(k) for k in range(a, a + Q.shape[1])]).T
            R, J, _ = hs.residual_jacobian(Q, w, P)
            try:
                dQ = np.linalg.solve(np.moveaxis(J[N:, N:], -1, 0), np.moveaxis(R[N:], -1, 0)[..., None])[..., 0]
            except np.linalg.LinAlgError:
                return float("inf")
            Q[N:] = -dQ.T
            amp = np.array([hs.layout.amplitudes(Q, i) for i in range(n)])   # (n, 3H + 3, M)
            top = np.max(amp[:, 1:H + 1], axis=(0, 1))
            est = np.max(amp[:, H + 1:], axis=(0, 1))
            ok = top > 0
            if np.any(ok):
                worst = max(worst, float(np.max(est[ok] / top[ok])))
        return worst

    def output(self, name):
        """Harmonics of the output, input or coordinate ``name`` at every point, as a
        :class:`~qvsym.hb.response.Response` (closed form next to the residual, exact for
        polynomial outputs; AFT otherwise): ``curve.output("tire_force").rms()``."""
        from qvsym.hb.response import curve_response

        return curve_response(self, name)

    def max_abs_of(self, Q, dof=None, samples=256):
        """max over one period of |q_dof(t)| for coefficients Q (N,) or (N, M) of this layout."""
        return max_abs(self.layout, Q, self.dof if dof is None else dof, samples)

    def max_abs(self, dof=None, samples=256):
        """max over one period of |q_dof(t)| at every point, shape (M,)."""
        return max_abs(self.layout, self.Q, self.dof if dof is None else dof, samples)

    def to_json(self, dof=None):
        """The documented ``frc --json`` fields (docs/design.md section 12) (plus what is needed to reload)."""
        dof = self.dof if dof is None else dof
        mult = np.asarray(self.multipliers)
        return {
            "model": self.model.name,
            "params": dict(self.model.params),
            "harmonics_order": self.harmonics,
            "subharmonic": self.subharmonic,
            "dof": self.layout.coordinates[self.layout.dof(dof)],
            "parameter": self.parameter,
            "values": np.asarray(self.values).tolist(),
            "omega": np.asarray(self.omega).tolist(),
            "harmonics": self.amplitudes(dof).T.tolist(),
            "max_abs": self.max_abs(dof).tolist(),
            "stable": [bool(s) for s in self.stable],
            "multipliers": [[[float(m.real), float(m.imag)] if np.isfinite(m) else None for m in row]
                            for row in mult],  # None where not computed (stability=False)
            "bifurcations": [dict(b.as_dict(), amplitude=float(self.max_abs_of(b.Q, dof)))
                             for b in self.bifurcations],
            "peaks": [{"harmonic": int(p.harmonic), "omega": float(p.omega), "value": float(p.value),
                       "amplitude": float(p.amplitude), "max_abs": float(p.max_abs)} for p in self.peaks],
            **status_fields(self),
            "method": self.method,
            "newton_iterations": int(self.newton_iterations),
            "stability_fallbacks": int(self.stability_fallbacks),
        }

    # -- persistence -------------------------------------------------------------------
    def _meta(self):
        from qvsym.model.toml_format import model_to_toml

        return {"model_toml": model_to_toml(self.model), "harmonics": self.harmonics,
                "subharmonic": self.subharmonic, "parameter": self.parameter, "status": int(self.status),
                "message": self.message,
                "method": self.method, "dof": self.dof, "newton_iterations": int(self.newton_iterations),
                "stability_fallbacks": int(self.stability_fallbacks),
                "bifurcations": [b.as_dict() for b in self.bifurcations],
                "peaks": [{"omega": float(p.omega), "value": float(p.value), "harmonic": int(p.harmonic),
                           "amplitude": float(p.amplitude), "max_abs": float(p.max_abs), "index": int(p.index),
                           "Q": np.asarray(p.Q).tolist()} for p in self.peaks]}

    def save(self, path):
        """Write the curve to ``path`` (.npz: arrays + metadata; .json: everything as JSON)."""
        from qvsym.atomic import write_bytes_atomic, write_text_atomic

        path = str(path)
        meta = self._meta()
        nb, n = len(self.bifurcations), self.layout.n_dof
        bQ = np.array([b.Q for b in self.bifurcations]).reshape(nb, self.layout.size)
        bmu = np.array([_mult_or_nan(b.multipliers, n) for b in self.bifurcations]).reshape(nb, 2 * n)
        if path.endswith(".json"):
            data = dict(self.to_json(), _meta=meta, Q=np.asarray(self.Q).tolist(),
                        bifurcation_Q=bQ.tolist(),
                        bifurcation_multipliers=[[[m.real, m.imag] for m in row] for row in bmu])
            write_text_atomic(path, dumps(data, indent=None))
            return path
        import io

        buf = io.BytesIO()
        np.savez_compressed(buf, Q=self.Q, omega=self.omega, values=self.values, stable=self.stable,
                            multipliers=self.multipliers, bifurcation_Q=bQ,
                            bifurcation_multipliers=bmu,
                            meta=np.array(json.dumps(meta, sort_keys=True)))
        if not path.endswith(".npz"):
            path += ".npz"
        write_bytes_atomic(path, buf.getvalue())
        return path

    @classmethod
    def load(cls, path):
        """Read a curve written by :meth:`save`."""
        from qvsym.model.toml_format import model_from_toml

        path = str(path)
        if path.endswith(".json"):
            with open(path) as fh:
                data = json.load(fh)
            meta = data["_meta"]
            Q = np.array(data["Q"], dtype=float)
            omega = np.array(data["omega"], dtype=float)
            values = np.array(data["values"], dtype=float)
            stable = np.array(data["stable"], dtype=bool)
            mult = np.array([[m if m is not None else [np.nan, np.nan] for m in row] for row in data["multipliers"]],
                            dtype=float)
            mult = mult[..., 0] + 1j * mult[..., 1] if mult.size else np.zeros((len(omega), 0), complex)
            bQ = np.array(data["bifurcation_Q"], dtype=float)
            bm = np.array(data["bifurcation_multipliers"], dtype=float)
            bmu = bm[..., 0] + 1j * bm[..., 1] if bm.size else np.zeros((0, 0), complex)
        else:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                Q, omega, values, stable = z["Q"], z["omega"], z["values"], z["stable"]
                mult, bQ, bmu = z["multipliers"], z["bifurcation_Q"], z["bifurcation_multipliers"]
        model = model_from_toml(meta["model_toml"], source=path)
        bifs = [Bifurcation(b["type"], b["omega"], b["amplitude"], b["index"], bQ[i], b["value"],
                            bmu[i] if len(bmu) else None)
                for i, b in enumerate(meta["bifurcations"])]
        peaks = [Peak(p["omega"], p["value"], p["harmonic"], p["amplitude"], p["max_abs"], p["index"],
                      np.array(p["Q"], dtype=float)) for p in meta.get("peaks", [])]
        status, message = _status_of(meta)
        return cls(model=model, harmonics=meta["harmonics"], subharmonic=meta["subharmonic"], omega=omega,
                   parameter=meta["parameter"], values=values, Q=Q, stable=stable, multipliers=mult,
                   bifurcations=bifs, status=status, message=message, method=meta["method"], dof=meta["dof"],
                   newton_iterations=meta["newton_iterations"], peaks=peaks,
                   stability_fallbacks=meta.get("stability_fallbacks", 0))

    # -- figure ------------------------------------------------------------------------
    def plot(self, ax=None, dof=None, harmonic=None, **line):
        """Draw the branch: max |q| (or the amplitude of ``harmonic``) of ``dof`` versus the
        continuation variable; stable parts solid, unstable dashed, bifurcations marked.
        Returns the matplotlib Axes."""
        from qvsym.plotting.curve import plot_curve

        return plot_curve(self, ax=ax, dof=dof, harmonic=harmonic, **line)


def _status_of(meta):
    """(status code, message) from saved metadata; files of qvsym 0.1 stored the message only."""
    status = meta["status"]
    if isinstance(status, str):
        code = COMPLETE if status.startswith("complete") else STOPPED if status.startswith(("stopped", "running")) \
            else FAILED
        return code, status
    return int(status), meta.get("message", MESSAGES.get(int(status), ""))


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



def _mult_or_nan(mu, n):
    if mu is None:
        return np.full(2 * n, np.nan + 0j)
    return np.asarray(mu, dtype=complex)
