"""qvsym simulate: Newmark-beta time integration of one trajectory or a batch of frequencies."""

from __future__ import annotations

import sys

import numpy as np

from qvsym.errors import InputError

from .common import (
    add_hz,
    add_model,
    add_outputs,
    check_output,
    model_from_args,
    parse_frequencies,
    parse_frequency_range,
    parse_value,
    write_json,
)

HELP = "Newmark-beta time integration (Poincare samples, steady-state harmonics, motion type)"
DESCRIPTION = (HELP + ". --omega takes one value, a comma list, or LO:HI:N (a batch). Writes poincare "
               "([q..., q'...] at t = k T after the transient), harmonics (steady-state amplitudes, "
               "k = 0 is |mean|), max_abs and motion (period-N from the Poincare samples, else "
               "'not periodic' or 'unbounded') per frequency to --json.")


def add_arguments(p):
    add_model(p)
    p.add_argument("--omega", required=True, metavar="W",
                   help="exciter frequency in rad/s: W, W1,W2,... or LO:HI:N; in Hz: 2.5Hz, 1:3Hz:20 "
                        "(or the numbers with --hz)")
    add_hz(p, figures=False)
    p.add_argument("--periods", type=int, default=300, metavar="N", help="forcing periods (default 300)")
    p.add_argument("--steps-per-period", type=int, default=256, metavar="S", help="steps per period (default 256)")
    p.add_argument("--transient", type=int, metavar="N", help="periods discarded (default periods/2)")
    p.add_argument("--x0", metavar="X", help="initial coordinates, comma-separated (default rest)")
    p.add_argument("--v0", metavar="V", help="initial velocities, comma-separated (default rest)")
    p.add_argument("--beta", type=float, default=0.25, help="Newmark beta (default 1/4; 1/6 linear acceleration)")
    p.add_argument("--gamma", type=float, default=0.5, help="Newmark gamma (default 1/2)")
    p.add_argument("--max-harmonic", type=int, default=10, metavar="H", help="harmonics reported (default 10)")
    p.add_argument("--subharmonic", "-v", type=int, default=1, metavar="V",
                   help="report harmonics of w / V (for period-V motion, default 1)")
    p.add_argument("--decimate", type=int, default=1, metavar="D", help="plot every D-th step (default 1)")
    p.add_argument("--bound", type=float, metavar="B", help="|q| above B is divergence (default 1e6)")
    p.add_argument("--backend", choices=["auto", "numba", "numpy"], default="auto",
                   help="compiled kernel (numba) or numpy (default auto)")
    add_outputs(p)


def _omegas(text, hz=False):
    """The frequencies of --omega in rad/s (``hz``: the numbers are in Hz)."""
    text = str(text)
    if ":" in text:
        lo, hi, n = parse_frequency_range(text, "--omega", hz=hz, count=True)
        return np.linspace(lo, hi, n)
    return np.array(parse_frequencies(text, "--omega", hz=hz))


def _vector(text, what, n):
    if text is None:
        return None
    vals = np.array([parse_value(v, what) for v in str(text).split(",")])
    if vals.size not in (1, n):
        raise InputError(f"{what} {text!r}: give {n} comma-separated value(s), one per coordinate")
    return vals


def motion_of(poincare, max_period=16, rtol=1e-4):
    """'period-N' from the Poincare samples (2n, K) by the return test of qvsym.dynamics.poincare,
    'not periodic' when no period up to ``max_period`` returns, 'unbounded' if NaN."""
    from qvsym.dynamics.poincare import detect_period

    if not np.all(np.isfinite(poincare)):
        return "unbounded", None
    K = poincare.shape[1]
    mp = min(max_period, K // 2)
    if mp < 1:
        return "unknown", None
    test = detect_period(poincare, max_period=mp, rtol=rtol)
    if test.period is None:
        return "not periodic", None
    return f"period-{test.period}", int(test.period)


def run(args):
    from qvsym.time.newmark import simulate

    check_output(args.json, args.force)
    check_output(args.plot, args.force)
    model = model_from_args(args)
    omega = _omegas(args.omega, args.hz)
    n = model.n_dof
    x0 = _vector(args.x0, "--x0", n)
    v0 = _vector(args.v0, "--v0", n)
    if x0 is not None and x0.size == 1:
        x0 = np.full(n, x0[0])
    if v0 is not None and v0.size == 1:
        v0 = np.full(n, v0[0])
    sim = simulate(model, omega, periods=args.periods, steps_per_period=args.steps_per_period, x0=x0, v0=v0,
                   transient=args.transient, beta=args.beta, gamma=args.gamma, decimate=args.decimate,
                   bound=args.bound, max_harmonic=args.max_harmonic, subharmonic=args.subharmonic,
                   record="all" if args.plot else "summary", backend=args.backend)
    runs = []
    for b in range(sim.batch):
        motion, period = motion_of(sim.poincare[:, :, b])
        runs.append({
            "omega": float(sim.omega[b]),
            "poincare": sim.poincare[:, :, b].T.tolist(),
            "harmonics": sim.harmonics[:, :, b].tolist(),
            "coefficients": sim.coefficients[:, :, b].tolist(),
            "max_abs": sim.max_abs[:, b].tolist(),
            "final_q": sim.final_q[:, b].tolist(),
            "final_qd": sim.final_qd[:, b].tolist(),
            "motion": motion,
            "period": period,
            "diverged": bool(sim.diverged[b]),
            "diverged_time": None if not sim.diverged[b] else float(sim.diverged_time[b]),
        })
    if args.json:
        data = {"model": model.name, "params": dict(model.params), "coordinates": list(model.coordinates),
                "periods": sim.periods, "transient": sim.transient, "steps_per_period": sim.steps_per_period,
                "beta": sim.beta, "gamma": sim.gamma, "subharmonic": sim.subharmonic, "backend": sim.backend,
                "motion_test": "period test on the Poincare samples (qvsym.dynamics.poincare.detect_period, rtol 1e-4)",
                "messages": sim.messages}
        if sim.batch == 1:
            data.update(runs[0])
        else:
            data["runs"] = runs
            data["omega"] = sim.omega.tolist()
            data["poincare"] = [r["poincare"] for r in runs]
            data["harmonics"] = [r["harmonics"] for r in runs]
            data["motion"] = [r["motion"] for r in runs]
        write_json(args.json, data)
    if args.plot:
        _plot(sim, args.plot)
    if not args.quiet:
        name = model.coordinates[0]
        print(f"{model.name}: {sim.periods} periods x {sim.steps_per_period} steps ({sim.backend}), "
              f"transient {sim.transient}")
        print(f"{'f (Hz)' if args.hz else 'omega':>10s} {'motion':>13s} {'max|' + name + '|':>12s} {'a0':>11s} {'a1':>11s} {'a2':>11s} {'a3':>11s}")
        for b, r in enumerate(runs):
            a = sim.harmonics[0, :, b]
            cols = " ".join(f"{a[k]:11.4e}" if k < a.size else " " * 11 for k in range(4))
            print(f"{sim.omega[b] / (2 * np.pi if args.hz else 1.0):10.5g} {r['motion']:>13s} {sim.max_abs[0, b]:12.5e} {cols}")
        periods = {r["period"] for r in runs if r["period"] and r["period"] > 1}
        if periods and args.subharmonic == 1:
            print(f"note: period-{max(periods)} motion has harmonics of w/{max(periods)}; pass "
                  f"--subharmonic {max(periods)} to report them", file=sys.stderr)
        for m in sim.messages:
            print(m, file=sys.stderr)
    return 1 if sim.diverged.all() else 0


def _plot(sim, path):
    from qvsym.plotting.signals import plot_simulation_overview
    from qvsym.plotting.style import save_figure

    save_figure(plot_simulation_overview(sim), path)
