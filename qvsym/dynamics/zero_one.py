"""The 0-1 test for chaos (Gottwald & Melbourne 2004), in the form of their 2009 notes.

Given a scalar observable phi(j), j = 1..N (stroboscopic Poincare samples, not a dense time
series: dense sampling of a chaotic flow gives K near 0), and c in (0, pi)::

    p_c(n) = sum_{j<=n} phi(j) cos(j c),   q_c(n) = sum_{j<=n} phi(j) sin(j c)
    M_c(n) = mean_j [(p_c(j+n) - p_c(j))^2 + (q_c(j+n) - q_c(j))^2],   n <= N / 10
    D_c(n) = M_c(n) - (E phi)^2 (1 - cos n c) / (1 - cos c)     (modified mean-square displacement)
    K_c    = corr(n, D_c(n))
    K      = median of K_c over random c in (pi/5, 4 pi/5)

K is near 1 for chaos (the translation variables p, q diffuse) and near 0 for regular
(periodic or quasi-periodic) motion. Reference: G. A. Gottwald and I. Melbourne, "On the
implementation of the 0-1 test for chaos", SIAM J. Appl. Dyn. Syst. 8 (2009), arXiv:0906.1418.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvsym.errors import InputError

__all__ = ["ZeroOneResult", "zero_one_test"]


@dataclass(frozen=True)
class ZeroOneResult:
    """K (median of ``K_c``), the per-c correlations ``K_c`` (n_c,) and the values ``c`` (n_c,)."""

    K: float
    K_c: np.ndarray
    c: np.ndarray
    samples: int


def _msd(phi, c, ncut):
    """M_c(n), n = 1..ncut, for each c: shape (len(c), ncut)."""
    N = phi.size
    j = np.arange(1, N + 1)
    z = np.cumsum(phi[None, :] * np.exp(1j * np.outer(c, j)), axis=1)  # (nc, N)
    # sum_{j=0}^{N-1-n} |z[j+n] - z[j]|^2 = S(n..N-1) + S(0..N-1-n) - 2 Re sum z[j+n] conj z[j]
    a2 = np.abs(z) ** 2
    cs = np.concatenate([np.zeros((c.size, 1)), np.cumsum(a2, axis=1)], axis=1)
    L = 1 << int(np.ceil(np.log2(2 * N)))
    Z = np.fft.fft(z, L, axis=1)
    corr = np.fft.ifft(np.abs(Z) ** 2, axis=1)  # corr[n] = sum_j z[j+n] conj z[j]
    n = np.arange(1, ncut + 1)
    total = (cs[:, N:N + 1] - cs[:, n]) + cs[:, N - n] - 2 * corr[:, n].real
    return total / (N - n)


def zero_one_test(phi, n_c=100, seed=0, ncut=None, c=None, tolerance=1e-7):
    """Gottwald-Melbourne 0-1 test on the samples ``phi``.

    Parameters
    ----------
    phi : array (N,)
        Once-per-forcing-period samples of one observable (N >= 100; 500-5000 is typical).
    n_c : int
        Number of random c in (pi/5, 4 pi/5) (seeded by ``seed``, so runs are repeatable).
    ncut : int
        Largest lag n (default N / 10).
    c : array, optional
        Explicit values of c instead of random ones.
    tolerance : float
        A signal whose peak-to-peak variation is below ``tolerance`` times its root mean
        square counts as constant (K = 0): the test is meaningless on the round-off or the
        decaying transient left on a converged fixed point.

    Returns
    -------
    ZeroOneResult
        ``K`` near 1: chaotic; near 0: regular. A constant signal gives K = 0.
    """
    phi = np.asarray(phi, dtype=float).ravel()
    if phi.size < 100:
        raise InputError(f"the 0-1 test needs at least 100 samples, got {phi.size}; integrate more periods")
    if not np.all(np.isfinite(phi)):
        raise InputError("the 0-1 test needs finite samples (the motion diverged?)")
    N = phi.size
    ncut = max(10, N // 10) if ncut is None else int(ncut)
    if not 2 <= ncut < N:
        raise InputError(f"ncut must lie in 2..{N - 1}")
    if c is None:
        c = np.random.default_rng(seed).uniform(np.pi / 5, 4 * np.pi / 5, int(n_c))
    c = np.atleast_1d(np.asarray(c, dtype=float))
    # The mean enters M_c only through the oscillating term (E phi)^2 (1 - cos nc)/(1 - cos c);
    # removing it first is the same correction without the cancellation of large numbers.
    x = phi - phi.mean()
    scale = np.mean(phi ** 2)
    if scale == 0 or np.ptp(x) <= float(tolerance) * np.sqrt(scale):
        return ZeroOneResult(K=0.0, K_c=np.zeros(c.size), c=c, samples=N)
    D = _msd(x, c, ncut)
    n = np.arange(1, ncut + 1, dtype=float)
    nc = n - n.mean()
    Dc = D - D.mean(axis=1, keepdims=True)
    den = np.sqrt(np.sum(nc ** 2) * np.sum(Dc ** 2, axis=1))
    Kc = np.where(den > 0, (Dc @ nc) / np.where(den > 0, den, 1.0), 0.0)
    return ZeroOneResult(K=float(np.median(Kc)), K_c=Kc, c=c, samples=N)
