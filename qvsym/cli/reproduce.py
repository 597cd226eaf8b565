"""qvsym reproduce: the seed paper's study on quarter-vehicle, as a report with figures and data."""

from __future__ import annotations

import sys
import time

HELP = "run the paper's study on quarter-vehicle and write report.md, report.html, figures and data"


def add_arguments(p):
    p.add_argument("--out", default="report", metavar="DIR", help="output folder (default ./report)")
    p.add_argument("--quick", action="store_true", help="every section, smaller sizes (about a minute)")
    p.add_argument("--section", action="append", metavar="NAME",
                   help="run only this section (repeatable); see the report for names")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args):
    from qvsym.studies.reproduce import reproduce

    t0 = time.perf_counter()
    rep = reproduce(args.out, quick=args.quick, progress=not args.quiet, sections=args.section)
    failed = [s for s in rep.sections if s.error]
    print(f"report written to {args.out}/report.md and report.html in {time.perf_counter() - t0:.1f} s "
          f"({len(rep.sections)} sections, {sum(len(s.phenomena) for s in rep.sections)} phenomena)")
    for s in failed:
        print(f"qvsym: section {s.key} failed: {s.error}", file=sys.stderr)
    return 1 if failed else 0
