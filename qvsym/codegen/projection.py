"""Closed-form Fourier-Galerkin projection of polynomial equations of motion.

The harmonic ansatz (docs/design.md section 4), with theta = w t / v,

    q_i(theta) = Q0_i + sum_{k=1..H} (Qc_k,i cos k theta + Qs_k,i sin k theta),

turns every polynomial term of M q'' + f(q, q', t, w; p) into a trigonometric polynomial
whose coefficients are exact polynomials in the unknowns. Products are formed by real
coefficient convolution (the product-to-sum identities with the rational factor 1/2), never
by ``integrate`` and never by ``expand`` plus trigonometric reduction. Every convolution
output becomes one named intermediate, so the expression DAG grows like H^2 per product
instead of the H^3 of a fully expanded polynomial, and the projection stays exact for any
degree.

The residual is the Galerkin projection with weights 1/(2 pi) on the constant and 1/pi on
cos k theta and sin k theta: component (0, i) is the mean of equation i, components
(c k, i) and (s k, i) its cosine and sine Fourier coefficients. For a linear oscillator this
is the usual HB matrix equation.

The Jacobian dR/dQ is assembled from the Fourier coefficients of the derivative terms
df/dq and df/dq' (each column is the projection of a derivative signal times one basis
function), dR/dw and dR/dp by forward-mode differentiation through the intermediates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from qvsym.codegen.tangents import Tangents
from qvsym.errors import GenerationError
from qvsym.model.eom import EquationsOfMotion
from qvsym.model.parse import NON_POLYNOMIAL_FUNCTIONS

__all__ = ["Signal", "Projector", "HarmonicExpressions", "project", "unknown_names", "degrees",
           "ResponseExpressions", "project_responses", "output_degree"]

HALF = sp.Rational(1, 2)


def unknown_names(coordinates, harmonics):
    """Names of the harmonic unknowns in layout order: per harmonic block, n DOF each.

    ``x__0`` is the constant of DOF x, ``x__c3`` and ``x__s3`` its third cosine and sine.
    """
    names = [f"{c}__0" for c in coordinates]
    for k in range(1, harmonics + 1):
        names += [f"{c}__c{k}" for c in coordinates]
        names += [f"{c}__s{k}" for c in coordinates]
    return names


@dataclass
class Signal:
    """A real trigonometric polynomial a[0] + sum_k a[k] cos k theta + b[k] sin k theta.

    ``a`` and ``b`` are lists of SymPy expressions of equal length D + 1; ``b[0]`` is 0.
    """

    a: list
    b: list

    @property
    def degree(self) -> int:
        return len(self.a) - 1

    @classmethod
    def constant(cls, value):
        return cls([sp.sympify(value)], [sp.S.Zero])

    @classmethod
    def harmonic(cls, k, cos_coeff=sp.S.One, sin_coeff=sp.S.Zero):
        a = [sp.S.Zero] * (k + 1)
        b = [sp.S.Zero] * (k + 1)
        if k == 0:
            a[0] = cos_coeff
        else:
            a[k], b[k] = cos_coeff, sin_coeff
        return cls(a, b)

    def coefficient(self, k):
        """(cos, sin) coefficient of harmonic k (zero beyond the degree)."""
        if k > self.degree:
            return sp.S.Zero, sp.S.Zero
        return self.a[k], self.b[k]

    def scaled(self, c):
        return Signal([c * x for x in self.a], [c * x for x in self.b])

    def plus(self, other):
        n = max(len(self.a), len(other.a))
        pad = lambda v: v + [sp.S.Zero] * (n - len(v))  # noqa: E731
        a1, b1, a2, b2 = pad(self.a), pad(self.b), pad(other.a), pad(other.b)
        return Signal([x + y for x, y in zip(a1, a2)], [x + y for x, y in zip(b1, b2)])


def _is_zero(x):
    return x is sp.S.Zero or (not isinstance(x, sp.Basic) and x == 0)


def convolve(A: Signal, B: Signal) -> Signal:
    """Exact product of two trigonometric polynomials (product-to-sum identities).

    Each product of coefficients is formed once with its factor 1/2; the sum per harmonic is
    then the canonical ``Add``: the same expression as 1/2 times the sum of the products
    (halving is exact), without distributing 1/2 over every term a second time."""
    DA, DB = A.degree, B.degree
    D = DA + DB
    ca = [[] for _ in range(D + 1)]
    cb = [[] for _ in range(D + 1)]
    half = HALF
    for j in range(DA + 1):
        aj, bj = A.a[j], A.b[j]
        za, zb = _is_zero(aj), _is_zero(bj)
        if za and zb:
            continue
        for l in range(DB + 1):
            al, bl = B.a[l], B.b[l]
            zal, zbl = _is_zero(al), _is_zero(bl)
            if zal and zbl:
                continue
            # halves of aj al, bj bl, aj bl and bj al (None where zero)
            aa = None if za or zal else sp.Mul(half, aj, al)
            bb = None if zb or zbl else sp.Mul(half, bj, bl)
            ab = None if za or zbl else sp.Mul(half, aj, bl)
            ba = None if zb or zal else sp.Mul(half, bj, al)
            s = j + l
            _put(ca[s], aa, bb, True)
            if s > 0:
                _put(cb[s], ab, ba)
            d = j - l
            if d >= 0:
                _put(ca[d], aa, bb)
                if d > 0:
                    _put(cb[d], ba, ab, True)
            else:
                _put(ca[-d], aa, bb)
                _put(cb[-d], ab, ba, True)
    a = [sp.Add(*t) if t else sp.S.Zero for t in ca]
    b = [sp.Add(*t) if t else sp.S.Zero for t in cb]
    b[0] = sp.S.Zero
    return Signal(a, b)


def _put(terms, first, second, subtract=False):
    """Append ``first`` and ``second`` (or its negative), skipping the zero ones (None)."""
    if first is not None:
        terms.append(first)
    if second is not None:
        terms.append(-second if subtract else second)


@dataclass
class Projector:
    """Builds the projection DAG: a list of named intermediates and signals of expressions.

    Parameters
    ----------
    eom : EquationsOfMotion
    harmonics : int
        H, the number of harmonics of the ansatz.
    subharmonic : int
        v; the base frequency of the ansatz is w / v.
    """

    eom: EquationsOfMotion
    harmonics: int
    subharmonic: int = 1
    assignments: list = field(default_factory=list)
    _memo: dict = field(default_factory=dict)
    _counter: int = 0

    def __post_init__(self):
        s = self.eom.symbols
        H, v = self.harmonics, self.subharmonic
        self.unknowns = tuple(sp.Symbol(n, real=True) for n in unknown_names(self.eom.model.coordinates, H))
        n = len(s.q)
        self.state = set(s.q) | set(s.qd)
        self.t, self.w = s.t, s.w
        self.base = s.w / v  # base angular frequency of the ansatz, rad/s
        self.q_signals = []
        self.qd_signals = []
        self.qdd_signals = []
        for i in range(n):
            a = [self.unknowns[i]] + [self.unknowns[n * (2 * k - 1) + i] for k in range(1, H + 1)]
            b = [sp.S.Zero] + [self.unknowns[n * 2 * k + i] for k in range(1, H + 1)]
            self.q_signals.append(Signal(a, b))
            # d/dt = (w/v) d/dtheta: (a cos + b sin)' = k (b cos - a sin)
            self.qd_signals.append(Signal(
                [sp.S.Zero] + [k * self.base * b[k] for k in range(1, H + 1)],
                [sp.S.Zero] + [-k * self.base * a[k] for k in range(1, H + 1)]))
            self.qdd_signals.append(Signal(
                [sp.S.Zero] + [-(k * self.base) ** 2 * a[k] for k in range(1, H + 1)],
                [sp.S.Zero] + [-(k * self.base) ** 2 * b[k] for k in range(1, H + 1)]))
        self._leaf = {qi: sig for qi, sig in zip(s.q, self.q_signals)}
        self._leaf.update({qi: sig for qi, sig in zip(s.qd, self.qd_signals)})

    # -------------------------------------------------------------- intermediates
    def _name(self, prefix="_s"):
        name = f"{prefix}{self._counter}"
        self._counter += 1
        return sp.Symbol(name, real=True)

    def define(self, expr, prefix="_s"):
        """Name ``expr`` as an intermediate unless it is an atom or a monomial."""
        if expr.is_Atom or (expr.is_Mul and all(f.is_Atom or f.is_Pow and f.base.is_Atom for f in expr.args)):
            return expr
        sym = self._name(prefix)
        self.assignments.append((sym, expr))
        return sym

    def _materialize(self, sig):
        return Signal([self.define(x) for x in sig.a], [self.define(x) for x in sig.b])

    # -------------------------------------------------------------- signals
    def signal(self, expr) -> Signal:
        """Signal (exact trigonometric polynomial) of an expression in q, q', t."""
        expr = sp.sympify(expr)
        key = expr
        if key in self._memo:
            return self._memo[key]
        sig = self._signal(expr)
        self._memo[key] = sig
        return sig

    def _depends(self, expr):
        fs = expr.free_symbols
        return bool(fs & self.state) or self.t in fs

    def _signal(self, expr):
        if not self._depends(expr):
            return Signal.constant(expr)
        if expr in self._leaf:
            return self._leaf[expr]
        if expr.is_Add:
            terms = sorted(expr.args, key=sp.default_sort_key)
            out = self.signal(terms[0])
            for term in terms[1:]:
                out = out.plus(self.signal(term))
            return out
        if expr.is_Mul:
            scalar = [f for f in expr.args if not self._depends(f)]
            factors = sorted((f for f in expr.args if self._depends(f)), key=sp.default_sort_key)
            out = self.signal(factors[0])
            for f in factors[1:]:
                out = self.product(out, self.signal(f))
            return out.scaled(sp.Mul(*scalar)) if scalar else out
        if expr.is_Pow:
            base, e = expr.args
            if self._depends(e):
                raise GenerationError(
                    f"term {expr} has a state- or time-dependent exponent and no closed-form projection; use method='aft'"
                )
            if not (e.is_Integer and e > 0):
                raise GenerationError(
                    f"term {expr} is not a polynomial (exponent {e}) and has no closed-form projection; use method='aft'"
                )
            return self.power(self.signal(base), int(e))
        if isinstance(expr, (sp.cos, sp.sin)) and not (expr.args[0].free_symbols & self.state):
            return self._forcing(expr)
        if isinstance(expr, NON_POLYNOMIAL_FUNCTIONS) or expr.is_Function or isinstance(expr, sp.Piecewise):
            raise GenerationError(
                f"term {expr} is not polynomial in the state and has no closed-form projection; use method='aft'"
            )
        raise GenerationError(f"term {expr} has no closed-form projection; use method='aft'")

    def _forcing(self, expr):
        arg = sp.expand(expr.args[0])
        coeff = arg.coeff(self.t)
        phase = sp.simplify(arg - coeff * self.t)
        ratio = sp.nsimplify(sp.simplify(coeff / self.w))
        k = ratio * self.subharmonic
        if not ratio.is_Rational or not k.is_Integer:
            raise GenerationError(
                f"forcing {expr} has frequency {ratio} w, which is not a multiple of w/{self.subharmonic}; "
                f"use a subharmonic order v with {ratio}*v an integer"
            )
        k = int(k)
        sign = 1
        if k < 0:
            k, sign = -k, -1
        if k > self.harmonics:
            raise GenerationError(
                f"forcing {expr} acts on harmonic {k} of the ansatz, above H = {self.harmonics}; raise the harmonics"
            )
        # cos(k th + phi) = cos(phi) cos(k th) - sin(phi) sin(k th)
        # sin(k th + phi) = sin(phi) cos(k th) + cos(phi) sin(k th)
        if isinstance(expr, sp.cos):
            return Signal.harmonic(k, sp.cos(phase), -sign * sp.sin(phase))
        return Signal.harmonic(k, sp.sin(phase), sign * sp.cos(phase))

    def product(self, A, B):
        out = convolve(self._materialize(A), self._materialize(B))
        return self._materialize(out)

    def power(self, A, e):
        A = self._materialize(A)
        result = None
        square = A
        while e:
            if e & 1:
                result = square if result is None else self.product(result, square)
            e >>= 1
            if e:
                square = self.product(square, square)
        return result


@dataclass
class HarmonicExpressions:
    """The projected system: intermediates and output expressions.

    Attributes
    ----------
    unknowns : tuple of Symbol, length N = n (2H + 1)
    assignments : list of (Symbol, Expr), in dependency order
    residual : list of N Expr
    jacobian_q : dict (row, col) -> Expr, the nonzero entries of dR/dQ
    jacobian_w : list of N Expr, dR/dw
    jacobian_p : dict (row, parameter index) -> Expr, the nonzero entries of dR/dp
    velocity_jacobian : dict (row, col) -> Expr, projection of df/dq' times the basis
        (the first-order matrix of Hill's quadratic eigenvalue problem)
    """

    unknowns: tuple
    assignments: list
    residual: list
    jacobian_q: dict
    jacobian_w: list
    jacobian_p: dict
    velocity_jacobian: dict


def _block_index(n, k, kind, i):
    """Index of DOF i, harmonic k, kind '0' | 'c' | 's' in the layout."""
    if k == 0:
        return i
    return n * (2 * k - 1) + i if kind == "c" else n * 2 * k + i


def _forward_tangent(assignments, outputs, var, proj):
    """d outputs / d var through the intermediates (forward mode). Returns list of Expr."""
    tangent = {}
    for sym, rhs in list(assignments):
        d = sp.diff(rhs, var)
        for u in rhs.free_symbols:
            tu = tangent.get(u)
            if tu is not None:
                d += sp.diff(rhs, u) * tu
        if d != 0:
            tangent[sym] = proj.define(d, prefix="_d")
    out = []
    for expr in outputs:
        d = sp.diff(expr, var)
        for u in expr.free_symbols:
            tu = tangent.get(u)
            if tu is not None:
                d += sp.diff(expr, u) * tu
        out.append(d)
    return out


def degrees(eom):
    """(total degree of f in q and q', or None if not polynomial; largest forcing ratio r)."""
    s = eom.symbols
    state = list(s.q) + list(s.qd)
    dummy = sp.Symbol("_forcing")
    ratios = [sp.S.Zero]
    degree = 0
    for fi in eom.force:
        for node in sp.preorder_traversal(fi):
            if isinstance(node, (sp.sin, sp.cos)) and s.t in node.free_symbols:
                k = sp.expand(sp.expand(node.args[0]).coeff(s.t) / s.w)
                # a declared frequency ratio r (cos(r w t)) is the second tone: w's own ratio is k at r = 0
                ratios.append(abs(k.subs({x: 0 for x in k.free_symbols})))
        g = fi.replace(lambda e: isinstance(e, (sp.sin, sp.cos)) and s.t in e.free_symbols, lambda e: dummy)
        if not g.is_polynomial(*state):
            degree = None
        elif degree is not None and g != 0:
            degree = max(degree, sp.Poly(g, *state).total_degree())
    return degree, float(max(ratios))


#: Refuse generation when (state degree x H x n)^2 exceeds this: about a minute of SymPy
#: work and a multi-megabyte module (measured: degree 9, H = 10, n = 1 takes ~9 s at 8100).
MAX_GENERATION_SIZE = 40000


def project(eom: EquationsOfMotion, harmonics: int, subharmonic: int = 1,
            forward_mode: bool = False) -> HarmonicExpressions:
    """Project ``eom`` on the harmonic ansatz; return the residual and all its Jacobians.

    ``forward_mode``: dR/dw and dR/dp by one forward-mode pass per seed through the
    intermediates (:class:`qvsym.codegen.tangents.Tangents`, several times faster on large
    models); the default takes ``sympy.diff`` of every intermediate, the text of the committed
    first-order modules. Both are exact; their expressions differ in form only."""
    if harmonics < 1:
        raise GenerationError(f"harmonics must be at least 1, got {harmonics}")
    if subharmonic < 1:
        raise GenerationError(f"subharmonic order must be at least 1, got {subharmonic}")
    s = eom.symbols
    n, H = len(s.q), harmonics
    N = n * (2 * H + 1)
    degree, _ = degrees(eom)
    if degree is not None and (degree * H * n) ** 2 > MAX_GENERATION_SIZE:
        raise GenerationError(
            f"state degree {degree} with H = {H} and {n} DOF would generate an oversized module "
            f"(size measure {(degree * H * n) ** 2} > {MAX_GENERATION_SIZE}); lower H or use method='aft'"
        )
    proj = Projector(eom, H, subharmonic)
    # Residual: signal of M q'' + f, truncated at H.
    eq_signals = []
    for i in range(n):
        sig = proj.signal(eom.force[i])
        for j in range(n):
            if eom.mass[i, j] != 0:
                sig = sig.plus(proj.qdd_signals[j].scaled(eom.mass[i, j]))
        eq_signals.append(sig)
    residual = [sp.S.Zero] * N
    for i, sig in enumerate(eq_signals):
        for k in range(H + 1):
            a, b = sig.coefficient(k)
            residual[_block_index(n, k, "c", i)] = a
            if k:
                residual[_block_index(n, k, "s", i)] = b

    # dR/dQ from the signals of df_i/dq_j and df_i/dq'_j times the basis functions.
    base = proj.base
    jac_q, vel_jac = {}, {}
    for i in range(n):
        for j in range(n):
            dq = proj._materialize(proj.signal(sp.diff(eom.force[i], s.q[j])))
            dqd = proj._materialize(proj.signal(sp.diff(eom.force[i], s.qd[j])))
            mij = eom.mass[i, j]
            for l in range(H + 1):
                kinds = ("c",) if l == 0 else ("c", "s")
                for kind in kinds:
                    col = _block_index(n, l, kind, j)
                    if kind == "c":
                        phi = Signal.harmonic(l)
                        dphi = Signal.harmonic(l, sp.S.Zero, -l * base) if l else None  # -l w/v sin
                    else:
                        phi = Signal.harmonic(l, sp.S.Zero, sp.S.One)
                        dphi = Signal.harmonic(l, l * base, sp.S.Zero)  # l w/v cos
                    g = convolve(dq, phi)
                    hv = convolve(dqd, phi)
                    h = convolve(dqd, dphi) if dphi is not None else None
                    for k in range(H + 1):
                        for rkind in (("c",) if k == 0 else ("c", "s")):
                            row = _block_index(n, k, rkind, i)
                            pick = 0 if rkind == "c" else 1
                            val = g.coefficient(k)[pick]
                            if h is not None:
                                val += h.coefficient(k)[pick]
                            if mij != 0 and k == l and rkind == kind:
                                val += -mij * (l * base) ** 2
                            if val != 0:
                                jac_q[(row, col)] = val
                            vval = hv.coefficient(k)[pick]
                            if vval != 0:
                                vel_jac[(row, col)] = vval

    primal = list(proj.assignments)  # tangents are taken through these only
    if forward_mode:
        tangents = Tangents(primal, define=lambda expr: proj.define(expr, prefix="_d"))

        def tangent(var):
            return tangents.derivative(residual, {var: sp.S.One})
    else:
        def tangent(var):
            return _forward_tangent(primal, residual, var, proj)
    jac_w = tangent(s.w)
    jac_p = {}
    for pi, psym in enumerate(s.params):
        col = tangent(psym)
        for row, val in enumerate(col):
            if val != 0:
                jac_p[(row, pi)] = val
    return HarmonicExpressions(proj.unknowns, proj.assignments, residual, jac_q, jac_w, jac_p, vel_jac)


@dataclass
class ResponseExpressions:
    """Harmonics of the outputs and inputs of a model on the harmonic ansatz.

    Attributes
    ----------
    unknowns : tuple of Symbol, length N = n (2H + 1)
    assignments : list of (Symbol, Expr), in dependency order
    outputs : list of lists of Expr, shape (n_outputs, 2H + 1)
        Per output, the coefficients [O0, Oc1, Os1, ..., OcH, OsH] of its signal: the exact
        Fourier coefficients k = 0..H of the output evaluated on the ansatz (its harmonics
        above H are not kept), in the scaling of the unknowns (O0 the mean, Oc_k and Os_k the
        cosine and sine amplitudes).
    inputs : list of lists of Expr, shape (n_inputs, 2H + 1)
        The same for the prescribed inputs (functions of w and the parameters only).
    """

    unknowns: tuple
    assignments: list
    outputs: list
    inputs: list


def output_degree(eom):
    """Total degree of the outputs in q and q' (None if one is not polynomial; 0 if none)."""
    s = eom.symbols
    state = list(s.q) + list(s.qd)
    dummy = sp.Symbol("_forcing")
    degree = 0
    for O in eom.outputs:
        g = O.replace(lambda e: isinstance(e, (sp.sin, sp.cos)) and s.t in e.free_symbols, lambda e: dummy)
        if not g.is_polynomial(*state):
            return None
        if g != 0:
            degree = max(degree, sp.Poly(g, *state).total_degree())
    return degree


def _coefficients(sig, H):
    out = []
    for k in range(H + 1):
        a, b = sig.coefficient(k)
        out += [a] if k == 0 else [a, b]
    return out


def project_responses(eom: EquationsOfMotion, harmonics: int, subharmonic: int = 1) -> ResponseExpressions:
    """Harmonics k = 0..H of every output and input of ``eom`` on the ansatz (exact for
    polynomial outputs; a term with no closed form raises GenerationError naming AFT)."""
    s = eom.symbols
    n, H = len(s.q), harmonics
    degree = output_degree(eom)
    if degree is not None and (degree * H * n) ** 2 > MAX_GENERATION_SIZE:
        raise GenerationError(
            f"outputs of degree {degree} with H = {H} and {n} DOF would generate an oversized module "
            f"(size measure {(degree * H * n) ** 2} > {MAX_GENERATION_SIZE}); lower H or use method='aft'"
        )
    proj = Projector(eom, H, subharmonic)
    outputs = [_coefficients(proj.signal(O), H) for O in eom.outputs]
    inputs = [_coefficients(proj.signal(Y), H) for Y in eom.inputs]
    return ResponseExpressions(proj.unknowns, proj.assignments, outputs, inputs)
