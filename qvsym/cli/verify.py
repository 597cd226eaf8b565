"""qvsym verify: an IHBM frequency-response curve checked point by point by Newmark."""

from __future__ import annotations

from qvsym.errors import InputError

from .common import (
    add_hz,
    add_model,
    add_outputs,
    add_solver_options,
    check_output,
    model_from_args,
    parse_frequency_range,
    solver_options,
    write_csv,
    write_json,
)

HELP = "verify an IHBM frequency-response curve by Newmark integration on every stable branch"
DESCRIPTION = (HELP + ". Starts Newmark from the harmonic-balance state at t = 0 of points on each stable "
               "branch (both branches where the curve is multi-valued), integrates to steady state, "
               "compares harmonic amplitudes, Fourier coefficients and max |q|, and runs a dt "
               "refinement study (error falling as dt^2 to the H truncation floor). Exit 1 if a point "
               "disagrees beyond --tolerance.")


def add_arguments(p):
    add_model(p)
    add_solver_options(p, harmonics=7)
    p.add_argument("--omega", required=True, metavar="LO:HI",
                   help="frequency range in rad/s, e.g. 3:14, or in Hz: 0.5:2.2Hz (or the numbers with --hz)")
    add_hz(p)
    p.add_argument("--subharmonic", "-v", type=int, default=1, metavar="V", help="subharmonic order v (default 1)")
    p.add_argument("--dof", default="0", metavar="I", help="DOF (index or name) compared (default 0)")
    p.add_argument("--points", type=int, default=3, metavar="N", help="points per stable branch (default 3)")
    p.add_argument("--steps-per-period", type=int, default=512, metavar="S", help="Newmark steps per period (default 512)")
    p.add_argument("--max-steps-per-period", type=int, metavar="S",
                   help="rerun a point that misses the tolerance with doubled steps while its gap falls as dt^2, "
                        "up to S steps per period (default 4x --steps-per-period; equal to it: no reruns)")
    p.add_argument("--periods", type=int, metavar="N", help="periods integrated (default: from the damping)")
    p.add_argument("--tolerance", type=float, default=1e-3, help="relative agreement required (default 1e-3)")
    p.add_argument("--no-refine", action="store_true", help="skip the dt refinement study")
    add_outputs(p)
    p.add_argument("--csv", metavar="PATH", help="write one row per checked point (the table) to PATH")


def run(args):
    from qvsym.studies.verify import verify

    lo, hi = parse_frequency_range(args.omega, "--omega", hz=args.hz)
    solver = solver_options(args)
    for name, value, low in (("--subharmonic", args.subharmonic, 1),
                             ("--points", args.points, 1), ("--steps-per-period", args.steps_per_period, 4)):
        if value < low:
            raise InputError(f"{name} {value}: must be at least {low}")
    top = args.max_steps_per_period
    if top is not None and top < args.steps_per_period:
        raise InputError(f"--max-steps-per-period {top}: must be at least --steps-per-period ({args.steps_per_period})")
    if args.periods is not None and args.periods < 2:
        raise InputError(f"--periods {args.periods}: must be at least 2")
    if not args.tolerance > 0:
        raise InputError(f"--tolerance {args.tolerance}: must be positive")
    check_output(args.json, args.force)
    check_output(args.csv, args.force)
    check_output(args.plot, args.force)
    model = model_from_args(args)
    dof = int(args.dof) if str(args.dof).isdigit() else args.dof
    result = verify(model, omega=(lo, hi), subharmonic=args.subharmonic, dof=dof, **solver,
                    per_branch=args.points, steps_per_period=args.steps_per_period, periods=args.periods,
                    tolerance=args.tolerance, refine=not args.no_refine, max_steps_per_period=top)
    if args.json:
        write_json(args.json, result.to_json())
    if args.csv:
        write_csv(args.csv, result.table_columns())
    if args.plot:
        from qvsym.plotting.style import save_figure

        save_figure(result.plot(hz=args.hz), args.plot)
    if not args.quiet:
        print(result.table(hz=args.hz))
    return 0 if result.passed.all() else 1
