"""qvsym generate: write a model's generated numpy modules, or check the committed ones.

One rule for where the files go (see :mod:`qvsym.codegen.naming`): the committed modules of
the presets are rewritten in the checkout's ``generated/`` (``--all``, or the regeneration
command in the header of one of them); every other module goes to the user module folder,
``--generated DIR`` (or ``$QVSYM_GENERATED``) if named, else the cache, which is exactly where
the solvers look for it.
"""

from __future__ import annotations

import sys
import time

from qvsym.errors import InputError

from .common import model_from_args

HELP = "generate the closed-form IHBM and time-domain modules of a model (or --check them)"
DESCRIPTION = (HELP + ". A user's model (or a preset at an H that is not committed) is written to the "
               "folder named by --generated DIR / QVSYM_GENERATED, else to the cache (~/.cache/qvsym): the "
               "solvers load it from there. --all rewrites the committed modules of the presets in a "
               "checkout's generated/.")


def add_arguments(p):
    p.add_argument("model", metavar="MODEL", nargs="?", help="preset name or .toml path (omit with --check or --all)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="accepted for symmetry; parameters are arguments of generated code")
    p.add_argument("--harmonics", "-H", type=int, action="append", metavar="H",
                   help="number of harmonics (repeatable); omit for the time-domain module only")
    p.add_argument("--subharmonic", "-v", type=int, default=1, metavar="V", help="subharmonic order v (default 1)")
    p.add_argument("--generated", "--out", dest="generated", metavar="DIR",
                   help="folder of generated modules, which the solvers then use when given the same "
                        "--generated DIR or QVSYM_GENERATED=DIR (default: the cache; with --all and --check: "
                        "the checkout's generated/)")
    p.add_argument("--all", action="store_true", help="regenerate every committed module of the presets")
    p.add_argument("--check", action="store_true",
                   help="regenerate the committed modules in memory; exit 1 naming any that are stale")


def run(args):
    if args.check:
        return _check(args.generated)
    if args.all:
        return _all(args.generated)
    if not args.model:
        raise InputError("give a MODEL, or --all, or --check")
    for H in args.harmonics or []:
        if H < 1:
            raise InputError(f"--harmonics {H}: H must be at least 1")
    if args.subharmonic < 1:
        raise InputError(f"--subharmonic {args.subharmonic}: v must be at least 1")
    model = model_from_args(args)
    t0 = time.perf_counter()
    paths = _write(model, args.harmonics, args.subharmonic, args.generated)
    for p in paths:
        print(p)
    print(f"generated {len(paths)} module(s) in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return 0


def _check(folder):
    from qvsym.codegen.committed import check_committed

    stale, extra = check_committed(folder)
    for name in stale:
        print(f"stale: {name}", file=sys.stderr)
    for name in extra:
        print(f"not written by the generator: {name}", file=sys.stderr)
    if stale or extra:
        print("qvsym: generated/ is out of date; run `qvsym generate --all`", file=sys.stderr)
        return 1
    print("generated/ is up to date")
    return 0


def _all(folder):
    from qvsym.codegen.naming import is_checkout
    from qvsym.codegen.committed import COMMITTED, COMMITTED_SECOND_ORDER, generate_committed
    from qvsym.codegen.second_order_writer import generate_second_order
    from qvsym.model.catalog import load_model

    if folder is None and not is_checkout():
        raise InputError("--all rewrites the committed modules of a source checkout; this qvsym is installed, "
                         "so name a folder with --generated DIR")
    for name, by_v in COMMITTED.items():
        for v, hs in by_v.items():
            t0 = time.perf_counter()
            paths = generate_committed(load_model(name), hs, v, folder)
            print(f"{name} v={v} H={hs}: {len(paths)} files in {time.perf_counter() - t0:.1f} s")
    for name, by_v in COMMITTED_SECOND_ORDER.items():
        for v, hs in by_v.items():
            t0 = time.perf_counter()
            paths = generate_second_order(load_model(name), hs, v, folder)
            print(f"{name} v={v} H={hs} second order: {len(paths)} files in {time.perf_counter() - t0:.1f} s")
    return 0


def _committed_preset(model, harmonics, subharmonic):
    """True when every requested module of ``model`` is a committed one (a preset at a committed H)."""
    from qvsym.codegen.committed import COMMITTED
    from qvsym.model.catalog import load_model

    if model.name not in COMMITTED or load_model(model.name).fingerprint != model.fingerprint:
        return False
    return all(H in COMMITTED[model.name].get(subharmonic, []) for H in harmonics or [])


def _write(model, harmonics, subharmonic, folder):
    """Write the modules where the solvers find them; returns the paths."""
    from qvsym.codegen.loader import find_module
    from qvsym.codegen.naming import is_checkout
    from qvsym.codegen.writer import generate
    from qvsym.codegen.committed import generate_committed

    if folder is None and _committed_preset(model, harmonics, subharmonic):
        if is_checkout():   # the header command of a committed module rewrites it in generated/
            return generate_committed(model, harmonics, subharmonic)
        found = [find_module(model)] + [find_module(model, H, subharmonic) for H in harmonics or []]
        if all(p is not None for p in found):
            print("committed modules of the installed package, up to date:", file=sys.stderr)
            return found
    return generate(model, harmonics, subharmonic, folder)
