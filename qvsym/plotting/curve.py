"""Figures of continuation results: branches with stability and bifurcations."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["plot_curve", "BIFURCATION_MARKERS", "UNCONVERGED_LABEL"]

#: legend entry of the cross drawn over a bifurcation marked unconverged (too few harmonics)
UNCONVERGED_LABEL = "unconverged in H (x)"

#: marker and colour of each kind of bifurcation point
BIFURCATION_MARKERS = {"fold": ("o", "k"), "period-doubling": ("s", "C3"), "neimark-sacker": ("D", "C2"),
                       "branch-point": ("^", "C1")}


def plot_curve(curve, ax=None, dof=None, harmonic=None, *, hz=False, **line):
    """Draw the branch: max |q| (or the amplitude of ``harmonic``) of ``dof`` versus the
    continuation variable (the frequency in Hz with ``hz``); stable parts solid, unstable
    dashed, bifurcations marked. Returns the matplotlib Axes."""
    fresh = ax is None
    if fresh:
        _, ax = plt.subplots(figsize=(7, 4.5))
    tag = f", v = {curve.subharmonic}" if curve.subharmonic > 1 else ""
    dof = curve.dof if dof is None else dof
    i = curve.layout.dof(dof)
    name = curve.layout.coordinates[i]
    if harmonic is None:
        y = curve.max_abs(dof)
        ylabel = f"max |{name}(t)|"
    else:
        y = curve.amplitudes(dof)[:, int(harmonic)]
        ylabel = f"|{name}| harmonic {harmonic}"
    per_hz = 2 * np.pi if hz and curve.parameter is None else 1.0
    x = np.asarray(curve.values) / per_hz
    color = line.pop("color", "C0")
    stable = np.asarray(curve.stable, dtype=bool)
    first = {True: True, False: True}
    start = 0
    for j in range(1, len(x) + 1):
        if j == len(x) or stable[j] != stable[start]:
            seg = slice(start, min(j + 1, len(x)))
            s = bool(stable[start])
            ax.plot(x[seg], y[seg], "-" if s else "--", color=color,
                    label=(("stable" if s else "unstable") + tag) if first[s] else None, **line)
            first[s] = False
            start = j
    shown = {t.get_label() for t in ax.get_lines()}
    for b in curve.bifurcations:
        m, c = BIFURCATION_MARKERS.get(b.kind, ("x", "k"))
        if harmonic is None:
            yb = curve.max_abs_of(b.Q, dof)
        else:
            yb = curve.layout.amplitudes(b.Q, dof)[int(harmonic)]
        ax.plot([b.value / per_hz], [yb], m, color=c, mfc="none", ms=7,
                label=b.kind if b.kind not in shown else None)
        shown.add(b.kind)
        if b.converged is False:   # the harmonics above H are not negligible here
            ax.plot([b.value / per_hz], [yb], "x", color="C3", ms=9, mew=1.2,
                    label=UNCONVERGED_LABEL if UNCONVERGED_LABEL not in shown else None)
            shown.add(UNCONVERGED_LABEL)
    unit = dict(getattr(curve.model, "units", ()) or ())
    if curve.parameter is None:
        ax.set_xlabel("excitation frequency f (Hz)" if hz else "excitation frequency ω (rad/s)")
    else:
        ax.set_xlabel(f"{curve.parameter} ({unit.get(curve.parameter, '-')})")
    ax.set_ylabel(f"{ylabel} ({curve.model.coordinate_unit(name)})")
    if fresh:
        ax.set_title(f"{curve.model.name}, H = {curve.harmonics}{tag}")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax
