"""qvsym bifurcation: Poincare points against a swept parameter (forward, backward or both)."""

from __future__ import annotations

import numpy as np

from qvsym.errors import InputError

from .common import (
    add_labelled_outputs,
    add_model,
    add_outputs,
    check_output,
    labelled_paths,
    model_from_args,
    parse_range,
    parse_frequencies,
    parse_frequency_range,
    progress_enabled,
    write_json,
    write_labelled,
)

HELP = "bifurcation diagram: stroboscopic Poincare points against omega or any model parameter"
DESCRIPTION = (HELP + ". Batched Newmark; each value starts from the previous final state (hysteresis) "
               "unless --fresh. Writes values, poincare (list of sample lists [q..., q'...] per value), "
               "direction, sweep, period and settled to --json.")


def add_arguments(p):
    add_model(p)
    p.add_argument("--param", default="omega", metavar="NAME",
                   help="swept parameter: omega (rad/s, default) or a model parameter")
    p.add_argument("--range", required=True, metavar="LO:HI:N", help="values LO..HI, N of them")
    p.add_argument("--omega", metavar="W", help="fixed exciter frequency (rad/s, or 2.5Hz) when --param is not omega")
    p.add_argument("--direction", choices=["forward", "backward", "both"], default="forward",
                   help="sweep direction (default forward)")
    p.add_argument("--fresh", action="store_true",
                   help="start every value from --x0/--v0 instead of the previous state")
    p.add_argument("--x0", metavar="X", help="initial displacement(s), SI (default rest)")
    p.add_argument("--v0", metavar="V", help="initial velocity(ies), SI (default rest)")
    p.add_argument("--transient", type=int, default=200, metavar="N",
                   help="forcing periods discarded per value (default 200)")
    p.add_argument("--samples", type=int, default=64, metavar="K", help="Poincare samples per value (default 64)")
    p.add_argument("--steps-per-period", type=int, default=128, metavar="S",
                   help="Newmark steps per forcing period (default 128)")
    p.add_argument("--dof", default="0", metavar="I", help="coordinate plotted (index or name, default 0)")
    p.add_argument("--store", metavar="DIR", help="with --fresh: run on the sweep engine and checkpoint the chunks "
                   "in DIR (rerunning resumes)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="with --fresh: run the chunks on this Dask cluster")
    p.add_argument("--workers", type=int, metavar="K", help="with --fresh: local worker processes of the sweep engine")
    add_outputs(p)
    add_labelled_outputs(p)


def run(args):
    from qvsym.dynamics.diagram import bifurcation_diagram

    from .classify import parse_vector

    sweeps_omega = args.param in ("omega", "w")
    lo, hi, count = parse_frequency_range(args.range, "--range", count=True) if sweeps_omega else \
        parse_range(args.range, "--range", count=True)
    check_output(args.json, args.force)
    check_output(args.plot, args.force)
    labelled = labelled_paths(args)
    model = model_from_args(args)
    omega = None
    if args.param not in ("omega", "w"):
        if args.omega is None:
            raise InputError(f"--param {args.param} needs --omega W (the fixed exciter frequency, rad/s)")
        omega = parse_frequencies(args.omega, "--omega")[0]
    dof = str(args.dof)
    if dof.isdigit():
        dof = int(dof)
    elif dof in model.coordinates:
        dof = model.coordinates.index(dof)
    else:
        raise InputError(f"--dof {args.dof}: use an index or one of {', '.join(model.coordinates)}")
    if not 0 <= dof < len(model.coordinates):
        raise InputError(f"--dof {args.dof}: the model has {len(model.coordinates)} coordinates")
    values = np.linspace(lo, hi, count)
    bar = None
    if progress_enabled(args):
        from tqdm.auto import tqdm

        bar = tqdm(total=count, desc="bifurcation diagram", unit="value", leave=False)

    def progress(done, total):
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    engine = args.store or args.scheduler or args.workers
    if engine and not args.fresh:
        raise InputError("--store, --scheduler and --workers need --fresh: a sweep that carries the state from "
                         "value to value is sequential and cannot be split into chunks")
    if engine and args.direction != "forward":
        raise InputError("--fresh starts every value from --x0/--v0, so --direction has no meaning with --store, "
                         "--scheduler or --workers; drop it")
    if engine:
        from qvsym.sweep.diagram import sweep_diagram

        d = sweep_diagram(model, args.param, lo, hi, count, omega=omega, x0=parse_vector(args.x0, "--x0"),
                          v0=parse_vector(args.v0, "--v0"), transient=args.transient, samples=args.samples,
                          steps_per_period=args.steps_per_period, store=args.store, scheduler=args.scheduler,
                          workers=args.workers, progress=progress_enabled(args))
    else:
        d = bifurcation_diagram(model, args.param, values, direction=args.direction, omega=omega,
                                carry=not args.fresh, x0=parse_vector(args.x0, "--x0"),
                                v0=parse_vector(args.v0, "--v0"), transient=args.transient,
                                samples=args.samples, steps_per_period=args.steps_per_period, progress=progress)
    if bar is not None:
        bar.close()
    if args.json:
        write_json(args.json, d.to_json())
    write_labelled(d, labelled)
    if args.plot:
        from qvsym.plotting.style import save_figure

        ax = d.plot(dof=dof)
        save_figure(ax.figure, args.plot)
    if not args.quiet:
        per = d.period
        print(f"{model.name}: {len(d.values)} values of {d.parameter}, direction {d.direction}; "
              f"periodic {int(np.sum(per > 0))}, non-periodic {int(np.sum(per == 0))}, "
              f"diverged {int(np.sum(per < 0))}, unsettled {int(np.sum(~d.settled & (per >= 0)))}")
    return 0
