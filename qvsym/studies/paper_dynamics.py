"""The time-domain sections of the seed paper's study: periodic, quasi-periodic and chaotic
cases (time history, spectrum, phase portrait, Poincare map and their classification),
bifurcation diagrams and basins of attraction."""

from __future__ import annotations

import numpy as np

from qvsym.model.catalog import load_model
from qvsym.studies.report import Section, params_text

__all__ = ["section_time_domain", "section_bifurcation", "section_basins"]


def section_bifurcation(rep, ctx):
    """Bifurcation diagrams against w, c1 and me (Newmark, Poincare section, both sweep directions)."""
    import matplotlib.pyplot as plt

    from qvsym.dynamics.diagram import bifurcation_diagram
    from qvsym.studies.examples import CHAOS_EXAMPLE, chaos_example_diagram

    s = Section("bifurcation", "Bifurcation diagrams against w, c1 and me")
    quick = ctx["quick"]
    n = 40 if quick else 250
    kw = dict(transient=100 if quick else 200, samples=32 if quick else 64, steps_per_period=128)
    model = ctx["model"]
    wn = float(np.sqrt(model.params["k1"] / model.params["m"]))
    diagrams = [("omega", model, np.linspace(10.0, 20.0, n), None,
                 "quarter-vehicle defaults, w from 10 to 20 rad/s (both sweep directions)")]
    ex = CHAOS_EXAMPLE
    cm = load_model(ex["model"]).with_params(**ex["params"])
    ptext = ", ".join(f"{k} = {v:g}" for k, v in ex["params"].items())
    # the documented path: from rest at 1.30 w_n, coarse steps to 1.41 w_n, then fine ones
    # (coarse steps jump to coexisting orbits); 512 steps per period for the 0.2 m orbit
    route = dict(coarse=23, fine=0.0005 if quick else 0.0001, transient=150 if quick else 300,
                 samples=kw["samples"])
    diagrams.append(("omega", cm, None, None, f"route to chaos ({ptext}): {ex['route']}", "forward", route))
    diagrams += [("c1", model, np.linspace(150.0, 450.0, n), 15.5, "damping c1 at w = 15.5 rad/s", "both", kw),
                 ("me", model, np.linspace(3.0, 8.0, n), 15.5, "exciter amplitude me at w = 15.5 rad/s", "both", kw)]
    diagrams[0] = diagrams[0] + ("both", kw)
    rows = []
    for k, (param, m, values, omega, text, direction, opts) in enumerate(diagrams):
        if values is None:
            d = chaos_example_diagram(**opts)
            per = list(d.period)
            first = {p: per.index(p) for p in (2, 4, 8, 16) if p in per}
            last = max(first.values()) if first else 0
            band = [d.values[i] / ex["omega_n"] for i in range(last, len(per)) if per[i] == 0]
            s.phenomena.append(("period-doubling route to chaos", f"quarter-vehicle, {ptext}",
                                "period " + " -> ".join(str(p) for p in first) + " first at w/w_n = "
                                + ", ".join(f"{d.values[i] / ex['omega_n']:.4f}" for i in first.values())
                                + (f"; no period up to 16 for w/w_n in [{min(band):.4f}, {max(band):.4f}] "
                                   "(the chaotic band; Lyapunov and 0-1 evidence in the chaotic case)" if band else "")))
        else:
            d = bifurcation_diagram(m, param, values, direction=direction, omega=omega, **opts)
        fig, ax = plt.subplots(figsize=(7.5, 4.5))
        d.plot(ax=ax, scale=wn if param == "omega" and m.name == "quarter-vehicle" else None,
               unit=dict(m.units).get(param))
        ax.set_title(text, fontsize="medium")
        stem = f"bifurcation_{k}_{param}"
        s.fig(rep.save_figure(fig, stem), f"Bifurcation diagram: {text}. x(kT) at the Poincare "
              "section after the transient; forward sweep dots, backward crosses.")
        def counts(direction):
            per = d.period[d.sweep == direction]
            return ", ".join(f"{'none' if p == 0 else ('diverged' if p < 0 else f'period-{p}')}: {int(np.sum(per == p))}"
                             for p in np.unique(per)) or "-"
        per = d.period[d.sweep == "forward"]
        rows.append((text, counts("forward"), counts("backward")))
        rep.save_data(stem, d.to_json())
        multi = [(d.values[i], d.period[i], d.sweep[i]) for i in range(len(d.values)) if d.period[i] > 1]
        if multi:
            vals = [v for v, _, _ in multi]
            s.phenomena.append((f"multi-periodic motion in the {param} sweep", text,
                                f"Poincare period {int(max(p for _, p, _ in multi))} detected for {param} from "
                                f"{min(vals):.4g} to {max(vals):.4g} ({', '.join(sorted({w for _, _, w in multi}))} "
                                "sweep, Newmark)"))
        fw = d.sweep == "forward"
        if param == "omega" and np.any(fw) and np.any(~fw):
            def amp(mask):
                return np.array([np.max(np.abs(np.asarray(d.poincare[i])[:, 0])) for i in np.nonzero(mask)[0]])
            a_f, a_b = amp(fw), amp(~fw)
            vf, vb = d.values[fw], d.values[~fw]
            order = np.argsort(vb)
            gap = np.abs(a_f - np.interp(vf, vb[order], a_b[order])) > 0.2 * np.maximum(a_f, 1e-9)
            if np.any(gap):
                s.phenomena.append(("sweep-direction hysteresis (coexisting attractors)", text,
                                    f"forward and backward sweeps differ for w in [{vf[gap].min():.2f}, "
                                    f"{vf[gap].max():.2f}] rad/s"))
    s.table(["diagram", "forward sweep: motions (values)", "backward sweep: motions (values)"], rows)
    return s


def section_basins(rep, ctx):
    """Basins of attraction of the coexisting stable periodic solutions in the multi-valued range."""
    from qvsym.dynamics.basins import basins_of_attraction

    s = Section("basins", "Basins of attraction in the multi-valued range")
    base = ctx["base"]
    w = 9.0
    grid = (40, 40) if ctx["quick"] else (160, 160)
    bm = basins_of_attraction(base, w, (-0.1, 0.1), (-1.0, 1.0), grid=grid,
                              transient=100 if ctx["quick"] else 150, samples=16 if ctx["quick"] else 32)
    ax = bm.plot()
    s.fig(rep.save_figure(ax.figure, "basins"),
          f"Basins of attraction at w = {w:g} rad/s ({params_text(base, ['c1', 'me'])}), a frequency between "
          "the two folds: the attractor each initial condition (x(0), x'(0)) reaches, with the attractors' "
          "Poincare points.")
    fr = bm.fractions()
    rows = [(a.label, f"period-{a.period}", f"{a.max_abs * 1e3:.2f}", f"{fr.get(a.label, 0.0):.3f}") for a in bm.attractors]
    for lab, name in ((-1, "diverged"), (-2, "not periodic")):
        if fr.get(lab):
            rows.append((lab, name, "-", f"{fr[lab]:.3f}"))
    s.table(["attractor", "motion", "abs x(kT) at the Poincare points (mm)", "share of the grid"], rows)
    if len(bm.attractors) >= 2:
        s.phenomena.append(("coexisting attractors with intertwined basins", f"w = {w:g} rad/s, "
                            + params_text(base, ["c1", "me"]),
                            f"{len(bm.attractors)} periodic attractors on a {grid[0]} x {grid[1]} grid of initial "
                            "conditions, shares " + ", ".join(f"{fr.get(a.label, 0):.2f}" for a in bm.attractors)))
    rep.save_data("basins", bm.to_json())
    return s


# ---------------------------------------------------------------------------- time domain
def _cases(ctx):
    """The periodic, multi-periodic, chaotic and quasi-periodic cases of the time-domain study."""
    from qvsym.studies.examples import CHAOS_EXAMPLE, NEIMARK_SACKER_EXAMPLE

    qv = "quarter-vehicle"
    cases = [
        ("periodic", qv, {"me": 1.5}, 5.0, None, "period-1 response below the primary resonance"),
        ("multi-periodic", qv, {}, 15.5, None, "period-2 response at the default parameters, w about 2.2 w_n"),
    ]
    ex = CHAOS_EXAMPLE
    cases.append(("chaotic", ex["model"], dict(ex["params"]), float(ex["chaotic_omega"]),
                  tuple(ex["chaotic_state"]), f"the chaotic band at the end of the {ex['route']}"))
    ns = NEIMARK_SACKER_EXAMPLE
    cases.append(("quasi-periodic", ns["model"], dict(ns["params"]), float(ns["quasi_periodic_omega"]), None,
                  "between the two Neimark-Sacker points of the 2-DOF quarter car; the largest exponent is zero "
                  "within its error bar"))
    return cases


def _case_figure(rep, key, sim, cls, title, spp):
    import matplotlib.pyplot as plt

    from qvsym.dynamics.spectrum import amplitude_spectrum

    model = sim.model
    name = model.coordinates[0]
    w = float(sim.omega[0])
    T = 2 * np.pi / w
    t, q, qd = sim.t[:, 0], sim.q[0, :, 0], sim.qd[0, :, 0]
    steady = t >= sim.transient * T - 1e-12
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    show = t >= t[-1] - 12 * T
    axes[0, 0].plot(t[show], q[show] * 1e3, lw=0.8)
    axes[0, 0].set_xlabel("time t (s)")
    axes[0, 0].set_ylabel(f"{name} (mm)")
    axes[0, 0].set_title("time history (last 12 periods)")
    window = "none" if cls.motion.startswith("period") else "hann"
    spec = amplitude_spectrum(q[steady], T / spp, w, window=window)
    axes[0, 1].semilogy(spec.order, np.maximum(spec.amplitude, 1e-12) * 1e3, lw=0.8)
    axes[0, 1].set_xlim(0, 6)
    axes[0, 1].set_ylim(max(1e-7, spec.amplitude.max() * 1e3 * 1e-7), None)
    axes[0, 1].set_xlabel(f"frequency / exciter frequency (-)   [exciter {w / 2 / np.pi:.3f} Hz]")
    axes[0, 1].set_ylabel(f"amplitude of {name} (mm)")
    axes[0, 1].set_title(f"amplitude spectrum ({window} window, {spec.periods} periods)")
    pc = sim.poincare[:, :, 0]
    recent = t >= t[-1] - 100 * T   # the last 100 periods of the orbit; every Poincare point
    axes[1, 0].plot(q[recent] * 1e3, qd[recent], lw=0.4, color="0.5", label="trajectory (last 100 periods)")
    axes[1, 0].plot(pc[0] * 1e3, pc[model.n_dof], ".", ms=3, color="C3", label="Poincare points")
    axes[1, 0].set_xlabel(f"{name} (mm)")
    axes[1, 0].set_ylabel(f"{name}' (m/s)")
    axes[1, 0].set_title("phase portrait")
    axes[1, 0].legend(fontsize="small")
    axes[1, 1].plot(pc[0] * 1e3, pc[model.n_dof], ".", ms=2, color="C3")
    axes[1, 1].set_xlabel(f"{name}(kT) (mm)")
    axes[1, 1].set_ylabel(f"{name}'(kT) (m/s)")
    axes[1, 1].set_title(f"Poincare map ({pc.shape[1]} points)")
    fig.suptitle(title)
    fig.tight_layout()
    return rep.save_figure(fig, key)


def section_time_domain(rep, ctx):
    from qvsym.dynamics.classify import classify
    from qvsym.time.newmark import simulate

    s = Section("time_domain", "Time histories, spectra, phase portraits and Poincare maps")
    s.p("Each case is integrated by Newmark (average acceleration) from rest and classified by qvsym's "
        "classifier: the attractor is settled at S and 2S RK4 steps per period; a period is accepted only for a "
        "Newton-confirmed stable orbit, whose Lyapunov exponents are then the exact Floquet values (error: the "
        "change from S to 2S); otherwise the spectrum comes from QR on the variational equations with a "
        "window-halving error bar, chaos needs the largest exponent above three error bars, and a torus needs "
        "it zero within its error bar together with a closed invariant curve and a stable rotation number. "
        "Exponents are in 1/s.")
    rows = []
    periods, transient = (300, 200) if ctx["quick"] else (600, 300)
    for label, model_name, params, omega, state, note in _cases(ctx):
        model = load_model(model_name).with_params(**params)
        x0, v0 = state if state is not None else (None, None)
        # the chaotic orbit is strongly nonlinear (x up to 0.2 m): 512 steps per period
        spp = 512 if label == "chaotic" else (128 if ctx["quick"] else 256)
        n_periods = periods + (1500 if label in ("chaotic", "quasi-periodic") else 0)  # fill the Poincare map
        sim = simulate(model, omega, periods=n_periods, steps_per_period=spp, transient=transient, x0=x0, v0=v0,
                       record="steady")
        cls = classify(model, omega, x0=x0, v0=v0, periods=(400 if label == "chaotic" else 200) if ctx["quick"] else 1000,
                       transient=100 if ctx["quick"] else 200, steps_per_period=256 if label == "chaotic" else 128)
        lam = ", ".join(f"{v:.4f} ± {e:.1g}" for v, e in zip(cls.lyapunov, cls.lyapunov_error))
        title = (f"{label}: {model.name}, w = {omega:g} rad/s"
                 + (f", {', '.join(f'{k} = {v:g}' for k, v in params.items())}" if params else "")
                 + f" -> {cls.motion}")
        stem = _case_figure(rep, f"case_{label.replace('-', '_')}", sim, cls, title, spp)
        s.fig(stem, f"{label} case ({note}): time history, spectrum, phase portrait with Poincare points, "
                    f"Poincare map. Classified {cls.motion}.")
        method = {"floquet": "Floquet", "qr-slope": "QR"}.get(cls.evidence.get("lyapunov_method"), "")
        evidence = (f"classified {cls.motion}; Lyapunov exponents ({method}) ({lam}) 1/s; "
                    f"0-1 test K = {cls.zero_one_K:.3f}")
        rows.append((label, model.name, ", ".join(f"{k} = {v:g}" for k, v in params.items()) or "defaults",
                     f"{omega:g}", cls.motion, lam, f"{cls.zero_one_K:.3f}"))
        s.phenomena.append((f"{cls.motion} motion ({label} case)",
                            f"{model.name}, w = {omega:g} rad/s" + (f", {params}" if params else ""), evidence))
        rep.save_data(f"case_{label.replace('-', '_')}", {"classification": cls.to_json(), "omega": omega,
                                                          "model": model.name, "params": model.params})
    s.table(["case", "model", "parameters", "w (rad/s)", "motion", "Lyapunov exponents ± error (1/s)", "0-1 K"], rows)
    return s
