"""Options shared by the subcommands, and their parsing into qvsym objects."""

from __future__ import annotations

import json
import math
import os
import sys

from qvsym.errors import InputError
from qvsym.model.catalog import load_model

__all__ = ["add_model", "add_outputs", "model_from_args", "parse_range", "parse_value",
           "write_json", "progress_enabled"]


def add_model(parser):
    parser.add_argument("model", metavar="MODEL", help="preset name (quarter-vehicle, duffing, "
                        "quarter-car-2dof, quarter-car-2dof-exciter, half-car-4dof) or path to a .toml model file")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a parameter value (repeatable), e.g. --set c1=400")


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
    """Write ``data`` as JSON atomically (sorted keys, so runs are byte-identical)."""
    from qvsym.atomic import write_text_atomic

    text = json.dumps(data, sort_keys=True, indent=1, default=_default) + "\n"
    write_text_atomic(path, text)


def _default(obj):
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def progress_enabled(args):
    return not getattr(args, "quiet", False) and sys.stderr.isatty()
