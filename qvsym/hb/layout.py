"""Index map of the harmonic unknowns (docs/design.md section 4), without SymPy.

Q = [Q0 (n), Qc1 (n), Qs1 (n), ..., QcH (n), QsH (n)], length n (2H + 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Layout"]


@dataclass(frozen=True)
class Layout:
    """Layout of the unknowns for ``coordinates`` with H harmonics and subharmonic order v."""

    coordinates: tuple
    harmonics: int
    subharmonic: int = 1

    @property
    def n_dof(self) -> int:
        return len(self.coordinates)

    @property
    def size(self) -> int:
        return self.n_dof * (2 * self.harmonics + 1)

    def dof(self, dof) -> int:
        """Index of a DOF given by name or number."""
        if isinstance(dof, str):
            try:
                return self.coordinates.index(dof)
            except ValueError:
                from qvsym.errors import InputError

                raise InputError(f"unknown coordinate {dof!r}; coordinates are {', '.join(self.coordinates)}") from None
        dof = int(dof)
        if not 0 <= dof < self.n_dof:
            from qvsym.errors import InputError

            raise InputError(f"DOF index {dof} out of range 0..{self.n_dof - 1}")
        return dof

    def index(self, dof, k, kind="c") -> int:
        """Index of harmonic k (0 for the constant) of ``dof``; kind 'c' (cosine) or 's' (sine)."""
        i, n = self.dof(dof), self.n_dof
        if k == 0:
            return i
        return n * (2 * k - 1) + i if kind == "c" else n * 2 * k + i

    @property
    def names(self) -> list:
        names = [f"{c}__0" for c in self.coordinates]
        for k in range(1, self.harmonics + 1):
            names += [f"{c}__c{k}" for c in self.coordinates]
            names += [f"{c}__s{k}" for c in self.coordinates]
        return names

    def amplitudes(self, Q, dof=0):
        """Amplitudes of harmonics k = 0..H of ``dof``: |Q0| and sqrt(Qc_k^2 + Qs_k^2).

        Q has shape (N, *B); the result has shape (H + 1, *B).
        """
        Q = np.asarray(Q, dtype=float)
        i = self.dof(dof)
        out = [np.abs(Q[self.index(i, 0)])]
        for k in range(1, self.harmonics + 1):
            out.append(np.hypot(Q[self.index(i, k, "c")], Q[self.index(i, k, "s")]))
        return np.array(out)

    def basis(self, theta):
        """Basis functions at phases ``theta`` (rad): E of shape (len(theta), 2H + 1) with
        columns [1, cos th, sin th, ..., cos H th, sin H th], and its first and second
        theta-derivatives."""
        th = np.asarray(theta, dtype=float)
        H = self.harmonics
        E = np.empty(th.shape + (2 * H + 1,))
        dE = np.zeros_like(E)
        ddE = np.zeros_like(E)
        E[..., 0] = 1.0
        for k in range(1, H + 1):
            c, s = np.cos(k * th), np.sin(k * th)
            E[..., 2 * k - 1], E[..., 2 * k] = c, s
            dE[..., 2 * k - 1], dE[..., 2 * k] = -k * s, k * c
            ddE[..., 2 * k - 1], ddE[..., 2 * k] = -k * k * c, -k * k * s
        return E, dE, ddE

    def blocks(self, Q):
        """Q (N, *B) -> coefficient array of shape (2H + 1, n, *B)."""
        Q = np.asarray(Q, dtype=float)
        return Q.reshape((2 * self.harmonics + 1, self.n_dof) + Q.shape[1:])

    def synthesize(self, Q, theta, derivative=0):
        """q_i(theta) (or its theta-derivative), shape (n, len(theta), *B)."""
        E = self.basis(theta)[derivative]
        C = self.blocks(Q)
        return np.einsum("mk,kn...->nm...", E, C)
