"""qvsym solutions: every periodic solution at one frequency, with stability and the evidence."""

from __future__ import annotations

from qvsym.errors import InputError

from .common import (add_model, add_outputs, add_solver_options, check_output, model_from_args, parse_value,
                     solver_options, write_json)

HELP = "every periodic solution at one frequency (homotopy and deflated multistart), with stability"
DESCRIPTION = (HELP + ". A polynomial model (closed form): total-degree homotopy of the harmonic-balance system at "
               "--homotopy-harmonics (every path accounted for), its real solutions lifted to -H, and a deflated "
               "Newton multistart at -H as a second net. AFT: the multistart only, reported as not proven "
               "complete. The table lists each solution's first-harmonic amplitude, largest Floquet multiplier "
               "and stability; then the paths (finite, at infinity, failed) and what only the second net found. "
               "Exit 0 also when not proven complete (the message says why).")


def add_arguments(p):
    add_model(p)
    p.add_argument("--omega", "-w", required=True, metavar="W", help="excitation frequency (rad/s)")
    add_solver_options(p)
    p.add_argument("--homotopy-harmonics", type=int, default=1, metavar="H0",
                   help="harmonics of the homotopy (default 1; its paths grow as degree^(n (2 H0 + 1)))")
    p.add_argument("--starts", type=int, default=64, metavar="N", help="starts of the deflated multistart (default 64)")
    p.add_argument("--dof", default="0", metavar="I", help="coordinate of the amplitudes (index or name; default 0)")
    add_outputs(p, plot=False)


def run(args):
    from qvsym.steady_states.states import solutions

    omega = parse_value(args.omega, "--omega")
    options = solver_options(args)
    if options["samples"] is not None:
        raise InputError("--aft-samples is not used by `qvsym solutions` (AFT samples exactly by default)")
    if args.starts < 0 or args.homotopy_harmonics < 1:
        raise InputError("--starts must be at least 0 and --homotopy-harmonics at least 1")
    check_output(args.json, args.force)
    dof = int(args.dof) if str(args.dof).isdigit() else args.dof
    result = solutions(model_from_args(args), omega, harmonics=options["harmonics"],
                       method=options.get("method", "closed-form"),
                       dof=dof, homotopy_harmonics=args.homotopy_harmonics, starts=args.starts)
    if args.json:
        write_json(args.json, result.to_json())
    if not args.quiet:
        print(result.summary())
    return 0
