"""The frequency pair of ``qvsym frc`` and ``qvsym simulate``: --ratio [NAME=]R (the second tone
at R w), --phase PARAM (a model that writes it through a phase parameter) and --harmonics2."""

from __future__ import annotations

import math
import sys

from qvsym.errors import InputError

from .common import check_output, parse_value, write_csv, write_json


def add_ratio_option(p, phase=False):
    """--ratio (both commands); --phase and --harmonics2 (frc)."""
    p.add_argument("--ratio", metavar="[NAME=]R",
                   help="second excitation tone at R w: the model declares the ratio (frequency_ratios = [\"r\"] in "
                        "[model], forces in cos(r*w*t)); NAME defaults to it" +
                        ("; frc then traces the quasi-periodic two-tone response (qvsym.two_tone_response)"
                         if phase else ""))
    if phase:
        p.add_argument("--phase", metavar="PARAM",
                       help="with --ratio R: the model writes the second tone through the phase parameter PARAM "
                            "(F2*cos(PARAM)), set to R w t")
        p.add_argument("--harmonics2", type=int, default=3, metavar="H2",
                       help="with --ratio: harmonics of the second tone (default 3)")


def parse_ratio(text, model, phase=None):
    """(model with the ratio set, R) from --ratio [NAME=]R."""
    name, _, value = str(text).rpartition("=")
    r = parse_value(value, "--ratio")
    if not r > 0:
        raise InputError(f"--ratio {text}: the frequency ratio must be positive")
    if phase is not None:
        if name:
            raise InputError(f"--ratio {text} with --phase: give the ratio as a number")
        return model, r
    if not model.frequency_ratios:
        raise InputError(f"--ratio: model {model.name!r} declares no frequency ratio; add frequency_ratios = "
                         "[\"r\"] to its [model] table and write the tone as cos(r*w*t) (or use --phase PARAM)")
    name = name or model.frequency_ratios[0]
    if name not in model.frequency_ratios:
        raise InputError(f"--ratio {text}: {name!r} is not a frequency ratio of {model.name!r} "
                         f"(declared: {', '.join(model.frequency_ratios)})")
    return model.with_params(**{name: r}), r


def run_frc(args, model, lo, hi):
    """``qvsym frc --ratio``: the two-tone response over [lo, hi], a table, --json and --csv."""
    from qvsym.quasiperiodic.forced import two_tone_response

    for flag, given in (("--period-doubled", args.period_doubled), ("--backbone", args.backbone),
                        ("--comfort", args.comfort), ("--output", args.output), ("--plot", args.plot),
                        ("--subharmonic", args.subharmonic != 1), ("--method", args.method is not None),
                        ("--direction down", args.direction != "up"), ("--dof", str(args.dof) != "0"),
                        ("--aft-samples", args.aft_samples is not None), ("--no-stability", args.no_stability),
                        ("--max-amplitude", getattr(args, "max_amplitude", None) is not None)):
        if given:
            raise InputError(f"{flag} is for the periodic response; with --ratio the two-tone response gives "
                             "--json and --csv (plot it with qvsym.plotting.tori.plot_torus_branch)")
    if args.harmonics2 < 1:
        raise InputError(f"--harmonics2 {args.harmonics2}: H2 must be at least 1")
    check_output(args.json, args.force)
    check_output(args.csv, args.force)
    model, r = parse_ratio(args.ratio, model, args.phase)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    branch = two_tone_response(model, args.phase, r, omega=(lo, hi), harmonics=(args.harmonics, args.harmonics2),
                               max_points=args.max_points,
                               progress=None if args.quiet else
                               (lambda k, w: say(f"  {k:4d} points, w = {w:.6g} rad/s") if k % 20 == 0 else None))
    if args.json:
        data = branch.to_json()
        data.update(ratio=r, params=dict(branch.model.params),
                    coefficients=branch.coefficients.reshape(len(branch), -1).tolist())
        write_json(args.json, data)
    if args.csv:
        write_csv(args.csv, {"omega": branch.omega, "omega2": branch.omega2, "amplitude": branch.amplitude,
                             **{f"spread_{q}": [branch.torus(i).spread(d, 128) for i in range(len(branch))]
                                for d, q in enumerate(branch.model.coordinates)}})
    if not args.quiet:
        summary(branch, r, args.hz)
    return 0 if branch.success else 1


def summary(branch, r, hz=False):
    """The two-tone branch as a table of about a dozen rows."""
    q = branch.model.coordinates[0]
    print(f"two-tone response of {branch.model.name} at w and {r:.9g} w, harmonics {branch.truncation.harmonics}: "
          f"{len(branch)} points, {branch.message}")
    per, unit = (2 * math.pi, "Hz") if hz else (1.0, "rad/s")
    print(f"{'f' if hz else 'w'} ({unit})".rjust(12) + f"{'f2' if hz else 'w2'} ({unit})".rjust(14)
          + f"{'quasi amp':>12} {'spread ' + q:>12}")
    step = max(1, len(branch) // 12)
    for i in list(range(0, len(branch), step)) + ([len(branch) - 1] if (len(branch) - 1) % step else []):
        print(f"{branch.omega[i] / per:12.6f}{branch.omega2[i] / per:14.6f} {branch.amplitude[i]:11.4g} "
              f"{branch.torus(i).spread(0, 128):12.5g}")
