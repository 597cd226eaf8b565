"""The truncation set of a two-frequency Fourier series and its sampling grid, without SymPy.

A quasi-periodic response is written on the 2-torus of the hypertimes theta1 = w t,
theta2 = w2 t::

    q(theta1, theta2) = a_0 + sum_(k1, k2) a_k cos(k1 theta1 + k2 theta2) + b_k sin(k1 theta1 + k2 theta2)

over the pairs k = (k1, k2) of the box |k1| <= H1, |k2| <= H2 on one half-plane (k and -k
give the same pair of functions): k1 = 0, 0 < k2 <= H2, and 0 < k1 <= H1, -H2 <= k2 <= H2.
That is P = ((2 H1 + 1)(2 H2 + 1) - 1) / 2 pairs and K = 2 P + 1 basis functions per DOF.
The coefficient array C has shape (K, n): row 0 the mean, rows 2 j - 1 and 2 j the cosine
and sine coefficients of pair j (j = 1 .. P in the order above); the unknown vector is
C.ravel() (index row * n + dof, as the one-frequency layout of qvsym.hb.layout).

The time derivative is d/dt = w d/dtheta1 + w2 d/dtheta2, on the coefficients the matrix
D = w D1 + w2 D2 (:meth:`Truncation.derivative`): term k turns at k1 w + k2 w2.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from qvsym.errors import InputError

__all__ = ["Truncation", "grid_size"]


def grid_size(harmonics, state_degree, forcing_harmonic):
    """Samples N per hypertime direction that make the projection of a polynomial exact.

    A product of degree d of series with |k_i| <= H has |k_i| <= d H; with a forcing term of
    harmonic F the force has |k_i| <= d H + 2 F at most; aliasing onto |k_i| <= H is absent
    when N > (d + 1) H + 2 F, hence N = (d + 1) H + 2 F + 1. Non-polynomial terms (``state_degree``
    None) get 8 H + 16 samples and an aliasing error that falls as N grows.
    """
    if state_degree is None:
        return 8 * int(harmonics) + 16
    return (int(state_degree) + 1) * int(harmonics) + 2 * int(np.ceil(forcing_harmonic)) + 1


@dataclass(frozen=True)
class Truncation:
    """The box |k1| <= H1, |k2| <= H2 (half-plane) for ``n_dof`` coordinates, sampled on an
    N1 x N2 grid of (theta1, theta2)."""

    harmonics: tuple
    n_dof: int
    samples: tuple

    def __post_init__(self):
        h = tuple(int(x) for x in self.harmonics)
        if len(h) != 2 or min(h) < 1 or max(h) > 32:
            raise InputError(f"harmonics must be a pair (H1, H2) of integers 1..32, got {self.harmonics!r}")
        s = tuple(int(x) for x in self.samples)
        if len(s) != 2 or s[0] <= 2 * h[0] or s[1] <= 2 * h[1]:
            raise InputError(f"samples {self.samples!r} must exceed 2 H per direction (H = {h})")
        object.__setattr__(self, "harmonics", h)
        object.__setattr__(self, "samples", s)

    @cached_property
    def pairs(self) -> np.ndarray:
        """(P, 2) integer array of (k1, k2), the order of the coefficient rows."""
        H1, H2 = self.harmonics
        out = [(0, k2) for k2 in range(1, H2 + 1)]
        out += [(k1, k2) for k1 in range(1, H1 + 1) for k2 in range(-H2, H2 + 1)]
        return np.array(out, dtype=int).reshape(-1, 2)

    @property
    def width(self) -> int:
        """K = 2 P + 1 basis functions per DOF."""
        return 2 * len(self.pairs) + 1

    @property
    def size(self) -> int:
        """Number of unknowns K n."""
        return self.width * self.n_dof

    def row(self, k1, k2, kind="c") -> int:
        """Row of C holding the cosine (``kind="c"``) or sine coefficient of (k1, k2)."""
        if (k1, k2) == (0, 0):
            return 0
        if k1 < 0 or (k1 == 0 and k2 < 0):
            k1, k2 = -k1, -k2
        hit = np.nonzero((self.pairs[:, 0] == k1) & (self.pairs[:, 1] == k2))[0]
        if hit.size == 0:
            raise InputError(f"the pair ({k1}, {k2}) is outside the truncation |k1| <= {self.harmonics[0]}, "
                             f"|k2| <= {self.harmonics[1]}")
        return 2 * int(hit[0]) + 1 + (kind != "c")

    def phases(self, theta1, theta2):
        """k1 theta1 + k2 theta2 for every pair: shape (*theta.shape, P)."""
        t1, t2 = np.broadcast_arrays(np.asarray(theta1, dtype=float), np.asarray(theta2, dtype=float))
        return t1[..., None] * self.pairs[:, 0] + t2[..., None] * self.pairs[:, 1]

    def basis(self, theta1, theta2):
        """Basis functions at (theta1, theta2): shape (*theta.shape, K), columns [1, cos, sin, ...]."""
        ph = self.phases(theta1, theta2)
        E = np.empty(ph.shape[:-1] + (self.width,))
        E[..., 0] = 1.0
        E[..., 1::2] = np.cos(ph)
        E[..., 2::2] = np.sin(ph)
        return E

    @cached_property
    def grid(self):
        """(theta1, theta2) of the N1 N2 samples, flattened (theta1 the slow index)."""
        N1, N2 = self.samples
        t1, t2 = np.meshgrid(2 * np.pi * np.arange(N1) / N1, 2 * np.pi * np.arange(N2) / N2, indexing="ij")
        return t1.ravel(), t2.ravel()

    @cached_property
    def E(self) -> np.ndarray:
        """Basis on the grid, (G, K)."""
        return self.basis(*self.grid)

    @cached_property
    def P(self) -> np.ndarray:
        """Discrete projection onto the basis, (K, G): P E = I on the grid (exact quadrature)."""
        G = self.E.shape[0]
        P = self.E.T * (2.0 / G)
        P[0] = 1.0 / G
        return P

    def derivative(self, direction) -> np.ndarray:
        """d/dtheta_direction (1 or 2) on the coefficient rows, (K, K)."""
        k = self.pairs[:, int(direction) - 1].astype(float)
        D = np.zeros((self.width, self.width))
        j = np.arange(len(k))
        D[2 * j + 1, 2 * j + 2] = k    # new cos-coefficient = k * sin-coefficient
        D[2 * j + 2, 2 * j + 1] = -k   # new sin-coefficient = -k * cos-coefficient
        return D

    @cached_property
    def stacked(self) -> np.ndarray:
        """[E; E D1; E D2] on the grid, (3 G, K): the values and both hypertime derivatives of a
        series in one product with its coefficients."""
        return np.ascontiguousarray(np.vstack([self.E, self.E @ self.D1, self.E @ self.D2]))

    @cached_property
    def D1(self):
        return self.derivative(1)

    @cached_property
    def D2(self):
        return self.derivative(2)

    def blocks(self, x):
        """Unknown vector (K n,) -> coefficient array (K, n)."""
        return np.asarray(x, dtype=float).reshape(self.width, self.n_dof)

    def quasi_mask(self) -> np.ndarray:
        """Rows whose pair has k2 != 0 (the part of the response that is not periodic in w t)."""
        m = np.zeros(self.width, dtype=bool)
        m[1::2] = m[2::2] = self.pairs[:, 1] != 0
        return m

    def synthesize(self, C, theta1, theta2):
        """q at (theta1, theta2): shape (n, *theta.shape)."""
        E = self.basis(theta1, theta2)
        return np.moveaxis(E @ np.asarray(C, dtype=float).reshape(self.width, self.n_dof), -1, 0)
