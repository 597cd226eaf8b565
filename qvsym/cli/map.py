"""qvsym map: a 1-D or 2-D map of motion type, largest Lyapunov exponent or amplitude."""

from __future__ import annotations

import sys

from qvsym.errors import InputError

from .common import (
    add_labelled_outputs,
    add_model,
    add_outputs,
    check_output,
    labelled_paths,
    model_from_args,
    parse_frequencies,
    parse_frequency_range,
    parse_range,
    parse_value,
    progress_enabled,
    write_json,
    write_labelled,
)

HELP = "map motion type, Lyapunov exponent or amplitude over omega and/or parameters (chunked, resumable)"
DESCRIPTION = (
    "Sweep a 1-D or 2-D grid over the exciter frequency (w) and/or model parameters. The grid is cut into "
    "chunks (one batched Newmark run each) that run on a local process pool (default: all cores) or on a "
    "Dask cluster (--scheduler ADDRESS). With --store DIR every finished chunk is saved with a checksum: "
    "re-running the same command resumes, and a store of a different sweep is refused."
)


def add_arguments(p):
    add_model(p)
    p.add_argument("--x", required=True, metavar="NAME=LO:HI:N",
                   help="first axis: w (exciter frequency, rad/s) or a parameter, e.g. w=5:40:200")
    p.add_argument("--y", metavar="NAME=LO:HI:M", help="second axis (omit for a 1-D sweep), e.g. me=1:20:100")
    p.add_argument("--quantity", choices=["motion", "lyapunov", "amplitude", "poincare"], default="motion",
                   help="what to compute at each point (default motion)")
    p.add_argument("--omega", metavar="W", help="fixed exciter frequency (rad/s) when neither axis is w")
    p.add_argument("--periods", type=int, default=300, help="forcing periods per point, transient included (300)")
    p.add_argument("--transient", type=int, help="periods discarded first (default half of --periods)")
    p.add_argument("--steps-per-period", type=int, default=128, help="Newmark steps per period (128)")
    p.add_argument("--x0", metavar="X[,X...]", help="initial displacements, one per DOF (m); default rest")
    p.add_argument("--v0", metavar="V[,V...]", help="initial velocities, one per DOF (m/s); default rest")
    p.add_argument("--dof", type=int, default=0, help="DOF index reported by --quantity amplitude (0)")
    p.add_argument("--max-period", type=int, default=8, help="largest period N recognized as period-N (8)")
    p.add_argument("--store", metavar="DIR", help="folder for checkpointed results (resumable)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the chunks on the Dask cluster at ADDRESS (e.g. tcp://10.0.0.5:8786)")
    p.add_argument("--workers", type=int, help="local worker processes (default all cores; 1 = in process)")
    p.add_argument("--chunk-size", type=int, default=64, help="grid points per chunk (64)")
    p.add_argument("--engine", choices=["auto", "numba", "numpy"], default="auto",
                   help="integration engine (auto: numba when installed)")
    add_outputs(p)
    add_labelled_outputs(p)


def parse_axis(text, what):
    """'w=LO:HI:N' or 'me=LO:HI:N' -> Axis."""
    from qvsym.sweep.engine import Axis

    if text is None:
        return None
    if "=" not in text:
        raise InputError(f"{what} {text!r}: write NAME=LO:HI:N, for example {what} w=5:40:200")
    name, rng = text.split("=", 1)
    if name.strip() in ("w", "omega"):   # a frequency axis: rad/s, or Hz written on a bound (w=1:6Hz:100)
        lo, hi, n = parse_frequency_range(rng, f"{what} {name.strip()}", count=True)
    else:
        lo, hi, n = parse_range(rng, f"{what} {name.strip()}", count=True)
    return Axis(name.strip(), lo, hi, n)


def _vector(text, what):
    if text is None:
        return None
    return tuple(parse_value(v.strip(), what) for v in text.split(","))


def run(args):
    from qvsym.sweep.engine import SweepSpec, run_sweep

    check_output(args.json, args.force)
    check_output(args.plot, args.force)
    labelled = labelled_paths(args)
    model = model_from_args(args)
    spec = SweepSpec(
        model=model, x=parse_axis(args.x, "--x"), y=parse_axis(args.y, "--y"), quantity=args.quantity,
        omega=None if args.omega is None else parse_frequencies(args.omega, "--omega")[0], periods=args.periods,
        transient=args.transient, steps_per_period=args.steps_per_period, x0=_vector(args.x0, "--x0"),
        v0=_vector(args.v0, "--v0"), dof=args.dof, max_period=args.max_period, chunk_size=args.chunk_size,
        engine=args.engine,
    )
    if args.plot and spec.quantity == "poincare" and spec.y is not None:
        raise InputError("--plot: a 2-D grid of Poincare samples has no figure; drop --y, or use --quantity motion")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: use at least 1")
    if args.scheduler and args.workers is not None:
        raise InputError("--workers sets local processes; with --scheduler the cluster's workers are used")
    try:
        result = run_sweep(spec, store=args.store, workers=args.workers, scheduler=args.scheduler,
                           progress=progress_enabled(args))
    except KeyboardInterrupt:
        if args.store:
            print(f"qvsym: finished chunks are saved in {args.store}; run the same command to resume",
                  file=sys.stderr)
        raise
    if not args.quiet:
        print(_summary(result))
        for line in result.messages:
            print(f"qvsym: {line}", file=sys.stderr)
    if args.json:
        write_json(args.json, result.to_json())
    write_labelled(result, labelled)
    if args.plot:
        result.plot(args.plot)
    return 0


def _summary(result):
    import numpy as np

    from qvsym.sweep.quantities import UNSETTLED, motion_label

    spec = result.spec
    grid = " x ".join(str(a.n) for a in spec.axes)
    line = (f"{spec.model.name}: {spec.quantity} over {' x '.join(a.name for a in spec.axes)} ({grid} points, "
            f"{spec.n_chunks} chunks: {len(result.computed)} computed, {len(result.reused)} reused"
            + (f", store {result.store}" if result.store else "") + ")")
    z = result.values
    if spec.quantity == "motion":
        codes, counts = np.unique(z, return_counts=True)
        line += "\n" + ", ".join(f"{motion_label(c)}: {k}" for c, k in zip(codes.tolist(), counts.tolist()))
        if np.any(z == UNSETTLED):
            line += ("\nunsettled points did not reach a periodic orbit, chaos or a torus within the settling "
                     "budget (qvsym classify at one of them shows the failed checks)")
    elif np.isfinite(z).any():
        line += f"\nrange {np.nanmin(z):.6g} .. {np.nanmax(z):.6g}; unbounded points: {int(np.isnan(z).sum())}"
    return line
