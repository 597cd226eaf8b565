"""The two-frequency harmonic-balance residual of a model by a two-dimensional AFT.

For M q'' + f(q, q', t, w; p) = 0 and the series of :mod:`qvsym.quasiperiodic.basis`, the
residual is the projection of the equation of motion on the basis, evaluated on the
N1 x N2 grid of hypertimes (the generated time-domain functions of the model give f and its
tangents at every sample; the mass term is exact on the coefficients)::

    R(C, w, w2) = M C D^T D^T + P f(E C, E D C, t, w; p),  D = w D1 + w2 D2,

(C of shape (K, n) with the mass acting on the DOF axis) with the analytic Jacobian

    dR/dC = P diag(df/dq) E + P diag(df/dq') E D + D^2 (x) M,
    dR/dw = P (df/dq' . E D1 C + df/dw) + (D1 D + D D1) C M,   dR/dw2 the same with D2, no df/dw.

How the force sees the two hypertimes (``excitation``):

- ``"autonomous"``: the model is forced at w only (f depends on t through w t), theta2 is
  the free phase of a self-excited or bifurcated oscillation: t = theta1 / w.
- ``"phase"``: the model carries a second excitation written in a phase parameter, for
  example the forces ``F1*cos(w*t) + F2*cos(phi)`` with ``phi`` a parameter (the model
  language admits only functions periodic in w t, so an incommensurate tone r w t is
  declared through its phase). At every grid point the phase parameter is set to theta2;
  with w2 = r w the response is the one to ``F2*cos(r*w*t)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.quasiperiodic.basis import Truncation, grid_size

__all__ = ["TwoFrequencySystem", "two_frequency_system", "EXCITATIONS"]

EXCITATIONS = ("autonomous", "phase")


@dataclass(frozen=True)
class TwoFrequencySystem:
    """R(C, w, w2) = 0 of one model at fixed parameter values.

    Attributes
    ----------
    model : Model
    time : module
        The model's generated time-domain functions.
    truncation : Truncation
        Pairs (k1, k2), grid and operators.
    params : ndarray (P,)
        Parameter values in ``model.parameter_names`` order.
    excitation : str
        ``"autonomous"`` or ``"phase"`` (module docstring).
    phase_index : int or None
        Index of the phase parameter for ``"phase"``.
    """

    model: object
    time: object = field(repr=False)
    truncation: Truncation
    params: np.ndarray = field(repr=False)
    excitation: str = "autonomous"
    phase_index: int | None = None

    @property
    def size(self):
        return self.truncation.size

    def _arguments(self, w, params=None):
        """t (G,) and p (P, G) at the grid for excitation frequency w."""
        p = self.params if params is None else np.asarray(params, dtype=float)
        t1, t2 = self.truncation.grid
        P = np.repeat(p[:, None], t1.size, axis=1)
        if self.phase_index is not None:
            P[self.phase_index] = t2
        return t1 / w, P

    def _signals(self, C, w, w2):
        tr = self.truncation
        D = w * tr.D1 + w2 * tr.D2
        q = tr.E @ C          # (G, n)
        qd = tr.E @ (D @ C)
        return D, q.T, qd.T

    def residual(self, x, w, w2, params=None):
        """R, shape (K n,)."""
        tr = self.truncation
        C = tr.blocks(x)
        D, q, qd = self._signals(C, w, w2)
        t, p = self._arguments(w, params)
        f = np.asarray(self.time.force(q, qd, t, w, p))               # (n, G)
        M = self._mass(params)
        return (tr.P @ f.T + D @ D @ C @ M.T).ravel()

    def _mass(self, params=None):
        p = self.params if params is None else np.asarray(params, dtype=float)
        return np.atleast_2d(np.asarray(self.time.mass(p), dtype=float))

    def residual_jacobian(self, x, w, w2, params=None):
        """(R (K n,), dR/dx (K n, K n), dR/dw (K n,), dR/dw2 (K n,))."""
        tr = self.truncation
        n, K = tr.n_dof, tr.width
        C = tr.blocks(x)
        G = tr.E.shape[0]
        # two matrix products in all (small products each pay the BLAS start-up, which a
        # loaded machine multiplies): the series and its two derivatives, then one projection
        Z = (tr.stacked @ C).reshape(3, G, n)
        q, q1, q2 = Z[0].T, Z[1].T, Z[2].T
        qd = w * q1 + w2 * q2
        D = w * tr.D1 + w2 * tr.D2
        t, p = self._arguments(w, params)
        f, Kt, Ct = (np.asarray(a, dtype=float) for a in self.time.force_and_tangents(q, qd, t, w, p))
        Kt = np.broadcast_to(Kt, (n, n, G))
        Ct = np.broadcast_to(Ct, (n, n, G))
        fw = np.asarray(self.time.force_dw(q, qd, t, w, p), dtype=float)
        E = tr.stacked[:G]
        ED = w * tr.stacked[G:2 * G] + w2 * tr.stacked[2 * G:]
        A = Kt[:, :, :, None] * E[None, None] + Ct[:, :, :, None] * ED[None, None]     # (n, n, G, K)
        g1 = np.einsum("ijg,jg->ig", Ct, q1) + fw
        g2 = np.einsum("ijg,jg->ig", Ct, q2)
        B = np.concatenate([A.transpose(2, 0, 1, 3).reshape(G, n * n * K), f.T, g1.T, g2.T], axis=1)
        out = tr.P @ B                                                                   # (K, n n K + 3 n)
        M = self._mass(params)
        J = out[:, :n * n * K].reshape(K, n, n, K).transpose(0, 1, 3, 2) + np.einsum("kl,ij->kilj", D @ D, M)
        rest = out[:, n * n * K:]
        R = (rest[:, :n] + D @ D @ C @ M.T).ravel()
        Rw = (rest[:, n:2 * n] + (tr.D1 @ D + D @ tr.D1) @ C @ M.T).ravel()
        Rw2 = (rest[:, 2 * n:] + (tr.D2 @ D + D @ tr.D2) @ C @ M.T).ravel()
        return R, J.reshape(K * n, K * n), Rw, Rw2

    def quasi_amplitude(self, x):
        """RMS over the torus of the part of q with k2 != 0, per DOF summed: sqrt(sum (a^2 + b^2) / 2)."""
        C = self.truncation.blocks(x)
        return float(np.sqrt(0.5 * np.sum(C[self.truncation.quasi_mask()] ** 2)))


def two_frequency_system(model, harmonics=(5, 3), excitation="autonomous", phase=None, samples=None):
    """The two-frequency harmonic-balance system of ``model``.

    Parameters
    ----------
    model : Model or str
    harmonics : (H1, H2)
        Box truncation |k1| <= H1, |k2| <= H2 (half-plane), see :mod:`qvsym.quasiperiodic.basis`.
    excitation : {"autonomous", "phase"}
        How the force depends on the two hypertimes (module docstring).
    phase : str, optional
        Name of the phase parameter of the second excitation for ``"phase"``.
    samples : (N1, N2), optional
        Grid; default :func:`qvsym.quasiperiodic.basis.grid_size` per direction (exact for polynomials).
    """
    from qvsym.codegen.loader import time_domain
    from qvsym.model.catalog import load_model

    model = load_model(model)
    if excitation not in EXCITATIONS:
        raise InputError(f"unknown excitation {excitation!r}: use one of {', '.join(EXCITATIONS)}")
    try:
        H1, H2 = (int(h) for h in harmonics)
    except (TypeError, ValueError):
        raise InputError(f"harmonics must be a pair (H1, H2) of integers, got {harmonics!r}") from None
    time = time_domain(model)
    degree = getattr(time, "STATE_DEGREE", None)
    F = float(getattr(time, "FORCING_HARMONIC", 1.0))
    if samples is None:
        samples = (grid_size(H1, degree, F), grid_size(H2, degree, 1.0 if excitation == "phase" else 0.0))
    index = None
    if excitation == "phase":
        if phase not in model.parameter_names:
            raise InputError(f"excitation 'phase' needs phase=<parameter name>; {model.name} has parameters "
                             f"{', '.join(model.parameter_names)}")
        index = list(model.parameter_names).index(phase)
    system = TwoFrequencySystem(model, time, Truncation((H1, H2), len(model.coordinates), samples),
                                np.array(model.parameter_vector(), dtype=float), excitation, index)
    return system
