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
           "parse_value", "write_json", "write_csv", "progress_enabled", "cli_wording", "PYTHON_TO_CLI", "add_hz",
           "parse_frequencies", "parse_frequency_range", "frequency_text", "join_negative_values"]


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
    parser.add_argument("--method", choices=["auto", "closed-form", "piecewise", "aft"],
                        help="default auto: closed-form generated residuals for polynomial models, the exact "
                             "piecewise projection for forces switched by Max, Min, abs, sign, Heaviside (stops, "
                             "lift-off), AFT (alternating frequency-time) for other terms")
    parser.add_argument("--aft-samples", type=int, metavar="N",
                        help="AFT phases per period (with --method aft; non-smooth terms need 1024 or more)")


def solver_options(args):
    """Checked keyword arguments ``harmonics``, ``method``, ``samples`` from :func:`add_solver_options`
    (``method`` only when --method is given, so the library's default applies otherwise)."""
    if args.harmonics < 1:
        raise InputError(f"--harmonics {args.harmonics}: H must be at least 1")
    if args.aft_samples is not None and (args.method != "aft" or args.aft_samples < 4):
        raise InputError("--aft-samples N needs --method aft and N >= 4")
    out = {"harmonics": args.harmonics, "samples": args.aft_samples}
    if args.method is not None:
        out["method"] = args.method
    return out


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


def add_labelled_outputs(parser):
    """``--out PATH`` (.nc or .zarr) and ``--nc PATH``: the result as labelled arrays (xarray)."""
    parser.add_argument("--out", metavar="PATH", help="write the result as labelled arrays: PATH.zarr (Zarr folder) "
                        "or PATH.nc (netCDF); needs qvsym[xarray]")
    parser.add_argument("--nc", metavar="PATH", help="write the result as netCDF to PATH (.nc); needs qvsym[xarray]")


def labelled_paths(args):
    """The --out / --nc paths, checked before any work (suffix, folder, --force, xarray installed)."""
    from qvsym.labelled import require_xarray

    paths = [p for p in (getattr(args, "out", None), getattr(args, "nc", None)) if p]
    if getattr(args, "nc", None) and not args.nc.endswith(".nc"):
        raise InputError(f"--nc {args.nc}: the file name must end in .nc")
    for path in paths:
        if not path.endswith((".nc", ".zarr")):
            raise InputError(f"--out {path}: the name must end in .zarr (Zarr folder) or .nc (netCDF)")
        check_output(path, getattr(args, "force", False))
    if paths:
        require_xarray()
        if any(p.endswith(".zarr") for p in paths):
            from qvsym.sweep.zarr_store import zarr_missing

            if zarr_missing():
                raise InputError(f"--out: writing Zarr needs zarr 3, but {zarr_missing()}")
    return paths


def write_labelled(result, paths):
    """Write ``result.save(path)`` for every path of :func:`labelled_paths`."""
    for path in paths:
        result.save(path)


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


def add_hz(parser, figures=True):
    parser.add_argument("--hz", action="store_true",
                        help="frequencies in Hz: the ones you type (--omega; a value written 20Hz or 125rad/s "
                             "keeps its own unit) and the ones printed" + (" and drawn" if figures else "")
                        + " (JSON and CSV stay in rad/s)")


#: a number followed by its unit: 20Hz, 20 hz, 125rad/s
_UNIT = re.compile(r"^(.*?)\s*(hz|rad/s)$", re.IGNORECASE)


def _split_unit(text):
    """('20', 'hz') for '20Hz', ('125', 'rad/s') for '125 rad/s', ('3', None) for '3'."""
    m = _UNIT.match(str(text).strip())
    return (m.group(1), m.group(2).lower()) if m else (str(text).strip(), None)


def _one_unit(what, text, units, hz):
    """True for Hz: the unit written on the values (one for all), else ``hz``."""
    written = {u for u in units if u is not None}
    if len(written) > 1:
        raise InputError(f"{what} {text!r}: one unit for all values, Hz or rad/s, e.g. {what} 0.5:20Hz")
    return written == {"hz"} if written else bool(hz)


def _positive(what, text, values, in_hz):
    if any(v <= 0 for v in values):
        raise InputError(f"{what} {text!r}: a frequency must be positive ({'Hz' if in_hz else 'rad/s'}): "
                         "give values above 0")


def parse_frequency_range(text, what="--omega", hz=False, count=False):
    """'LO:HI' (or 'LO:HI:N' when ``count``) of positive frequencies -> (lo, hi[, n]) in rad/s.

    The bounds are in rad/s, or in Hz with ``hz`` (``--hz``); a unit written on a bound
    (``0.5:20Hz``, ``3:125rad/s``) applies to both and wins over ``hz``."""
    parts = str(text).split(":")
    if len(parts) != (3 if count else 2):
        raise InputError(f"{what} {text!r}: write LO:HI{':N' if count else ''}, for example "
                         f"{what} {'1:20Hz:50' if count else '0.5:20Hz'} (Hz) or {'3:125:50' if count else '3:125'} "
                         "(rad/s)")
    bounds = [_split_unit(v) for v in parts[:2]]
    if count and _split_unit(parts[2])[1] is not None:
        raise InputError(f"{what} {text!r}: N is a count; write the unit on the bounds, e.g. {what} 1:20Hz:50")
    in_hz = _one_unit(what, text, [u for _, u in bounds], hz)
    lo, hi = (parse_value(v, what) for v, _ in bounds)
    if hi <= lo:
        raise InputError(f"{what} {text!r}: the upper bound must exceed the lower bound")
    n = None
    if count:
        try:
            n = int(parts[2])
        except ValueError:
            raise InputError(f"{what} {text!r}: N must be a whole number") from None
        if n < 1:
            raise InputError(f"{what} {text!r}: N must be at least 1")
    _positive(what, text, (lo, hi), in_hz)
    scale = 2 * math.pi if in_hz else 1.0
    return (lo * scale, hi * scale) if n is None else (lo * scale, hi * scale, n)


def parse_frequencies(text, what="--omega", hz=False):
    """'W' or 'W1,W2,...' of positive frequencies -> list of float in rad/s (units as in
    :func:`parse_frequency_range`)."""
    items = [_split_unit(v) for v in str(text).split(",")]
    in_hz = _one_unit(what, text, [u for _, u in items], hz)
    values = [parse_value(v, what) for v, _ in items]
    _positive(what, text, values, in_hz)
    return [v * (2 * math.pi if in_hz else 1.0) for v in values]


def frequency_text(omega, hz=False, decimals=6):
    """'w = 7.003100 rad/s' or, with ``hz``, 'f = 1.114582 Hz' (``omega`` in rad/s)."""
    if hz:
        return f"f = {omega / (2 * math.pi):.{decimals}f} Hz"
    return f"w = {omega:.{decimals}f} rad/s"


#: a value that starts with a minus sign and a digit: -5:125, -0.1,0, -.5
_NEGATIVE = re.compile(r"^-\.?\d")


def join_negative_values(argv):
    """``argv`` with ``--opt -5:125`` written ``--opt=-5:125``.

    argparse reads a token that starts with '-' and is not a plain number as an option, so
    ``--omega -5:125`` ends in "expected one argument"; joined, the value reaches the
    option's own check, which says what is wrong with it."""
    out = []
    for tok in argv:
        prev = out[-1] if out else ""
        if _NEGATIVE.match(tok) and prev.startswith("-") and not _NEGATIVE.match(prev) and "=" not in prev \
                and len(prev) > 1:
            out[-1] = f"{prev}={tok}" if prev.startswith("--") else f"{prev}{tok}"
        else:
            out.append(tok)
    return out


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
