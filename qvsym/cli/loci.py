"""qvsym loci: two-parameter loci of folds, period doubling and Neimark-Sacker points, and the chart."""

from __future__ import annotations

import math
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
    parse_range,
    parse_value,
    progress_enabled,
    write_json,
)

HELP = "two-parameter bifurcation loci (fold, period-doubling, Neimark-Sacker) and the stability chart"
DESCRIPTION = (HELP + ". Continues the bifurcation points found on single curves along the first parameter "
               "(frequency responses over --omega, or parameter curves at a fixed --omega) in the plane of two "
               "parameters, on augmented systems with exact second derivatives. Writes every locus, the cusps, "
               "fold-flip, resonance, extremum and end points (with coordinates) to --json, and the chart (regions "
               "of one and three periodic solutions, period-2, quasi-periodic) to --plot. Exit 1 when every locus "
               "failed (what was traced is saved).")


def add_arguments(p):
    add_model(p)
    p.add_argument("--omega", required=True, metavar="LO:HI",
                   help="exciter frequency range in rad/s (first parameter), or one value W for two --param; "
                        "in Hz: 1:4Hz (or the numbers with --hz)")
    add_hz(p)
    p.add_argument("--param", action="append", required=True, metavar="NAME=LO:HI",
                   help="second parameter and its range, e.g. me=0.5:8 (twice at a fixed --omega W)")
    p.add_argument("--kinds", default="fold", metavar="K[,K...]",
                   help="which loci: fold, pd (period-doubling), ns (Neimark-Sacker); default fold")
    p.add_argument("--harmonics", "-H", type=int, default=5, metavar="H", help="number of harmonics (default 5)")
    p.add_argument("--start-values", metavar="V[,V...]",
                   help="values of the second parameter where the start curves are traced "
                        "(default: 1/4, 1/2, 3/4 of its range and the model's value)")
    p.add_argument("--dof", default="0", metavar="I", help="DOF (index or coordinate name) for amplitudes (default 0)")
    p.add_argument("--max-points", type=int, default=2000, metavar="N",
                   help="largest number of points per locus and direction (default 2000)")
    p.add_argument("--max-amplitude", type=float, metavar="A",
                   help="largest max |q| (any coordinate, its units) that counts: locus points beyond it are "
                        "marked and the regions they bound left out of the chart")
    p.add_argument("--map", metavar="NX,NY",
                   help="with --plot: overlay a motion map (Newmark from rest at NX x NY points of the same box, "
                        "as qvsym map --quantity motion; slow) to show agreement")
    p.add_argument("--workers", type=int, help="local worker processes of the --map sweep (default all cores)")
    add_outputs(p)


def _parse_params(items):
    out = {}
    for item in items:
        if "=" not in item:
            raise InputError(f"--param {item!r}: write NAME=LO:HI, for example --param me=0.5:8")
        name, rng = item.split("=", 1)
        name = name.strip()
        if name in out:
            raise InputError(f"--param {name} is given twice")
        out[name] = parse_range(rng, f"--param {name}")
    return out


def run(args):
    from qvsym.locus.loci import loci

    if args.harmonics < 1:
        raise InputError(f"--harmonics {args.harmonics}: H must be at least 1")
    if args.max_points < 2:
        raise InputError(f"--max-points {args.max_points}: need at least 2 points")
    omega = parse_frequency_range(args.omega, "--omega", hz=args.hz) if ":" in args.omega else \
        parse_frequencies(args.omega, "--omega", hz=args.hz)[0]
    params = _parse_params(args.param)
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    if not kinds:
        raise InputError("--kinds: name at least one of fold, pd, ns")
    starts = None if args.start_values is None else \
        [parse_value(v.strip(), "--start-values") for v in args.start_values.split(",")]
    grid = _grid(args.map) if args.map else None
    if grid and not args.plot:
        raise InputError("--map draws under the chart: give --plot FILE too")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: use at least 1")
    check_output(args.json, args.force)
    check_output(args.plot, args.force)
    model = model_from_args(args)
    dof = int(args.dof) if str(args.dof).lstrip("-").isdigit() else args.dof
    result = loci(model, omega, params, kinds=kinds, harmonics=args.harmonics, start_values=starts, dof=dof,
                  max_points=args.max_points, progress=progress_enabled(args), max_amplitude=args.max_amplitude)
    overlay = _motion_map(result, grid, args) if grid else None
    if args.json:
        data = result.to_json()
        if overlay is not None:
            data["map"] = overlay.to_json()
        write_json(args.json, data)
    if args.plot:
        from qvsym.plotting.style import save_figure

        ax = result.plot(overlay=overlay)
        if args.hz and result.parameters[0] == "omega":   # the chart keeps rad/s below, Hz above
            top = ax.secondary_xaxis("top", functions=(lambda w: w / (2 * math.pi), lambda f: f * 2 * math.pi))
            top.set_xlabel("excitation frequency f (Hz)")
        save_figure(ax.figure, args.plot)
    if not args.quiet:
        _summary(result, args.hz)
    if not result.success:
        print(f"qvsym: error: {result.message}", file=sys.stderr)
        if args.json:
            print(f"qvsym: partial results saved to {args.json}", file=sys.stderr)
        return 1
    return 0


def _grid(text):
    parts = text.split(",")
    try:
        nx, ny = (int(v) for v in parts)
    except ValueError:
        raise InputError(f"--map {text!r}: write NX,NY, for example --map 40,20") from None
    if nx < 2 or ny < 2:
        raise InputError(f"--map {text!r}: need at least 2 points on each axis")
    return nx, ny


def _motion_map(result, grid, args):
    """A fresh-start motion map over the box of ``result`` (the sweep engine's defaults)."""
    from qvsym.sweep.engine import Axis, SweepSpec, run_sweep

    (alo, ahi), (blo, bhi) = result.ranges
    a, b = result.parameters
    spec = SweepSpec(model=result.model, x=Axis(a, alo, ahi, grid[0]), y=Axis(b, blo, bhi, grid[1]),
                     quantity="motion", omega=result.omega)
    return run_sweep(spec, workers=args.workers, progress=progress_enabled(args))


def _summary(result, hz=False):
    """One line per locus and special point; the frequency in Hz with ``hz``."""
    a, b = result.parameters
    per = 2 * math.pi if hz and a == "omega" else 1.0
    a_name = "f (Hz)" if per != 1.0 else a
    print(f"{result.model.name}: loci in ({a}, {b}), H = {result.harmonics}, {len(result.loci)} loci; "
          f"{result.message}")
    name = result.model.coordinates[result.dof]
    for i, c in enumerate(result.loci):
        trunc = "" if c.truncation is None else f", truncation up to {np.nanmax(c.truncation):.1e}"
        print(f"  locus {i}: {c.kind:15s} {len(c):5d} points, "
              f"{a_name} {c.a.min() / per:.6g}..{c.a.max() / per:.6g}, "
              f"{b} {c.b.min():.6g}..{c.b.max():.6g}, max|{name}| {c.amplitude.min():.4g}..{c.amplitude.max():.4g}"
              f"{trunc}{' (closed)' if c.closed else ''}; {c.message}")
    for p in result.points:
        print(f"  {p.kind:20s} locus {p.locus}: {a_name} = {p.a / per:.6f}, {b} = {p.b:.6f}, "
              f"max|{name}| = {p.amplitude:.4g}" + (f"  [{p.note}]" if p.note else ""))
