"""What every result object shares: a status code with a message, and one way to write JSON.

Every result of qvsym (:class:`~qvsym.hb.curve.Curve`, :class:`~qvsym.time.newmark.Simulation`,
:class:`~qvsym.dynamics.classify.Classification`, :class:`~qvsym.dynamics.diagram.BifurcationDiagram`,
:class:`~qvsym.dynamics.basins.BasinMap`, :class:`~qvsym.sweep.engine.SweepResult`,
:class:`~qvsym.studies.verify.Verification`, :class:`~qvsym.studies.family.Study`) carries, as
scipy's ``OdeResult`` does,

- ``status``: an integer code, one of :data:`MESSAGES`;
- ``message``: one line saying what happened (the code's text, or something more specific);
- ``success``: ``status >= 0`` (the result is usable as a whole).

:func:`to_jsonable` turns numpy scalars and arrays, complex numbers and non-finite floats
into plain JSON values (NaN and infinities become ``null``); :func:`dumps` writes sorted,
byte-reproducible JSON with it.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

__all__ = ["COMPLETE", "STOPPED", "PARTIAL", "FAILED", "MESSAGES", "StatusMixin", "to_jsonable", "dumps",
           "status_fields"]

#: the whole computation finished as asked
COMPLETE = 0
#: stopped at a limit the user set (a point budget, a bound not reached exactly); what is there is right
STOPPED = 1
#: finished, but some members of a batch failed (diverged trajectories, unbounded grid points)
PARTIAL = 2
#: a numerical failure (no convergence, divergence): the result holds what was computed before it
FAILED = -1

MESSAGES = {
    COMPLETE: "complete",
    STOPPED: "stopped at a limit before the end of the range; the result holds what was computed",
    PARTIAL: "complete, but some members of the batch failed (see message)",
    FAILED: "numerical failure (no convergence or divergence); the result holds what was computed so far",
}


class StatusMixin:
    """``success`` from ``status`` (``status`` and ``message`` are fields of the dataclass)."""

    @property
    def success(self) -> bool:
        """True when the result is usable as a whole (``status >= 0``)."""
        return int(self.status) >= 0


def status_fields(result) -> dict:
    """The three status entries of a result's JSON: status, message, success."""
    return {"status": int(result.status), "message": str(result.message), "success": bool(result.success)}


def to_jsonable(obj):
    """A copy of ``obj`` made of dict, list, str, int, float, bool and None only.

    numpy arrays become (nested) lists, numpy scalars Python numbers, complex numbers
    ``[real, imag]``, NaN and infinities ``None``; dataclasses are not expanded (give their
    ``to_json()``), and anything else unknown raises TypeError naming its type.
    """
    if obj is None or isinstance(obj, (str, bool)):
        return obj
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [to_jsonable(v) for v in obj.tolist()] if obj.ndim else to_jsonable(obj.item())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, (complex, np.complexfloating)):
        return [to_jsonable(obj.real), to_jsonable(obj.imag)]
    if dataclasses.is_dataclass(obj):
        raise TypeError(f"cannot write a {type(obj).__name__} as JSON: use its to_json()")
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def dumps(obj, indent=1) -> str:
    """Sorted JSON text of ``obj`` (through :func:`to_jsonable`), ending in a newline."""
    return json.dumps(to_jsonable(obj), sort_keys=True, indent=indent, allow_nan=False) + "\n"
