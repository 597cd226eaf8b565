"""Figures of quasi-periodic results: the invariant curve of a torus on the stroboscopic
section (with simulated section points over it) and a torus branch against frequency."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["plot_torus_section", "plot_torus_branch"]


def plot_torus_section(torus, points=None, dof=0, ax=None):
    """The invariant closed curve of ``torus`` in the plane (q_dof, q_dof') at theta1 = 0, and
    simulated section points (2 n, K) as dots. Returns the Axes."""
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 4.2))
    n = torus.truncation.n_dof
    name = torus.model.coordinates[dof]
    curve = torus.section(512)
    closed = np.vstack([curve, curve[:1]])
    if points is not None:
        P = np.asarray(points, dtype=float)
        ax.plot(P[dof], P[dof + n], ".", ms=3.0, color="C3", alpha=0.5,
                label=f"simulation, {P.shape[1]} section points")
    ax.plot(closed[:, dof], closed[:, dof + n], "-", color="C0", lw=1.0, zorder=3,
            label=f"two-frequency HB, rotation number {torus.rotation_number:.5f}")
    ax.set_xlabel(f"{name} (m)")
    ax.set_ylabel(f"{name}' (m/s)")
    ax.set_title(f"{torus.model.name}: torus section at w = {torus.omega:.6g} rad/s "
                 f"({torus.omega / (2 * np.pi):.4g} Hz)")
    ax.legend(loc="best")
    return ax


def plot_torus_branch(branch, axes=None):
    """Rotation number w2 / w and the spread of the first coordinate on the section against
    the excitation frequency (Hz). Stability of the tori is not computed: one solid line.
    Returns the two Axes."""
    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10.0, 3.8))
    f = np.asarray(branch.omega) / (2 * np.pi)
    spread = [branch.torus(i).spread(0, 128) for i in range(len(branch))]
    axes[0].plot(f, branch.rotation_number, "-", color="C0")
    for i, frac in branch.locked:
        axes[0].plot(f[i], branch.rotation_number[i], "o", mfc="none", color="C3")
    axes[0].set_xlabel("excitation frequency (Hz)")
    axes[0].set_ylabel("rotation number w2 / w (1)")
    axes[1].plot(f, spread, "-", color="C0")
    axes[1].set_xlabel("excitation frequency (Hz)")
    axes[1].set_ylabel(f"spread of {branch.model.coordinates[0]} on the section (m)")
    axes[0].set_title(f"{branch.model.name}: torus branch ({branch.message.split(';')[0]})", fontsize="small")
    return axes
