"""Equations of motion by Lagrange's equations with a Rayleigh dissipation function.

For T = 1/2 q'^T M q' with a constant mass matrix M, potential V(q), dissipation D(q, q')
and generalized forces Q(q, q', t, w):

    d/dt dT/dq' - dT/dq + dV/dq + dD/dq' = Q   =>   M q'' + f(q, q', t, w; p) = 0,
    f = dV/dq + dD/dq' - Q.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from qvsym.errors import ModelError
from qvsym.model.core import Model
from qvsym.model.parse import ModelSymbols, check_model

__all__ = ["EquationsOfMotion", "derive_equations"]


@dataclass(frozen=True)
class EquationsOfMotion:
    """M q'' + f(q, q', t, w; p) = 0 for a model.

    Attributes
    ----------
    model : Model
    symbols : ModelSymbols
    mass : sympy.Matrix, shape (n, n)
        Constant mass matrix (kg or kg m^2), a function of parameters only.
    force : sympy.Matrix, shape (n, 1)
        f: restoring plus damping minus external generalized forces (N or N m).
    """

    model: Model
    symbols: ModelSymbols
    mass: sp.Matrix
    force: sp.Matrix

    @property
    def equations(self) -> list:
        """The equations as a list of ``sympy.Eq``, one per coordinate."""
        qdd = sp.Matrix(self.symbols.qdd)
        lhs = self.mass * qdd + self.force
        return [sp.Eq(sp.expand(e), 0) for e in lhs]

    def latex(self) -> str:
        return r" \\ ".join(sp.latex(e) for e in self.equations)


def derive_equations(model: Model) -> EquationsOfMotion:
    """Derive M and f from the model's energies and forces (checks the model first)."""
    parsed = check_model(model)
    s = parsed.symbols
    T = sp.expand(parsed.kinetic)
    qd = sp.Matrix(s.qd)
    M = sp.hessian(T, s.qd)
    residue = sp.expand(T - (qd.T * M * qd)[0, 0] / 2)
    if residue != 0:
        raise ModelError(
            f"kinetic energy must be quadratic in the velocities, T = 1/2 q'^T M q'; the part {residue} is not"
        )
    for i, c in enumerate(model.coordinates):
        if M[i, i] == 0:
            raise ModelError(f"coordinate {c!r} has no kinetic energy: add a mass term for {c}_dot to [energy] kinetic")
    _check_mass_positive(M, s, model)
    V, D = parsed.potential, parsed.dissipation
    # Not expanded: relative coordinates such as (zs - zu)**3 stay factored, which keeps
    # the harmonic projection to one convolution chain per spring instead of one per monomial.
    f = sp.Matrix([
        sp.diff(V, qi) + sp.diff(D, qdi) - Fi
        for qi, qdi, Fi in zip(s.q, s.qd, parsed.forces)
    ])
    return EquationsOfMotion(model, s, sp.Matrix(M), f)


def _check_mass_positive(M, s, model):
    import numpy as np

    values = dict(zip(s.params, model.parameter_vector()))
    try:
        Mn = np.array(M.subs(values).evalf(), dtype=float)
    except (TypeError, ValueError):
        raise ModelError("the mass matrix does not evaluate to numbers at the default parameters") from None
    if not np.all(np.isfinite(Mn)) or np.linalg.eigvalsh((Mn + Mn.T) / 2).min() <= 0:
        raise ModelError(
            f"mass matrix is not positive definite at the default parameters (M = {Mn.tolist()}): masses must be positive"
        )
