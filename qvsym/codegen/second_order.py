"""Exact second derivatives of the projected residual, for the continuation of bifurcation loci.

A fold, period-doubling or Neimark-Sacker point is continued in two parameters on an
augmented system whose Jacobian needs the derivatives of the harmonic-balance Jacobians
themselves (docs/design.md section 7.4). They are taken here from the same projection DAG
as the residual (:func:`qvsym.codegen.projection.project`), by forward-mode differentiation
through its named intermediates, so they are exact and cost one tangent per intermediate:

- directional derivatives along a direction ``u`` of the unknowns (N symbols ``_u<j>``):
  ``D_u J_Q = sum_k dJ_Q/dQ_k u_k`` (N x N), ``D_u J_w`` (N) and ``D_u J_p`` (N x P). Because
  second derivatives commute, ``D_u J_Q`` is also d(J_Q u)/dQ, ``D_u J_w`` is (dJ_Q/dw) u and
  ``D_u J_p`` is (dJ_Q/dp) u: the three terms a bordered fold system needs;
- the directional derivative ``D_u D`` of the velocity Jacobian D of Hill's method, and its
  partial derivatives dD/dw (N x N) and dD/dp (N x N x P): the terms of the Neimark-Sacker
  system.

The writer (:func:`qvsym.codegen.second_order_writer.second_order_module_source`) turns these into a
companion module ``<stem>_h<H>[_nu<v>]_d2.py`` of plain numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from qvsym.codegen.projection import HarmonicExpressions, project
from qvsym.codegen.tangents import Tangents
from qvsym.model.eom import EquationsOfMotion

__all__ = ["SecondOrderExpressions", "second_order", "direction_symbols"]


def direction_symbols(size):
    """The N symbols ``_u0 .. _u<N-1>`` of a direction in the unknowns."""
    return tuple(sp.Symbol(f"_u{j}", real=True) for j in range(size))


@dataclass
class SecondOrderExpressions:
    """Second derivatives of a projected system, as SymPy expressions.

    Attributes
    ----------
    first : HarmonicExpressions
        The projection they differentiate (its intermediates are reused).
    direction : tuple of Symbol, length N
        The direction u of the directional derivatives.
    assignments : list of (Symbol, Expr)
        All intermediates, the projection's first, in dependency order.
    jacobian_q_dir : dict (row, col) -> Expr
        Nonzero entries of D_u J_Q.
    jacobian_w_dir : list of N Expr
        D_u J_w.
    jacobian_p_dir : dict (row, parameter) -> Expr
        Nonzero entries of D_u J_p.
    velocity_dir : dict (row, col) -> Expr
        Nonzero entries of D_u D.
    velocity_w : dict (row, col) -> Expr
        Nonzero entries of dD/dw.
    velocity_p : dict (row, col, parameter) -> Expr
        Nonzero entries of dD/dp.
    """

    first: HarmonicExpressions
    direction: tuple
    assignments: list
    jacobian_q_dir: dict
    jacobian_w_dir: list
    jacobian_p_dir: dict
    velocity_dir: dict
    velocity_w: dict
    velocity_p: dict


def second_order(eom: EquationsOfMotion, harmonics: int, subharmonic: int = 1,
                 first: HarmonicExpressions | None = None, legacy: bool = False) -> SecondOrderExpressions:
    """The second derivatives of the projection of ``eom`` with H = ``harmonics``, v = ``subharmonic``.

    ``legacy``: take dR/dw and dR/dp of the projection by ``sympy.diff`` per intermediate, as
    the first-order modules do (about 5 times slower on large models; the baseline of the
    bench row and of the test that the two agree), instead of by forward mode."""
    hx = first or project(eom, harmonics, subharmonic, forward_mode=not legacy)
    s = eom.symbols
    N = len(hx.unknowns)
    u = direction_symbols(N)
    tangents = Tangents(hx.assignments)
    seeds = dict(zip(hx.unknowns, u))
    jq = sorted(hx.jacobian_q.items())
    jp = sorted(hx.jacobian_p.items())
    vj = sorted(hx.velocity_jacobian.items())
    outputs = [e for _, e in jq] + list(hx.jacobian_w) + [e for _, e in jp] + [e for _, e in vj]
    d = iter(tangents.derivative(outputs, seeds))
    jq_dir = {k: e for (k, _), e in zip(jq, d)}
    jw_dir = [next(d) for _ in hx.jacobian_w]
    jp_dir = {k: e for (k, _), e in zip(jp, d)}
    v_dir = {k: e for (k, _), e in zip(vj, d)}
    v_exprs = [e for _, e in vj]
    v_w = dict(zip((k for k, _ in vj), tangents.derivative(v_exprs, {s.w: sp.S.One})))
    v_p = {}
    for pi, psym in enumerate(s.params):
        for (k, _), e in zip(vj, tangents.derivative(v_exprs, {psym: sp.S.One})):
            v_p[(k[0], k[1], pi)] = e

    def nonzero(entries):
        return {k: e for k, e in entries.items() if e != 0}

    return SecondOrderExpressions(hx, u, list(hx.assignments) + tangents.new, nonzero(jq_dir), jw_dir,
                                  nonzero(jp_dir), nonzero(v_dir), nonzero(v_w), nonzero(v_p))
