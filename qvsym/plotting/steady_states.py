"""Figure of a complete response: every branch, isolas marked."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["plot_complete"]


def plot_complete(response, ax=None, dof=None, harmonic=1):
    """Draw every branch of a :class:`~qvsym.steady_states.complete.CompleteResponse`: the
    amplitude of ``harmonic`` (default 1; None for max |q(t)|) of ``dof`` versus the excitation
    frequency (or the continued parameter), stable parts solid, unstable dashed; the main curve in blue, isolas in red
    (labelled with their frequency range), other branches in orange. Returns the Axes."""
    fresh = ax is None
    if fresh:
        _, ax = plt.subplots(figsize=(7, 4.5))
    main = response.branches[0]
    i = main.layout.dof(main.dof if dof is None else dof)
    name = main.layout.coordinates[i]
    shown = set()
    for k, b in enumerate(response.branches):
        y = b.max_abs(i) if harmonic is None else b.amplitudes(i)[:, int(harmonic)]
        x = np.asarray(b.values)
        unit = " rad/s" if b.parameter is None else ""
        kind = "main curve" if k == 0 else (f"isola {x.min():.3g}-{x.max():.3g}{unit}" if b.isola else "branch")
        color = "C0" if k == 0 else ("C3" if b.isola else "C1")
        stable = np.asarray(b.stable, dtype=bool)
        start = 0
        for j in range(1, len(x) + 1):
            if j == len(x) or stable[j] != stable[start]:
                seg = slice(start, min(j + 1, len(x)))
                label = f"{kind}, {'stable' if stable[start] else 'unstable'}"
                ax.plot(x[seg], y[seg], "-" if stable[start] else "--", color=color,
                        label=label if label not in shown else None)
                shown.add(label)
                start = j
    ylabel = f"max |{name}(t)|" if harmonic is None else f"|{name}| harmonic {harmonic}"
    if main.parameter is None:
        ax.set_xlabel("excitation frequency ω (rad/s)")
    else:
        unit = main.model.unit_of(main.parameter)
        ax.set_xlabel(f"{main.parameter}" + (f" ({unit})" if unit else "") + f" at ω = {main.omega[0]:.4g} rad/s")
    ax.set_ylabel(f"{ylabel} ({main.model.coordinate_unit(name)})")
    if fresh:
        ax.set_title(f"{main.model.name}, H = {main.harmonics}: {len(response.branches)} branches, "
                     f"{len(response.isolas)} isola(s)")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax
