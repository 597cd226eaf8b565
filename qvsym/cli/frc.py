"""qvsym frc: amplitude-frequency curve by IHBM continuation, with stability and bifurcations."""

from __future__ import annotations

import sys

from qvsym.errors import ConvergenceError, InputError

from .common import (
    add_model,
    add_outputs,
    add_solver_options,
    check_output,
    model_from_args,
    parse_range,
    progress_enabled,
    solver_options,
    write_csv,
    write_json,
)

HELP = "amplitude-frequency response curve (IHBM arclength continuation, stability, bifurcations)"
DESCRIPTION = (HELP + ". Writes the whole curve to --json, points first: omega, harmonics (points x (H+1) "
               "amplitudes of --dof), max_abs, coefficients (points x unknowns, every DOF), stable, multipliers "
               "([re, im] pairs) and bifurcations ({type, omega, amplitude, converged, ...}); "
               "qvsym.Curve.load reads it back. --csv writes one row per point. A bifurcation where the harmonics "
               "above H are estimated above 1 % of the response is marked unconverged. "
               "Exit 1 with the computed part saved when Newton fails after step reduction.")


def add_arguments(p):
    add_model(p)
    add_solver_options(p, harmonics=5)
    p.add_argument("--omega", required=True, metavar="LO:HI", help="frequency range in rad/s, e.g. 0.2:30")
    p.add_argument("--dof", default="0", metavar="I", help="DOF (index or coordinate name) for amplitudes (default 0)")
    p.add_argument("--subharmonic", "-v", type=int, default=1, metavar="V", help="subharmonic order v (default 1)")
    p.add_argument("--max-points", type=int, default=5000, metavar="N", help="stop after N points (default 5000)")
    p.add_argument("--no-stability", action="store_true", help="skip the Floquet multipliers")
    p.add_argument("--direction", choices=["up", "down"], default="up",
                   help="start from the linear solution at LO and go up (default), or at HI and go down "
                        "(the low branch of a hardening resonance)")
    p.add_argument("--period-doubled", action="store_true",
                   help="also trace the v = 2 branch from every period-doubling point (JSON key 'branches')")
    add_outputs(p)
    p.add_argument("--csv", metavar="PATH", help="write one row per point (omega, stable, max |q|, harmonic "
                   "amplitudes and coefficients of every DOF) to PATH")


def _dof(text):
    text = str(text)
    return int(text) if text.lstrip("-").isdigit() else text


def run(args):
    from qvsym.hb.continuation import frc

    lo, hi = parse_range(args.omega, "--omega", positive=True)
    solver = solver_options(args)
    if args.subharmonic < 1:
        raise InputError(f"--subharmonic {args.subharmonic}: v must be at least 1")
    if args.max_points < 2:
        raise InputError(f"--max-points {args.max_points}: need at least 2 points")
    check_output(args.json, args.force)
    check_output(args.csv, args.force)
    check_output(args.plot, args.force)
    model = model_from_args(args)
    dof = _dof(args.dof)
    try:
        curve = frc(model, omega=(lo, hi), subharmonic=args.subharmonic, dof=dof, max_points=args.max_points,
                    stability=not args.no_stability, progress=progress_enabled(args),
                    direction=1.0 if args.direction == "up" else -1.0, **solver)
    except ConvergenceError as exc:
        if exc.partial is not None:
            if args.json:
                write_json(args.json, exc.partial.to_json())
                exc.saved = args.json
            if args.csv:
                write_csv(args.csv, exc.partial.table_columns())
                exc.saved = exc.saved or args.csv
            if args.plot and len(exc.partial) > 1:
                _plot(exc.partial, args.plot)
        raise
    branches = []
    if args.period_doubled:
        if args.subharmonic != 1 or args.no_stability:
            raise InputError("--period-doubled needs a v = 1 curve with stability (no --subharmonic, no --no-stability)")
        from qvsym.hb.switching import switch_to_period_doubled

        for b in curve.bifurcations:
            if b.kind == "period-doubling":
                try:
                    branches.append(switch_to_period_doubled(curve, b, omega=(lo, hi), max_points=args.max_points))
                except ConvergenceError as exc:
                    print(f"qvsym: warning: no period-doubled branch from w = {b.omega:.6g}: {exc}", file=sys.stderr)
    if args.json:
        data = curve.to_json()
        if args.period_doubled:
            data["branches"] = [c.to_json(curve.dof) for c in branches]
        write_json(args.json, data)
    if args.csv:
        write_csv(args.csv, curve.table_columns())
    if args.plot:
        _plot(curve, args.plot, branches)
    if not args.quiet:
        _summary(curve)
        for c in branches:
            _summary(c)
    return 0


def _plot(curve, path, branches=()):
    ax = curve.plot()
    for i, c in enumerate(branches):
        c.plot(ax=ax, color=f"C{i + 1}")
    from qvsym.plotting.style import save_figure

    save_figure(ax.figure, path)


def _summary(curve):
    out = sys.stdout
    name = curve.layout.coordinates[curve.dof]
    print(f"{curve.model.name}: H = {curve.harmonics}, v = {curve.subharmonic}, {len(curve)} points, "
          f"{curve.newton_iterations} Newton iterations, {int(curve.stable.sum())} stable; {curve.message}", file=out)
    for b in curve.bifurcations:
        flag = ""
        if b.converged is False:
            flag = (f"  UNCONVERGED: harmonics above H estimated at {b.truncation:.1e} of the response; "
                    f"check with more --harmonics")
        print(f"  {b.kind:16s} w = {b.omega:.6f} rad/s  max|{name}| = {b.amplitude:.6g}{flag}", file=out)
    for p in curve.peaks:
        print(f"  peak of a{p.harmonic:<11d} w = {p.omega:.6f} rad/s  a{p.harmonic} = {p.amplitude:.6g}", file=out)
