"""Newton with deflation and the deflated multistart: the second net, and the only net of
non-polynomial (AFT) models.

Deflation (Farrell, Birkisson and Funke, SIAM J. Sci. Comput. 37, 2015) multiplies the
residual by m(Q) = prod_r (1 / |Q - r|^2 + 1) over the solutions r already found, so that
Newton cannot converge to them again; the deflated Newton step is the plain step
dQ = -J^-1 R scaled by 1 / (1 - grad(log m) . dQ) (their eq. 3.3), so deflation costs one dot
product per iteration. Every start runs in one batched call of the closed form; the batches
run one after the other, each deflated by every solution of the batches before it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["deflated_multistart", "random_starts", "polish", "distinct_columns", "SAME_SOLUTION"]

#: two solutions closer than this (relative to max(|Q|, scale)) are one
SAME_SOLUTION = 1e-6
#: Newton converged when the correction is below this (relative to max(|Q|, scale))
NEWTON_TOLERANCE = 1e-11


def random_starts(layout, low, high, count, seed=0):
    """``count`` starting points (N, count): the first harmonic of every DOF at a random phase
    and an amplitude log-uniform in [low, high], the constant and the higher harmonics at
    random values a tenth of that (a 1 / k fall-off)."""
    rng = np.random.default_rng(seed)
    n, H = layout.n_dof, layout.harmonics
    Q = np.zeros((layout.size, count))
    amp = np.exp(rng.uniform(np.log(low), np.log(high), size=(n, count)))
    for i in range(n):
        phase = rng.uniform(0, 2 * np.pi, size=count)
        Q[layout.index(i, 1, "c")] = amp[i] * np.cos(phase)
        Q[layout.index(i, 1, "s")] = amp[i] * np.sin(phase)
        Q[layout.index(i, 0)] = 0.1 * amp[i] * rng.normal(size=count)
        for k in range(2, H + 1):
            Q[layout.index(i, k, "c")] = 0.1 * amp[i] / k * rng.normal(size=count)
            Q[layout.index(i, k, "s")] = 0.1 * amp[i] / k * rng.normal(size=count)
    return Q


def _steps(J, R):
    """Plain Newton steps -J^-1 R for J (N, N, B), R (N, B); nan columns where J is singular."""
    Jm, Rm = np.moveaxis(J, -1, 0), np.moveaxis(R, -1, 0)[..., None]
    out = np.full(Rm.shape[:-1], np.nan)
    ok = np.isfinite(Jm).all(axis=(1, 2)) & np.isfinite(Rm[..., 0]).all(axis=1)
    with np.errstate(all="ignore"):
        det_ok = np.abs(np.linalg.det(Jm[ok])) > 0 if ok.any() else np.zeros(0, dtype=bool)
    use = np.flatnonzero(ok)[det_ok]
    if use.size:
        out[use] = -np.linalg.solve(Jm[use], Rm[use])[..., 0]
    return out.T


def _deflation_factor(Q, dQ, roots):
    """1 / (1 - grad(log m) . dQ) for m = prod_r (|Q - r|^-2 + 1), columns of Q and dQ."""
    if roots.shape[1] == 0:
        return np.ones(Q.shape[1])
    diff = Q[:, :, None] - roots[:, None, :]                    # (N, B, K)
    d2 = np.maximum(np.sum(diff * diff, axis=0), 1e-300)        # (B, K)
    # d/dQ log(|Q - r|^-2 + 1) = -2 |Q - r|^-4 (Q - r) / (|Q - r|^-2 + 1)
    weight = -2.0 / (d2 * d2) / (1.0 / d2 + 1.0)                # (B, K)
    grad = np.einsum("nbk,bk->nb", diff, weight)
    with np.errstate(all="ignore"):
        return 1.0 / (1.0 - np.sum(grad * dQ, axis=0))


def polish(system, Q, omega, scale, iterations=40):
    """Plain batched Newton from the columns of Q (N, B) at ``omega``: (Q, converged (B,))."""
    Q = np.array(Q, dtype=float)
    conv = np.zeros(Q.shape[1], dtype=bool)
    for _ in range(iterations):
        idx = np.flatnonzero(~conv & np.isfinite(Q).all(axis=0))
        if idx.size == 0:
            break
        R, J, _ = system.residual_jacobian(Q[:, idx], omega)
        dQ = _steps(np.asarray(J, dtype=float), np.asarray(R, dtype=float))
        Q[:, idx] += dQ
        size = np.maximum(np.max(np.abs(Q[:, idx]), axis=0), scale)
        with np.errstate(invalid="ignore"):
            conv[idx] = np.max(np.abs(dQ), axis=0) <= NEWTON_TOLERANCE * size
    return Q, conv & np.isfinite(Q).all(axis=0)


def deflated_multistart(system, omega, scale, known=None, starts=64, batch=16, iterations=80, seed=0,
                        bound=None, reach=100.0):
    """Solutions of R(Q, ``omega``) = 0 from ``starts`` random starts, deflated by ``known``
    (N, K) and by each other batch by batch.

    Parameters
    ----------
    system : HarmonicSystem
    omega : float
        rad/s.
    scale : float
        The size of Q (units of the coordinates; the linear response is a good one): the
        starts' amplitudes are log-uniform in [scale / 30, ``reach`` max(scale, |known|)].
    known : ndarray (N, K), optional
        Solutions already found (by the homotopy): deflated from the start.
    bound : float, optional
        Starts whose iterates exceed this max |Q| are abandoned (default 10 ``reach`` times
        the largest start amplitude's scale).

    Returns
    -------
    new : ndarray (N, S)
        The distinct converged solutions not among ``known``.
    info : dict
        starts, converged (starts that ended at a solution), diverged, stalled.
    """
    N = system.size
    roots = np.zeros((N, 0)) if known is None else np.array(known, dtype=float).reshape(N, -1)
    bound = 10.0 * reach * max(scale, float(np.max(np.abs(roots), initial=0.0))) if bound is None else float(bound)
    top = max(scale, float(np.max(np.abs(roots), initial=0.0)))
    S0 = random_starts(system.layout, scale / 30.0, reach * top, starts, seed)
    new = np.zeros((N, 0))
    info = {"starts": int(starts), "converged": 0, "diverged": 0, "stalled": 0}
    for a in range(0, starts, batch):
        Q = S0[:, a:a + batch].copy()
        B = Q.shape[1]
        state = np.zeros(B, dtype=int)   # 0 running, 1 converged, 2 diverged
        scaled_roots = np.concatenate([roots, new], axis=1) / scale
        for _ in range(iterations):
            idx = np.flatnonzero(state == 0)
            if idx.size == 0:
                break
            R, J, _ = system.residual_jacobian(Q[:, idx], omega)
            dQ = _steps(np.asarray(J, dtype=float), np.asarray(R, dtype=float))
            tau = _deflation_factor(Q[:, idx] / scale, dQ / scale, scaled_roots)
            step = tau[None, :] * dQ
            # damped: never more than the size of the iterate (deflation can throw far)
            size = np.maximum(np.max(np.abs(Q[:, idx]), axis=0), scale)
            norm = np.max(np.abs(step), axis=0)
            with np.errstate(invalid="ignore", divide="ignore"):
                step *= np.minimum(1.0, size / norm)[None, :]
            Q[:, idx] += step
            bad = ~np.isfinite(Q[:, idx]).all(axis=0) | (np.max(np.abs(Q[:, idx]), axis=0) > bound)
            with np.errstate(invalid="ignore"):
                done = ~bad & (np.max(np.abs(dQ), axis=0) <= 1e-9 * size)
            state[idx[bad]] = 2
            state[idx[done]] = 1
        info["diverged"] += int(np.sum(state == 2))
        info["stalled"] += int(np.sum(state == 0))
        got, conv = polish(system, Q[:, state == 1], omega, scale)
        info["converged"] += int(np.sum(conv))
        candidates = distinct_columns(got[:, conv], scale)
        for j in range(candidates.shape[1]):
            q = candidates[:, j]
            pool = np.concatenate([roots, new], axis=1)
            if not _among(q, pool, scale):
                new = np.concatenate([new, q[:, None]], axis=1)
    return new, info


def _among(q, pool, scale):
    if pool.shape[1] == 0:
        return False
    tol = SAME_SOLUTION * max(float(np.max(np.abs(q))), scale)
    return bool(np.min(np.max(np.abs(pool - q[:, None]), axis=0)) <= tol)


def distinct_columns(Q, scale):
    """The columns of Q (N, B) with duplicates (to SAME_SOLUTION) removed, first kept."""
    keep = np.zeros((Q.shape[0], 0))
    for j in range(Q.shape[1]):
        if not _among(Q[:, j], keep, scale):
            keep = np.concatenate([keep, Q[:, j:j + 1]], axis=1)
    return keep
