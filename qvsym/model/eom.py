"""Equations of motion by Lagrange's equations with a Rayleigh dissipation function.

For T = 1/2 q'^T M q' with a constant mass matrix M, potential V(q), dissipation D(q, q')
and generalized forces Q(q, q', t, w):

    d/dt dT/dq' - dT/dq + dV/dq + dD/dq' = Q   =>   M q'' + f(q, q', t, w; p) = 0,
    f = dV/dq + dD/dq' - Q.

Prescribed inputs y(t) (base motions) are known functions of time: V, D and Q are
differentiated with y and y' held as symbols, then y and y' are replaced by the input
expressions and their time derivatives, so f depends on t through them; T may not use them,
so the mass matrix stays constant. Outputs are expressions in q, q', q'' and the inputs;
q'' is replaced through the equations of motion, q'' = -M^-1 f, so every output becomes a
function of (q, q', t, w; p) like f.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from qvsym.errors import ModelError
from qvsym.model.core import Model
from qvsym.model.parse import ModelSymbols, check_model

__all__ = ["EquationsOfMotion", "derive_equations", "input_motion"]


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
        f: restoring plus damping minus external generalized forces (N or N m), with the
        inputs replaced by their functions of time.
    inputs : tuple of sympy.Expr
        The prescribed inputs y_j(t), in ``model.input_names`` order.
    outputs : tuple of sympy.Expr
        The outputs as functions of (q, q', t, w; p): accelerations replaced by -M^-1 f,
        inputs and their derivatives by their functions of time; ``model.output_names`` order.
    """

    model: Model
    symbols: ModelSymbols
    mass: sp.Matrix
    force: sp.Matrix
    inputs: tuple = ()
    outputs: tuple = ()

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
    motion = input_motion(s, parsed.inputs)
    if motion:
        f = f.xreplace(motion)
    outputs = _resolve_outputs(parsed.outputs, sp.Matrix(M), f, s, motion)
    return EquationsOfMotion(model, s, sp.Matrix(M), f, tuple(parsed.inputs), outputs)


def input_motion(symbols, inputs) -> dict:
    """Replacement of each input symbol y, y_dot, y_ddot by y(t), dy/dt, d2y/dt2."""
    out = {}
    for y, yd, ydd, Y in zip(symbols.y, symbols.yd, symbols.ydd, inputs):
        rate = sp.diff(Y, symbols.t)
        out[y], out[yd], out[ydd] = Y, rate, sp.diff(rate, symbols.t)
    return out


def _resolve_outputs(outputs, M, f, s, motion):
    """Outputs with q'' = -M^-1 f and the inputs replaced: functions of (q, q', t, w; p)."""
    if not outputs:
        return ()
    accel = {}
    if any(set(s.qdd) & O.free_symbols for O in outputs):
        n = M.shape[0]
        diagonal = all(M[i, j] == 0 for i in range(n) for j in range(n) if i != j)
        Minv = sp.diag(*[1 / M[i, i] for i in range(n)]) if diagonal else M.inv()
        qdd = -(Minv * f)
        accel = {a: qdd[i] for i, a in enumerate(s.qdd)}
    return tuple(O.xreplace(accel).xreplace(motion) for O in outputs)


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
