"""The sections beyond the seed paper: modes, backbone and damped nonlinear mode of the
quarter vehicle, and the design chart of jumps and period doubling drawn from the
two-parameter bifurcation loci."""

from __future__ import annotations

import numpy as np

from qvsym.studies.report import Section, params_text

__all__ = ["section_modes", "section_design_chart"]


def section_modes(rep, ctx):
    """Linear modes of the presets; the quarter vehicle's backbone among its forced curves, and the
    peaks that single-nonlinear-mode theory predicts from the damped nonlinear mode."""
    import matplotlib.pyplot as plt

    from qvsym.modal.backbone import backbone
    from qvsym.hb.frc import frc
    from qvsym.modal.linear import modes
    from qvsym.modal.nonlinear import nonlinear_mode
    from qvsym.model.presets import PRESETS

    s = Section("modes", "Modes: natural frequencies, backbone and damped nonlinear mode")
    rows = []
    for name in PRESETS:
        lin = modes(name)
        for j in range(lin.n_modes):
            rows.append((name, j + 1, f"{lin.omega[j]:.4f}", f"{lin.frequency_hz[j]:.4f}",
                         f"{lin.damping_ratio[j]:.4f}", lin.model.coordinates[lin.dominant_dof(j + 1)],
                         "yes" if lin.proportional else "no (complex modes)"))
    s.p("Linear modes at the static equilibrium (found by Newton on the generated functions, the exciter "
        "switched off): undamped natural frequencies, damping ratios from the complex eigenvalues, and the "
        "coordinate with the largest kinetic energy in each mode.")
    s.table(["preset", "mode", "w (rad/s)", "f (Hz)", "damping ratio", "dominant", "proportional damping"], rows)
    base, H = ctx["base"], ctx["H"]
    curves = [frc(base.with_params(me=me), omega=(3.0, 14.0), harmonics=H) for me in ctx["me_values"][:3]]
    a_max = 1.05 * max(float(np.max(c.amplitudes()[:, 1])) for c in curves)
    bb = backbone(base, 1, amplitude=(0.0, a_max), harmonics=H)
    damped = nonlinear_mode(base, 1, amplitude=(0.0, a_max), harmonics=H)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    table = []
    from matplotlib.lines import Line2D

    handles = []
    for k, (me, c) in enumerate(zip(ctx["me_values"], curves)):
        c.plot(ax=ax, harmonic=1, color=f"C{k}")
        handles.append(Line2D([], [], color=f"C{k}", label=f"forced, me = {me:g} kg m (unstable dashed)"))
        peak, pred = c.peak(1), damped.forced_peak(base.with_params(me=me))
        if peak is not None and pred is not None:
            ax.plot([pred.omega], [pred.amplitude], "x", color=f"C{k}", ms=8)
            table.append((f"{me:g}", f"{peak.omega:.4f}", f"{peak.amplitude * 1e3:.3f}", f"{pred.omega:.4f}",
                          f"{pred.amplitude * 1e3:.3f}", f"{100 * (pred.amplitude / peak.amplitude - 1):+.2f} %"))
    bb.plot(ax=ax, quantity="amplitude", color="k")
    damped.plot(ax=ax, quantity="amplitude", color="0.4")
    handles += [Line2D([], [], color="k", ls="-.", label="backbone (conservative)"),
                Line2D([], [], color="0.4", ls=":", label="damped nonlinear mode"),
                Line2D([], [], color="k", ls="", marker="o", mfc="none", label="fold"),
                Line2D([], [], color="k", ls="", marker="x", label="peak predicted from the damped mode")]
    ax.set_title(f"quarter-vehicle: backbone and forced responses, H = {H} ({params_text(base, ['c1'])})")
    ax.legend(handles=handles, fontsize="small", loc="upper left")
    s.fig(rep.save_figure(fig, "backbone"),
          "First-harmonic amplitude of x against w: forced responses for several exciter amplitudes (stable solid, "
          "unstable dashed), the backbone of the conservative system (dash-dotted), the damped nonlinear mode "
          "(dotted) and the resonance peaks predicted from it by single-nonlinear-mode theory (crosses).")
    s.table(["me (kg m)", "FRC peak w (rad/s)", "FRC peak a1 (mm)", "predicted w", "predicted a1 (mm)",
             "difference"], table)
    s.p(f"The backbone starts at the linear frequency {bb.omega[0]:.4f} rad/s and hardens to {bb.omega[-1]:.4f} "
        f"rad/s at a first-harmonic amplitude of {bb.amplitude[-1] * 1e3:.1f} mm; the forced curves bend around it. "
        f"The damped nonlinear mode (extended periodic motion concept) has damping ratio {damped.damping_ratio[0]:.4f} "
        f"at small amplitude (the linear c1 / (2 sqrt(k1 m))) and {damped.damping_ratio[-1]:.4f} at the largest: the "
        "damping force c1 x' stays, the frequency rises, and c2 x'^2 dissipates nothing over a harmonic cycle.")
    s.phenomena.append(("hardening backbone (free-vibration frequency rises with amplitude)",
                        params_text(base, ["k1", "k2", "k3"]),
                        f"w = {bb.omega[0]:.3f} -> {bb.omega[-1]:.3f} rad/s at a1 = {bb.amplitude[-1] * 1e3:.1f} mm, "
                        f"IHBM backbone H = {H}"))
    rep.save_data("modes", {"linear": [modes(name).to_json() for name in PRESETS], "backbone": bb.to_json(),
                            "damped": damped.to_json()})
    return s


def _design_loci(rep, ctx, model, name, rng, stem, text):
    """One chart of the design-chart section: fold and period-doubling loci in (w, name), started
    from the frequency responses at the model's value of ``name`` (up and down the range)."""
    from qvsym.locus.loci import loci

    H = 3 if ctx["quick"] else 5
    r = loci(model, omega=(5.0, 25.0), param={name: rng}, kinds=("fold", "pd"), harmonics=H,
             start_values=[model.params[name]], max_step=0.04)
    ax = r.plot()
    ax.set_title(f"quarter-vehicle: jumps and period doubling in (w, {name}), {text}, H = {H}", fontsize="medium")
    rep.save_data(stem, r.to_json())
    return r, rep.save_figure(ax.figure, stem)


def _special(result, kind, locus_kind, largest):
    """The special point of ``kind`` on a locus of ``locus_kind`` with the smallest (largest)
    value of the second parameter, or None."""
    pts = [p for p in result.points if p.kind == kind and result.loci[p.locus].kind == locus_kind]
    return (max if largest else min)(pts, key=lambda p: p.b) if pts else None


def _pd_inside_jumps(result):
    """True when every period-doubling locus lies inside a region of three periodic solutions."""
    from qvsym.locus.regions import polygon_contains

    regions = [poly for kind, poly in result.regions() if kind == "fold"]
    pd = result.of_kind("period-doubling")
    return bool(pd and regions) and all(any(polygon_contains(r, a, b) for r in regions)
                                        for c in pd for a, b in zip(c.a[1:-1], c.b[1:-1]))


def section_design_chart(rep, ctx):
    """Stability charts of quarter-vehicle from the bifurcation loci: (w, me) at the default
    damping and (w, c1) at the default exciter, with what they mean for the choice of both."""
    s = Section("design_chart", "Design chart: where the jumps and the period doubling live")
    model = ctx["model"]
    units = dict(model.units)
    s.p("Each curve below is a locus of bifurcation points continued in two parameters (qvsym loci): the fold "
        "locus bounds the region of three coexisting periodic solutions, where the response jumps; the "
        "period-doubling locus bounds the region where the small-amplitude period-1 motion is unstable through a "
        "Floquet multiplier below -1 and the motion is period-2. The loci are solutions of augmented "
        "harmonic-balance systems with exact second derivatives, not read off a grid; the special points are "
        "located on them.")
    c1, me = model.params["c1"], model.params["me"]
    r_me, stem = _design_loci(rep, ctx, model, "me", (0.5, 8.0), "design_chart_me", f"c1 = {c1:g} N s/m")
    s.fig(stem, "Stability chart in exciter frequency and unbalance at the default damping: fold loci (black) with "
          "the cusp, period-doubling locus (red) with its tip; shaded the regions they bound.")
    r_c1, stem = _design_loci(rep, ctx, model, "c1", (50.0, 1500.0), "design_chart_c1", f"me = {me:g} kg m")
    s.fig(stem, "Stability chart in exciter frequency and linear damping at the default exciter unbalance.")
    rows = []
    for r in (r_me, r_c1):
        b = r.parameters[1]
        rows += [(f"(w, {b})", f"{p.kind} ({r.loci[p.locus].kind} locus)", f"{p.a:.4f}",
                  f"{p.b:.4g} {units.get(b, '')}".strip(), f"{p.amplitude * 1e3:.2f}", p.note)
                 for p in r.points]
    s.table(["chart", "special point", "w (rad/s)", "second parameter", "max abs x (mm)", "note"], rows)
    found = {"cusp_me": _special(r_me, "cusp", "fold", False), "tip_me": _special(r_me, "extremum", "period-doubling", False),
             "cusp_c1": _special(r_c1, "cusp", "fold", True), "tip_c1": _special(r_c1, "extremum", "period-doubling", True),
             "edge_me": min((p for p in r_me.points if p.kind == "end" and p.note.startswith("omega = 25")),
                            key=lambda p: p.b, default=None)}
    if found["cusp_me"] is not None:
        p = found["cusp_me"]
        s.phenomena.append(("cusp: the jump region begins", f"c1 = {c1:g} N s/m",
                            f"fold loci merge at me = {p.b:.4f} kg m, w = {p.a:.4f} rad/s (IHBM loci)"))
    if found["cusp_c1"] is not None:
        p = found["cusp_c1"]
        s.phenomena.append(("cusp: the jump region ends", f"me = {me:g} kg m",
                            f"fold loci merge at c1 = {p.b:.1f} N s/m, w = {p.a:.4f} rad/s (IHBM loci)"))
    if found["tip_me"] is not None and found["tip_c1"] is not None:
        s.phenomena.append(("period-2 region (period doubling of the low branch)", f"c1 = {c1:g} N s/m; me = {me:g} kg m",
                            f"for me above {found['tip_me'].b:.3f} kg m and for c1 below {found['tip_c1'].b:.1f} N s/m "
                            "(tips of the period-doubling loci)"))
    s.p(_design_text(found, c1, me, _pd_inside_jumps(r_me)))
    return s


def _design_text(found, c1, me, inside):
    """What the two charts mean for the choice of damping and exciter amplitude."""
    parts = []
    cusp, edge, tip = found["cusp_me"], found["edge_me"], found["tip_me"]
    if cusp is not None:
        parts.append(f"With the default damping c1 = {c1:g} N s/m the response is single-valued (no jumps) only for "
                     f"an exciter unbalance below me = {cusp.b:.3f} kg m; above it a frequency band with three periodic "
                     f"solutions opens at w = {cusp.a:.2f} rad/s and widens quickly"
                     + (f", and from me = {edge.b:.2f} kg m on its upper edge lies beyond 25 rad/s (the resonance "
                        "hardly turns back)." if edge is not None else "."))
    if tip is not None:
        parts.append(f"Period doubling of the small-amplitude branch needs me above {tip.b:.2f} kg m; it then "
                     f"occupies a band starting near w = {tip.a:.1f} rad/s (about twice the natural frequency)"
                     + (", inside the jump region: there the low branch is period-2 while the resonant branch "
                        "coexists." if inside else "."))
    cusp_c1, tip_c1 = found["cusp_c1"], found["tip_c1"]
    if cusp_c1 is not None and tip_c1 is not None:
        parts.append(f"At the default exciter me = {me:g} kg m the period doubling disappears for c1 above "
                     f"{tip_c1.b:.0f} N s/m, and the jumps only for c1 above {cusp_c1.b:.0f} N s/m "
                     f"({cusp_c1.b / c1:.1f} times the default damping). Damping is therefore the lever against period "
                     "doubling; against jumps at this exciter it takes much more, and lowering the exciter amplitude "
                     "below the cusp removes both.")
    return " ".join(parts) or "No locus was found in the chosen ranges."
