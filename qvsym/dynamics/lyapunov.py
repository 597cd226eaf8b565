"""Lyapunov exponents by QR re-orthonormalisation of the variational equations.

The tangent flow of a model is integrated with its motion by
:func:`qvsym.dynamics.variational.integrate_variational` (RK4); every few steps the tangent
basis is re-orthonormalised, Y = Q R (modified Gram-Schmidt), and log |R_ii| is accumulated
(Benettin et al. 1980; Wolf et al. 1985). The result is the full spectrum of the
non-autonomous flow: 2n exponents in 1/s. There is no trivial zero exponent (time is not a
state variable): a periodic orbit has all exponents negative, quasi-periodic motion on a
2-torus has a largest exponent of zero, chaos a positive one.

Two estimators of each exponent from the accumulated log-norms L_i(t):

- ``"endpoint"``: L_i(t_end) / t_end, with the error of the largest from batch means over
  blocks of the window plus the drift between the whole window and its second half;
- ``"slope"``: the least-squares slope of L_i(t). On a torus L_1(t) only wobbles within a
  bounded range, so the endpoint converges as 1/t while the slope converges much faster;
  for chaos the two agree. Its error is the window-halving spread (the larger difference
  between the slope over the whole window and over either half) plus the standard error of
  the ensemble members' slopes.

Every estimate is in 1/s, never per forcing period. Invariant used as a check: the sum of the
exponents equals the time average of tr J = -<tr(M^-1 C)> (Liouville); for quarter-vehicle
this is -c1/m on a bounded orbit (docs/design.md section 1). :func:`qr_lyapunov` is the same
method for any flow given as Python functions (used for the Lorenz reference test).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.dynamics.variational import (
    DEFAULT_BOUND,
    VariationalRun,
    gram_schmidt,
    initial_state,
    integrate_variational,
    perturbed_copies,
    rk4_tangent_step,
)
from qvsym.errors import InputError

__all__ = ["LyapunovSpectrum", "qr_lyapunov", "lyapunov_spectrum", "spectrum_from_logs", "VariationalRun",
           "integrate_variational", "DEFAULT_BOUND", "initial_state", "perturbed_copies"]


@dataclass(frozen=True)
class LyapunovSpectrum:
    """Lyapunov spectrum of one attractor.

    Attributes
    ----------
    exponents : ndarray (d,)
        Exponents in 1/s, descending (mean over the ensemble members).
    largest : float
        The largest exponent, 1/s.
    largest_error : float
        Convergence estimate of ``largest`` (1/s): standard error by batch means over blocks
        of the measuring window (and over the ensemble members), plus the drift between the
        estimates over the whole window and over its second half.
    history_time : ndarray (K,)
        Times (s, from the start of the measuring window) of the running estimates.
    history : ndarray (K,)
        Running estimate of the largest exponent (1/s) at ``history_time``.
    members : ndarray (B, d)
        Spectrum of each ensemble member.
    duration : float
        Length of the measuring window, s.
    errors : ndarray (d,)
        Error estimate of every exponent (1/s), as ``largest_error`` for the largest.
    """

    exponents: np.ndarray
    largest: float
    largest_error: float
    history_time: np.ndarray
    history: np.ndarray
    members: np.ndarray
    duration: float
    errors: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def sum(self) -> float:
        """Sum of the exponents (1/s); equals the mean divergence of the flow."""
        return float(np.sum(self.exponents))


# ----------------------------------------------------------------- generic flows (numpy)

def qr_lyapunov(rhs, jacobian, y0, dt, steps, t0=0.0, transient_steps=0, renorm_every=1,
                blocks=10):
    """Full Lyapunov spectrum of the flow y' = rhs(t, y) by RK4 + QR re-orthonormalisation.

    Parameters
    ----------
    rhs : callable ``rhs(t, y) -> (d, B)``
        Right-hand side for a batch of states y (d, B).
    jacobian : callable ``jacobian(t, y) -> (d, d, B)``
        Its Jacobian d rhs / d y.
    y0 : array (d,) or (d, B)
        Initial states; B > 1 runs an ensemble whose spectra are averaged.
    dt : float
        Step (time units of the flow).
    steps : int
        Steps in the measuring window (after ``transient_steps`` discarded steps).
    renorm_every : int
        Steps between QR re-orthonormalisations.
    blocks : int
        Blocks of the window used for the batch-means error estimate.

    Returns
    -------
    LyapunovSpectrum
    """
    y = np.asarray(y0, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    d, B = y.shape
    steps = int(steps)
    renorm_every = max(1, int(renorm_every))
    if steps < renorm_every * blocks:
        raise InputError(f"qr_lyapunov: steps={steps} is too short for {blocks} blocks; give more steps")

    def fun(t, yy):
        return rhs(t, yy), jacobian(t, yy)

    t = float(t0)
    Y0 = np.zeros((d, d, B))
    for _ in range(int(transient_steps)):
        y, _Y = rk4_tangent_step(fun, t, y, Y0, dt)
        t += dt
    Y = np.repeat(np.eye(d)[:, :, None], B, axis=2)
    n_renorm = steps // renorm_every
    logs = np.zeros((d, n_renorm, B))
    for k in range(n_renorm):
        for _ in range(renorm_every):
            y, Y = rk4_tangent_step(fun, t, y, Y, dt)
            t += dt
        Y, logs[:, k] = gram_schmidt(Y)
    return spectrum_from_logs(logs, renorm_every * dt, blocks)


def _slopes(L, interval):
    """Least-squares slopes (d, B) of L (d, K + 1, B) sampled every ``interval`` s."""
    t = np.arange(L.shape[1]) * interval
    tc = t - t.mean()
    return np.einsum("k,dkb->db", tc, L - L.mean(axis=1, keepdims=True)) / np.sum(tc ** 2)


def _slope_estimates(logs, interval):
    """(exponents (d,), errors (d,), members (B, d), halves (2, d)) by the least-squares slope."""
    d, K, B = logs.shape
    L = np.concatenate([np.zeros((d, 1, B)), np.cumsum(logs, axis=1)], axis=1)
    members = _slopes(L, interval)  # (d, B)
    h = K // 2
    first, second = _slopes(L[:, :h + 1], interval).mean(axis=1), _slopes(L[:, h:], interval).mean(axis=1)
    whole = members.mean(axis=1)
    halving = np.maximum(np.abs(whole - first), np.abs(whole - second))
    spread = members.std(axis=1, ddof=1) / math.sqrt(B) if B > 1 else np.zeros(d)
    return whole, halving + spread, members.T, np.array([first, second])


def spectrum_from_logs(logs, interval, blocks=10, estimator="endpoint"):
    """logs (d, K, B) of log|R_ii| per interval of ``interval`` s -> LyapunovSpectrum.

    ``estimator`` is ``"endpoint"`` (L(t_end) / t_end) or ``"slope"`` (least-squares slope of
    L(t)); see the module docstring for the two error estimates.
    """
    if estimator not in ("endpoint", "slope"):
        raise InputError(f"estimator {estimator!r}: use 'endpoint' or 'slope'")
    d, K, B = logs.shape
    duration = K * interval
    if estimator == "slope" and K >= 4:
        exponents, errors, members, halves = _slope_estimates(logs, interval)
    else:
        members = (np.sum(logs, axis=1) / duration).T  # (B, d)
        exponents = members.mean(axis=0)
        halves = np.array([np.sum(logs[:, :K // 2], axis=(1, 2)) / (B * max(K // 2, 1) * interval),
                           np.sum(logs[:, K // 2:], axis=(1, 2)) / (B * (K - K // 2) * interval)])
        errors = None
    order = np.argsort(-exponents)
    exponents, members, halves = exponents[order], members[:, order], halves[:, order]
    lead = logs[order[0]]  # (K, B)
    run = np.cumsum(lead, axis=0).mean(axis=1) / (interval * np.arange(1, K + 1))
    nb = max(2, min(int(blocks), K))
    size = max(1, K // nb)
    local = lead[: nb * size].reshape(nb, size, B).sum(axis=1) / (size * interval)  # (nb, B)
    samples = local.ravel()
    se = float(np.std(samples, ddof=1) / math.sqrt(samples.size)) if samples.size > 1 else float("inf")
    drift = float(np.abs(halves[1] - exponents)[0])
    if errors is None:
        errors = np.abs(halves[1] - exponents) + se
    else:
        errors = errors[order]
    hist_idx = np.unique(np.linspace(0, K - 1, min(K, 200)).astype(int))
    return LyapunovSpectrum(
        exponents=exponents, largest=float(exponents[0]), largest_error=float(errors[0]),
        history_time=(hist_idx + 1) * interval, history=run[hist_idx], members=members,
        duration=float(duration), errors=np.asarray(errors, dtype=float),
        extra={"standard_error": se, "drift": drift, "blocks": nb, "estimator": estimator,
               "halves": halves.tolist()},
    )


def lyapunov_spectrum(model, omega, x0=None, v0=None, params=None, periods=400, transient=200,
                      steps_per_period=128, ensemble=1, perturbation=1e-6, seed=0, blocks=10,
                      backend="auto", return_run=False):
    """Full Lyapunov spectrum of the steady motion reached from (x0, v0).

    The trajectory runs ``transient`` forcing periods without tangents; then ``ensemble``
    copies of its state (the first exact, the others perturbed by ``perturbation`` times
    the state size, seeded) run ``periods`` periods with QR re-orthonormalisation. For a
    chaotic attractor the members decorrelate and the ensemble mean converges faster; for a
    periodic one they fall back onto the same orbit.

    Parameters
    ----------
    model : Model or preset name
    omega : float
        Exciter frequency, rad/s.
    x0, v0 : None, float or array (n,)
        Initial displacements (m) and velocities (m/s); default rest.
    params : dict or None
        Parameter overrides (name -> value).
    periods, transient, steps_per_period : int
    ensemble : int
    backend : "auto" | "numba" | "numpy"

    Returns
    -------
    LyapunovSpectrum (and the measuring :class:`VariationalRun` if ``return_run``)
    """
    from qvsym.model.catalog import load_model

    model = load_model(model)
    if params:
        model = model.with_params(**params)
    omega = float(omega)
    y = initial_state(model, x0, v0)
    T = 2 * math.pi / omega
    t0 = 0.0
    if transient > 0:
        pre = integrate_variational(model, omega, y, 0.0, int(transient), steps_per_period,
                                    tangent=False, backend=backend)
        if pre.diverged[0]:
            raise InputError(f"the motion is unbounded at omega={omega:g} rad/s (diverged in the transient)")
        y = pre.final[:, 0]
        t0 = int(transient) * T
    Y0 = perturbed_copies(y, ensemble, perturbation, np.random.default_rng(seed))
    run = integrate_variational(model, omega, Y0, t0, int(periods), steps_per_period,
                                tangent=True, backend=backend)
    ok = ~run.diverged
    if not ok.any():
        raise InputError(f"the motion is unbounded at omega={omega:g} rad/s")
    spec = spectrum_from_logs(run.logs[:, :, ok], T, blocks)
    return (spec, run) if return_run else spec
