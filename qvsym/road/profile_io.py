"""Reading and writing measured road profiles as CSV (distance, elevation), with one clear
line for every defect of the file (its path and line number)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from qvsym.errors import InputError

__all__ = ["read_profile_csv", "write_profile_csv"]


def _number(text):
    try:
        return float(text)
    except ValueError:  # fallback: not a number; the caller skips it as the header or raises
        return None


def read_profile_csv(path, columns=(0, 1), delimiter=None):
    """(distance (N,), elevation (N,)) from a CSV file; one header line is allowed.

    Raises InputError naming the file and line for a missing file, a row with too few fields,
    a non-number, a NaN, or distances that do not increase."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"profile file {path} does not exist")
    try:
        ci, cj = (int(c) for c in columns)
    except (TypeError, ValueError):
        raise InputError(f"columns must be two column numbers, got {columns!r}") from None
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read profile file {path} ({type(exc).__name__})") from None
    lines = text.splitlines()
    if delimiter is None:
        sample = next((ln for ln in lines if ln.strip()), "")
        delimiter = ";" if sample.count(";") > sample.count(",") else ("\t" if "\t" in sample and "," not in sample
                                                                       else ",")
    s, z = [], []
    for lineno, row in enumerate(csv.reader(lines, delimiter=delimiter), start=1):
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        if len(row) <= max(ci, cj):
            raise InputError(f"{path} line {lineno}: {len(row)} field(s), but column {max(ci, cj)} is needed "
                             "(distance and elevation)")
        a, b = _number(row[ci]), _number(row[cj])
        if a is None or b is None:
            if not s and lineno == _first_content_line(lines):
                continue  # the header
            bad = row[ci] if a is None else row[cj]
            raise InputError(f"{path} line {lineno}: {bad.strip()!r} is not a number")
        if not (math.isfinite(a) and math.isfinite(b)):
            raise InputError(f"{path} line {lineno}: NaN or infinite value ({row[ci].strip()}, {row[cj].strip()})")
        if s and a <= s[-1]:
            raise InputError(f"{path} line {lineno}: distance {a:g} does not exceed the previous {s[-1]:g}: "
                             "distances must increase")
        s.append(a)
        z.append(b)
    if len(s) < 4:
        raise InputError(f"{path}: {len(s)} profile point(s); a measured profile needs at least 4")
    return np.array(s), np.array(z)


def _first_content_line(lines):
    for i, ln in enumerate(lines, start=1):
        if ln.strip() and not ln.lstrip().startswith("#"):
            return i
    return 0


def write_profile_csv(path, s, z):
    """Write (distance_m, elevation_m) rows atomically, floats as their shortest exact repr."""
    from qvsym.atomic import write_text_atomic

    rows = ["distance_m,elevation_m"] + [f"{a!r},{b!r}" for a, b in zip(map(float, s), map(float, z))]
    write_text_atomic(path, "\n".join(rows) + "\n")
