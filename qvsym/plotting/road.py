"""Figures of the car on a road: a profile, time histories of a road run, an output's PSD
against the exact linear answer, and a speed x class study."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["plot_profile", "plot_road_response", "plot_road_psd", "plot_road_grid"]


def plot_profile(profile, ax=None, span=None):
    """Elevation (mm) against distance (m) of a :class:`~qvsym.road.profile.RoadProfile`
    over ``span`` = (s0, s1) m (default all); returns the Axes."""
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 2.8))
    s0, s1 = (0.0, profile.length) if span is None else (float(span[0]), float(span[1]))
    n = int(min(max((s1 - s0) / profile.ds * 4, 200), 200_000))
    s = np.linspace(s0, s1 if profile.periodic else min(s1, profile.length), n)
    ax.plot(s, 1e3 * profile.elevation(s), "-", lw=0.8, color="C0")
    ax.set_xlabel("distance s (m)")
    ax.set_ylabel("elevation z (mm)")
    ax.set_title(profile.name)
    return ax


def _unit(model, name):
    return model.unit_of(name.removesuffix("_dot")) + ("/s" if name.endswith("_dot") else "")


def plot_road_response(res, names=None, member=0, fig=None):
    """Time histories of ``names`` (default: the first road input and up to three outputs)
    of member ``member`` of a :class:`~qvsym.vehicle.road_response.RoadResponse`, the
    statistics window shaded; returns the Figure."""
    m = res.model
    if names is None:
        names = list(m.input_names[:1]) + list(m.output_names[:3])
    names = list(names)
    if fig is None:
        fig = plt.figure(figsize=(8, 1.9 * len(names) + 0.6))
    axes = np.atleast_1d(fig.subplots(len(names), 1, sharex=True))
    for ax, name in zip(axes, names):
        x = res.signal(name)[:, int(member)]
        ax.plot(res.t, x, "-", lw=0.6, color="C0")
        if res.settle > 0:
            ax.axvspan(0.0, res.settle, color="0.85", lw=0, label="settling (dropped)")
        ax.set_ylabel(f"{name} ({_unit(m, name)})")
    axes[-1].set_xlabel("time t (s)")
    cls = f"class {res.road_class}, " if res.road_class else ""
    axes[0].set_title(f"{m.name}: {cls}{res.speed[int(member)]:g} m/s")
    if res.settle > 0:
        axes[0].legend(loc="upper right", fontsize=7)
    return fig


def plot_road_psd(res, name, spectrum=None, member=0, ax=None):
    """Welch PSD of output ``name`` of a road run (solid) and, with ``spectrum`` (a
    :class:`~qvsym.vehicle.road_spectral.RoadSpectrum` at the run's speed), the exact
    linear PSD (dashed black); log-log against frequency in Hz over the road's band (the
    spectral answer is zero outside it); returns the Axes."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 3.8))
    V = float(res.speed[int(member)])
    lo, hi = res.profiles[int(member)]["left"]["band"]
    f, S = res.psd(name, member=member)
    keep = (f > 0) & (f >= 0.5 * lo * V) & (f <= 1.5 * hi * V)
    ax.loglog(f[keep], S[keep], "-", lw=0.9, color="C0", label="time domain, Welch (the model as given)")
    if spectrum is not None:
        exact = spectrum.psd_of(name, f[keep], speed=V)
        ax.loglog(f[keep], np.where(exact > 0, exact, np.nan), "--", color="k", lw=1.0,
                  label="exact linear answer (linearised at rest)")
    top = float(np.max(S[keep])) if np.any(keep) else 1.0
    ax.set_ylim(top * 1e-6, top * 3)
    unit = _unit(res.model, name)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"PSD of {name} ({unit}^2/Hz)")
    ax.set_title(f"{res.model.name}: class {res.road_class or '-'}, {V:g} m/s")
    ax.legend(fontsize=8)
    return ax


def plot_road_grid(grid, name="aw", fig=None):
    """The seed mean of field ``name`` of a speed x class study against speed (km/h), one
    line per class; returns the Figure."""
    if fig is None:
        fig = plt.figure(figsize=(6.5, 4))
    ax = fig.subplots()
    speeds = np.asarray(grid.spec.speeds) * 3.6
    values = grid.seed_mean(name)
    for j, c in enumerate(grid.spec.classes):
        ax.plot(speeds, values[:, j], "o-", ms=3, lw=1.0, label=f"class {c}")
    ax.set_xlabel("speed (km/h)")
    label = {"aw": f"ISO 2631-1 a_w of {grid.spec.acceleration} ({grid.spec.weighting}, m/s^2)",
             "vdv": "VDV (m/s^1.75)"}.get(name, name)
    ax.set_ylabel(label)
    ax.set_yscale("log")
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_title(f"{grid.spec.model.name}: seed mean of {len(grid.spec.seeds)} road(s), {grid.spec.duration:g} s each")
    ax.legend(fontsize=7, ncol=2)
    return fig
