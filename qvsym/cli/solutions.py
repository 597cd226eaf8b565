"""qvsym solutions: every periodic solution at one frequency, with stability and the evidence."""

from __future__ import annotations

from qvsym.errors import InputError

from .common import (add_model, add_outputs, add_solver_options, check_output, model_from_args, parse_value,
                     parse_frequency_range, progress_enabled, solver_options, write_json)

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


#: options of `qvsym frc` that --complete does not take (it traces every branch itself)
NOT_WITH_COMPLETE = ("period_doubled", "backbone", "comfort", "csv", "output")


def run_complete_frc(args):
    """`qvsym frc MODEL --omega LO:HI --complete`: every branch (qvsym.complete_frc), the branch
    table on stdout, --json with every branch, --plot with isolas marked."""
    from qvsym.steady_states.complete import complete_frc

    omega = parse_frequency_range(args.omega, "--omega", hz=args.hz)
    solver = solver_options(args)
    if args.ratio is not None or args.phase is not None:
        raise InputError("--complete is for one tone: drop --ratio/--phase")
    used = [name for name in NOT_WITH_COMPLETE if getattr(args, name, None)]
    if used or args.subharmonic != 1 or args.direction != "up":
        flags = [f"--{name.replace('_', '-')}" for name in used] + \
            (["--subharmonic"] if args.subharmonic != 1 else []) + (["--direction"] if args.direction != "up" else [])
        raise InputError(f"--complete traces every branch itself: drop {', '.join(flags)}")
    if solver["samples"] is not None:
        raise InputError("--aft-samples is not used with --complete (AFT samples exactly by default)")
    for path in (args.json, args.plot):
        check_output(path, args.force)
    dof = int(args.dof) if str(args.dof).lstrip("-").isdigit() else args.dof
    model = model_from_args(args)
    options = {k: v for k, v in solver.items() if k != "samples"}
    result = complete_frc(model, omega, dof=dof, max_points=args.max_points, stability=not args.no_stability,
                          progress=progress_enabled(args), max_amplitude=args.max_amplitude,
                          **options)
    if args.json:
        write_json(args.json, {"branches": [b.to_json() | {"closed": b.closed, "isola": b.isola}
                                            for b in result.branches],
                               "table": result.table(), "samples": result.samples, "counts": result.counts,
                               "rounds": result.rounds, "status": result.status, "message": result.message})
    if args.plot:
        from qvsym.plotting.style import save_figure

        save_figure(result.plot().figure, args.plot)
    if not args.quiet:
        print(f"{model.name}: {len(result.branches)} branch(es), {len(result.isolas)} isola(s) in "
              f"{omega[0]:g}-{omega[1]:g} rad/s, H = {options['harmonics']}")
        print(f"  {'#':>3}  {'kind':6}  {'w from (rad/s)':>14}  {'to':>9}  {'A1 from':>10}  {'to':>10}  stable part")
        for row in result.table():
            print(f"  {row['branch']:>3}  {row['kind']:6}  {row['omega_min']:>14.6g}  {row['omega_max']:>9.6g}  "
                  f"{row['amplitude_min']:>10.6g}  {row['amplitude_max']:>10.6g}  "
                  f"{'yes' if row['stable_part'] else 'no'}")
        print(result.message)
    return 0
