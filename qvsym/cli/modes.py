"""qvsym modes: linear modes at the static equilibrium, backbones and damped nonlinear modes."""

from __future__ import annotations

import sys

from qvsym.errors import ConvergenceError, InputError

from .common import (
    add_hz,
    add_model,
    add_outputs,
    check_output,
    frequency_text,
    model_from_args,
    parse_value,
    progress_enabled,
    write_json,
)

HELP = "linear modes at the static equilibrium; backbone curves and damped nonlinear modes"
DESCRIPTION = (HELP + ". Without --backbone/--damped: natural frequencies (rad/s, Hz), mass-normalized shapes and "
               "modal damping ratios (complex modes for non-proportional damping). With --backbone: free periodic "
               "motions of the conservative system (excitation and damping switched off by the tool) continued "
               "from each --mode in --amplitude or --energy, internal resonances reported; with --damped: the "
               "damped nonlinear modes (extended periodic motion concept), frequency and damping ratio against "
               "the amplitude. Exit 1 with the computed part saved when the continuation fails.")


def add_arguments(p):
    add_model(p)
    kind = p.add_mutually_exclusive_group()
    kind.add_argument("--backbone", action="store_true", help="backbone curves (conservative free system)")
    kind.add_argument("--damped", action="store_true", help="damped nonlinear modes (EPMC, excitation switched off)")
    p.add_argument("--mode", type=int, action="append", metavar="J",
                   help="mode number, 1 = lowest (repeatable; default 1)")
    rng = p.add_mutually_exclusive_group()
    rng.add_argument("--amplitude", metavar="A_MAX", help="continue to this first-harmonic amplitude of the "
                     "reference coordinate (its unit), from 0")
    rng.add_argument("--energy", metavar="E_MAX", help="continue to this mean mechanical energy (J), from 0")
    p.add_argument("--harmonics", "-H", type=int, default=5, metavar="H", help="number of harmonics (default 5)")
    p.add_argument("--dof", metavar="I", help="reference coordinate (index or name; default: the one with the "
                   "largest kinetic energy in the mode)")
    p.add_argument("--method", choices=["closed-form", "aft"],
                   help="closed-form generated residuals or AFT; default: the library's default")
    p.add_argument("--max-points", type=int, default=2000, metavar="N", help="points per branch (default 2000)")
    add_hz(p)
    add_outputs(p)


def _dof(text):
    if text is None:
        return None
    text = str(text)
    return int(text) if text.lstrip("-").isdigit() else text


def run(args):
    from qvsym.modal.linear import modes

    nonlinear = args.backbone or args.damped
    if not nonlinear and (args.amplitude or args.energy):
        raise InputError("--amplitude/--energy need --backbone or --damped")
    if nonlinear and not (args.amplitude or args.energy):
        raise InputError("--backbone/--damped need a range: --amplitude A_MAX or --energy E_MAX")
    if args.harmonics < 1:
        raise InputError(f"--harmonics {args.harmonics}: H must be at least 1")
    if args.max_points < 2:
        raise InputError(f"--max-points {args.max_points}: need at least 2 points")
    check_output(args.json, args.force)
    check_output(args.plot, args.force)
    model = model_from_args(args)
    linear = modes(model)
    if not nonlinear:
        if args.json:
            write_json(args.json, linear.to_json())
        if args.plot:
            _save(linear.plot(), args.plot)
        if not args.quiet:
            print(linear.summary())
        return 0
    top = parse_value(args.amplitude or args.energy, "--amplitude" if args.amplitude else "--energy")
    if top <= 0:
        raise InputError(f"{'--amplitude' if args.amplitude else '--energy'} must be positive")
    branches, code = _branches(model, args, top)
    if args.json:
        write_json(args.json, {"linear": linear.to_json(), "modes": [b.to_json() for b in branches]})
    if args.plot and branches:
        _plot(branches, args.plot, args.damped, args.hz)
    if not args.quiet:
        print(linear.summary())
        for b in branches:
            _summary(b, args.hz)
    return code


def _branches(model, args, top):
    from qvsym.modal.backbone import backbone
    from qvsym.modal.nonlinear import nonlinear_mode

    solver = backbone if args.backbone else nonlinear_mode
    rng = {"energy": (0.0, top)} if args.energy else {"amplitude": (0.0, top)}
    method = {} if args.method is None else {"method": args.method}   # else the library's default
    out, code = [], 0
    for j in args.mode or [1]:
        try:
            out.append(solver(model, j, harmonics=args.harmonics, dof=_dof(args.dof), **method,
                              max_points=args.max_points, progress=progress_enabled(args), **rng))
        except ConvergenceError as exc:
            if exc.partial is None:
                raise
            print(f"qvsym: error: {str(exc).splitlines()[0]}", file=sys.stderr)
            out.append(exc.partial)
            code = 1
    return out, code


def _plot(branches, path, damped, hz=False):
    """One row per branch: frequency-amplitude, frequency-energy (and damping ratio)."""
    import matplotlib.pyplot as plt

    from qvsym.plotting.style import save_figure

    cols = 3 if damped else 2
    fig, axes = plt.subplots(len(branches), cols, figsize=(5.2 * cols, 4.0 * len(branches)), squeeze=False)
    for row, b in zip(axes, branches):
        b.plot(ax=row[0], hz=hz)
        b.plot_energy(ax=row[1], hz=hz)
        if damped:
            b.plot_damping(ax=row[2])
    fig.suptitle(f"{branches[0].model.name}: {'damped nonlinear modes' if damped else 'backbone curves'}")
    fig.tight_layout()
    save_figure(fig, path)


def _save(ax, path):
    from qvsym.plotting.style import save_figure

    save_figure(ax.figure, path)


def _summary(b, hz=False):
    lin_w = b.linear.omega[b.mode - 1]
    kind = "backbone" if b.conservative else "damped nonlinear mode"
    print(f"{b.model.name}: {kind} {b.mode}, H = {b.harmonics}, {len(b)} points, reference {b.coordinate}; "
          f"{b.message}")
    print(f"  {frequency_text(lin_w, hz)} (linear) -> {frequency_text(b.omega[-1], hz)} "
          f"at amplitude {b.amplitude[-1]:.6g} "
          f"{b.model.coordinate_unit(b.coordinate)}, energy {b.energy[-1]:.6g} J")
    if not b.conservative:
        print(f"  damping ratio: {b.damping_ratio[0]:.6g} -> {b.damping_ratio[-1]:.6g}")
    for r in b.internal_resonances:
        print(f"  {r.label} internal resonance with mode {r.mode} at {frequency_text(r.omega, hz)}, "
              f"amplitude {r.amplitude:.6g}, energy {r.energy:.6g} J" + (" (jumped across)" if r.jumped else ""))
