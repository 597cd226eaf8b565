"""Isolated road obstacles and their exact Fourier series as periodic trains.

Every shape is given in a local coordinate x (m) from the obstacle's centre, with its
elevation z(x) (m) and slope dz/dx, zero outside its footprint:

- ``"half-cosine"``: the round-top hump z = h cos(pi x / l), |x| <= l/2 (a half period of a
  cosine; the slope jumps to +-pi h / l at the ends, as on a real round-top hump);
- ``"raised-cosine"``: z = h (1 + cos(2 pi x / l)) / 2, |x| <= l/2 (smooth, slope 0 at the ends);
- ``"table"``: the trapezoid speed table, plateau p at height h between linear ramps of length
  r each (l = p + 2 r);
- a pothole is a table of negative height with short ramps (its edges); a step is a
  raised-cosine transition (:func:`step_shape`).

**Trains.** Identical obstacles every L metres form a profile of period L; at speed V the input
is periodic in time with the fundamental w = 2 pi V / L. Its Fourier series (centred on an
obstacle, so only cosines) is z(x) = a_0 + sum_k a_k cos(2 pi k x / L) with, for b = 2 pi k / L,

- half-cosine: a_0 = 2 h l / (pi L), a_k = (2 h / L) 2 a cos(b l / 2) / (a^2 - b^2), a = pi / l
  (a_k = h l / L where b = a);
- raised cosine: a_0 = h l / (2 L), a_k = (2 h / L) sin(b l / 2) c^2 / (b (c^2 - b^2)), c = 2 pi / l
  (a_k = h l / (2 L) where b = c);
- table: a_0 = h (p + r) / L, a_k = (4 h / L) (cos(b p / 2) - cos(b (p / 2 + r))) / (r b^2),

each the integral (2 / L) int z(x) cos(b x) dx over the footprint in closed form.
"""

from __future__ import annotations

import math

import numpy as np

from qvsym.errors import InputError
from qvsym.road.checks import finite, positive

__all__ = ["SHAPES", "obstacle_shape", "step_shape", "train_fourier", "footprint"]

SHAPES = ("half-cosine", "raised-cosine", "table")


def footprint(shape, length, ramp=None):
    """(total length l (m), plateau p (m), ramp r (m)) of an obstacle, checked."""
    if shape not in SHAPES:
        raise InputError(f"unknown obstacle shape {shape!r}; use one of {', '.join(SHAPES)}")
    length = positive(length, "obstacle length")
    if shape != "table":
        return length, 0.0, 0.0
    r = positive(ramp if ramp is not None else length / 4, "ramp length")
    if 2 * r > length:
        raise InputError(f"a table of length {length} m cannot have two ramps of {r} m: give ramp <= length / 2")
    return length, length - 2 * r, r


def obstacle_shape(x, height, length, shape="half-cosine", ramp=None):
    """(z, dz/dx) of one obstacle at local coordinates ``x`` (m, from its centre), shape of ``x``."""
    x = np.asarray(x, dtype=float)
    h = finite(height, "obstacle height")
    l, p, r = footprint(shape, length, ramp)
    inside = np.abs(x) <= l / 2
    if shape == "half-cosine":
        a = math.pi / l
        z, dz = h * np.cos(a * x), -h * a * np.sin(a * x)
    elif shape == "raised-cosine":
        c = 2 * math.pi / l
        z, dz = h * (1 + np.cos(c * x)) / 2, -h * c * np.sin(c * x) / 2
    else:
        ax = np.abs(x)
        on_ramp = ax > p / 2
        z = np.where(on_ramp, h * (1 - (ax - p / 2) / r), h)
        dz = np.where(on_ramp, -np.sign(x) * h / r, 0.0)
    return np.where(inside, z, 0.0), np.where(inside, dz, 0.0)


def step_shape(x, height, ramp):
    """(z, dz/dx) of a step of ``height`` (m) whose raised-cosine transition of length
    ``ramp`` (m) is centred at x = 0: 0 before, ``height`` after."""
    x = np.asarray(x, dtype=float)
    h = finite(height, "step height")
    r = positive(ramp, "step ramp length")
    u = np.clip(x / r + 0.5, 0.0, 1.0)
    z = h * (1 - np.cos(math.pi * u)) / 2
    dz = np.where((u > 0) & (u < 1), h * math.pi / (2 * r) * np.sin(math.pi * u), 0.0)
    return z, dz


def train_fourier(height, length, spacing, harmonics, shape="half-cosine", ramp=None):
    """Fourier cosine coefficients (a_0, a_1, ..., a_K), shape (K + 1,), of a train of
    obstacles every ``spacing`` m, centred on one obstacle (module docstring); z in m."""
    h = finite(height, "obstacle height")
    l, p, r = footprint(shape, length, ramp)
    L = positive(spacing, "spacing")
    if l > L:
        raise InputError(f"obstacles of length {l} m do not fit a spacing of {L} m: give spacing >= length")
    K = int(harmonics)
    if K < 1:
        raise InputError(f"harmonics must be at least 1, got {harmonics}")
    b = 2 * math.pi * np.arange(1, K + 1) / L
    if shape == "half-cosine":
        a = math.pi / l
        near = np.isclose(b, a, rtol=1e-12, atol=0.0)
        den = np.where(near, 1.0, a ** 2 - b ** 2)
        ak = np.where(near, h * l / L, (2 * h / L) * 2 * a * np.cos(b * l / 2) / den)
        a0 = 2 * h * l / (math.pi * L)
    elif shape == "raised-cosine":
        c = 2 * math.pi / l
        near = np.isclose(b, c, rtol=1e-12, atol=0.0)
        den = np.where(near, 1.0, b * (c ** 2 - b ** 2))
        ak = np.where(near, h * l / (2 * L), (2 * h / L) * np.sin(b * l / 2) * c ** 2 / den)
        a0 = h * l / (2 * L)
    else:
        ak = (4 * h / L) * (np.cos(b * p / 2) - np.cos(b * (p / 2 + r))) / (r * b ** 2)
        a0 = h * (p + r) / L
    return np.concatenate([[a0], ak])
