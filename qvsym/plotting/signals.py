"""Signals of one run: time histories, amplitude spectra and phase portraits."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["plot_simulation", "plot_simulation_overview", "plot_time_history", "plot_spectrum",
           "plot_phase_portrait", "readable_ticks"]


def plot_simulation(sim, b=0, dof=0, ax=None):
    """Time history of ``dof`` with the Poincare samples marked; returns the axes."""
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    i = sim.model.dof_index(dof)
    if sim.t.shape[0]:
        ax.plot(sim.t[:, b], sim.q[i, :, b], lw=0.8, color="C0", label="Newmark q(t)")
    T = 2 * np.pi / sim.omega[b]
    tk = T * np.arange(sim.transient, sim.periods + 1)
    ax.plot(tk, sim.poincare[i, :, b], ".", color="C3", ms=4, label="Poincare samples q(kT)")
    if sim.transient:
        ax.axvline(sim.transient * T, color="0.5", ls=":", lw=0.8, label="end of transient")
    ax.set_xlabel("time t (s)")
    name = sim.model.coordinates[i]
    ax.set_ylabel(f"{name} ({sim.model.coordinate_unit(name)})")
    ax.set_title(f"{sim.model.name}: w = {sim.omega[b]:.6g} rad/s (f = {sim.omega[b] / (2 * np.pi):.6g} Hz), "
                 f"S = {sim.steps_per_period}")
    ax.legend(loc="upper right", fontsize=7)
    return ax


def plot_simulation_overview(sim, b=0, dof=0, fig=None):
    """Time history with the Poincare samples (left) and the steady-state phase portrait
    (right) of trajectory ``b``; returns the Figure."""
    if fig is None:
        fig = plt.figure(figsize=(11, 3.8))
    axes = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2, 1]})
    plot_simulation(sim, b=b, dof=dof, ax=axes[0])
    i = sim.model.dof_index(dof)
    n = sim.model.n_dof
    name = sim.model.coordinates[i]
    unit = sim.model.coordinate_unit(name)
    if sim.t.shape[0]:
        keep = sim.t[:, b] >= sim.transient * sim.period[b]
        axes[1].plot(sim.q[i, keep, b], sim.qd[i, keep, b], lw=0.6, color="C0", label="steady state")
    axes[1].plot(sim.poincare[i, :, b], sim.poincare[n + i, :, b], ".", color="C3", ms=5, label="Poincare samples")
    axes[1].set_xlabel(f"{name} ({unit})")
    axes[1].set_ylabel(f"d{name}/dt ({unit}/s)")
    axes[1].set_title("phase portrait")
    axes[1].legend(fontsize=7)
    readable_ticks(axes[1])
    return fig


def plot_time_history(t, x, ax=None, label="x", unit="m"):
    """Time history x(t); returns the matplotlib Axes."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3))
    ax.plot(t, x, "-", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{label} ({unit})")
    return ax


def plot_spectrum(spectrum, ax=None, unit="m", axis="order", log=True):
    """Amplitude spectrum against exciter order (``axis="order"``) or Hz (``axis="hz"``)."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3))
    xs = spectrum.order if axis == "order" else spectrum.frequency
    ax.plot(xs, spectrum.amplitude, "-", lw=0.8)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("multiple of the exciter frequency (-)" if axis == "order" else "frequency (Hz)")
    ax.set_ylabel(f"amplitude ({unit})")
    return ax


def plot_phase_portrait(q, qd, poincare=None, ax=None, coordinate="x", units=("m", "m/s")):
    """Phase portrait q' against q, with the Poincare points on top.

    q, qd : arrays (S,) of one coordinate and its velocity; poincare : (2, K) or None.
    Returns the matplotlib Axes.
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    ax.plot(q, qd, "-", lw=0.5, color="0.5", label="trajectory")
    if poincare is not None:
        ax.plot(poincare[0], poincare[1], ".", ms=3, color="C3", label="Poincare section")
    ax.set_xlabel(f"{coordinate} ({units[0]})")
    ax.set_ylabel(f"{coordinate}' ({units[1]})")
    ax.legend(loc="best", fontsize="small")
    readable_ticks(ax)
    return ax


def readable_ticks(ax, nbins=5):
    """At most ``nbins`` ticks per axis, with a common power of ten moved to the axis end
    (so labels such as 0.0125 0.0150 0.0175 do not run into each other in a small panel)."""
    from matplotlib.ticker import MaxNLocator, ScalarFormatter

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=nbins))
        fmt = ScalarFormatter(useMathText=True)
        fmt.set_powerlimits((-2, 3))
        axis.set_major_formatter(fmt)
    return ax
