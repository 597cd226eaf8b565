"""Figures of dynamics results: classification panels, basins of attraction, bifurcation diagrams."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap

from qvsym.plotting.signals import plot_phase_portrait, plot_spectrum, plot_time_history

__all__ = ["plot_classification", "plot_basins", "plot_bifurcation_diagram"]


def plot_classification(result, dof=0, periods=20, fig=None):
    """Time history (last ``periods`` periods), phase portrait with the Poincare points,
    and amplitude spectrum (against multiples of the exciter frequency) of coordinate
    ``dof``. Returns the matplotlib Figure."""
    if fig is None:
        fig = plt.figure(figsize=(12, 3.8))
    axs = fig.subplots(1, 3)
    n = len(result.coordinates)
    name = result.coordinates[dof]
    title = f"{result.model.name}, w = {result.omega:g} rad/s: {result.motion}"
    if result.states is None or result.states.shape[1] == 0:
        axs[0].set_title(title)
        return fig
    k = min(result.states.shape[1], int(periods) * (result.states.shape[1] // max(1, result.poincare.shape[1])))
    plot_time_history(result.time[-k:], result.states[dof, -k:], ax=axs[0], label=name)
    plot_phase_portrait(result.states[dof, -k:], result.states[dof + n, -k:],
                        result.poincare[[dof, dof + n]], ax=axs[1], coordinate=name)
    plot_spectrum(result.spectrum, ax=axs[2])
    lam = result.exponent_text(0, digits=3) if hasattr(result, "exponent_text") else "n/a"
    axs[1].set_title(f"{title}\nlambda_1 = {lam}, K = {result.zero_one_K:.2f}", fontsize="small")
    fig.tight_layout()
    return fig


def plot_basins(basins, ax=None):
    """Colour map of the basins with the attractors' Poincare points on top."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 5))
    nat = len(basins.attractors)
    colours = ["0.15", "0.85"] + [plt.cm.tab10(i % 10) for i in range(nat)]
    img = basins.labels + 2  # -2 -> 0, -1 -> 1, k -> k + 2
    ax.imshow(img, origin="lower", aspect="auto", interpolation="nearest",
              extent=(basins.x0[0], basins.x0[-1], basins.v0[0], basins.v0[-1]),
              cmap=ListedColormap(colours), vmin=-0.5, vmax=nat + 1.5)
    n = len(basins.coordinates)
    handles = []
    for a in basins.attractors:
        h, = ax.plot(a.points[basins.dof], a.points[basins.dof + n], "o", ms=5, mec="k",
                     color=colours[a.label + 2], label=f"attractor {a.label}: period-{a.period}, "
                     f"max|{basins.coordinates[basins.dof]}| = {a.max_abs:.3g} m")
        handles.append(h)
    name = basins.coordinates[basins.dof]
    ax.set_xlabel(f"initial {name} (m)")
    ax.set_ylabel(f"initial {name}' (m/s)")
    ax.set_title(f"{basins.model.name}: basins of attraction at w = {basins.omega:g} rad/s", fontsize="small")
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="x-small")
    return ax


def plot_bifurcation_diagram(diagram, ax=None, dof=0, velocity=False, scale=None, unit=None):
    """Draw q_dof (or q'_dof) at the Poincare section against the parameter.

    Forward and backward sweeps get two colours; ``scale`` divides the parameter axis (e.g.
    w_n for w / w_n). Returns the matplotlib Axes.
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4.5))
    n = len(diagram.coordinates)
    j = dof + (n if velocity else 0)
    s = 1.0 if scale is None else float(scale)
    for name, colour, mark in (("forward", "C0", "."), ("backward", "C3", "x")):
        idx = np.nonzero(diagram.sweep == name)[0]
        if idx.size == 0:
            continue
        xs = np.concatenate([np.full(len(diagram.poincare[i]), diagram.values[i] / s) for i in idx])
        ys = np.concatenate([np.asarray(diagram.poincare[i])[:, j] for i in idx])
        ax.plot(xs, ys, mark, ms=1.2 if mark == "." else 2.0, color=colour, label=f"{name} sweep",
                alpha=0.7, linestyle="none")
    coord = diagram.coordinates[dof] + ("'" if velocity else "")
    if diagram.parameter == "omega":
        label = "w / w_n (-)" if scale is not None else "exciter frequency w (rad/s)"
    else:
        label = f"{diagram.parameter}" + (f" ({unit})" if unit else "")
    ax.set_xlabel(label)
    ax.set_ylabel(f"{coord}(kT) ({'m/s' if velocity else 'm'})")
    ax.set_title(f"{diagram.model.name}: bifurcation diagram (Poincare section)")
    ax.legend(loc="best", fontsize="small", markerscale=4)
    return ax
