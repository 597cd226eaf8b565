"""Harmonics of a model's outputs and inputs on the harmonic ansatz, by AFT.

A generated closed-form module of a model with outputs carries ``output_harmonics(Q, w, p)``
and ``input_harmonics(w, p)`` (exact, :mod:`qvsym.codegen.projection`). This module gives the
same two functions, with the same layout and scaling, from the time-domain module: the
ansatz q(theta), q'(theta) is synthesized at M equally spaced phases, the generated
``output_values`` / ``input_values`` are evaluated there, and the discrete Fourier sums give
the coefficients. For outputs polynomial of degree d in (q, q'), M > (d + 1) H + 2 r v
samples make these sums exact (no aliasing), so AFT is an independent check of the closed
form; non-polynomial outputs (abs, Max, ...) have no closed form and are evaluated here,
with an aliasing error that falls as M grows. It also serves Newmark results: their
Fourier coefficients are in the IHBM layout.

The layout of one output is that of one coordinate: [O0, Oc1, Os1, ..., OcH, OsH], so that
O(theta) = O0 + sum_k Oc_k cos(k theta) + Os_k sin(k theta), theta = w t / v.
"""

from __future__ import annotations

import numpy as np

from qvsym.hb.aft import AFTModule, default_samples
from qvsym.hb.layout import Layout

__all__ = ["AFTResponses", "response_names"]


def response_names(time_module):
    """(output names, input names) recorded in a generated time-domain module."""
    return tuple(getattr(time_module, "OUTPUTS", ())), tuple(getattr(time_module, "INPUTS", ()))


class AFTResponses:
    """``output_harmonics`` and ``input_harmonics`` of a model, by AFT on its time module.

    Parameters
    ----------
    time_module : module
        The model's generated ``<stem>_time`` module.
    harmonics, subharmonic : int
        H and v of the ansatz.
    samples : int, optional
        M, the phases per period; default: exact for the degree of the outputs and of the
        equations (:func:`qvsym.hb.aft.default_samples`).
    """

    def __init__(self, time_module, harmonics, subharmonic=1, samples=None):
        self.time = time_module
        self.HARMONICS, self.SUBHARMONIC = int(harmonics), int(subharmonic)
        self.OUTPUTS, self.INPUTS = response_names(time_module)
        self.layout = Layout(tuple(time_module.COORDINATES), self.HARMONICS, self.SUBHARMONIC)
        if samples is None:
            degrees = [getattr(time_module, "OUTPUT_DEGREE", None), getattr(time_module, "STATE_DEGREE", None)]
            degree = None if None in degrees else max(degrees)
            samples = default_samples(self.HARMONICS, self.SUBHARMONIC, degree,
                                      getattr(time_module, "FORCING_HARMONIC", 1.0))
        # the phases, basis and discrete projection of the residual's AFT, shared
        aft = AFTModule(time_module, self.HARMONICS, self.SUBHARMONIC, samples)
        self.samples, self.theta, self.E, self.dE, self.P = aft.samples, aft.theta, aft.E, aft.dE, aft.P

    def _batch(self, Q, w, p):
        Q = np.asarray(Q, dtype=float)
        w = np.asarray(w, dtype=float)
        p = np.asarray(p, dtype=float)
        N = self.layout.size
        if Q.ndim == 0 or Q.shape[0] != N:
            raise ValueError(f"Q must have shape ({N}, *batch), got {Q.shape}")
        shape = np.broadcast_shapes(Q.shape[1:], w.shape, p.shape[1:])
        nb = int(np.prod(shape)) if shape else 1
        Qb = np.broadcast_to(Q.reshape(Q.shape[:1] + (1,) * (len(shape) - Q.ndim + 1) + Q.shape[1:]),
                             (N,) + shape).reshape(N, nb)
        wb = np.broadcast_to(w, shape).reshape(nb)
        pb = np.broadcast_to(p.reshape(p.shape[:1] + (1,) * (len(shape) - p.ndim + 1) + p.shape[1:]),
                             (p.shape[0],) + shape).reshape(p.shape[0], nb)
        return Qb, wb, pb, shape

    def _project(self, g, shape):  # g (m, M, nb) -> (m, 2H + 1, *shape)
        out = np.einsum("km,imb->ikb", self.P, g)
        return out.reshape(out.shape[:2] + shape)

    def output_harmonics(self, Q, w, p):
        """Harmonics of the outputs, shape (n_outputs, 2H + 1, *B)."""
        Qb, wb, pb, shape = self._batch(Q, w, p)
        if not self.OUTPUTS:
            return np.zeros((0, 2 * self.HARMONICS + 1) + shape)
        n, K = self.layout.n_dof, 2 * self.HARMONICS + 1
        C = Qb.reshape(K, n, -1)
        base = wb / self.SUBHARMONIC
        q = np.einsum("mk,knb->nmb", self.E, C)
        qd = np.einsum("mk,knb->nmb", self.dE, C) * base
        t = self.theta[:, None] / base[None, :]
        g = self.time.output_values(q, qd, t, wb[None, :], pb[:, None, :])
        return self._project(g, shape)

    def input_harmonics(self, w, p):
        """Harmonics of the inputs, shape (n_inputs, 2H + 1, *B)."""
        w = np.asarray(w, dtype=float)
        p = np.asarray(p, dtype=float)
        shape = np.broadcast_shapes(w.shape, p.shape[1:])
        if not self.INPUTS:
            return np.zeros((0, 2 * self.HARMONICS + 1) + shape)
        nb = int(np.prod(shape)) if shape else 1
        wb = np.broadcast_to(w, shape).reshape(nb)
        pb = np.broadcast_to(p.reshape(p.shape[:1] + (1,) * (len(shape) - p.ndim + 1) + p.shape[1:]),
                             (p.shape[0],) + shape).reshape(p.shape[0], nb)
        t = self.theta[:, None] / (wb / self.SUBHARMONIC)[None, :]
        g = self.time.input_values(t, wb[None, :], pb[:, None, :])
        return self._project(g, shape)
