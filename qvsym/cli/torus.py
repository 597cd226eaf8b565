"""qvsym torus: the invariant torus born at a Neimark-Sacker point of the frequency response."""

from __future__ import annotations

import sys

import numpy as np

from qvsym.errors import InputError

from .common import add_model, add_outputs, check_output, model_from_args, parse_range, parse_value, write_json

HELP = "quasi-periodic response: the torus born at a Neimark-Sacker point, continued in w"
DESCRIPTION = (HELP + ". Traces the frequency response over --omega, takes its N-th Neimark-Sacker point "
               "(--from-ns N, 1 = lowest frequency), starts the torus from the critical Floquet mode and follows it "
               "by two-frequency harmonic balance until the range ends, the torus collapses onto the periodic branch "
               "or the corrector fails. Prints w, w2, the rotation number and the flagged near-resonant ratios; "
               "--simulate W checks the torus at W against a Newmark run started on it. Exit 1 when the "
               "continuation failed (the computed part is saved).")


def add_arguments(p):
    add_model(p)
    p.add_argument("--from-ns", type=int, default=1, metavar="N",
                   help="which Neimark-Sacker point of the response to start from (1 = lowest w; default 1)")
    p.add_argument("--omega", required=True, metavar="LO:HI", help="frequency range, rad/s")
    p.add_argument("--harmonics", "-H", type=int, default=5, metavar="H1", help="harmonics of w (default 5)")
    p.add_argument("--harmonics2", type=int, default=3, metavar="H2", help="harmonics of w2 (default 3)")
    p.add_argument("--max-points", type=int, default=300, metavar="N", help="torus points (default 300)")
    p.add_argument("--simulate", metavar="W", help="check the torus at W rad/s against a Newmark run started on it")
    p.add_argument("--periods", type=int, default=2000, metavar="K", help="periods of the check run (default 2000)")
    add_outputs(p)


def run(args):
    from qvsym.hb.frc import frc
    from qvsym.quasiperiodic.neimark_sacker import tori

    lo, hi = parse_range(args.omega, "--omega", positive=True)
    if args.harmonics < 1 or args.harmonics2 < 1:
        raise InputError("--harmonics and --harmonics2 must be at least 1")
    if args.from_ns < 1:
        raise InputError(f"--from-ns {args.from_ns}: N counts from 1")
    check_output(args.json, args.force)
    check_output(args.plot, args.force)
    w_check = None if args.simulate is None else parse_value(args.simulate, "--simulate")
    model = model_from_args(args)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    say(f"frequency response of {model.name} over {lo:g}..{hi:g} rad/s (H = {args.harmonics}) ...")
    curve = frc(model, omega=(lo, hi), harmonics=args.harmonics, progress=not args.quiet and sys.stderr.isatty())
    points = sorted((b for b in curve.bifurcations if b.kind == "neimark-sacker"), key=lambda b: b.omega)
    if len(points) < args.from_ns:
        raise InputError(f"--from-ns {args.from_ns}: the response over {lo:g}..{hi:g} rad/s has "
                         f"{len(points)} Neimark-Sacker point(s); widen --omega or change parameters")
    start = points[args.from_ns - 1]
    say(f"torus from the Neimark-Sacker point at w = {start.omega:.6g} rad/s ...")
    branch = tori(model, start, (lo, hi), harmonics=(args.harmonics, args.harmonics2), max_points=args.max_points,
                  progress=None if args.quiet else
                  (lambda k, w, r: say(f"  {k:4d} points, w = {w:.6g} rad/s, rotation number {r:.6f}")
                   if k % 10 == 0 else None))
    out = {"neimark_sacker": [b.as_dict() for b in points], "start": start.as_dict(), "torus": branch.to_json()}
    check, sim_points = None, None
    if w_check is not None:
        check, sim_points, torus = _check(model, branch, w_check, args.periods)
        out["check"] = check
    if args.json:
        write_json(args.json, out)
    if args.plot:
        _plot(branch, None if w_check is None else torus, sim_points, args.plot)
    if not args.quiet:
        _summary(branch, check)
    return 0 if branch.success else 1


def _check(model, branch, w, periods):
    from qvsym.dynamics.torus import torus_test
    from qvsym.time.newmark import simulate

    torus = branch.at(w)
    x = torus.state(0.0, 0.0)
    n = len(model.coordinates)
    sim = simulate(model, w, periods=int(periods), steps_per_period=256, transient=0, x0=x[:n], v0=x[n:])
    pts = sim.poincare[:, int(periods) // 3:, 0]
    test = torus_test(pts)
    return ({"omega": w, "rotation_number_hb": torus.rotation_number,
             "rotation_number_simulation": float(abs(np.mean(test.rotation))),
             "max_section_distance": float(np.max(torus.distance(pts))), "torus_test": test.summary()}, pts, torus)


def _plot(branch, torus, points, path):
    import matplotlib.pyplot as plt

    from qvsym.plotting.style import save_figure
    from qvsym.plotting.tori import plot_torus_branch, plot_torus_section

    fig, axes = plt.subplots(1, 3 if torus is not None else 2, figsize=(15.0 if torus is not None else 10.0, 4.0))
    plot_torus_branch(branch, axes[:2])
    if torus is not None:
        plot_torus_section(torus, points, ax=axes[2])
    fig.tight_layout()
    save_figure(fig, path)


def _summary(branch, check):
    print(f"torus branch of {branch.model.name}, harmonics {branch.truncation.harmonics}: {len(branch)} points, "
          f"{branch.message}")
    print(f"{'w (rad/s)':>12} {'w2 (rad/s)':>12} {'rotation':>10} {'amplitude':>11}")
    step = max(1, len(branch) // 12)
    for i in list(range(0, len(branch), step)) + ([len(branch) - 1] if (len(branch) - 1) % step else []):
        print(f"{branch.omega[i]:12.6f} {branch.omega2[i]:12.6f} {branch.rotation_number[i]:10.6f} "
              f"{branch.amplitude[i]:11.4g}")
    if branch.locked:
        near = sorted({str(f) for _, f in branch.locked})
        print(f"rotation number near {', '.join(near)} at {len(branch.locked)} point(s): possible phase locking")
    if check:
        print(f"check at w = {check['omega']:g} rad/s: rotation number {check['rotation_number_hb']:.6f} (HB) vs "
              f"{check['rotation_number_simulation']:.6f} (Newmark), section distance "
              f"{check['max_section_distance']:.2g} of the spread")
