"""Options shared by the subcommands, and their parsing into qvsym objects."""

from __future__ import annotations

import math
import os
import re
import sys
from pathlib import Path

from qvsym.errors import InputError
from qvsym.model.catalog import load_model

__all__ = ["add_model", "add_outputs", "add_solver_options", "solver_options", "model_from_args", "parse_range",
           "parse_value", "write_json", "write_csv", "progress_enabled", "cli_wording", "PYTHON_TO_CLI"]


def add_model(parser):
    parser.add_argument("model", metavar="MODEL", help="preset name (quarter-vehicle, duffing, "
                        "quarter-car-2dof, quarter-car-2dof-exciter, half-car-4dof) or path to a .toml model file")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a parameter value (repeatable), e.g. --set c1=400")
    add_generated(parser)


def add_generated(parser):
    parser.add_argument("--generated", metavar="DIR",
                        help="folder of generated modules for models without committed ones (the same as "
                             "QVSYM_GENERATED=DIR; default the cache ~/.cache/qvsym); `qvsym generate MODEL "
                             "--generated DIR` writes there")


def add_solver_options(parser, harmonics=5):
    """The options of every subcommand that solves by harmonic balance: --harmonics,
    --method, --aft-samples (one spelling, one meaning, one check)."""
    parser.add_argument("--harmonics", "-H", type=int, default=harmonics, metavar="H",
                        help=f"number of harmonics (default {harmonics})")
    parser.add_argument("--method", choices=["closed-form", "aft"], default="closed-form",
                        help="closed-form generated residuals (default) or AFT (alternating frequency-time, for "
                             "terms without a closed form: abs, sign, Max, ...)")
    parser.add_argument("--aft-samples", type=int, metavar="N",
                        help="AFT phases per period (with --method aft; non-smooth terms need 1024 or more)")


def solver_options(args):
    """Checked keyword arguments ``harmonics``, ``method``, ``samples`` from :func:`add_solver_options`."""
    if args.harmonics < 1:
        raise InputError(f"--harmonics {args.harmonics}: H must be at least 1")
    if args.aft_samples is not None and (args.method != "aft" or args.aft_samples < 4):
        raise InputError("--aft-samples N needs --method aft and N >= 4")
    return {"harmonics": args.harmonics, "method": args.method, "samples": args.aft_samples}


#: Python argument names of the library and the command-line options that set them; messages
#: raised by the library name the Python argument, the command line shows its own option.
PYTHON_TO_CLI = {"method": "--method", "samples": "--aft-samples", "harmonics": "--harmonics",
                 "subharmonic": "--subharmonic", "steps_per_period": "--steps-per-period",
                 "per_branch": "--points", "max_points": "--max-points", "store": "--store",
                 "workers": "--workers", "scheduler": "--scheduler", "quantity": "--quantity"}

_PY_ARG = re.compile(r"\b(" + "|".join(PYTHON_TO_CLI) + r")=(?:'([^']*)'|\"([^\"]*)\"|([^\s,;:()]+))")


def cli_wording(message: str) -> str:
    """``message`` with Python keyword arguments (``method='aft'``) written as the command
    line's options (``--method aft``)."""
    def option(m):
        value = next(g for g in m.groups()[1:] if g is not None)
        return f"{PYTHON_TO_CLI[m.group(1)]} {value}"

    return _PY_ARG.sub(option, message)


def add_outputs(parser, plot=True):
    parser.add_argument("--json", metavar="PATH", help="write machine-readable results to PATH")
    if plot:
        parser.add_argument("--plot", metavar="FILE", help="draw a figure to FILE (.png or .pdf)")
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    parser.add_argument("--quiet", action="store_true", help="no progress bars or tables")


def parse_value(text, what):
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{what}: {text!r} is not finite")
    return value


def model_from_args(args):
    """The model of MODEL and --set; --generated DIR becomes the user module folder of this process."""
    if getattr(args, "generated", None):
        from qvsym.codegen.naming import GENERATED_ENV

        os.environ[GENERATED_ENV] = str(Path(args.generated).expanduser().resolve())
    model = load_model(args.model)
    values = {}
    for item in args.set:
        if "=" not in item:
            raise InputError(f"--set {item!r}: write NAME=VALUE, for example --set c1=400")
        name, text = item.split("=", 1)
        values[name.strip()] = parse_value(text.strip(), f"--set {name.strip()}")
    return model.with_params(**values) if values else model


def parse_range(text, what="range", count=False, positive=False):
    """'LO:HI' -> (lo, hi), or 'LO:HI:N' -> (lo, hi, n) when ``count``."""
    parts = str(text).split(":")
    want = 3 if count else 2
    if len(parts) != want:
        form = "LO:HI:N" if count else "LO:HI"
        raise InputError(f"{what} {text!r}: write {form}, for example {'0.5:3:200' if count else '0.5:3'}")
    lo = parse_value(parts[0], what)
    hi = parse_value(parts[1], what)
    if hi <= lo:
        raise InputError(f"{what} {text!r}: the upper bound must exceed the lower bound")
    if positive and lo <= 0:
        raise InputError(f"{what} {text!r}: values must be positive")
    if count:
        try:
            n = int(parts[2])
        except ValueError:
            raise InputError(f"{what} {text!r}: N must be a whole number") from None
        if n < 1:
            raise InputError(f"{what} {text!r}: N must be at least 1")
        return lo, hi, n
    return lo, hi


def check_output(path, force=False):
    """Refuse an existing file unless ``force``; refuse an unwritable folder."""
    if path is None:
        return None
    d = os.path.dirname(os.path.abspath(path)) or "."
    if not os.path.isdir(d):
        raise InputError(f"output folder {d} does not exist")
    if not os.access(d, os.W_OK):
        raise InputError(f"output folder {d} is not writable")
    if os.path.exists(path) and not force:
        raise InputError(f"output file {path} exists; pass --force to overwrite it")
    return path


def write_json(path, data):
    """Write ``data`` as JSON atomically (sorted keys, so runs are byte-identical; numpy
    arrays as lists, NaN and infinities as null: :func:`qvsym.results.dumps`)."""
    from qvsym.atomic import write_text_atomic
    from qvsym.results import dumps

    write_text_atomic(path, dumps(data, indent=1))


def write_csv(path, columns):
    """Write ``columns`` (name -> array (M,)) as CSV atomically: a header line, then one row
    per point; floats as their shortest exact repr, so the file reads back bit for bit."""
    import numpy as np

    from qvsym.atomic import write_text_atomic

    names = list(columns)
    data = [np.asarray(columns[n]) for n in names]
    rows = [",".join(names)]
    for i in range(len(data[0]) if data else 0):
        rows.append(",".join(str(bool(c[i])) if c.dtype == bool else repr(float(c[i])) for c in data))
    write_text_atomic(path, "\n".join(rows) + "\n")


def progress_enabled(args):
    return not getattr(args, "quiet", False) and sys.stderr.isatty()
