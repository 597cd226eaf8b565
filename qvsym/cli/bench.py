"""qvsym bench: speed measured as ratios against baselines run in the same process."""

from __future__ import annotations

from qvsym.errors import InputError

from .common import add_outputs, check_output, write_json

HELP = "run the benchmarks (ratios against baselines measured in the same run)"


def add_arguments(p):
    from qvsym.bench import GROUPS

    p.add_argument("--only", action="append", choices=GROUPS, metavar="GROUP",
                   help=f"run only these groups ({', '.join(GROUPS)}); repeatable")
    p.add_argument("--quick", action="store_true", help="fewer sizes and shorter timings")
    add_outputs(p, plot=False)


def format_rows(rows):
    lines = [f"{'group':9s} {'case':64s} {'value':>12s} {'unit':10s} {'baseline':>12s} {'ratio':>8s}"]
    for r in rows:
        base = f"{r.baseline:12.4g}" if r.baseline is not None else " " * 12
        ratio = f"{r.ratio:8.2f}" if r.ratio is not None else " " * 8
        lines.append(f"{r.group:9s} {r.case[:64]:64s} {r.value:12.4g} {r.unit:10s} {base} {ratio}")
    return "\n".join(lines)


def run(args):
    from qvsym.bench import run_groups

    check_output(args.json, args.force)
    rows = run_groups(args.only, quick=args.quick)
    if not rows:
        raise InputError("no benchmark group is available")
    print(format_rows(rows))
    if args.json:
        write_json(args.json, {"rows": [r.as_dict() for r in rows]})
    return 0
