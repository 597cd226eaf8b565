"""The nondimensional form of a model: time in units of 1 / w_ref, coordinates in units of L.

With q = L xi, tau = w_ref t and the exciter frequency W = w / w_ref, Lagrange's equations of
the model, multiplied by L / E0 with the energy scale E0 = m_ref L^2 w_ref^2, become those of a
model in xi(tau) whose energies and forces are

    T' = T(q' = L w_ref xi') / E0,   V' = V(q = L xi) / E0,   D' = D(...) / (E0 w_ref),
    Q'_i = L Q_i(q = L xi, q' = L w_ref xi', t = tau / w_ref, w = W w_ref) / E0.

For the quarter vehicle with L, m_ref = m and w_ref = sqrt(k1/m) this is the form of docs/design.md section 1.5
xi'' + 2 zeta xi' + eta xi'^2 + xi + alpha2 xi^2 + alpha3 xi^3 = f W^2 cos(W tau), with
zeta = c1 / (2 m w_n), eta = c2 L / m, alpha2 = k2 L / k1, alpha3 = k3 L^2 / k1, f = me / (m L).
The returned model keeps the dimensional parameters and adds L_ref, w_ref and m_ref, so every
solver applies to it unchanged; its responses are those of the original divided by L, at
frequencies divided by w_ref.

Inputs and outputs keep their dimensional values: an input y(t) becomes y(tau / w_ref) (its
rate in the energies dy/dt = w_ref dy/dtau), and an output is rewritten in xi, xi', xi'' so
that it still gives the same quantity in its own unit (a tire force in N, an acceleration in
m/s^2).
"""

from __future__ import annotations

import math

import sympy as sp

from qvsym.errors import ModelError
from qvsym.model.catalog import load_model
from qvsym.model.core import Model
from qvsym.model.parse import check_model

__all__ = ["nondimensionalize", "reference_scales"]

_REF = ("L_ref", "w_ref", "m_ref")


def reference_scales(model) -> tuple:
    """Default (m_ref, w_ref): the first diagonal mass and sqrt(k_11 / m_11) of the
    linearization at q = 0, at the model's parameter values (kg, rad/s)."""
    from qvsym.model.eom import derive_equations

    model = load_model(model)
    eom = derive_equations(model)
    s = eom.symbols
    values = dict(zip(s.params, model.parameter_vector()))
    at_rest = {**{q: 0 for q in s.q}, **{v: 0 for v in s.qd}, s.t: 0, s.w: 1}
    m11 = float(eom.mass[0, 0].subs(values))
    k11 = float(sp.diff(eom.force[0], s.q[0]).subs(at_rest).subs(values))
    if not (m11 > 0 and k11 > 0):
        raise ModelError("the first coordinate has no positive linear stiffness at rest; give w_ref explicitly")
    return m11, math.sqrt(k11 / m11)


def nondimensionalize(model, length, m_ref=None, w_ref=None, name=None) -> Model:
    """The nondimensional form of ``model`` (see the module docstring).

    Parameters
    ----------
    model : Model or str
    length : float
        L, the length scale (m) of every coordinate.
    m_ref, w_ref : float, optional
        Mass (kg) and frequency (rad/s) scales; default :func:`reference_scales`.
    name : str, optional
        Name of the new model (default ``<name>-nondim``).
    """
    model = load_model(model)
    if not (isinstance(length, (int, float)) and math.isfinite(length) and length > 0):
        raise ModelError(f"length scale {length!r} must be a positive number (m)")
    clash = [r for r in _REF if r in model.parameter_names]
    if clash:
        raise ModelError(f"model already has a parameter named {clash[0]!r}; rename it")
    if m_ref is None or w_ref is None:
        m0, w0 = reference_scales(model)
        m_ref = m0 if m_ref is None else m_ref
        w_ref = w0 if w_ref is None else w_ref
    parsed = check_model(model)
    s = parsed.symbols
    L, W0, M0 = (sp.Symbol(n, positive=True) for n in _REF)
    E0 = M0 * L**2 * W0**2
    sub = {**{q: L * q for q in s.q}, **{v: L * W0 * v for v in s.qd}, s.t: s.t / W0, s.w: s.w * W0,
           **{a: L * W0**2 * a for a in s.qdd}, **{r: W0 * r for r in s.yd}, **{r: W0**2 * r for r in s.ydd}}

    def text(expr):
        return str(sp.simplify(sp.expand(expr.xreplace(sub))))

    forces = tuple((c, text(L * F / E0)) for c, F in zip(model.coordinates, parsed.forces) if F != 0)
    params = tuple(model.parameters) + (("L_ref", float(length)), ("w_ref", float(w_ref)), ("m_ref", float(m_ref)))
    units = tuple(model.units) + (("L_ref", "m"), ("w_ref", "rad/s"), ("m_ref", "kg"))
    return Model(
        name=name or f"{model.name}-nondim",
        coordinates=model.coordinates,
        parameters=params,
        kinetic=text(parsed.kinetic / E0),
        potential=text(parsed.potential / E0),
        dissipation=text(parsed.dissipation / (E0 * W0)),
        forces=forces,
        description=f"nondimensional form of {model.name}: q = L_ref xi, tau = w_ref t, W = w / w_ref",
        units=units,
        inputs=tuple((n, text(Y)) for n, Y in zip(model.input_names, parsed.inputs)),
        outputs=tuple((n, text(O)) for n, O in zip(model.output_names, parsed.outputs)),
    )
