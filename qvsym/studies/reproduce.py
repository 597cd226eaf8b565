"""``qvsym reproduce``: the seed paper's study on the quarter-vehicle model, as a report.

The report (report.md and a self-contained report.html, figures as PNG and PDF, data as
JSON) is rewritten after every section, so an interrupted run keeps what it computed. A
section that fails numerically is reported in the report and the run goes on; the exit
status is then 1.

Study parameters. The paper's model section is lost; the model is the reconstruction of
docs/design.md section 1. With its default exciter (me = 5.5 kg m) the force me w^2 grows
faster than linear damping can bound the hardening backbone (the upper branch of the
single-harmonic relation ends only if c1 > sqrt(3/4 k3 me^2 / m) = 669 N s/m), so the
primary resonance never turns back and shows no jump down in any finite range. The
frequency-response studies therefore use me = 1.5 kg m (documented in the report), where
the classic hardening S-curve with two folds appears at the default damping.
"""

from __future__ import annotations

import base64
import html
import json
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qvsym.atomic import write_text_atomic
from qvsym.errors import QvsymError
from qvsym.model.catalog import load_model

__all__ = ["reproduce", "STUDY_BASE", "Report"]

#: Parameter overrides of the frequency-response studies (see the module docstring).
STUDY_BASE = {"me": 1.5}


@dataclass
class Section:
    """One report section: blocks ('p', text) | ('table', header, rows) | ('fig', stem, caption)."""

    key: str
    title: str
    blocks: list = field(default_factory=list)
    phenomena: list = field(default_factory=list)   # rows: (phenomenon, parameters, evidence)
    seconds: float = 0.0
    error: str | None = None

    def p(self, text):
        self.blocks.append(("p", text))

    def table(self, header, rows):
        self.blocks.append(("table", list(header), [list(r) for r in rows]))

    def fig(self, stem, caption):
        self.blocks.append(("fig", stem, caption))


@dataclass
class Report:
    """Where and how a report is written; ``sections`` fill as the run goes."""

    out: Path
    quick: bool
    sections: list = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)

    def __post_init__(self):
        self.out = Path(self.out)
        (self.out / "figures").mkdir(parents=True, exist_ok=True)
        (self.out / "data").mkdir(parents=True, exist_ok=True)

    # -------------------------------------------------------------- outputs
    def save_figure(self, fig, stem):
        """Write ``fig`` as figures/<stem>.pdf and .png; return ``stem`` (for :meth:`Section.fig`)."""
        from qvsym.plotting.style import save_figure

        save_figure(fig, self.out / "figures" / f"{stem}.pdf", close=False)
        save_figure(fig, self.out / "figures" / f"{stem}.png")
        return stem

    def save_data(self, stem, data):
        text = json.dumps(data, sort_keys=True, indent=1, default=_json_default) + "\n"
        write_text_atomic(self.out / "data" / f"{stem}.json", text)
        return f"data/{stem}.json"

    def write(self):
        write_text_atomic(self.out / "report.md", self.markdown())
        write_text_atomic(self.out / "report.html", self.html())

    # -------------------------------------------------------------- rendering
    def _phenomena(self):
        rows, seen = [], set()
        for s in self.sections:
            for row in s.phenomena:
                key = (row[0], row[2])   # the same finding reached by two studies is listed once
                if key not in seen:
                    seen.add(key)
                    rows.append(row)
        return rows

    def markdown(self):
        out = ["# qvsym reproduce: nonlinear dynamics of a quarter vehicle with external periodic excitation", ""]
        out += [_INTRO, ""]
        for s in self.sections:
            out += [f"## {s.title}", ""]
            if s.error:
                out += [f"**This section failed:** {s.error}", ""]
            for b in s.blocks:
                if b[0] == "p":
                    out += [b[1], ""]
                elif b[0] == "table":
                    out += ["| " + " | ".join(b[1]) + " |", "|" + "---|" * len(b[1])]
                    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in b[2]]
                    out += [""]
                else:
                    out += [f"![{b[2]}](figures/{b[1]}.png)", "", f"*{b[2]}* ([PDF](figures/{b[1]}.pdf))", ""]
            out += [f"<sub>section time {s.seconds:.1f} s</sub>", ""]
        rows = self._phenomena()
        out += ["## Phenomena found", ""]
        if rows:
            out += ["| phenomenon | parameters | evidence |", "|---|---|---|"]
            out += [f"| {a} | {b} | {c} |" for a, b, c in rows]
        else:
            out += ["(none yet)"]
        total = time.perf_counter() - self.started
        out += ["", f"Total run time {total:.1f} s ({'quick' if self.quick else 'full'} mode)."]
        return "\n".join(out) + "\n"

    def html(self):
        parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>qvsym reproduce</title>",
                 "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}"
                 "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:2px 6px;font-size:90%}"
                 "img{max-width:100%}figcaption{font-style:italic;font-size:90%}</style></head><body>",
                 "<h1>qvsym reproduce: nonlinear dynamics of a quarter vehicle with external periodic excitation</h1>",
                 f"<p>{html.escape(_INTRO)}</p>"]
        for s in self.sections:
            parts.append(f"<h2>{html.escape(s.title)}</h2>")
            if s.error:
                parts.append(f"<p><b>This section failed:</b> {html.escape(s.error)}</p>")
            for b in s.blocks:
                if b[0] == "p":
                    parts.append(f"<p>{html.escape(b[1])}</p>")
                elif b[0] == "table":
                    parts.append(_html_table(b[1], b[2]))
                else:
                    png = self.out / "figures" / f"{b[1]}.png"
                    data = base64.b64encode(png.read_bytes()).decode() if png.exists() else ""
                    parts.append(f"<figure><img alt='{html.escape(b[2])}' src='data:image/png;base64,{data}'>"
                                 f"<figcaption>{html.escape(b[2])}</figcaption></figure>")
        parts.append("<h2>Phenomena found</h2>")
        parts.append(_html_table(["phenomenon", "parameters", "evidence"], self._phenomena()))
        parts.append("</body></html>")
        return "\n".join(parts) + "\n"


def _html_table(header, rows):
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(type(obj).__name__)


_INTRO = ("This report reruns the study of 'Nonlinear dynamic analysis of a quarter vehicle system with "
          "external periodic excitation' with qvsym. The paper's own model section is lost; the model used here "
          "is qvsym's reconstruction (docs/design.md section 1): m x'' + c1 x' + c2 x'^2 + k1 x + k2 x^2 + k3 x^3 = "
          "me w^2 cos(w t), x the combined tire and suspension deflection, the force that of a "
          "double-eccentric-shaft exciter. Periodic responses come from exact closed-form incremental harmonic "
          "balance (IHBM) with pseudo-arclength continuation and Hill stability; every periodic answer is "
          "checkable by Newmark time integration, which also gives the non-periodic motions.")


def _params_text(model, keys=None):
    p = model.params
    units = dict(model.units)
    keys = keys or list(p)
    return ", ".join(f"{k} = {p[k]:g} {units.get(k, '')}".rstrip() for k in keys)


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
                                _params_text(base.with_params(**{parameter: v}), [parameter] + [k for k in ("c1", "me") if k != parameter]),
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
    from qvsym.hb.continuation import frc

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
    ax.set_title(f"quarter-vehicle harmonics, H = {H} ({_params_text(base, ['c1', 'me'])})")
    ax.legend(fontsize="small")
    s.fig(rep.save_figure(fig, "superharmonic"),
          "Amplitude of each harmonic k w of the response against the excitation frequency; triangles mark the "
          "located super-harmonic resonance peaks (harmonic k resonating when k w is near w_n).")
    rows = []
    for p in sorted(peaks, key=lambda p: p.omega):
        ratio = p.omega * p.harmonic / wn
        rows.append((p.harmonic, f"{p.omega:.3f}", f"{p.omega / wn:.3f}", f"{ratio:.3f}", f"{p.amplitude:.3e}"))
        s.phenomena.append((f"super-harmonic resonance of order {p.harmonic}",
                            _params_text(base, ["c1", "me"]),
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

    from qvsym.hb.continuation import frc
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
        s.phenomena.append(("coexisting stable periodic solutions (hysteresis)", _params_text(base, ["c1", "me"]),
                            f"Newmark started on each of the two stable IHBM branches at w = {multi[0]:.4f} rad/s "
                            "stays on it; both agree with IHBM to "
                            f"{np.max(v.errors[np.isclose(v.omega, multi[0])]):.1e}"))
    s.phenomena.append(("IHBM verified by Newmark", _params_text(base, ["c1", "me"]),
                        f"{len(v.omega)} points on the stable branches, largest relative gap {np.max(v.errors):.1e} "
                        "at 512 steps per period"))
    rep.save_data("verification", v.to_json())
    return s


def section_period_doubling(rep, ctx):
    """Period doubling of the low branch at the default parameters, the v = 2 branch, Newmark check."""
    import matplotlib.pyplot as plt

    from qvsym.hb.continuation import frc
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
    from qvsym.hb.continuation import continue_parameter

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
          f"Basins of attraction at w = {w:g} rad/s ({_params_text(base, ['c1', 'me'])}), a frequency between "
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
                            + _params_text(base, ["c1", "me"]),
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


def section_modes(rep, ctx):
    """Linear modes of the presets; the quarter vehicle's backbone among its forced curves, and the
    peaks that single-nonlinear-mode theory predicts from the damped nonlinear mode."""
    import matplotlib.pyplot as plt

    from qvsym.hb.backbone import backbone
    from qvsym.hb.continuation import frc
    from qvsym.hb.modes import modes
    from qvsym.hb.nonlinear_modes import nonlinear_mode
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
    ax.set_title(f"quarter-vehicle: backbone and forced responses, H = {H} ({_params_text(base, ['c1'])})")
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
                        _params_text(base, ["k1", "k2", "k3"]),
                        f"w = {bb.omega[0]:.3f} -> {bb.omega[-1]:.3f} rad/s at a1 = {bb.amplitude[-1] * 1e3:.1f} mm, "
                        f"IHBM backbone H = {H}"))
    rep.save_data("modes", {"linear": [modes(name).to_json() for name in PRESETS], "backbone": bb.to_json(),
                            "damped": damped.to_json()})
    return s


def _design_loci(rep, ctx, model, name, rng, stem, text):
    """One chart of the design-chart section: fold and period-doubling loci in (w, name), started
    from the frequency responses at the model's value of ``name`` (up and down the range)."""
    from qvsym.hb.loci import loci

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
    from qvsym.hb.locus_regions import polygon_contains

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


SECTIONS = [section_model, section_damping, section_exciter, section_hysteresis, section_superharmonic,
            section_verification, section_period_doubling, section_time_domain, section_bifurcation,
            section_basins, section_design_chart]
SECTIONS.append(section_modes)


def study_context(quick):
    model = load_model("quarter-vehicle")
    return {
        "model": model,
        "base": model.with_params(**STUDY_BASE),
        "quick": quick,
        "H": 5 if quick else 7,
        "omega": (0.5, 25.0),
        "c1_values": [200.0, 250.0, 400.0, 800.0],
        "me_values": [0.5, 1.0, 1.5, 1.8],
    }


def reproduce(out, quick=False, progress=True, sections=None) -> Report:
    """Run the study and write the report into ``out``; returns the Report.

    A section that raises a numerical error is recorded (with its message) and the run
    continues; the report is rewritten after every section.
    """
    rep = Report(Path(out), quick)
    ctx = study_context(quick)
    chosen = [f for f in SECTIONS if sections is None or f.__name__.removeprefix("section_") in sections]
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(chosen), desc="reproduce", unit="section", file=sys.stderr)
    import matplotlib

    from qvsym.plotting.style import STYLE

    for fn in chosen:
        t0 = time.perf_counter()
        name = fn.__name__.removeprefix("section_")
        if bar:
            bar.set_postfix_str(name)
        try:
            with matplotlib.rc_context(STYLE):   # one style for every figure of the report
                sec = fn(rep, ctx)
        except (QvsymError, np.linalg.LinAlgError, FloatingPointError, ArithmeticError) as exc:
            sec = Section(name, name.replace("_", " ").capitalize())
            sec.error = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        except Exception as exc:  # keep the rest of the report; the traceback goes to the log
            sec = Section(name, name.replace("_", " ").capitalize())
            sec.error = f"internal error {type(exc).__name__}: {exc}"
            traceback.print_exc(file=sys.stderr)
        sec.seconds = time.perf_counter() - t0
        rep.sections.append(sec)
        rep.write()
        if bar:
            bar.update(1)
    if bar:
        bar.close()
    return rep
