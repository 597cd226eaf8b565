"""qvsym road: the car on a random road, over a hump or a measured profile: time-domain
statistics, ISO 2631-1 comfort and road holding; --grid for a speed x class study."""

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
    parse_value,
    write_csv,
    write_json,
    write_labelled,
)

HELP = "ride on a road: ISO 8608 random roads, humps, measured profiles; statistics, ISO 2631 comfort"
DESCRIPTION = (HELP + ". The model's [inputs] are driven by the road at --speed (a rear wheel sees the front road "
               "a wheelbase later); the run starts from the static equilibrium on the compiled Newmark kernel and "
               "drops the settling time before the statistics. Prints mean, RMS, extremes of every output, the "
               "ISO 2631-1 values of the acceleration (a_w, VDV, MTVV, crest factor, reaction) and the tyre "
               "lift-off and bump-stop fractions; --linear adds the exact linear RMS at the static equilibrium, --equivalent the approximate RMS "
               "of the Gaussian equivalent linearisation of the nonlinear car. "
               "--grid runs every --speed x --class x --seed and prints the seed means of a_w.")


def add_arguments(p):
    add_model(p)
    road = p.add_mutually_exclusive_group()
    road.add_argument("--class", dest="road_class", default=None, metavar="C",
                      help="ISO 8608 road class A..H (default C); with --grid several letters, e.g. BCDE")
    road.add_argument("--profile", metavar="FILE.csv", help="measured profile: CSV rows of distance, elevation (m)")
    road.add_argument("--hump", metavar="H:L[:SHAPE]", help="one obstacle of height H (m) and length L (m), "
                      "SHAPE half-cosine (default), raised-cosine or table; 10 m of flat road before it")
    p.add_argument("--scale", type=float, default=1.0, help="with --profile: factor on both columns (1e-3 for mm)")
    p.add_argument("--speed", default="20", metavar="V[,V...]", help="speed(s) in m/s (default 20)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="statistics window (s); default 300 on a random road, the profile's length on a profile")
    p.add_argument("--seed", default="1", metavar="N[,N...]", help="road seed(s) of a random road (default 1)")
    p.add_argument("--dt", type=float, default=None, metavar="S", help="time step (s); default 1/20 of the "
                   "period of the highest frequency (road band top or car mode)")
    p.add_argument("--acceleration", default=None, metavar="NAME",
                   help="output weighted for comfort (default body_acc when the model has it)")
    p.add_argument("--weighting", default="Wk", choices=["Wk", "Wd", "We", "Wc"],
                   help="ISO 2631-1 weighting of --acceleration (default Wk, vertical)")
    p.add_argument("--rattle-space", type=float, default=None, metavar="M",
                   help="suspension working space (m) for the bump-stop probability")
    p.add_argument("--linear", action="store_true", help="add the exact linear RMS (random roads only)")
    p.add_argument("--equivalent", action="store_true", help="add the RMS of the Gaussian equivalent "
                   "linearisation (approximate, fast; random roads only)")
    p.add_argument("--grid", action="store_true", help="speed x class x seed study (needs --class letters)")
    p.add_argument("--workers", type=int, metavar="K", help="with --grid: local worker processes")
    p.add_argument("--store", metavar="DIR", help="with --grid: save every finished run in DIR (rerun resumes)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="with --grid: run on this Dask cluster")
    p.add_argument("--csv", metavar="PATH", help="write the statistics table as CSV")
    add_outputs(p)
    add_labelled_outputs(p)


def _check_outputs(args):
    """Refuse every output file before anything runs, so nothing is written half."""
    for path in (args.json, args.csv, args.plot):
        check_output(path, args.force)
    if args.plot and not str(args.plot).lower().endswith((".png", ".pdf", ".svg")):
        raise InputError(f"--plot {args.plot}: the figure file must end in .png, .pdf or .svg")


def _numbers(text, what, whole=False):
    out = []
    for part in str(text).split(","):
        if not part.strip():
            continue
        v = parse_value(part.strip(), what)
        if whole:
            if v != int(v) or v < 0:
                raise InputError(f"{what} {text!r}: seeds are whole numbers >= 0")
            v = int(v)
        elif v <= 0:
            raise InputError(f"{what} {text!r}: speeds must be positive (m/s)")
        out.append(v)
    if not out:
        raise InputError(f"{what} {text!r}: give at least one value")
    return out


def _hump(text):
    from qvsym.road.profile import RoadProfile

    parts = str(text).split(":")
    if len(parts) not in (2, 3):
        raise InputError(f"--hump {text!r}: write H:L or H:L:SHAPE, for example --hump 0.08:3:half-cosine")
    h, length = parse_value(parts[0], "--hump height"), parse_value(parts[1], "--hump length")
    return RoadProfile.hump(h, length, shape=parts[2] if len(parts) == 3 else "half-cosine")


def _road(args):
    """(profile argument of road_response, default duration)."""
    from qvsym.road.profile import RoadProfile

    if args.profile:
        prof = RoadProfile.from_csv(args.profile, scale=args.scale)
    elif args.hump:
        prof = _hump(args.hump)
    else:
        return (args.road_class or "C"), 300.0
    return prof, None


def run(args):
    import numpy as np

    if args.grid:
        return _run_grid(args)
    if args.workers or args.store or args.scheduler or args.out or args.nc:
        raise InputError("--workers, --store, --scheduler, --out and --nc apply to --grid")
    from qvsym.vehicle.road_response import road_response

    _check_outputs(args)
    model = model_from_args(args)
    profile, duration = _road(args)
    speeds = _numbers(args.speed, "--speed")
    seeds = _numbers(args.seed, "--seed", whole=True)
    if not isinstance(profile, str):
        if len(seeds) > 1:
            raise InputError("--seed takes one value with --profile or --hump (the road is fixed)")
        seeds = 0
        if args.linear or args.equivalent:
            raise InputError("--linear and --equivalent need a random road (--class); a profile has no road PSD")
    if args.duration is not None:
        duration = args.duration
    if duration is None:
        duration = _profile_time(model, profile, min(speeds))
    res = road_response(model, profile, speeds, duration, seed=seeds, dt=args.dt)
    acc = _acceleration(model, args.acceleration)
    rows = _rows(res, acc, args)
    spectra = {}
    for flag, method, key in ((args.linear, "integral", "linear"), (args.equivalent, "equivalent", "equivalent")):
        if not flag:
            continue
        from qvsym.vehicle.road_spectral import road_spectral

        spectra[key] = road_spectral(model, profile, speeds, weighting=args.weighting, method=method)
        for row in rows:
            value = np.atleast_1d(spectra[key].rms(row["output"]))
            row[f"{key}_rms"] = float(value[speeds.index(row["speed"])])
    if args.json:
        data = res.to_json()
        data["comfort"] = _comfort(res, acc, args.weighting)
        data["road_holding"] = res.road_holding(rattle_space=args.rattle_space).to_json() if res.status != -1 else None
        for key, spectrum in spectra.items():
            data[key] = spectrum.to_json()
        write_json(args.json, data)
    if args.csv:
        _write_rows(args.csv, rows)
    if args.plot:
        from qvsym.plotting.style import save_figure

        save_figure(res.plot(), args.plot)
    if not args.quiet:
        _print(res, rows, acc, args)
    for m in res.messages:
        print(f"qvsym: {m}", file=sys.stderr)
    return 0 if res.status == 0 else 1


def _write_rows(path, rows):
    """The statistics table as CSV (one row per member and output), floats as their shortest
    exact repr, atomically."""
    from qvsym.atomic import write_text_atomic

    keys = ["member", "speed", "seed", "output", "unit", "mean", "rms", "std", "min", "max"]
    keys += [k for k in ("linear_rms", "equivalent_rms") if rows and k in rows[0]]
    lines = [",".join(keys)] + [",".join(repr(r[k]) if isinstance(r[k], float) else str(r[k]) for k in keys)
                                for r in rows]
    write_text_atomic(path, "\n".join(lines) + "\n")


def _profile_time(model, profile, speed):
    """The time (s) the slowest member needs to take every wheel over the whole profile."""
    from qvsym.vehicle.road_model import wheel_layout

    wheelbase = max((w.offset for w in wheel_layout(model)), default=0.0)
    span = profile.length - wheelbase
    if span <= 0:
        raise InputError(f"the profile of {profile.length:g} m is shorter than the car ({wheelbase:g} m)")
    return span / speed * (1 - 1e-9)


def _acceleration(model, name):
    if name is not None:
        if name not in model.output_names:
            raise InputError(f"--acceleration {name}: the model's outputs are {', '.join(model.output_names)}")
        return name
    return "body_acc" if "body_acc" in model.output_names else None


def _comfort(res, acc, weighting):
    if acc is None:
        return None
    out = []
    for b in range(res.batch):
        if res.diverged[b]:
            out.append(None)
        else:
            out.append(res.comfort(acc, weighting, member=b).to_json())
    return out


def _rows(res, acc, args):
    rows = res.table()
    for row, b in zip(rows, [b for b in range(res.batch) for _ in res.model.output_names]):
        row["member"] = b
    return rows


def _print(res, rows, acc, args):
    head = f"{'output':<20} {'unit':<7} {'mean':>11} {'rms':>11} {'min':>11} {'max':>11}"
    extra = [k for k in ("linear_rms", "equivalent_rms") if rows and k in rows[0]]
    for k in extra:
        head += f" {k.replace('_', ' '):>14}"
    for b in range(res.batch):
        seed = f", seed {int(res.seed[b])}" if res.seed[b] >= 0 else ""
        road = f"class {res.road_class}" if res.road_class else res.profiles[b]["left"]["name"]
        print(f"{res.model.name} on {road} at {res.speed[b]:g} m/s{seed}: {res.duration:.6g} s after "
              f"{res.settle:.3g} s settling, dt = {res.dt:.3g} s, {res.message}")
        print(head)
        for r in rows:
            if r["member"] != b:
                continue
            line = (f"{r['output']:<20} {r['unit']:<7} {r['mean']:>11.4g} {r['rms']:>11.4g} {r['min']:>11.4g} "
                    f"{r['max']:>11.4g}")
            for k in extra:
                line += f" {r[k]:>14.4g}"
            print(line)
        if "equivalent_rms" in extra:
            print("equivalent rms: approximate (Gaussian equivalent linearisation about the static equilibrium, "
                  "mean shifts not modelled)")
        if res.diverged[b]:
            continue
        if acc is not None:
            c = res.comfort(acc, args.weighting, member=b)
            print(f"ISO 2631-1 {acc} ({c.weighting}): a_w {c.aw:.4g} m/s^2, VDV {c.vdv:.4g} m/s^1.75, MTVV "
                  f"{c.mtvv:.4g} m/s^2, crest factor {c.crest_factor:.3g}: {c.reaction}")
        rh = res.road_holding(rattle_space=args.rattle_space)
        for name, v in rh.lift_off.items():
            print(f"{name}: RMS {float(rh.tire_load[name][b]):.4g}, wheel off the road {100 * float(v[b]):.3g} % "
                  f"of the time (Gaussian estimate {100 * float(rh.lift_off_gaussian[name][b]):.3g} %)")
        for name, v in rh.rattle.items():
            print(f"{name}: beyond +-{args.rattle_space:g} m {100 * float(v[b]):.3g} % of the time")


def _run_grid(args):
    import numpy as np

    from qvsym.cli.common import progress_enabled
    from qvsym.vehicle.road_study import road_grid

    if args.profile or args.hump or args.linear or args.equivalent:
        raise InputError("--grid runs random roads: give --class letters, not --profile, --hump, --linear or "
                         "--equivalent")
    if args.scheduler and args.workers:
        raise InputError("--scheduler and --workers exclude each other: the cluster has its own workers")
    _check_outputs(args)
    labelled = labelled_paths(args)
    model = model_from_args(args)
    speeds = _numbers(args.speed, "--speed")
    seeds = _numbers(args.seed, "--seed", whole=True)
    classes = tuple((args.road_class or "C").replace(",", "").strip().upper())
    grid = road_grid(model, speeds, classes, seeds, duration=args.duration or 100.0,
                     acceleration=_acceleration(model, args.acceleration) or "body_acc", weighting=args.weighting,
                     rattle_space=args.rattle_space, dt=args.dt, store=args.store, workers=args.workers,
                     scheduler=args.scheduler,
                     progress=progress_enabled(args))
    if args.json:
        write_json(args.json, grid.to_json())
    write_labelled(grid, labelled)
    aw = grid.seed_mean("aw")
    if args.csv:
        cols = {"speed": np.repeat(speeds, len(classes)), "class_index": np.tile(np.arange(len(classes)), len(speeds)),
                "aw": aw.ravel(), "vdv": grid.seed_mean("vdv").ravel()}
        write_csv(args.csv, cols)
    if args.plot:
        from qvsym.plotting.style import save_figure

        save_figure(grid.plot("aw"), args.plot)
    if not args.quiet:
        print(f"seed mean of ISO 2631-1 a_w ({grid.spec.weighting}, m/s^2) of {grid.spec.acceleration}, "
              f"{len(seeds)} seed(s), {grid.spec.duration:g} s each: {grid.message}")
        print(f"{'speed (m/s)':>12} " + " ".join(f"{c:>9}" for c in classes))
        for i, v in enumerate(speeds):
            print(f"{v:>12g} " + " ".join(f"{x:>9.4g}" for x in aw[i]))
    return 0 if grid.status == 0 else 1
