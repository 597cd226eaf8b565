"""The frequency-domain sections of the seed paper's study: the model, the influence of the
damping and of the exciter amplitude, the hysteresis against the exciter amplitude, the
super-harmonic resonances, the verification of IHBM by Newmark and the period doubling of
the low branch (each a function ``section_<name>(report, context) -> Section``)."""

from __future__ import annotations

import numpy as np

from qvsym.studies.report import Section, params_text

__all__ = ["section_model", "section_damping", "section_exciter", "section_hysteresis", "section_superharmonic",
           "section_verification", "section_period_doubling"]


# ============================================================================ sections
def section_model(rep, ctx):
    s = Section("model", "Model and parameter values")
    m = ctx["model"]
    s.p("Equation (SI units; x in m, t in s, w in rad/s): m x'' + c1 x' + c2 x'^2 + k1 x + k2 x^2 + k3 x^3 "
        "= me w^2 cos(w t). The paper's model section is lost and this model is qvsym's reconstruction "
        "(docs/design.md section 1), not the paper's own equation.")
    units = dict(m.units)
    s.table(["parameter", "default", "unit", "used in the frequency-response studies"],
            [(k, f"{v:g}", units.get(k, ""), f"{ctx['base'].params[k]:g}") for k, v in m.parameters])
    wn = float(np.sqrt(m.params["k1"] / m.params["m"]))
    s.p(f"Linear natural frequency w_n = sqrt(k1/m) = {wn:.3f} rad/s ({wn / 2 / np.pi:.3f} Hz); damping ratio "
        f"c1 / (2 sqrt(k1 m)) = {m.params['c1'] / (2 * np.sqrt(m.params['k1'] * m.params['m'])):.3f}.")
    s.p("Tuning: with the default me = 5.5 kg m the exciter force me w^2 outgrows the damping along the "
        "hardening backbone (the single-harmonic upper branch ends only if c1 > sqrt(3/4 k3 me^2/m) = "
        f"{np.sqrt(0.75 * m.params['k3'] * 5.5**2 / m.params['m']):.0f} N s/m), so the resonance never turns "
        "back. The frequency-response studies use me = 1.5 kg m, where the hardening curve folds; the "
        "time-domain studies state their parameters where they appear.")
    s.p("Liouville invariant (docs/design.md section 10.1): with damping c1 x' + c2 x'^2 depending on x' only, the Floquet "
        "multipliers of any T-periodic orbit multiply to exp(-c1 T/m) < 1, so this single-DOF model has no "
        "Neimark-Sacker bifurcation and no quasi-periodic route; the quasi-periodic case below uses the "
        "2-DOF quarter car.")
    rep.save_data("model", {"name": m.name, "defaults": m.params, "study": ctx["base"].params,
                            "equation": "m x'' + c1 x' + c2 x'^2 + k1 x + k2 x^2 + k3 x^3 = me w^2 cos(w t)"})
    return s


def _family_section(rep, ctx, key, title, parameter, values, text):
    from qvsym.studies.family import frc_family

    s = Section(key, title)
    base = ctx["base"]
    study = frc_family(base, parameter, values, omega=ctx["omega"], harmonics=ctx["H"])
    ax = study.plot()
    s.fig(rep.save_figure(ax.figure, key),
          f"Amplitude-frequency curves of quarter-vehicle for several {parameter} (H = {ctx['H']}); stable "
          "solid, unstable dashed, folds (jump points) circled.")
    rep.save_data(key, study.to_json())
    rows = []
    for v, c in zip(study.values, study.items):
        folds = sorted(b.omega for b in c.bifurcations if b.kind == "fold")
        i = int(np.argmax(c.max_abs()))
        rows.append((f"{v:g}", f"{c.omega[i]:.3f}", f"{c.max_abs()[i] * 1e3:.2f}",
                     ", ".join(f"{w:.3f}" for w in folds) or "none", c.status))
        if len(folds) >= 2:
            s.phenomena.append(("multi-valued hardening resonance with jumps",
                                params_text(base.with_params(**{parameter: v}), [parameter] + [k for k in ("c1", "me") if k != parameter]),
                                f"folds at w = {folds[0]:.3f} (jump up) and {folds[-1]:.3f} rad/s (jump down), IHBM H = {ctx['H']}"))
    s.table([parameter, "w at max (rad/s)", "max abs x (mm)", "folds w (rad/s)", "status"], rows)
    s.p(text)
    for m in study.messages:
        s.p(f"Note: {m}")
    return s


def section_damping(rep, ctx):
    return _family_section(rep, ctx, "damping", "Influence of the damping coefficient", "c1", ctx["c1_values"],
                           "Lower damping lets the hardening resonance bend further to the right and rise higher; "
                           "the frequency range between the two folds (where two stable solutions coexist and "
                           "the response jumps) widens as c1 falls and vanishes for strong damping.")


def section_exciter(rep, ctx):
    return _family_section(rep, ctx, "exciter", "Influence of the exciter amplitude", "me", ctx["me_values"],
                           "A larger eccentric moment me raises the force me w^2 and bends the resonance further "
                           "into the hardening range; below a threshold the curve is single-valued.")


def section_superharmonic(rep, ctx):
    from qvsym.hb.frc import frc

    s = Section("superharmonic", "Super-harmonic resonances")
    base = ctx["base"]
    H = ctx["H"]
    wn = float(np.sqrt(base.params["k1"] / base.params["m"]))
    c = frc(base, omega=(0.5, 1.3 * wn), harmonics=H)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    A = c.amplitudes().T   # (H + 1, points): one row per harmonic
    for k in range(0, min(H, 4) + 1):
        ax.semilogy(c.omega, np.maximum(A[k], 1e-12), label=f"k = {k}" + (" (DC)" if k == 0 else ""))
    for frac, name in ((1 / 3, "w_n/3"), (1 / 2, "w_n/2"), (1.0, "w_n")):
        ax.axvline(frac * wn, color="0.6", lw=0.8, ls=":")
        ax.text(frac * wn, 2e-9, name, rotation=90, va="bottom", fontsize=8)
    # a super-harmonic resonance of order k: harmonic k peaks where k w is near w_n
    peaks = [p for p in c.peaks if p.harmonic >= 2 and abs(p.harmonic * p.omega / wn - 1) < 0.25]
    for p in peaks:
        ax.plot([p.omega], [p.amplitude], "v", color=f"C{p.harmonic}", ms=6)
    ax.set_xlabel("excitation frequency ω (rad/s)")
    ax.set_ylabel("harmonic amplitude |x_k| (m)")
    ax.set_ylim(1e-9, None)
    ax.set_title(f"quarter-vehicle harmonics, H = {H} ({params_text(base, ['c1', 'me'])})")
    ax.legend(fontsize="small")
    s.fig(rep.save_figure(fig, "superharmonic"),
          "Amplitude of each harmonic k w of the response against the excitation frequency; triangles mark the "
          "located super-harmonic resonance peaks (harmonic k resonating when k w is near w_n).")
    rows = []
    for p in sorted(peaks, key=lambda p: p.omega):
        ratio = p.omega * p.harmonic / wn
        rows.append((p.harmonic, f"{p.omega:.3f}", f"{p.omega / wn:.3f}", f"{ratio:.3f}", f"{p.amplitude:.3e}"))
        s.phenomena.append((f"super-harmonic resonance of order {p.harmonic}",
                            params_text(base, ["c1", "me"]),
                            f"peak of harmonic {p.harmonic} at w = {p.omega:.3f} rad/s = {p.omega / wn:.3f} w_n "
                            f"(k w = {ratio:.3f} w_n), amplitude {p.amplitude:.2e} m, IHBM H = {H}"))
    s.table(["harmonic k", "w (rad/s)", "w / w_n", "k w / w_n", "amplitude (m)"], rows)
    s.p("The quadratic stiffness k2 and damping c2 feed the DC offset and the even harmonics, the cubic "
        "stiffness the odd ones; when a multiple k w of the excitation frequency meets the (amplitude-dependent) "
        "natural frequency, harmonic k resonates: the paper's 'spur-harmonic' response.")
    rep.save_data("superharmonic", c.to_json())
    return s


def section_verification(rep, ctx):
    """IHBM against Newmark on every stable branch, overlaid, with the dt^2 refinement study."""
    import matplotlib.pyplot as plt

    from qvsym.hb.frc import frc
    from qvsym.studies.verify import verify

    s = Section("verification", "IHBM against Newmark")
    base, H = ctx["base"], ctx["H"]
    curve = frc(base, omega=ctx["omega"], harmonics=H)
    refine_steps = (64, 128, 256, 512) if ctx["quick"] else (64, 128, 256, 512, 1024, 2048)
    v = verify(base, curve=curve, per_branch=2 if ctx["quick"] else 3, steps_per_period=512,
               refine=True, refine_steps=refine_steps, floor_harmonics=(1, 3))
    ax = v.plot()
    ax.set_title(f"quarter-vehicle: IHBM (H = {H}) and Newmark (512 steps/period)")
    s.fig(rep.save_figure(ax.figure, "verification"),
          "Amplitude-frequency curve by IHBM with the steady-state max |x| of Newmark runs started on each stable "
          "branch (crosses), including both stable solutions inside the multi-valued range.")
    rows = [(f"{w:.4f}", int(b), f"{hm * 1e3:.4f}", f"{nm * 1e3:.4f}", f"{e:.2e}")
            for w, b, hm, nm, e in zip(v.omega, v.branch, v.hb_max_abs, v.newmark_max_abs, v.errors)]
    s.table(["w (rad/s)", "branch", "IHBM max abs x (mm)", "Newmark max abs x (mm)", "relative gap"], rows)
    finer = int(np.count_nonzero(v.point_steps > 512))
    s.p(f"All {len(v.omega)} points agree within {v.tolerance:g} relative at 512 steps per period"
        + (f" ({finer} of them rerun with up to {int(np.max(v.point_steps))} steps, where the gap at 512 fell as "
           "dt^2)" if finer else "") + f": {bool(np.all(v.passed))}. The largest gap is {np.max(v.errors):.2e}.")
    r = v.refinement
    if r is not None:
        fig, ax = plt.subplots(figsize=(6.5, 4.3))
        S = np.asarray(r.steps_per_period, dtype=float)
        ax.loglog(S, r.error, "o-", label=f"against IHBM H = {r.harmonics}")
        for h, e in sorted(r.floors.items()):
            ax.loglog(S, e, "s--", ms=4, label=f"against IHBM H = {h} (truncation floor)")
        ax.loglog(S, r.error[0] * (S[0] / S) ** 2, "k:", lw=1, label="slope dt^2")
        ax.set_xlabel("Newmark steps per forcing period (-)")
        ax.set_ylabel("relative gap of the harmonic coefficients (-)")
        ax.set_title(f"refinement at w = {r.omega:.3f} rad/s (branch {r.branch})")
        ax.legend(fontsize="small")
        s.fig(rep.save_figure(fig, "refinement"),
              "The gap between Newmark and IHBM falls as dt^2 until it reaches the truncation floor of the "
              "harmonic count it is compared with.")
        s.p("Observed orders between successive refinements: " + ", ".join(f"{o:.2f}" for o in r.order) + ".")
    multi = [w for w in np.unique(np.round(v.omega, 6)) if np.sum(np.isclose(v.omega, w)) > 1]
    if multi:
        s.phenomena.append(("coexisting stable periodic solutions (hysteresis)", params_text(base, ["c1", "me"]),
                            f"Newmark started on each of the two stable IHBM branches at w = {multi[0]:.4f} rad/s "
                            "stays on it; both agree with IHBM to "
                            f"{np.max(v.errors[np.isclose(v.omega, multi[0])]):.1e}"))
    s.phenomena.append(("IHBM verified by Newmark", params_text(base, ["c1", "me"]),
                        f"{len(v.omega)} points on the stable branches, largest relative gap {np.max(v.errors):.1e} "
                        "at 512 steps per period"))
    rep.save_data("verification", v.to_json())
    return s


def section_period_doubling(rep, ctx):
    """Period doubling of the low branch at the default parameters, the v = 2 branch, Newmark check."""
    import matplotlib.pyplot as plt

    from qvsym.hb.frc import frc
    from qvsym.hb.switching import switch_to_period_doubled
    from qvsym.time.newmark import simulate

    s = Section("period_doubling", "Period doubling and the period-2 branch")
    model = ctx["model"]
    H = 5
    curve = frc(model, omega=(5.0, 25.0), harmonics=H, direction=-1)
    pds = sorted((b for b in curve.bifurcations if b.kind == "period-doubling"), key=lambda b: b.omega)
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    curve.plot(ax=ax, color="C0")
    rows = [(b.kind, f"{b.omega:.4f}", f"{b.amplitude * 1e3:.3f}") for b in curve.bifurcations]
    s.p("Default parameters (me = 5.5 kg m). Continued downward from w = 25 rad/s, the small-amplitude branch of "
        "the hardening resonance loses stability through a multiplier leaving the unit circle at -1 (period "
        "doubling, located by solving for it) and regains it at a second period-doubling point.")
    if pds:
        v2 = switch_to_period_doubled(curve, pds[0], omega=(pds[0].omega - 2.0, pds[-1].omega + 2.0), harmonics=2 * H)
        v2.plot(ax=ax, color="C2")
        omega_pd = float(np.mean([b.omega for b in pds])) if len(pds) > 1 else pds[0].omega + 0.5
        sim = simulate(model, omega_pd, periods=400, steps_per_period=256, transient=300)
        pc = sim.poincare[0, :, 0]
        ax.plot([omega_pd] * len(pc), np.abs(pc) * 0 + sim.max_abs[0, 0], "x", color="C3", ms=8,
                label="Newmark max |x| from rest")
        pts = np.unique(np.round(pc, 6))
        s.p(f"Branch switching at w = {pds[0].omega:.4f} rad/s onto the v = 2 ansatz (H = {2 * H} harmonics of "
            f"w/2) traces the period-2 branch (green). Newmark from rest at w = {omega_pd:.3f} rad/s settles on a "
            f"motion with {len(pts)} distinct Poincare points (x(kT) = "
            f"{', '.join(f'{p * 1e3:.3f}' for p in pts[:4])} mm) and max |x| = {sim.max_abs[0, 0] * 1e3:.3f} mm.")
        j = int(np.argmin(np.abs(v2.omega - omega_pd)))
        s.p(f"The period-2 IHBM branch gives max |x| = {v2.max_abs()[j] * 1e3:.3f} mm at w = {v2.omega[j]:.3f} "
            "rad/s.")
        s.phenomena.append(("period-doubling bifurcation (period-1 to period-2)", "quarter-vehicle defaults",
                            "multipliers through -1 at w = " + ", ".join(f"{b.omega:.4f}" for b in pds)
                            + f" rad/s (IHBM H = {H}, Hill); Newmark at w = {omega_pd:.3f} gives {len(pts)} "
                            "Poincare points"))
        rep.save_data("period_doubling", {"period1": curve.to_json(), "period2": v2.to_json()})
    ax.legend(fontsize="small")
    ax.set_title("quarter-vehicle defaults: period doubling of the low branch")
    s.fig(rep.save_figure(fig, "period_doubling"),
          "Period-1 branch (blue, stable solid, unstable dashed) with its bifurcations, the period-2 branch "
          "from branch switching (green) and Newmark (cross).")
    s.table(["bifurcation", "w (rad/s)", "max abs x (mm)"], rows)
    return s


def section_hysteresis(rep, ctx):
    """Amplitude against the exciter amplitude at fixed frequency: an S-curve with two folds."""
    from qvsym.hb.frc import continue_parameter

    s = Section("hysteresis", "Hysteresis in the exciter amplitude at fixed frequency")
    base, H = ctx["base"], ctx["H"]
    w = 9.0
    c = continue_parameter(base, "me", (0.2, 4.0), omega=w, harmonics=H)
    ax = c.plot()
    ax.set_title(f"quarter-vehicle at w = {w:g} rad/s: response against the exciter amplitude")
    s.fig(rep.save_figure(ax.figure, "hysteresis_me"),
          f"max |x| against me at w = {w:g} rad/s by parameter continuation (IHBM H = {H}); folds circled.")
    folds = sorted(b.value for b in c.bifurcations if b.kind == "fold")
    s.p(f"Raising me at w = {w:g} rad/s the response follows the lower branch to the fold at me = "
        + (f"{folds[-1]:.3f}" if folds else "?") + " kg m and jumps up; lowering me it stays on the upper branch "
        "down to the fold at me = " + (f"{folds[0]:.3f}" if folds else "?") + " kg m and jumps down.")
    if len(folds) == 2:
        s.phenomena.append(("jump hysteresis in the exciter amplitude", f"w = {w:g} rad/s, c1 = {base.params['c1']:g} N s/m",
                            f"folds at me = {folds[0]:.3f} and {folds[1]:.3f} kg m (IHBM parameter continuation, H = {H})"))
    rep.save_data("hysteresis_me", c.to_json())
    return s
