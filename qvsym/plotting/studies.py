"""Figures of studies: families of curves and the verification of IHBM by Newmark."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

__all__ = ["plot_family", "plot_verification"]


def plot_family(study, ax=None, dof=None):
    """The curves of an frc study on one Axes (stable solid, unstable dashed, bifurcations
    marked, one colour per value), returned; or stacked bifurcation diagrams, one panel per
    value (``ax`` may then be a sequence of Axes, one per member), and the Figure returned."""
    unit = dict(study.model.units).get(study.parameter, "")
    if study.kind == "frc":
        if ax is None:
            _, ax = plt.subplots(figsize=(7.5, 4.8))
        for k, (v, c) in enumerate(zip(study.values, study.items)):
            c.plot(ax=ax, dof=dof, color=f"C{k % 10}")
            ax.lines[-1].set_label(None)
        handles = [Line2D([], [], color=f"C{k % 10}", label=f"{study.parameter} = {v:g} {unit}")
                   for k, v in enumerate(study.values)]
        handles += [Line2D([], [], color="k", ls="-", label="stable"),
                    Line2D([], [], color="k", ls="--", label="unstable"),
                    Line2D([], [], color="k", marker="o", mfc="none", ls="", label="fold (jump)")]
        ax.legend(handles=handles, fontsize="small", loc="upper left")
        ax.set_title(f"{study.model.name}: influence of {study.parameter}")
        return ax
    if ax is None:
        fig, axes = plt.subplots(len(study.items), 1, figsize=(7.5, 2.4 * len(study.items)), sharex=True,
                                 squeeze=False)
        axes = list(axes[:, 0])
    else:
        axes = list(ax) if hasattr(ax, "__len__") else [ax]
        if len(axes) != len(study.items):
            from qvsym.errors import InputError

            raise InputError(f"a bifurcation study has {len(study.items)} panels: give that many Axes as ax")
        fig = axes[0].figure
    for a, v, d in zip(axes, study.values, study.items):
        d.plot(ax=a)
        a.set_title(f"{study.parameter} = {v:g} {unit}", fontsize="small")
    fig.suptitle(f"{study.model.name}: bifurcation diagrams for several {study.parameter}")
    fig.tight_layout()
    return fig


def plot_verification(verification, ax=None, *, hz=False):
    """The FRC (stable solid, unstable dashed, bifurcations) with the Newmark max |q| overlaid
    (against the frequency in Hz with ``hz``)."""
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4.5))
    verification.curve.plot(ax=ax, dof=verification.dof, hz=hz)
    ok = verification.passed
    x = verification.omega / (2 * np.pi) if hz else verification.omega
    ax.plot(x[ok], verification.newmark_max_abs[ok], "x", color="C3", ms=8, mew=1.5,
            label=f"Newmark, S = {verification.steps_per_period} (agrees)")
    if (~ok).any():
        ax.plot(x[~ok], verification.newmark_max_abs[~ok], "+", color="k", ms=10, mew=1.5,
                label="Newmark (disagrees)")
    ax.legend(loc="best", fontsize="small")
    ax.set_title(f"{verification.curve.model.name}: IHBM (H = {verification.harmonics}) verified by Newmark")
    return ax
