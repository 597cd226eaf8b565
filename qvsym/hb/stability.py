"""Stability of harmonic-balance solutions: Floquet multipliers by Hill's method, and an
independent monodromy-matrix check by time integration of the variational equations.

Hill's method. A perturbation e^(s t) p(theta) of the periodic solution q(theta),
theta = w t / v, with p expanded on the same 2H + 1 basis functions, satisfies the
quadratic eigenproblem::

    (Lambda2 s^2 + Lambda1 s + J_Q) p = 0,
    Lambda2 = blockdiag(M),  Lambda1 = D + 2 (w / v) blockdiag(M) nabla,

where J_Q = dR/dQ is the harmonic-balance Jacobian, D the Galerkin projection of df/dq'
(``HarmonicSystem.velocity_jacobian``) and nabla the d/dtheta matrix on the coefficients.
Of its 2N eigenvalues s, 2n are Floquet exponents (the others are copies shifted by
i k w / v, inaccurate because of the truncation); they are picked by the
eigenvector-symmetry criterion (the copies have eigenvectors whose harmonic content is
centred on k != 0), and the multipliers are exp(s T), T = 2 pi v / w.

Monodromy. The state [q, q'] and its fundamental matrix are integrated over one period
T from the harmonic-balance orbit (optionally refined by shooting into the exact periodic
orbit); the eigenvalues of the fundamental matrix at T are the multipliers. The integration
runs in compiled code (:mod:`qvsym.hb.monodromy`: fixed-step 8th-order Runge-Kutta, step
count doubled until two counts agree), or with scipy's DOP853 and a Python right-hand side
(``method="scipy"``, the reference, and the path of models the compiled one cannot serve).
"""

from __future__ import annotations

import functools

import numpy as np

from qvsym.hb.monodromy import Monodromy, NotCompiled, monodromy_many, orbit_monodromy, scipy_monodromy

__all__ = ["hill_matrices", "hill_exponents", "hill_multipliers", "monodromy", "Monodromy", "is_stable",
           "liouville_log_product", "floquet_multipliers", "floquet_multipliers_batch", "STABILITY_TOLERANCE",
           "UNCHECKED"]

# |mu| above 1 + this is unstable (multipliers of a converged HB solution carry round-off).
STABILITY_TOLERANCE = 1e-9
# two Hill candidates whose multipliers agree to this (relative) are one Floquet family
DUPLICATE_TOLERANCE = 1e-4
# Hill multipliers are trusted when sum log|mu| matches Liouville's formula to this
LIOUVILLE_TOLERANCE = 1e-3
#: the method label of Hill multipliers that fail Liouville's check and that no monodromy confirmed
UNCHECKED = "hill-unchecked"


@functools.lru_cache(maxsize=64)
def _derivative_matrix(harmonics, n):
    """d/dtheta on the coefficient vector Q (N, N) (layout of docs/design.md section 4)."""
    d = np.zeros((2 * harmonics + 1, 2 * harmonics + 1))
    for k in range(1, harmonics + 1):
        d[2 * k - 1, 2 * k] = k   # new cos-coefficient = k * sin-coefficient
        d[2 * k, 2 * k - 1] = -k  # new sin-coefficient = -k * cos-coefficient
    return np.kron(d, np.eye(n))


def hill_matrices(system, Q, omega, params=None, J_Q=None):
    """The matrices (Lambda2, Lambda1, J_Q) of Hill's quadratic eigenproblem, each (N, N).

    Parameters
    ----------
    system : HarmonicSystem
    Q : ndarray, shape (N,)
        Harmonic coefficients of a solution (units of the coordinates).
    omega : float
        Excitation frequency w (rad/s).
    params : ndarray, shape (P,), optional
        Parameter values overriding the system's.
    J_Q : ndarray, shape (N, N), optional
        dR/dQ at (Q, omega) if already computed.
    """
    layout = system.layout
    H, v = layout.harmonics, layout.subharmonic
    Q = np.asarray(Q, dtype=float)
    if J_Q is None:
        J_Q = system.jacobian(Q, omega, params)[0]
    D = np.asarray(system.velocity_jacobian(Q, omega, params), dtype=float)
    M = np.atleast_2d(np.asarray(system.mass(params), dtype=float))
    L2 = np.kron(np.eye(2 * H + 1), M)
    L1 = D + 2.0 * (float(omega) / v) * np.kron(_derivative_matrix(H, 1), M)
    return L2, L1, np.asarray(J_Q, dtype=float)


def _centroids(vectors, harmonics, n):
    """Harmonic centroid of each eigenvector in the complex-exponential basis, (2N,).

    Coefficient of e^(+i k theta): (c - i s) / 2, of e^(-i k theta): (c + i s) / 2."""
    p = vectors.reshape(2 * harmonics + 1, n, -1)
    c, s = p[1::2], p[2::2]  # (H, n, 2N)
    plus = np.sum(np.abs(c - 1j * s) ** 2, axis=1) / 4  # (H, 2N)
    minus = np.sum(np.abs(c + 1j * s) ** 2, axis=1) / 4
    k = np.arange(1, harmonics + 1)[:, None]
    total = np.sum(np.abs(p[0]) ** 2, axis=0) + plus.sum(axis=0) + minus.sum(axis=0)
    return np.sum(k * (plus - minus), axis=0) / np.maximum(total, 1e-300)


def hill_exponents(system, Q, omega, params=None, J_Q=None, select="symmetry"):
    """Floquet exponents s (1/s) of a harmonic-balance solution by Hill's method.

    Parameters
    ----------
    system, Q, omega, params, J_Q
        As :func:`hill_matrices`.
    select : {"symmetry", "imaginary"}
        Which 2n of the 2N eigenvalues are kept: those whose eigenvectors are centred on
        the harmonic k = 0 (default; after Lazarus & Thomas 2010, ties broken by |Im s|),
        or those with the smallest |Im s|. Shifted copies of an exponent
        already kept are skipped in both cases.

    Returns
    -------
    ndarray, shape (2n,), complex
    """
    if select not in ("symmetry", "imaginary"):
        from qvsym.errors import InputError

        raise InputError(f"unknown eigenvalue selection {select!r}: use 'symmetry' or 'imaginary'")
    L2, L1, J = hill_matrices(system, Q, omega, params, J_Q)
    A = _first_order(L2, L1, J, system.layout.n_dof, system.layout.harmonics)
    if select == "imaginary":
        return _select(np.linalg.eigvals(A), None, system.layout, float(omega), select)
    s, vec = np.linalg.eig(A)
    return _select(s, vec, system.layout, float(omega), select)


def _first_order(L2, L1, J, n, H):
    """The 2N x 2N first-order matrix of Hill's quadratic eigenproblem."""
    N = J.shape[0]
    L2inv = np.kron(np.eye(2 * H + 1), np.linalg.inv(L2[:n, :n]))
    A = np.zeros((2 * N, 2 * N))
    A[:N, N:] = np.eye(N)
    A[N:, :N] = -L2inv @ J
    A[N:, N:] = -L2inv @ L1
    return A


def _select(s, vec, layout, omega, select, indices=False):
    """The 2n Floquet exponents among the eigenvalues ``s`` of Hill's matrix (eigenvectors
    ``vec`` for the symmetry criterion), sorted by decreasing real part (with their indices
    into ``s`` when ``indices``)."""
    n, N = layout.n_dof, layout.size
    if select == "imaginary":
        order = np.argsort(np.abs(s.imag), kind="stable")
    else:
        # centroid of the eigenvector (a shifted copy s + i k w / v is centred on k away
        # from the true one); ties broken by a small |Im s| v / w term, which rejects the
        # low-H artefact of a DC-centred pair far off the principal strip without hurting
        # modes much faster than the excitation (|Im s| >> w, centroid 0)
        score = np.abs(_centroids(vec[:N], layout.harmonics, n)) + \
            0.01 * np.abs(s.imag) * layout.subharmonic / omega
        order = np.argsort(score, kind="stable")
    # Greedy pick in that order, skipping a candidate whose multiplier exp(s T) repeats one
    # already taken (to DUPLICATE_TOLERANCE): shifted copies s + i k w / v of one family give
    # the same multiplier. At real negative multipliers the two best candidates are
    # a + i w / 2v and its conjugate, one family: without this the multiplier comes out
    # twice. A truly double multiplier is refilled from the skipped candidates at the end,
    # so the error is bounded by the tolerance.
    T = 2.0 * np.pi * layout.subharmonic / omega
    chosen, kept_mu, skipped = [], [], []
    for j in order:
        c = s[j]
        mu = np.exp(min(c.real * T, 300.0)) * np.exp(1j * c.imag * T)
        if any(abs(mu - m) <= DUPLICATE_TOLERANCE * max(abs(m), 1e-300) for m in kept_mu):
            skipped.append(j)
            continue
        chosen.append(j)
        kept_mu.append(mu)
        if len(chosen) == 2 * n:
            break
    chosen += skipped[:2 * n - len(chosen)]
    chosen = np.array(chosen, dtype=int)
    chosen = chosen[np.argsort(-s[chosen].real, kind="stable")]
    return (s[chosen], chosen) if indices else s[chosen]


def _capped_exp(sT):
    """exp(sT) with |exp(sT)| <= e^300 (no overflow): the multipliers of exponents s times T."""
    return np.exp(np.minimum(sT.real, 300.0)) * np.exp(1j * sT.imag)


def _to_multipliers(s, subharmonic, omega):
    mu = _capped_exp(s * 2.0 * np.pi * subharmonic / float(omega))
    return mu[np.argsort(-np.abs(mu), kind="stable")]


def hill_multipliers(system, Q, omega, params=None, J_Q=None, select="symmetry"):
    """Floquet multipliers exp(s T), T = 2 pi v / w, by Hill's method; shape (2n,) complex,
    sorted by decreasing modulus."""
    return _to_multipliers(hill_exponents(system, Q, omega, params, J_Q, select), system.layout.subharmonic, omega)


def is_stable(multipliers, tolerance=STABILITY_TOLERANCE):
    """True when every multiplier lies inside the unit circle (up to ``tolerance``)."""
    return bool(np.max(np.abs(multipliers)) <= 1.0 + tolerance)


def monodromy(system, Q, omega, params=None, rtol=1e-11, atol=None, refine=False, max_refine=8, method="auto",
              full_output=False):
    """Floquet multipliers from the monodromy matrix of the time-domain equations.

    Integrates M q'' + f(q, q', t, w) = 0 and its variational equations over one period
    T = 2 pi v / w, starting on the harmonic-balance orbit at t = 0.

    Parameters
    ----------
    system : HarmonicSystem
    Q : ndarray, shape (N,)
    omega : float
        rad/s.
    params : ndarray, shape (P,), optional
    rtol, atol : float
        DOP853 tolerances of the scipy path (atol defaults to 1e-3 rtol times the state
        scale); the compiled path doubles its steps until two counts agree to
        :data:`qvsym.hb.monodromy.TOLERANCE`.
    refine : bool
        First correct the initial state by shooting (Newton on x(T) - x(0) with the
        monodromy matrix), so that the multipliers are those of the exact periodic orbit
        rather than of the truncated harmonic-balance one. Steps that do not reduce
        |x(T) - x(0)| are refused, so a poor start keeps the harmonic-balance orbit.
    method : {"auto", "compiled", "scipy"}
        "compiled": the variational equations in numba (:func:`qvsym.hb.monodromy.compiled_monodromy`,
        fixed-step 8th-order Runge-Kutta with step doubling); "scipy": scipy's DOP853 with a
        Python right-hand side (the reference); "auto" (default): compiled, or scipy where
        the compiled path is not available for the model or does not converge (the reason
        in ``note`` of the full output).
    full_output : bool
        Return a :class:`Monodromy` instead of the tuple.

    Returns
    -------
    multipliers : ndarray, shape (2n,), complex, by decreasing modulus
    Phi : ndarray, shape (2n, 2n)
        The monodromy matrix.
    x0 : ndarray, shape (2n,)
        The initial state [q(0), q'(0)] used (refined if requested).

    Raises
    ------
    ConvergenceError
        The integration failed (the orbit leaves every bound within one period: scipy's
        step size underflows, the compiled path leaves 1e6 times the orbit's size at two
        step counts or stops converging as its steps double).
    """
    from qvsym.errors import ConvergenceError, InputError

    if method not in ("auto", "compiled", "scipy"):
        raise InputError(f"unknown monodromy method {method!r}: use 'auto', 'compiled' or 'scipy'")
    note = ""
    if method != "scipy":
        try:
            out = orbit_monodromy(system, Q, omega, params, refine, max_refine)
        except NotCompiled as exc:
            if method == "compiled":
                raise ConvergenceError(f"compiled monodromy at w = {float(omega):g} rad/s: {exc}") from None
            note = str(exc)
        else:
            return out if full_output else (out.multipliers, out.matrix, out.x0)
    out = scipy_monodromy(system, Q, omega, params, rtol, atol, refine, max_refine, note)
    return out if full_output else (out.multipliers, out.matrix, out.x0)


def liouville_log_product(system, Q, omega, params=None):
    """log of the product of all Floquet multipliers by Liouville's formula:
    log det Phi(T) = -int_0^T tr(M^-1 df/dq'(t)) dt = -T tr(M^-1 D_00), with D_00 the
    constant-constant block of ``velocity_jacobian`` (the period mean of df/dq'), exact
    in closed form. Returns a float.
    """
    layout = system.layout
    n = layout.n_dof
    D = np.asarray(system.velocity_jacobian(Q, omega, params), dtype=float)
    Minv = np.linalg.inv(np.atleast_2d(np.asarray(system.mass(params), dtype=float)))
    T = 2 * np.pi * layout.subharmonic / float(omega)
    return -float(np.trace(Minv @ D[:n, :n])) * T


def floquet_multipliers(system, Q, omega, params=None, J_Q=None, check=True):
    """Floquet multipliers by Hill's method, checked against Liouville's formula.

    When the selected Hill multipliers do not multiply to exp(-int tr(M^-1 C) dt) (to
    LIOUVILLE_TOLERANCE in the log), the selection is not trustworthy (low H, strongly
    nonlinear orbits): the smallest-|Im s| selection is tried, then the monodromy matrix
    of the harmonic-balance orbit (:func:`monodromy`: compiled, or scipy's DOP853 where the
    compiled path cannot serve). When that integration fails, or ``check`` is
    False (no monodromy: a branch that ran away), Hill's answer is returned labelled
    "hill-unchecked": it failed Liouville's check and nothing confirmed it.

    Returns
    -------
    multipliers : ndarray, shape (2n,), complex
    method : str
        "hill", "hill-imaginary", "monodromy" (the compiled integration), "monodromy-scipy"
        (scipy's DOP853: the compiled path is not available for the model or did not converge)
        or "hill-unchecked".
    """
    mu, how = _hill_checked(system, Q, omega, params, J_Q)
    if how is not None:
        return mu, how
    if not check:
        return mu, UNCHECKED
    try:
        out = monodromy(system, Q, omega, params, rtol=1e-10, full_output=True)
    except Exception:  # fallback: the orbit cannot be integrated; Hill's answer, labelled unchecked (counted)
        return mu, UNCHECKED
    return out.multipliers, _label(out)


def _label(out):
    return "monodromy" if out.method == "compiled" else "monodromy-scipy"


def _hill_checked(system, Q, omega, params, J_Q):
    """(multipliers, "hill" or "hill-imaginary") of the first Hill selection that passes
    Liouville's check, or (the symmetry selection's multipliers, None)."""
    target = liouville_log_product(system, Q, omega, params)
    scale = max(1.0, abs(target))
    first = None
    for select in ("symmetry", "imaginary"):
        mu = hill_multipliers(system, Q, omega, params, J_Q, select)
        first = mu if first is None else first
        with np.errstate(divide="ignore"):
            got = float(np.sum(np.log(np.abs(mu))))
        if np.isfinite(got) and abs(got - target) <= LIOUVILLE_TOLERANCE * scale:
            return mu, ("hill" if select == "symmetry" else "hill-imaginary")
        if not np.isfinite(got) and np.isfinite(target) and target < -600:
            return mu, "hill"  # all multipliers underflow together: tiny, stable
    return first, None


#: points between full eigenvalue computations when the exponents are followed along a branch
TRACK_SYNC = 32
#: a followed exponent whose eigenvector centroid exceeds this is handed back to the full selection
TRACK_CENTROID = 0.5
#: a followed multiplier whose conjugate is not in its set to this (relative) is handed back too
CONJUGATE_TOLERANCE = 1e-8


def floquet_multipliers_batch(system, Q, omega, params, J_Q, track=True, branches=None, check=True, progress=False):
    """:func:`floquet_multipliers` at M points at once, the points being consecutive points
    of a branch (for ``track``) or any points.

    Hill's matrices of all points are built together. With ``track=False`` all of them go
    through one stacked eigenvalue call and the selection of :func:`hill_exponents`. With
    ``track`` (default) the full eigenproblem is solved only every :data:`TRACK_SYNC`
    points; in between, each selected exponent is followed by Newton's method on Hill's
    quadratic eigenproblem (:func:`qvsym.hb.exponent_tracking.track_exponents`), which converges to the
    same eigenvalue of the same matrix. A segment whose followed exponents do not reproduce
    the full selection at its end, or leave the principal strip (eigenvector centroid above
    :data:`TRACK_CENTROID`), or fail to converge, is recomputed by the full path. Every point
    then gets the Liouville check, and where it fails the |Im s| selection point by point,
    then the monodromy matrices of the points that still fail, all in one compiled call
    (:func:`qvsym.hb.monodromy.monodromy_many`). The multipliers equal
    :func:`floquet_multipliers` to round-off.

    Parameters
    ----------
    system : HarmonicSystem
    Q : ndarray, shape (N, M)
    omega : ndarray, shape (M,)
        rad/s.
    params : ndarray, shape (P, M)
    J_Q : ndarray, shape (M, N, N)
        dR/dQ at each point.
    track : bool
        Follow the exponents between full solutions (consecutive branch points only).
    branches : sequence of int, optional
        Indices where a new branch starts (several branches in one call, as a family of
        curves; exponents are never followed across them). Default: one branch.
    check : bool
        Run the monodromy fallback where Liouville's check fails (see
        :func:`floquet_multipliers`).
    progress : bool
        A progress bar (tqdm, stderr) over the points of the fallbacks (a monodromy
        integration on the scipy path takes up to about a second a point).

    Returns
    -------
    multipliers : ndarray, shape (M, 2n), complex
    methods : list of str
        "hill", "hill-imaginary", "monodromy", "monodromy-scipy" or "hill-unchecked" per point
        (as :func:`floquet_multipliers`).
    """
    layout = system.layout
    n, H, v = layout.n_dof, layout.harmonics, layout.subharmonic
    Q = np.asarray(Q, dtype=float)
    omega = np.asarray(omega, dtype=float)
    params = np.asarray(params, dtype=float)
    J_Q = np.asarray(J_Q, dtype=float)
    count, N, K = Q.shape[1], Q.shape[0], 2 * H + 1
    if count == 0:
        return np.zeros((0, 2 * n), dtype=complex), []
    D = np.moveaxis(np.asarray(system.velocity_jacobian(Q, omega, params), dtype=float), -1, 0)  # (M, N, N)
    Minv = np.linalg.inv(np.moveaxis(np.asarray(system.mass(params), dtype=float).reshape(n, n, count), -1, 0))

    def blockwise(X):  # (I_K kron M^-1) X for each point, X (M, N, N)
        return np.einsum("kij,kbjc->kbic", Minv, X.reshape(count, K, n, N)).reshape(count, N, N)

    # Hill's matrix A = [[0, I], [-B0, -B1]] with B0 = Lambda2^-1 J_Q, B1 = Lambda2^-1 Lambda1;
    # (I kron M^-1)(nabla kron M) = nabla kron I: the gyroscopic part needs no inverse
    B0 = blockwise(J_Q)
    B1 = blockwise(D) + 2.0 * (omega / v)[:, None, None] * np.kron(_derivative_matrix(H, 1), np.eye(n))[None]
    T = 2.0 * np.pi * v / omega
    target = -np.einsum("kij,kji->k", Minv, D[:, :n, :n]) * T
    exps = np.full((count, 2 * n), np.nan + 0j)
    tracker = _tracker() if track and count > 2 else None
    if tracker is None:
        exps[:] = _full_exponents(B0, B1, layout, omega, np.arange(count))[0]
    else:
        starts = np.unique(np.concatenate([[0], np.asarray([] if branches is None else branches, dtype=int)]))
        _tracked_exponents(tracker, B0, B1, layout, omega, exps, starts)
    sT = exps * T[:, None]
    mu = _capped_exp(sT)
    mu = np.take_along_axis(mu, np.argsort(-np.abs(mu), axis=1, kind="stable"), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        got = np.sum(np.log(np.abs(mu)), axis=1)
    good = (np.isfinite(got) & (np.abs(got - target) <= LIOUVILLE_TOLERANCE * np.maximum(1.0, np.abs(target)))) | \
        (~np.isfinite(got) & np.isfinite(target) & (target < -600) & ~np.isnan(got))
    methods = ["hill"] * count
    redo = np.flatnonzero(~good)
    bar = None
    if progress and redo.size:
        from tqdm.auto import tqdm

        bar = tqdm(total=int(redo.size), desc="stability: Liouville check failed, monodromy" if check else
                   "stability: Liouville check failed", unit="point", leave=False)
    _fallbacks(system, Q, omega, params, B0, B1, target, mu, methods, redo, check, bar)
    if bar is not None:
        bar.close()
    return mu, methods


def _fallbacks(system, Q, omega, params, B0, B1, target, mu, methods, redo, check, bar):
    """The fallbacks of :func:`floquet_multipliers_batch` at the points ``redo`` (their
    Hill multipliers failed Liouville's check): ``mu`` and ``methods`` are updated in place."""
    layout = system.layout
    v = layout.subharmonic
    # the |Im s| selection of the points that fail, from one stacked eigenvalue call
    retry = np.linalg.eigvals(_hill_first_order(B0[redo], B1[redo])) if redo.size else None
    pending = []
    for r, k in enumerate(redo):
        cand = _to_multipliers(_select(retry[r], None, layout, float(omega[k]), "imaginary"), v, omega[k])
        with np.errstate(divide="ignore"):
            got_k = float(np.sum(np.log(np.abs(cand))))
        if np.isfinite(got_k) and abs(got_k - target[k]) <= LIOUVILLE_TOLERANCE * max(1.0, abs(target[k])):
            mu[k], methods[k] = cand, "hill-imaginary"
        elif not np.isfinite(got_k) and np.isfinite(target[k]) and target[k] < -600:
            mu[k] = cand  # all multipliers underflow together: tiny, stable ("hill")
        else:
            methods[k] = UNCHECKED
            if check:
                pending.append(k)
                continue
        if bar is not None:
            bar.update(1)
    if pending:  # the monodromy matrices of all of them in one compiled call
        for k, out in zip(pending, monodromy_many(system, Q[:, pending], omega[pending], params[:, pending])):
            if out is not None:
                mu[k], methods[k] = out.multipliers, _label(out)
        if bar is not None:
            bar.update(len(pending))


def _hill_first_order(B0, B1):
    count, N = B0.shape[:2]
    A = np.zeros((count, 2 * N, 2 * N))
    A[:, :N, N:] = np.eye(N)
    A[:, N:, :N] = -B0
    A[:, N:, N:] = -B1
    return A


def _full_exponents(B0, B1, layout, omega, which):
    """Selected exponents (len(which), 2n) at the points ``which`` by one stacked eigenvalue
    call and the symmetry selection, with their eigenvectors (len(which), 2n, N)."""
    n, N = layout.n_dof, layout.size
    which = np.asarray(which, dtype=int)
    exps = np.empty((len(which), 2 * n), dtype=complex)
    vecs = np.empty((len(which), 2 * n, N), dtype=complex)
    if len(which) == 0:
        return exps, vecs
    s, vec = np.linalg.eig(_hill_first_order(B0[which], B1[which]))
    idx = _select_many(s, vec[:, :N], layout, omega[which])
    for r, k in enumerate(which):
        if idx[r, 0] < 0:  # the greedy pick skips a duplicate here: the per-point selection
            idx[r] = _select(s[r], vec[r], layout, float(omega[k]), "symmetry", indices=True)[1]
        exps[r] = s[r, idx[r]]
        vecs[r] = vec[r][:N, idx[r]].T
    return exps, vecs


def _select_many(s, vec, layout, omega):
    """Indices (M, 2n) into the eigenvalues ``s`` (M, 2N) of the symmetry selection of
    :func:`_select` for M eigenproblems at once (``vec``: the first N rows of the
    eigenvectors); rows of -1 where the greedy pick has to skip a duplicate."""
    n, H, v = layout.n_dof, layout.harmonics, layout.subharmonic
    count, twoN = s.shape
    p = vec.reshape(count, 2 * H + 1, n, twoN)
    c, sn = p[:, 1::2], p[:, 2::2]
    plus = np.sum(np.abs(c - 1j * sn) ** 2, axis=2) / 4              # (M, H, 2N)
    minus = np.sum(np.abs(c + 1j * sn) ** 2, axis=2) / 4
    k = np.arange(1, H + 1)[None, :, None]
    total = np.sum(np.abs(p[:, 0]) ** 2, axis=1) + plus.sum(axis=1) + minus.sum(axis=1)
    centroid = np.sum(k * (plus - minus), axis=1) / np.maximum(total, 1e-300)
    score = np.abs(centroid) + 0.01 * np.abs(s.imag) * v / omega[:, None]
    order = np.argsort(score, axis=1, kind="stable")[:, :2 * n]
    cand = np.take_along_axis(s, order, axis=1)                        # (M, 2n) in pick order
    T = (2.0 * np.pi * v / omega)[:, None]
    mu = _capped_exp(cand * T)
    ok = np.ones(count, dtype=bool)
    for j in range(1, 2 * n):
        for i in range(j):
            ok &= ~(np.abs(mu[:, j] - mu[:, i]) <= DUPLICATE_TOLERANCE * np.maximum(np.abs(mu[:, i]), 1e-300))
    idx = np.take_along_axis(order, np.argsort(-cand.real, axis=1, kind="stable"), axis=1)
    idx[~ok] = -1
    return idx


def _tracker():
    try:
        from qvsym.hb.exponent_tracking import track_exponents
    except Exception:  # fallback: numba missing or broken: the full path everywhere, same result
        return None
    return track_exponents


def _partners(s):
    """partner[j] = index of an earlier exponent whose conjugate s_j is (-1 if none)."""
    partner = np.full(len(s), -1, dtype=np.int64)
    for j in range(len(s)):
        for q in range(j):
            if partner[q] < 0 and abs(s[q].imag) > 1e-8 * max(1.0, abs(s[q])) and \
                    abs(s[j] - np.conj(s[q])) <= 1e-10 * max(1.0, abs(s[q])) and q not in partner:
                partner[j] = q
                break
    return partner


def _same_multipliers(a, b, T):
    """True when the exponent sets a and b give the same multipliers (to 1e-9 relative)."""
    ma, mb = np.exp(a * T), np.exp(b * T)
    return all(np.min(np.abs(mb - x)) <= 1e-9 * max(1.0, abs(x)) for x in ma)


def _plausible_sets(s, T):
    """(K,) bool: the multipliers exp(s T) of each row of followed exponents ``s`` (K, E),
    T (K,) s, form a set the full selection could return: closed under conjugation (the
    system is real) and without the same multiplier twice (two exponents that followed
    shifted copies of one family onto each other)."""
    mu = _capped_exp(s * T[:, None])
    size = np.maximum(np.abs(mu), 1e-300)
    gap = np.abs(mu[:, :, None] - mu[:, None, :])                        # (K, E, E)
    twice = np.any(np.triu(gap <= DUPLICATE_TOLERANCE * size[:, :, None], 1), axis=(1, 2))
    mirror = np.min(np.abs(mu[:, :, None] - np.conj(mu)[:, None, :]), axis=2)   # (K, E)
    closed = np.all(mirror <= CONJUGATE_TOLERANCE * np.maximum(size, 1.0), axis=1)
    return closed & ~twice


def _tracked_exponents(track, B0, B1, layout, omega, exps, starts):
    """Fill ``exps`` (M, 2n): full solutions every TRACK_SYNC points of each branch (branch
    k covers points starts[k] .. starts[k+1] - 1), exponents followed in between (see
    :func:`floquet_multipliers_batch`)."""
    count = B0.shape[0]
    H, n, v = layout.harmonics, layout.n_dof, layout.subharmonic
    ends = np.concatenate([starts[1:], [count]])
    sync = np.unique(np.concatenate([np.concatenate([np.arange(a, e, TRACK_SYNC), [e - 1]])
                                     for a, e in zip(starts, ends) if e > a]))
    last = set((ends - 1).tolist())
    full, vecs = _full_exponents(B0, B1, layout, omega, sync)
    exps[sync] = full
    E = 2 * n
    out_s = np.full((count, E), np.nan + 0j)
    centroid = np.zeros((count, E))
    ok = np.zeros(count, dtype=bool)
    rate = np.ascontiguousarray(omega / v)
    need = []
    for r in range(len(sync) - 1):
        a, b = int(sync[r]), int(sync[r + 1])
        if a in last:
            continue  # the next sync point starts another branch
        k, seed_s, seed_p = a, full[r], vecs[r]
        while True:
            k = int(track(B0, B1, seed_s, np.ascontiguousarray(seed_p), _partners(seed_s), H, n, rate, k + 1, b + 1,
                          8, out_s, centroid, ok))
            if k > b:
                break
            if k == b:  # gave up at the end: the full solution there is known
                out_s[b], ok[b] = full[r + 1], True
                break
            # following gave up at k (three failures in a row): a full solution there, and on
            ek, vk = _full_exponents(B0, B1, layout, omega, [k])
            out_s[k], centroid[k], ok[k] = ek[0], 0.0, True
            seed_s, seed_p = ek[0], vk[0]
        inner = np.arange(a + 1, b)
        T = 2.0 * np.pi * v / omega
        if not ok[b] or not _same_multipliers(out_s[b], full[r + 1], T[b]):
            # the end does not match: the followed exponents left the selection somewhere in
            # between; find where by bisection (full solutions at the midpoints) and take the
            # full selection from there on
            good, off, known = a, b, {}
            while off - good > 1:
                mid = (good + off) // 2
                e_mid = _full_exponents(B0, B1, layout, omega, [mid])[0][0]
                if ok[mid] and _same_multipliers(out_s[mid], e_mid, T[mid]):
                    good = mid
                else:
                    off, known[mid] = mid, e_mid
            for m, e in known.items():   # every midpoint that disagreed lies at or after off
                exps[m] = e
            need.extend(m for m in range(off, b) if m not in known)
            inner = np.arange(a + 1, off)
        bad = ~ok[inner] | np.any(np.abs(centroid[inner]) > TRACK_CENTROID, axis=1) | \
            ~_plausible_sets(out_s[inner], T[inner])
        need.extend(inner[bad].tolist())
        exps[inner[~bad]] = out_s[inner[~bad]]
    if need:
        exps[need] = _full_exponents(B0, B1, layout, omega, need)[0]
