"""Quasi-periodic solutions and branches of them: :class:`Torus`, :class:`QuasiPeriodicBranch`."""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from qvsym.errors import InputError
from qvsym.results import COMPLETE, StatusMixin

__all__ = ["Torus", "QuasiPeriodicBranch", "locked_ratio", "LOCKING_DENOMINATOR", "LOCKING_TOLERANCE"]

#: rotation numbers within LOCKING_TOLERANCE / q of p / q with q <= LOCKING_DENOMINATOR are flagged
LOCKING_DENOMINATOR = 12
LOCKING_TOLERANCE = 2e-3


def locked_ratio(rho, max_denominator=LOCKING_DENOMINATOR, tolerance=LOCKING_TOLERANCE):
    """The fraction p/q (q <= max_denominator) within tolerance / q of the rotation number, or None.

    Near such a ratio the flow on a torus may lock (a resonance tongue of order q): there
    the invariant torus is no longer a quasi-periodic solution and two-frequency harmonic
    balance computes it, at best, only approximately."""
    frac = Fraction(float(rho) % 1.0).limit_denominator(max_denominator)
    return frac if abs(float(frac) - float(rho) % 1.0) < tolerance / frac.denominator else None


@dataclass(frozen=True, eq=False)
class Torus:
    """One quasi-periodic solution q(theta1, theta2), theta1 = w t, theta2 = w2 t.

    Attributes
    ----------
    model : Model
    truncation : Truncation
    coefficients : ndarray (K, n)
        Layout of :mod:`qvsym.quasiperiodic.basis`, units of the coordinates.
    omega, omega2 : float
        The two base frequencies (rad/s).
    """

    model: object
    truncation: object = field(repr=False)
    coefficients: np.ndarray = field(repr=False)
    omega: float
    omega2: float

    @property
    def rotation_number(self) -> float:
        """w2 / w: turns of theta2 per forcing period."""
        return self.omega2 / self.omega

    def evaluate(self, theta1, theta2):
        """q at the hypertimes (rad): shape (n, *theta.shape)."""
        return self.truncation.synthesize(self.coefficients, theta1, theta2)

    def state(self, theta1, theta2):
        """[q, q'] at the hypertimes: shape (2 n, *theta.shape), q' in coordinate units per second."""
        tr = self.truncation
        D = self.omega * tr.D1 + self.omega2 * tr.D2
        return np.concatenate([tr.synthesize(self.coefficients, theta1, theta2),
                               tr.synthesize(D @ self.coefficients, theta1, theta2)])

    def at_time(self, t, theta2=0.0):
        """[q, q'] at times t (s) on the trajectory through theta2 at t = 0: (2 n, *t.shape)."""
        t = np.asarray(t, dtype=float)
        return self.state(self.omega * t, theta2 + self.omega2 * t)

    def section(self, samples=256):
        """The invariant closed curve on the stroboscopic section t = k 2 pi / w (theta1 = 0):
        states [q, q'] by row, shape (samples, 2 n), at theta2 = 2 pi j / samples."""
        if int(samples) < 3:
            raise InputError(f"samples must be at least 3, got {samples!r}")
        theta2 = 2 * np.pi * np.arange(int(samples)) / int(samples)
        return self.state(np.zeros_like(theta2), theta2).T

    def distance(self, points, samples=2048):
        """Distance of section points (2 n, K) (for example a simulation's Poincare samples)
        from the invariant curve, each coordinate divided by the curve's spread in it: (K,)."""
        curve = self.section(samples)                                   # (S, 2n)
        P = np.asarray(points, dtype=float)
        if P.ndim != 2 or P.shape[0] != curve.shape[1]:
            raise InputError(f"points must have shape ({curve.shape[1]}, K), got {P.shape}")
        spread = np.ptp(curve, axis=0)
        spread = np.where(spread > 0, spread, 1.0)
        X, Y = P.T / spread, curve / spread
        out = np.empty(X.shape[0])
        for i in range(0, X.shape[0], 128):   # chunks bound the (chunk, samples) distance table
            d2 = np.sum(X[i:i + 128] ** 2, axis=1)[:, None] - 2 * X[i:i + 128] @ Y.T + np.sum(Y ** 2, axis=1)
            out[i:i + 128] = np.sqrt(np.maximum(np.min(d2, axis=1), 0.0))
        return out

    def spread(self, dof=0, samples=512):
        """max - min of coordinate ``dof`` on the section (units of the coordinate)."""
        return float(np.ptp(self.section(samples)[:, int(dof)]))


@dataclass(frozen=True, eq=False)
class QuasiPeriodicBranch(StatusMixin):
    """A branch of quasi-periodic solutions continued in w.

    Attributes
    ----------
    model : Model
    truncation : Truncation
    omega, omega2 : ndarray (M,)
        Base frequencies at each point (rad/s).
    coefficients : ndarray (M, K, n)
    amplitude : ndarray (M,)
        RMS of the part with k2 != 0 (the quasi-periodic part; zero on a periodic orbit).
    locked : list of (index, Fraction)
        Points whose rotation number lies near a ratio of small denominator
        (:func:`locked_ratio`): possible phase locking there.
    status, message : int, str
        How the branch ended (results convention).
    retries : int
        Corrector failures retried with a halved step.
    kind : str
        ``"torus"`` (from a Neimark-Sacker point, w2 free) or ``"two-tone"`` (w2 = r w forced).
    corrector : callable or None
        Torus -> Torus at the same w, by Newton (used by :meth:`at`).
    collapse : float or None
        w (rad/s) where the torus shrank onto the periodic branch (a Neimark-Sacker point of
        it), when the branch ended so; None otherwise.
    """

    model: object
    truncation: object = field(repr=False)
    omega: np.ndarray
    omega2: np.ndarray = field(repr=False)
    coefficients: np.ndarray = field(repr=False)
    amplitude: np.ndarray = field(repr=False)
    locked: list = field(default_factory=list)
    status: int = COMPLETE
    message: str = "complete"
    retries: int = 0
    kind: str = "torus"
    corrector: object = field(default=None, repr=False)
    collapse: float | None = None

    def __len__(self):
        return len(self.omega)

    @property
    def rotation_number(self) -> np.ndarray:
        """w2 / w at each point."""
        return self.omega2 / self.omega

    def torus(self, index):
        """The solution at point ``index`` as a :class:`Torus`."""
        return Torus(self.model, self.truncation, self.coefficients[index], float(self.omega[index]),
                     float(self.omega2[index]))

    def at(self, omega):
        """The :class:`Torus` at excitation frequency ``omega`` (rad/s): interpolated between
        the two points of the branch that bracket it and corrected by Newton at ``omega``
        (the branch's ``corrector``). The first bracket along the branch is used where the
        branch folds."""
        w = np.asarray(self.omega)
        for i in range(len(w) - 1):
            lo, hi = sorted((w[i], w[i + 1]))
            if lo <= omega <= hi:
                s = 0.0 if hi == lo else (omega - w[i]) / (w[i + 1] - w[i])
                C = (1 - s) * self.coefficients[i] + s * self.coefficients[i + 1]
                w2 = (1 - s) * self.omega2[i] + s * self.omega2[i + 1]
                guess = Torus(self.model, self.truncation, C, float(omega), float(w2))
                return guess if self.corrector is None else self.corrector(guess)
        raise InputError(f"omega = {omega} rad/s is outside the branch ({w.min():.6g} .. {w.max():.6g} rad/s)")

    def to_json(self):
        from qvsym.results import status_fields, to_jsonable

        return to_jsonable({"kind": self.kind, "model": self.model.name, "harmonics": list(self.truncation.harmonics),
                            "omega": self.omega, "omega2": self.omega2, "rotation_number": self.rotation_number,
                            "amplitude": self.amplitude, "retries": self.retries, "collapse": self.collapse,
                            "locked": [[int(i), str(f)] for i, f in self.locked], **status_fields(self)})
