"""Figures of response quantities: transmissibility and FRF curves, ride comfort against w."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from qvsym.plotting.curve import BIFURCATION_MARKERS

__all__ = ["plot_transmissibility", "plot_comfort", "ratio_unit"]


def ratio_unit(num, den):
    """Unit of num / den for a label: "-" when they cancel."""
    if den is None or den in ("", "-", "1"):
        return num
    if num == den:
        return "-"
    if den == "m" and num.startswith("m/"):
        return "1/" + num[2:]
    return f"{num}/{den}"


def _segments(ax, x, y, stable, color, label, **line):
    """Stable parts solid, unstable dashed; one legend entry per style."""
    stable = np.ones(len(x), bool) if stable is None else np.asarray(stable, bool)
    first = {True: True, False: True}
    start = 0
    for j in range(1, len(x) + 1):
        if j == len(x) or stable[j] != stable[start]:
            seg = slice(start, min(j + 1, len(x)))
            s = bool(stable[start])
            tag = label if s else f"{label}, unstable"
            ax.plot(x[seg], y[seg], "-" if s else "--", color=color, label=tag if first[s] else None, **line)
            first[s] = False
            start = j


def _x(omega, hz):
    return np.asarray(omega, dtype=float) / (2 * np.pi) if hz else np.asarray(omega, dtype=float)


def _xlabel(ax, hz):
    ax.set_xlabel("excitation frequency f (Hz)" if hz else "excitation frequency ω (rad/s)")


def plot_transmissibility(curves, output, reference=None, *, hz=False, linear=True, labels=None, ax=None,
                          log=True):
    """|output| / |reference| at the exciter frequency against w (or f with ``hz``).

    Parameters
    ----------
    curves : Curve or sequence of Curve
        Frequency-response curves of models with that output (stable solid, unstable dashed,
        bifurcations marked).
    output : str
        An output, input or coordinate of the model.
    reference : str, optional
        The input (or other quantity) to divide by; default the model's first input. For a
        model without inputs the output's own amplitude (an FRF to the exciter) is drawn.
    linear : bool
        Also draw the model linearized at rest (the exact linear FRF) over the same range.
    labels : sequence of str, optional
        Legend label of each curve.
    log : bool
        Logarithmic ordinate.

    Returns
    -------
    matplotlib.axes.Axes
    """
    from qvsym.hb.response import curve_response, default_reference, linear_curve_response, transmissibility

    curves = [curves] if hasattr(curves, "omega") else list(curves)
    fresh = ax is None
    if fresh:
        _, ax = plt.subplots(figsize=(7, 4.5))
    model = curves[0].model
    reference = default_reference(model, output) if reference is None else reference

    def gain(curve_like, at="points"):
        out = curve_like(output, at)
        if reference is None:
            return out, np.abs(out.phasor())
        return out, np.abs(transmissibility(out, curve_like(reference, at)))

    for i, curve in enumerate(curves):
        color = f"C{i}"
        label = labels[i] if labels else (f"{curve.model.name}, H = {curve.harmonics}" if len(curves) > 1
                                          else f"nonlinear, H = {curve.harmonics}")
        out, T = gain(lambda n, at, c=curve: curve_response(c, n, at))
        _segments(ax, _x(out.omega, hz), T, out.stable, color, label)
        if curve.bifurcations:
            _, bT = gain(lambda n, at, c=curve: curve_response(c, n, "bifurcations"))
            shown = {t.get_label() for t in ax.get_lines()}
            for b, value in zip(curve.bifurcations, bT):
                m, c = BIFURCATION_MARKERS.get(b.kind, ("x", "k"))
                ax.plot([_x(b.omega, hz)], [value], m, color=c, mfc="none", ms=7,
                        label=b.kind if b.kind not in shown else None)
                shown.add(b.kind)
    if linear:
        lo = min(float(np.min(c.omega)) for c in curves)
        hi = max(float(np.max(c.omega)) for c in curves)
        omega = np.linspace(lo, hi, 600)
        _, T = gain(lambda n, at: linear_curve_response(model, n, omega, method=curves[0].method))
        ax.plot(_x(omega, hz), T, "-", color="0.45", lw=1.0, label="linearized at rest", zorder=1)
    unit = ratio_unit(model.unit_of(output), None if reference is None else model.unit_of(reference))
    name = f"|{output}| / |{reference}|" if reference is not None else f"|{output}| at ω"
    ax.set_ylabel(f"{name} ({unit})")
    _xlabel(ax, hz)
    if log:
        ax.set_yscale("log")
    if fresh:
        ax.set_title(f"{model.name}: transmissibility of {output}" if reference is not None
                     else f"{model.name}: frequency response of {output}")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3, which="both")
    return ax


def plot_comfort(comfort, *, hz=False, fig=None):
    """Ride comfort against w: plain and Wk- (vertical) or Wd-weighted (horizontal) RMS of the
    acceleration; the dynamic tire load ratio(s); the RMS of travel outputs if the model has them. Stable solid,
    unstable dashed. Returns the Figure."""
    travel = [n for n in comfort.rms if n.startswith("travel")]
    panels = 2 + bool(travel) if comfort.tire_load_ratio else 1 + bool(travel)
    if fig is None:
        fig, axes = plt.subplots(panels, 1, figsize=(7, 2.6 * panels + 0.6), sharex=True, squeeze=False)
        axes = axes[:, 0]
    else:
        axes = fig.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]
    x = _x(comfort.omega, hz)
    acc = comfort.acceleration
    ax = axes[0]
    _segments(ax, x, comfort.rms[acc], comfort.stable, "C0", "RMS")
    if comfort.wk is not None:
        _segments(ax, x, comfort.wk, comfort.stable, "C1", "Wk-weighted RMS (ISO 2631-1, vertical)")
    if comfort.wd is not None:
        _segments(ax, x, comfort.wd, comfort.stable, "C2", "Wd-weighted RMS (ISO 2631-1, horizontal)")
    ax.set_ylabel(f"{acc} ({comfort.units.get(acc, 'm/s^2')})")
    ax.legend(loc="best", fontsize="small")
    k = 1
    if comfort.tire_load_ratio:
        ax = axes[k]
        for i, (n, v) in enumerate(comfort.tire_load_ratio.items()):
            _segments(ax, x, v, comfort.stable, f"C{i + 3}", f"RMS of {n}")
        ax.axhline(1 / np.sqrt(2), color="0.5", lw=0.8, ls=":", label="1/√2 (sinusoidal load reaches the static load)")
        ax.set_ylabel("dynamic tire load ratio (-)")
        ax.legend(loc="best", fontsize="small")
        k += 1
    if travel:
        ax = axes[k]
        for i, n in enumerate(travel):
            _segments(ax, x, comfort.rms[n], comfort.stable, f"C{i + 5}", f"RMS of {n}")
        ax.set_ylabel(f"suspension travel ({comfort.units.get(travel[0], 'm')})")
        ax.legend(loc="best", fontsize="small")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    _xlabel(axes[-1], hz)
    fig.suptitle(f"{comfort.model.name}: ride comfort and road holding")
    return fig
