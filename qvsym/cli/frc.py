"""qvsym frc: amplitude-frequency curve by IHBM continuation, with stability and bifurcations."""

from __future__ import annotations

import sys

from qvsym.errors import ConvergenceError, InputError

from .common import (
    add_hz,
    add_model,
    add_outputs,
    add_solver_options,
    check_output,
    frequency_text,
    model_from_args,
    parse_frequency_range,
    progress_enabled,
    solver_options,
    write_csv,
    write_json,
)
from .two_tone import add_ratio_option
from .two_tone import run_frc as run_two_tone

HELP = "amplitude-frequency response curve (IHBM arclength continuation, stability, bifurcations)"
DESCRIPTION = (HELP + ". Writes the whole curve to --json, points first: omega, harmonics (points x (H+1) "
               "amplitudes of --dof), max_abs, coefficients (points x unknowns, every DOF), stable, multipliers "
               "([re, im] pairs) and bifurcations ({type, omega, amplitude, converged, ...}); "
               "'outputs' (--output), 'comfort' (--comfort) and 'backbones' with 'backbone_messages' (--backbone) when asked; "
               "qvsym.Curve.load reads it back. --csv writes one row per point. A bifurcation where the harmonics "
               "above H are estimated above 1 % of the response is marked unconverged. "
               "Exit 1 with the computed part saved when Newton fails after step reduction. With --ratio [NAME=]R (a model "
               "that declares frequency_ratios and forces in cos(r*w*t), or --phase PARAM), the quasi-periodic "
               "response to the tones w and R w (qvsym.two_tone_response): a table, --json (branch, coefficients) "
               "and --csv (omega, omega2, amplitude, spread of every coordinate on the section).")


def add_arguments(p):
    add_model(p)
    add_solver_options(p, harmonics=5)
    p.add_argument("--omega", required=True, metavar="LO:HI",
                   help="frequency range in rad/s, e.g. 0.2:30, or in Hz: 0.5:20Hz (or the numbers with --hz)")
    p.add_argument("--dof", default="0", metavar="I", help="DOF (index or coordinate name) for amplitudes (default 0)")
    p.add_argument("--subharmonic", "-v", type=int, default=1, metavar="V", help="subharmonic order v (default 1)")
    p.add_argument("--max-points", type=int, default=5000, metavar="N", help="stop after N points (default 5000)")
    p.add_argument("--max-amplitude", type=float, metavar="A",
                   help="stop the branch (as failed, its points kept) where max |q| of any coordinate passes A "
                        "(its units); without it only a runaway branch is stopped")
    p.add_argument("--no-stability", action="store_true", help="skip the Floquet multipliers")
    p.add_argument("--direction", choices=["up", "down"], default="up",
                   help="start from the linear solution at LO and go up (default), or at HI and go down "
                        "(the low branch of a hardening resonance)")
    p.add_argument("--period-doubled", action="store_true",
                   help="also trace the v = 2 branch from every period-doubling point (JSON key 'branches')")
    p.add_argument("--backbone", action="store_true",
                   help="overlay the backbone curve of every mode in the range (JSON key 'backbones')")
    p.add_argument("--output", action="append", default=[], metavar="NAME",
                   help="a model output (or input, coordinate) whose harmonics, RMS and transmissibility to the "
                        "road input go to --json (key 'outputs'); with --plot, the transmissibility figure "
                        "(nonlinear curve and the model linearized at rest); repeatable")
    add_hz(p)
    p.add_argument("--comfort", action="store_true",
                   help="ride comfort columns (RMS of every output, ISO 2631-1 Wk/Wd-weighted RMS of body_acc, "
                        "dynamic tire load ratio) in --json (key 'comfort') and a summary; with --plot, the "
                        "ride-comfort figure")
    add_outputs(p)
    p.add_argument("--csv", metavar="PATH", help="write one row per point (omega, stable, max |q|, harmonic "
                   "amplitudes and coefficients of every DOF) to PATH")
    add_ratio_option(p, phase=True)
    p.add_argument("--complete", action="store_true",
                   help="every branch in the range, isolas included (qvsym.frc(..., complete=True)): continuation "
                        "seeded from every solution of a refined frequency sample; prints the branch table, "
                        "--plot marks isolas, --json writes the branches")


def _dof(text):
    text = str(text)
    return int(text) if text.lstrip("-").isdigit() else text


def run(args):
    if args.complete:
        from .solutions import run_complete_frc

        return run_complete_frc(args)
    return _run_curve(args)


def _run_curve(args):
    from qvsym.hb.frc import frc

    lo, hi = parse_frequency_range(args.omega, "--omega", hz=args.hz)
    solver = solver_options(args)
    if args.ratio is not None or args.phase is not None:
        if args.ratio is None:
            raise InputError("--phase PARAM needs --ratio R (the second tone is at R w)")
        return run_two_tone(args, model_from_args(args), lo, hi)
    if args.subharmonic < 1:
        raise InputError(f"--subharmonic {args.subharmonic}: v must be at least 1")
    if args.max_points < 2:
        raise InputError(f"--max-points {args.max_points}: need at least 2 points")
    if args.plot and args.output and args.comfort:
        raise InputError("--plot draws one figure: give --output NAME (transmissibility) or --comfort, not both")
    check_output(args.json, args.force)
    check_output(args.csv, args.force)
    check_output(args.plot, args.force)
    model = model_from_args(args)
    _check_responses(model, args)
    dof = _dof(args.dof)
    try:
        curve = frc(model, omega=(lo, hi), subharmonic=args.subharmonic, dof=dof, max_points=args.max_points,
                    stability=not args.no_stability, progress=progress_enabled(args),
                    direction=1.0 if args.direction == "up" else -1.0, max_amplitude=args.max_amplitude, **solver)
    except ConvergenceError as exc:
        if exc.partial is not None:
            if args.json:
                write_json(args.json, exc.partial.to_json())
                exc.saved = args.json
            if args.csv:
                write_csv(args.csv, exc.partial.table_columns())
                exc.saved = exc.saved or args.csv
            if args.plot and len(exc.partial) > 1:
                _plot(exc.partial, args.plot, hz=args.hz)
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
                    print(f"qvsym: warning: no period-doubled branch from {frequency_text(b.omega, args.hz)}: {exc}",
                          file=sys.stderr)
    backbones = []
    if args.backbone:
        from qvsym.modal.backbone import backbones_for_curve

        try:
            backbones = backbones_for_curve(curve)
        except InputError as exc:   # the curve is kept; only the overlay is missing
            print(f"qvsym: warning: no backbone: {str(exc).splitlines()[0]}", file=sys.stderr)
        for line in getattr(backbones, "messages", ()):
            print(f"qvsym: warning: backbone: {line}", file=sys.stderr)
    comfort = None
    if args.comfort:
        from qvsym.vehicle.comfort import ride_comfort

        comfort = ride_comfort(curve)
    if args.json:
        data = curve.to_json()
        if args.period_doubled:
            data["branches"] = [c.to_json(curve.dof) for c in branches]
        if args.backbone:
            data["backbones"] = [b.to_json() for b in backbones]
            data["backbone_messages"] = list(getattr(backbones, "messages", ()))
        if args.output:
            data["outputs"] = {name: _output_json(curve, name) for name in args.output}
        if comfort is not None:
            data["comfort"] = comfort.to_json()
        write_json(args.json, data)
    if args.csv:
        write_csv(args.csv, curve.table_columns())
    if args.plot:
        if comfort is not None:
            from qvsym.plotting.style import save_figure

            save_figure(comfort.plot(hz=args.hz), args.plot)
        elif args.output:
            _plot_transmissibility(curve, args.output, args.plot, args.hz)
        else:
            _plot(curve, args.plot, branches, backbones, hz=args.hz)
    if not args.quiet:
        _summary(curve, args.hz)
        for c in branches:
            _summary(c, args.hz)
        for b in backbones:
            print(f"  backbone of mode {b.mode}: {frequency_text(b.omega[0], args.hz)} -> "
                  f"{frequency_text(b.omega[-1], args.hz)}; {b.message}")
        for name in args.output:
            _output_summary(curve, name, args.hz)
        if comfort is not None:
            _comfort_summary(comfort, args.hz)
    return 0


def _check_responses(model, args):
    """Unknown --output names and --comfort on a model without body_acc fail before tracing."""
    known = list(model.output_names) + list(model.input_names) + list(model.coordinates)
    for name in args.output:
        if name not in known:
            raise InputError(f"--output {name}: unknown output; the model {model.name!r} has {', '.join(known)}")
    if args.comfort and "body_acc" not in model.output_names:
        raise InputError(f"--comfort needs an output named body_acc (the vertical body acceleration); the model "
                         f"{model.name!r} has {', '.join(model.output_names) or 'no outputs'}")


def _output_json(curve, name):
    from qvsym.hb.response import default_reference, transmissibility

    out = curve.output(name)
    data = out.to_json()
    reference = default_reference(curve.model, name)
    if reference is not None and reference != name:
        T = transmissibility(out, curve.output(reference))
        data["reference"] = reference
        data["transmissibility"] = [[float(z.real), float(z.imag)] for z in T]
    return data


def _plot_transmissibility(curve, names, path, hz):
    from qvsym.plotting.response import plot_transmissibility
    from qvsym.plotting.style import save_figure

    if len(names) == 1:
        save_figure(plot_transmissibility(curve, names[0], hz=hz).figure, path)
        return
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(names), 1, figsize=(7, 3.2 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        plot_transmissibility(curve, name, hz=hz, ax=ax)
    save_figure(fig, path)


def _output_summary(curve, name, hz=False):
    out = curve.output(name)
    rms = out.rms()
    j = int(rms.argmax())
    print(f"  output {name}: max RMS {rms[j]:.6g} {out.unit} at {frequency_text(curve.omega[j], hz)}",
          file=sys.stdout)


def _comfort_summary(comfort, hz=False):
    print("  ride comfort (largest value on the stable parts, and where):", file=sys.stdout)
    for name, (value, omega) in comfort.worst().items():
        print(f"    {name:24s} {value:12.6g}  at {frequency_text(omega, hz)}", file=sys.stdout)


def _plot(curve, path, branches=(), backbones=(), hz=False):
    ax = curve.plot(hz=hz)
    for i, c in enumerate(branches):
        c.plot(ax=ax, color=f"C{i + 1}", hz=hz)
    for b in backbones:
        b.plot(ax=ax, dof=curve.dof, hz=hz)
    from qvsym.plotting.style import save_figure

    save_figure(ax.figure, path)


def _summary(curve, hz=False):
    out = sys.stdout
    name = curve.layout.coordinates[curve.dof]
    print(f"{curve.model.name}: H = {curve.harmonics}, v = {curve.subharmonic}, method {curve.method}, "
          f"{len(curve)} points, "
          f"{curve.newton_iterations} Newton iterations, {int(curve.stable.sum())} stable; {curve.message}", file=out)
    for b in curve.bifurcations:
        flag = ""
        if b.converged is False:
            flag = (f"  UNCONVERGED: harmonics above H estimated at {b.truncation:.1e} of the response; "
                    f"check with more --harmonics")
        print(f"  {b.kind:16s} {frequency_text(b.omega, hz)}  max|{name}| = {b.amplitude:.6g}{flag}", file=out)
    for p in curve.peaks:
        print(f"  peak of a{p.harmonic:<11d} {frequency_text(p.omega, hz)}  a{p.harmonic} = {p.amplitude:.6g}",
              file=out)
