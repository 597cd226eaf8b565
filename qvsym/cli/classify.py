"""qvsym classify: is the steady motion period-N, quasi-periodic, chaotic, unbounded or still unsettled?"""

from __future__ import annotations

import sys

from qvsym.errors import InputError

from .common import (
    add_model,
    add_outputs,
    check_output,
    model_from_args,
    parse_frequencies,
    parse_value,
    write_json,
)

HELP = ("classify the steady motion at one exciter frequency (period-N, quasi-periodic, chaotic, unbounded, "
        "unsettled)")
DESCRIPTION = (HELP + ". Settles the motion (RK4, confirmed at twice the steps), accepts a period only for a "
               "Newton-confirmed stable orbit (exact Floquet exponents), and otherwise measures the Lyapunov "
               "spectrum with error bars and tests for a torus. Writes motion, period, lyapunov (exponents, "
               "1/s), lyapunov_error, zero_one_K and the evidence (the checks that decided) to --json.")


def add_arguments(p):
    add_model(p)
    p.add_argument("--omega", required=True, metavar="W", help="exciter frequency in rad/s, or in Hz: 2.5Hz")
    p.add_argument("--x0", metavar="X", help="initial displacement(s), SI; one value or one per "
                   "coordinate separated by commas (default rest)")
    p.add_argument("--v0", metavar="V", help="initial velocity(ies), SI, as --x0")
    p.add_argument("--periods", type=int, default=500, metavar="N",
                   help="forcing periods of the measuring window (default 500)")
    p.add_argument("--transient", type=int, default=200, metavar="N",
                   help="forcing periods integrated before settling is judged; settling goes on while "
                        "the Poincare samples still move (default 200)")
    p.add_argument("--max-transient", type=int, metavar="N",
                   help="periods settling may take at most (default max(20 x transient, 20000))")
    p.add_argument("--no-step-check", action="store_true",
                   help="do not confirm the attractor at twice the steps per period (faster, less safe)")
    p.add_argument("--steps-per-period", type=int, default=128, metavar="S",
                   help="RK4 steps per forcing period, a multiple of 32 (default 128)")
    p.add_argument("--max-period", type=int, default=16, metavar="N",
                   help="largest period N recognised as period-N (default 16)")
    add_outputs(p)


def parse_vector(text, what):
    if text is None:
        return None
    parts = [s for s in str(text).replace(" ", "").split(",") if s]
    if not parts:
        raise InputError(f"{what} {text!r}: give a number or comma-separated numbers")
    vals = [parse_value(s, what) for s in parts]
    return vals[0] if len(vals) == 1 else vals


def run(args):
    from qvsym.dynamics.classify import classify

    omegas = parse_frequencies(args.omega, "--omega")
    if len(omegas) != 1:
        raise InputError(f"--omega {args.omega!r}: classify takes one frequency, e.g. --omega 15.5 or 2.5Hz")
    omega = omegas[0]
    check_output(args.json, args.force)
    check_output(args.plot, args.force)
    model = model_from_args(args)
    x0 = parse_vector(args.x0, "--x0")
    v0 = parse_vector(args.v0, "--v0")
    n = len(model.coordinates)
    for vec, what in ((x0, "--x0"), (v0, "--v0")):
        if isinstance(vec, list) and len(vec) != n:
            raise InputError(f"{what}: give one value or {n} values ({', '.join(model.coordinates)})")
    c = classify(model, omega, x0=x0, v0=v0, periods=args.periods, transient=args.transient,
                 steps_per_period=args.steps_per_period, max_period=args.max_period,
                 max_transient=args.max_transient, step_check=not args.no_step_check)
    if args.json:
        write_json(args.json, c.to_json())
    if args.plot:
        _plot(c, model, args.plot)
    if not args.quiet:
        ev = c.evidence
        how = {"floquet": "Floquet multipliers of the orbit", "qr-slope": "QR, least-squares slope"}
        lam = ", ".join(c.exponent_text(i) for i in range(len(c.lyapunov)))
        print(f"{model.name} at w = {omega:g} rad/s: {c.motion}", file=sys.stdout)
        if len(c.lyapunov):
            print(f"  Lyapunov exponents ({how.get(ev.get('lyapunov_method'), 'n/a')}): {lam}")
            print(f"  0-1 test K = {c.zero_one_K:.3f}; settled after {ev.get('transient')} periods")
        for steps, what in ev.get("attractor_by_step", {}).items():
            print(f"  S = {steps} steps per period: {what['text']}")
        for note in ev.get("notes", []):
            print(f"  note: {note}")
    return 0


def _plot(c, model, path):
    from qvsym.plotting.style import save_figure

    fig = c.plot()
    save_figure(fig, path)
