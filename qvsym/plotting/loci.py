"""The stability chart of two-parameter bifurcation loci (:class:`qvsym.locus.loci.LociResult`)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from qvsym.errors import InputError

__all__ = ["plot_loci", "LOCUS_STYLE", "REGION_STYLE", "POINT_MARKERS", "POINT_LABELS"]

#: line colour and label of each kind of locus
LOCUS_STYLE = {"fold": ("k", "fold locus (jump)"), "period-doubling": ("C3", "period-doubling locus"),
               "neimark-sacker": ("C2", "Neimark-Sacker locus")}
#: fill of the region each kind of locus bounds
REGION_STYLE = {
    "fold": dict(facecolor="#9ecae1", alpha=0.55, label="three periodic solutions (jumps)"),
    "period-doubling": dict(facecolor="#fcbba1", edgecolor="C3", hatch="///", alpha=0.45,
                            label="period-2 (period-1 unstable, multiplier < -1)"),
    "neimark-sacker": dict(facecolor="#c7e9c0", edgecolor="C2", hatch="\\\\\\", alpha=0.5,
                           label="quasi-periodic (period-1 unstable, complex pair)"),
}
#: legend text of each kind of special point
POINT_LABELS = {"cusp": "cusp (two folds merge)", "fold-flip": "fold-flip (PD meets fold)",
                "fold-neimark-sacker": "fold-Neimark-Sacker", "extremum": "extremum (tip of a region)",
                "end": "end (edge of the range)"}
#: marker, colour of each kind of special point
POINT_MARKERS = {"cusp": ("*", "k"), "fold-flip": ("D", "C3"), "fold-neimark-sacker": ("D", "C2"),
                 "1:2 resonance": ("^", "C2"), "1:3 resonance": ("v", "C2"), "1:4 resonance": ("<", "C2"),
                 "extremum": ("o", "0.3"), "end": (".", "0.3")}


def _label(result, name):
    if name == "omega":
        return "excitation frequency ω (rad/s)"
    unit = dict(getattr(result.model, "units", ()) or ()).get(name, "-")
    return f"{name} ({unit})"


def _overlay(ax, result, overlay):
    """Draw a 2-D sweep underneath, faded; returns the legend patches of its motions."""
    spec = overlay.spec
    if spec.y is None or spec.x.name != result.parameters[0] or spec.y.name != result.parameters[1]:
        got = (spec.x.name, None if spec.y is None else spec.y.name)
        raise InputError(f"the overlay map must have x = {result.parameters[0]} and y = {result.parameters[1]}, "
                         f"got {got}")
    from qvsym.plotting.maps import plot_map

    before = len(ax.collections)
    plot_map(overlay, ax=ax)
    for mesh in ax.collections[before:]:
        mesh.set_alpha(0.45)
    legend = ax.get_legend()
    handles = list(legend.legend_handles) if legend is not None else []
    for h in handles:
        h.set_alpha(0.45)
    return handles


def plot_loci(result, ax=None, overlay=None, regions=True):
    """Draw the loci of ``result`` in the plane of its two parameters, the regions they bound
    (three periodic solutions, period-2, quasi-periodic) and the special points, with the
    parameter axes in the model's units. ``overlay``: a 2-D motion or amplitude map
    (:class:`~qvsym.sweep.engine.SweepResult`) over the same axes, drawn faded underneath.
    Returns the matplotlib Axes."""
    fresh = ax is None
    if fresh:
        _, ax = plt.subplots(figsize=(8.0, 5.2), constrained_layout=True)
    extra = _overlay(ax, result, overlay) if overlay is not None else []
    handles = {}
    if regions:
        for kind, poly in result.regions():
            style = REGION_STYLE[kind]
            ax.fill(poly[:, 0], poly[:, 1], **{k: v for k, v in style.items() if k != "label"}, lw=0)
            handles.setdefault(style["label"], Patch(**style))
        if handles:
            handles.setdefault("one periodic solution", Patch(facecolor="white", edgecolor="0.6",
                                                              label="one periodic solution"))
    for locus in result.loci:
        colour, label = LOCUS_STYLE[locus.kind]
        ax.plot(locus.a, locus.b, "-", color=colour, lw=1.6)
        handles.setdefault(label, Line2D([], [], color=colour, lw=1.6, label=label))
        if locus.valid is not None and not np.all(locus.valid):
            # the points outside the validity of H (or the amplitude limit): grey crosses over the line
            bad = ~np.asarray(locus.valid)
            ax.plot(locus.a[bad], locus.b[bad], "x", color="0.35", ms=3, zorder=4)
            note = "outside the validity of H (not used for regions)"
            handles.setdefault(note, Line2D([], [], ls="", marker="x", color="0.35", ms=4, label=note))
    _points(ax, result, handles)
    (alo, ahi), (blo, bhi) = result.ranges
    ax.set_xlim(alo, ahi)
    ax.set_ylim(blo, bhi)
    ax.set_xlabel(_label(result, result.parameters[0]))
    ax.set_ylabel(_label(result, result.parameters[1]))
    if fresh:
        fixed = "" if result.omega is None else f", w = {result.omega:g} rad/s"
        ax.set_title(f"{result.model.name}: bifurcation loci, H = {result.harmonics}{fixed}")
    ax.legend(handles=extra + list(handles.values()), loc="upper left", bbox_to_anchor=(1.01, 1.0),
              fontsize="small", frameon=False)
    ax.grid(True, alpha=0.3)
    return ax


def _points(ax, result, handles):
    """Mark the special points; name the cusps, fold-flips, extrema and resonances with their
    coordinates (text above the point when it lies in the lower half of the chart, else below)."""
    (blo, bhi) = result.ranges[1]
    for p in result.points:
        marker, colour = POINT_MARKERS.get(p.kind, ("x", "k"))
        size = 12 if p.kind == "cusp" else 7
        face = "none" if p.kind == "extremum" else colour
        ax.plot([p.a], [p.b], marker, color=colour, ms=size, mfc=face, zorder=5)
        label = POINT_LABELS.get(p.kind, p.kind)
        handles.setdefault(label, Line2D([], [], ls="", marker=marker, color=colour, ms=size, mfc=face, label=label))
        if p.kind in ("cusp", "fold-flip", "extremum") or p.kind.endswith("resonance"):
            low = p.b < 0.5 * (blo + bhi)
            ax.annotate(f"{p.kind}\n({p.a:.4g}, {p.b:.4g})", (p.a, p.b), textcoords="offset points",
                        xytext=(7, 7 if low else -7), fontsize=7, va="bottom" if low else "top")
