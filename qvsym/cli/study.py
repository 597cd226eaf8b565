"""qvsym study: a family of FRCs (or bifurcation diagrams) for several values of one parameter."""

from __future__ import annotations

import sys

from qvsym.errors import InputError

from .common import (
    add_model,
    add_outputs,
    add_solver_options,
    check_output,
    model_from_args,
    parse_frequency_range,
    parse_value,
    solver_options,
    write_json,
)

HELP = "family of amplitude-frequency curves (or bifurcation diagrams) for several values of a parameter"


def add_arguments(p):
    add_model(p)
    p.add_argument("--vary", required=True, metavar="NAME=V1,V2,...",
                   help="the parameter and its values, e.g. --vary c1=200,400,800")
    p.add_argument("--omega", default="0.5:25", metavar="LO:HI", help="frequency range (rad/s, or 0.1:4Hz), default 0.5:25")
    add_solver_options(p, harmonics=7)
    p.add_argument("--kind", choices=["frc", "bifurcation"], default="frc",
                   help="frc (default) or bifurcation diagrams in omega (Newmark)")
    p.add_argument("--points", type=int, default=200, help="omega values per bifurcation diagram (default 200)")
    p.add_argument("--dof", default=None, help="DOF to draw (name or index; default the first)")
    p.add_argument("--store", metavar="DIR", help="with --kind bifurcation: fresh-start diagrams on the sweep "
                   "engine, checkpointed in DIR (rerunning resumes)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="with --kind bifurcation: run on this Dask cluster")
    p.add_argument("--workers", type=int, metavar="K", help="with --kind bifurcation: local worker processes")
    add_outputs(p)


def parse_vary(text):
    if "=" not in text:
        raise InputError(f"--vary {text!r}: write NAME=V1,V2,..., for example --vary c1=200,400,800")
    name, vals = text.split("=", 1)
    values = [parse_value(v, f"--vary {name}") for v in vals.split(",") if v.strip()]
    if not values:
        raise InputError(f"--vary {text!r}: give at least one value")
    return name.strip(), values


def run(args):
    import numpy as np

    from qvsym.studies.family import bifurcation_family, frc_family

    model = model_from_args(args)
    name, values = parse_vary(args.vary)
    lo, hi = parse_frequency_range(args.omega, "--omega")
    solver = solver_options(args)
    if args.kind == "frc" and (args.store or args.scheduler or args.workers):
        raise InputError("--store, --scheduler and --workers apply to --kind bifurcation (Newmark sweeps)")
    check_output(args.json, args.force)
    check_output(args.plot, args.force)
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(values), desc=f"study {name}", unit="member", file=sys.stderr)
    progress = (lambda done, total: bar.update(1)) if bar else None
    dof = args.dof if args.dof is None or not args.dof.isdigit() else int(args.dof)
    try:
        if args.kind == "frc":
            study = frc_family(model, vary={name: values}, omega=(lo, hi), progress=progress,
                               dof=0 if dof is None else dof, **solver)
        else:
            study = bifurcation_family(model, name, values, "omega", np.linspace(lo, hi, args.points),
                                       progress=progress, store=args.store, scheduler=args.scheduler,
                                       workers=args.workers)
    finally:
        if bar:
            bar.close()
    if args.json:
        write_json(args.json, study.to_json(dof) if args.kind == "frc" else study.to_json())
    if args.plot:
        from qvsym.plotting.style import save_figure

        save_figure(study.plot(dof=dof), args.plot)
    if not args.quiet:
        for v, it in zip(values, study.items):
            if args.kind == "frc":
                folds = [f"{b.omega:.3f}" for b in it.bifurcations if b.kind == "fold"]
                print(f"{name} = {v:g}: {len(it.omega)} points, folds at w = {', '.join(folds) or 'none'} rad/s, "
                      f"{it.status}")
    for m in study.messages:
        print(f"qvsym: {m}", file=sys.stderr)
    return 1 if study.messages else 0
