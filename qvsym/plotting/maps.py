"""Figures of sweeps: motion-type maps, colour maps of a quantity, fresh-start diagrams."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.patches import Patch

from qvsym.errors import InputError
from qvsym.sweep.quantities import (
    CHAOTIC,
    MAIN_FIELD,
    QUASI_PERIODIC,
    UNBOUNDED,
    UNSETTLED,
    axis_label,
    field_label,
    motion_label,
)

__all__ = ["plot_map"]


_MOTION_COLOURS = {UNBOUNDED: "#000000", CHAOTIC: "#d62728", QUASI_PERIODIC: "#ff7f0e", UNSETTLED: "#c7c7c7"}
_PERIOD_COLOURS = ["#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"]


def _motion_colour(code):
    return _MOTION_COLOURS.get(code) or _PERIOD_COLOURS[(code - 1) % len(_PERIOD_COLOURS)]


def plot_map(result, path=None, ax=None):
    """Draw a sweep: categorical motion map with legend, or a colour map with colorbar.

    A 1-D sweep is drawn as a curve (amplitude, exponent) or a strip of coloured points
    (motion). Draws on ``ax`` if given (else a new figure of the current backend); saves
    the figure to ``path`` if given. Returns the matplotlib Axes (one panel; a colour bar
    belongs to it).
    """
    spec = result.spec
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.0, 5.0), constrained_layout=True)
    else:
        fig = ax.figure
    name = MAIN_FIELD[spec.quantity]
    z = np.asarray(result.fields[name])
    xv = spec.x.values
    ax.set_xlabel(axis_label(spec, spec.x))
    if spec.quantity == "poincare":
        if spec.y is not None:
            raise InputError("a 2-D grid of Poincare samples has no figure: draw a 1-D sweep, or map "
                             "quantity='motion'")
        coord = spec.model.coordinates[spec.dof]
        K = z.shape[-1]
        ax.plot(np.repeat(xv, K), z[:, spec.dof, :].ravel(), ",", color="k", alpha=0.6)
        ax.set_ylabel(f"{coord}(kT) ({spec.model.coordinate_unit(coord)})")
        ax.set_title(f"{spec.model.name}: bifurcation diagram (Poincare samples, fresh start at each value)")
    elif spec.quantity == "motion":
        # legend order: period-1, period-2, ..., then quasi-periodic, chaotic, unbounded, unsettled
        codes = sorted(set(np.unique(z).tolist()), key=lambda c: (c < 1, abs(c)))
        colours = [_motion_colour(c) for c in codes]
        handles = [Patch(facecolor=_motion_colour(c), label=motion_label(c)) for c in codes]
        if spec.y is None:
            for c in codes:
                sel = z == c
                ax.scatter(xv[sel], np.zeros(sel.sum()), c=_motion_colour(c), s=30, marker="s")
            ax.set_yticks([])
        else:
            index = np.zeros(z.shape, dtype=int)
            for i, c in enumerate(codes):
                index[z == c] = i
            cmap = ListedColormap(colours)
            norm = BoundaryNorm(np.arange(len(codes) + 1) - 0.5, len(codes))
            ax.pcolormesh(xv, spec.y.values, index, cmap=cmap, norm=norm, shading="nearest")
            ax.set_ylabel(axis_label(spec, spec.y))
        ax.legend(handles=handles, title="motion", loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        ax.set_title(f"{spec.model.name}: motion type")
    else:
        label = field_label(spec, name)
        if spec.y is None:
            ax.plot(xv, z, "-o", ms=3)
            ax.set_ylabel(label)
            if spec.quantity == "lyapunov":
                ax.axhline(0.0, color="0.5", lw=0.8)
        else:
            masked = np.ma.masked_invalid(z)
            if spec.quantity == "lyapunov":  # diverging map centred on 0: chaos red, periodic blue
                lim = float(np.nanmax(np.abs(z))) if np.isfinite(z).any() else 1.0
                cmap = matplotlib.colormaps["RdBu_r"].with_extremes(bad="black")
                mesh = ax.pcolormesh(xv, spec.y.values, masked, cmap=cmap, vmin=-lim, vmax=lim, shading="nearest")
            else:
                cmap = matplotlib.colormaps["viridis"].with_extremes(bad="black")
                mesh = ax.pcolormesh(xv, spec.y.values, masked, cmap=cmap, shading="nearest")
            fig.colorbar(mesh, ax=ax, label=label)
            ax.set_ylabel(axis_label(spec, spec.y))
        ax.set_title(f"{spec.model.name}: {label.split(' (')[0]}"
                     + (" (black: unbounded)" if spec.y is not None and np.isnan(z).any() else ""))
    if path is not None:
        from qvsym.plotting.style import save_figure

        save_figure(fig, path, close=False)
    return ax
