"""qvsym generate: write a model's generated numpy modules, or check the committed ones."""

from __future__ import annotations

import sys
import time

from qvsym.errors import InputError

from .common import model_from_args

HELP = "generate the closed-form IHBM and time-domain modules of a model (or --check them)"


def add_arguments(p):
    p.add_argument("model", metavar="MODEL", nargs="?", help="preset name or .toml path (omit with --check or --all)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="accepted for symmetry; parameters are arguments of generated code")
    p.add_argument("--harmonics", "-H", type=int, action="append", metavar="H",
                   help="number of harmonics (repeatable); omit for the time-domain module only")
    p.add_argument("--subharmonic", "-v", type=int, default=1, metavar="V", help="subharmonic order v (default 1)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the checkout's generated/)")
    p.add_argument("--all", action="store_true", help="regenerate every committed module of the presets")
    p.add_argument("--check", action="store_true",
                   help="regenerate the committed modules in memory; exit 1 naming any that are stale")


def run(args):
    from qvsym.codegen.writer import COMMITTED, COMMITTED_SECOND_ORDER, check_committed, generate, generate_second_order
    from qvsym.model.catalog import load_model

    if args.check:
        stale, extra = check_committed(args.out)
        for name in stale:
            print(f"stale: {name}", file=sys.stderr)
        for name in extra:
            print(f"not written by the generator: {name}", file=sys.stderr)
        if stale or extra:
            print("qvsym: generated/ is out of date; run `qvsym generate --all`", file=sys.stderr)
            return 1
        print("generated/ is up to date")
        return 0
    if args.all:
        for name, by_v in COMMITTED.items():
            for v, hs in by_v.items():
                t0 = time.perf_counter()
                paths = generate(load_model(name), hs, v, args.out)
                print(f"{name} v={v} H={hs}: {len(paths)} files in {time.perf_counter() - t0:.1f} s")
        for name, by_v in COMMITTED_SECOND_ORDER.items():
            for v, hs in by_v.items():
                t0 = time.perf_counter()
                paths = generate_second_order(load_model(name), hs, v, args.out)
                print(f"{name} v={v} H={hs} second order: {len(paths)} files in {time.perf_counter() - t0:.1f} s")
        return 0
    if not args.model:
        raise InputError("give a MODEL, or --all, or --check")
    for H in args.harmonics or []:
        if H < 1:
            raise InputError(f"--harmonics {H}: H must be at least 1")
    if args.subharmonic < 1:
        raise InputError(f"--subharmonic {args.subharmonic}: v must be at least 1")
    model = model_from_args(args)
    t0 = time.perf_counter()
    paths = generate(model, args.harmonics, args.subharmonic, args.out)
    for p in paths:
        print(p)
    print(f"generated {len(paths)} module(s) in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return 0
