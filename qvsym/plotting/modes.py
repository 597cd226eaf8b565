"""Figures of modal results: linear mode shapes, backbones and damped nonlinear modes.

Backbones carry no stability (a conservative branch is neutrally stable at best), so they are
drawn dash-dotted, damped nonlinear modes dotted, to stand apart from the solid (stable) and
dashed (unstable) branches of a forced response they are overlaid on.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["plot_linear_modes", "plot_mode", "plot_frequency_energy", "plot_damping"]


def _axes(ax, size=(7, 4.5)):
    if ax is None:
        _, ax = plt.subplots(figsize=size)
        return ax, True
    return ax, False


def _labels(ax, xlabel, ylabel):
    """Axis labels, unless the Axes already has them (an overlay keeps the host's labels)."""
    if not ax.get_xlabel():
        ax.set_xlabel(xlabel)
    if not ax.get_ylabel():
        ax.set_ylabel(ylabel)


def _label(mode):
    kind = "backbone" if mode.conservative else "damped nonlinear mode"
    return f"{kind} {mode.mode} (H = {mode.harmonics})"


def _style(mode, line):
    line = dict(line)
    line.setdefault("color", f"C{(mode.mode + 2) % 10}")
    line.setdefault("ls", "-." if mode.conservative else ":")
    line.setdefault("lw", 1.4)
    line.setdefault("label", _label(mode))
    return line


def plot_linear_modes(modes, ax=None, **bar):
    """Grouped bars of the mass-normalized shapes: one group per coordinate, one bar per mode.
    Returns the Axes."""
    ax, fresh = _axes(ax)
    coords = list(modes.model.coordinates)
    n = modes.n_modes
    x = np.arange(len(coords))
    width = 0.8 / n
    for j in range(n):
        ax.bar(x + (j - (n - 1) / 2) * width, modes.shapes[:, j], width,
               label=f"mode {j + 1}: {modes.frequency_hz[j]:.4g} Hz, ζ = {modes.damping_ratio[j]:.3g}", **bar)
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels([f"{c} ({modes.model.coordinate_unit(c)})" for c in coords])
    _labels(ax, "coordinate", "mode shape, mass-normalized (unit of q / √kg)")
    if fresh:
        ax.set_title(f"{modes.model.name}: linear modes at the static equilibrium")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax


def _mark_resonances(ax, mode, x, y):
    shown = {t.get_label() for t in ax.get_lines()}
    for r in mode.internal_resonances:
        label = f"{r.label} internal resonance (mode {r.mode})"
        ax.plot([x[r.index]], [y[r.index]], "*", color="C3", ms=10, mfc="none",
                label=label if label not in shown else None)
        shown.add(label)


def plot_mode(mode, ax=None, dof=None, quantity="max_abs", *, hz=False, **line):
    """Frequency-amplitude plot of a nonlinear mode against w (rad/s; f in Hz with ``hz``): ``quantity`` "max_abs"
    is max |q_dof(t)| (as the frequency-response curves draw it), "deflection" max
    |q_dof(t) - q_eq|, "amplitude" the first-harmonic amplitude. Returns the Axes."""
    from qvsym.errors import InputError

    ax, fresh = _axes(ax)
    i = mode.dof if dof is None else mode.layout.dof(dof)
    name = mode.layout.coordinates[i]
    unit = mode.model.coordinate_unit(name)
    choices = {"max_abs": (mode.max_abs, f"max |{name}(t)|"),
               "deflection": (mode.deflection, f"max |{name}(t) - {name}_eq|"),
               "amplitude": (lambda k: mode.amplitudes(k)[:, 1], f"|{name}| harmonic 1")}
    if quantity not in choices:
        raise InputError(f"quantity {quantity!r}: use one of {', '.join(choices)}")
    values, ylabel = choices[quantity]
    y = values(i)
    x = mode.omega / (2 * np.pi) if hz else mode.omega
    ax.plot(x, y, **_style(mode, line))
    _mark_resonances(ax, mode, x, y)
    _labels(ax, "frequency f (Hz)" if hz else "frequency ω (rad/s)", f"{ylabel} ({unit})")
    if fresh:
        ax.set_title(f"{mode.model.name}: {_label(mode)}")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax


def plot_frequency_energy(mode, ax=None, *, hz=False, **line):
    """Frequency-energy plot: w (rad/s; f in Hz with ``hz``) against the mean mechanical
    energy (J, log axis). Returns the Axes."""
    ax, fresh = _axes(ax)
    keep = mode.energy > 0
    per = 2 * np.pi if hz else 1.0
    ax.semilogx(mode.energy[keep], mode.omega[keep] / per, **_style(mode, line))
    if mode.internal_resonances:
        e = np.where(keep, mode.energy, np.nan)
        _mark_resonances(ax, mode, e, mode.omega / per)
    ax.axhline(mode.linear.omega[mode.mode - 1] / per, color="0.6", lw=0.8, ls=":")
    _labels(ax, "energy E = <T + V> (J)", "frequency f (Hz)" if hz else "frequency ω (rad/s)")
    if fresh:
        ax.set_title(f"{mode.model.name}: frequency-energy plot, {_label(mode)}")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3, which="both")
    return ax


def plot_damping(mode, ax=None, **line):
    """Modal damping ratio zeta = xi / (2 w) against the first-harmonic amplitude of the
    reference coordinate; the linear modal damping ratio dotted. Returns the Axes."""
    ax, fresh = _axes(ax)
    name = mode.coordinate
    ax.plot(mode.amplitude, mode.damping_ratio, **_style(mode, line))
    ax.axhline(mode.linear.damping_ratio[mode.mode - 1], color="0.6", lw=0.8, ls=":",
               label="linear modal damping ratio")
    _labels(ax, f"amplitude of {name}, harmonic 1 ({mode.model.coordinate_unit(name)})", "modal damping ratio ζ (-)")
    if fresh:
        ax.set_title(f"{mode.model.name}: {_label(mode)}")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax
