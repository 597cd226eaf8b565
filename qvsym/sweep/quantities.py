"""What a sweep computes at each grid point, and the map figure.

Quantities (``SweepSpec.quantity``), each computed for a whole chunk at once:

``"amplitude"``
    One batched Newmark run (:func:`qvsym.time.newmark.integrate`) per chunk. Fields:
    ``max_abs`` (max |q_dof(t)| over the steady state, SI), ``a1`` (steady-state amplitude
    of the first harmonic of q_dof, SI), ``diverged``. NaN where the motion is unbounded.
``"lyapunov"``
    The largest Lyapunov exponent (1/s) of the motion reached from (x0, v0) after a fixed
    transient: variational equations with QR re-orthonormalisation
    (:mod:`qvsym.dynamics.lyapunov`, least-squares slope of the log-norm), batched over the
    points of the chunk that share a frequency; ``transient`` periods without tangents, then
    ``periods - transient`` measured. Fields: ``lyapunov``, ``lyapunov_error`` (window
    halving, 1/s), ``diverged``. This is a raw exponent map; the motion type with its own
    settling and exact exponents of periodic orbits is ``"motion"``.
``"motion"``
    The motion type as an integer code (:data:`MOTION_LABELS`): ``N >= 1`` period-N,
    ``0`` quasi-periodic, ``-1`` chaotic, ``-2`` unbounded, ``-3`` unsettled, from
    :func:`qvsym.classify` at every point, so a map takes exactly the decisions ``classify``
    takes (settling by successive windows, the attractor confirmed at twice the steps,
    Newton-confirmed periods, exact Floquet exponents for periodic motion), starting with
    ``transient`` periods and a first measuring window of ``periods - transient`` periods (at
    least 100; ``steps_per_period`` a multiple of 32). Fields: ``motion``, ``period`` (0 if
    none), ``lyapunov`` (largest exponent, 1/s), ``lyapunov_error`` (1/s), ``zero_one_K``,
    ``diverged``.
``"poincare"``
    The stroboscopic samples [q, q'](kT), k = transient .. periods, of one batched Newmark run
    per chunk: field ``poincare`` of shape (*grid, 2n, K) (SI), and ``diverged``. Over a 1-D
    grid with fresh initial conditions at every value this is a bifurcation diagram, drawn
    as one (the state is not carried from value to value: that is sequential, see
    :func:`qvsym.bifurcation_diagram`).
"""

from __future__ import annotations

import math

import numpy as np

from qvsym.results import status_fields, to_jsonable

__all__ = ["MOTION_LABELS", "MAIN_FIELD", "UNSETTLED", "UNBOUNDED", "CHAOTIC", "QUASI_PERIODIC", "motion_label", "quantity_fields", "quantity_method",
           "compute_quantity", "result_json", "axis_label", "field_label"]

UNSETTLED, UNBOUNDED, CHAOTIC, QUASI_PERIODIC = -3, -2, -1, 0
MOTION_LABELS = {UNSETTLED: "unsettled", UNBOUNDED: "unbounded", CHAOTIC: "chaotic", QUASI_PERIODIC: "quasi-periodic"}
_CODES = {v: k for k, v in MOTION_LABELS.items()}
MAIN_FIELD = {"amplitude": "max_abs", "lyapunov": "lyapunov", "motion": "motion", "poincare": "poincare"}

_FIELDS = {
    "amplitude": {"max_abs": {"dtype": "float64", "unit": "SI (m or rad)"},
                  "a1": {"dtype": "float64", "unit": "SI (m or rad)"},
                  "diverged": {"dtype": "bool", "unit": ""}},
    "lyapunov": {"lyapunov": {"dtype": "float64", "unit": "1/s"},
                 "lyapunov_error": {"dtype": "float64", "unit": "1/s"},
                 "diverged": {"dtype": "bool", "unit": ""}},
    "motion": {"motion": {"dtype": "int16", "unit": "code"},
               "period": {"dtype": "int16", "unit": "forcing periods"},
               "lyapunov": {"dtype": "float64", "unit": "1/s"},
               "lyapunov_error": {"dtype": "float64", "unit": "1/s"},
               "zero_one_K": {"dtype": "float64", "unit": ""},
               "diverged": {"dtype": "bool", "unit": ""}},
    "poincare": {"poincare": {"dtype": "float64", "unit": "SI ([q, q'] at t = kT), per point (2n, K)"},
                 "diverged": {"dtype": "bool", "unit": ""}},
}
_METHODS = {"amplitude": "newmark.integrate", "lyapunov": "lyapunov.integrate_variational",
            "motion": "classify", "poincare": "newmark.integrate"}


def motion_label(code) -> str:
    """``"period-2"``, ``"chaotic"``, ... for a motion code."""
    code = int(code)
    return f"period-{code}" if code >= 1 else MOTION_LABELS[code]


def quantity_fields(quantity) -> dict:
    """Fields of a quantity: name -> {"dtype", "unit"}."""
    return {k: dict(v) for k, v in _FIELDS[quantity].items()}


def quantity_method(quantity) -> str:
    return _METHODS[quantity]


# ----------------------------------------------------------------------------- computing

def compute_quantity(spec, omega, params) -> dict:
    """Fields of ``spec.quantity`` at the points (omega (B,) rad/s, params (P, B))."""
    if spec.quantity == "amplitude":
        return _amplitude(spec, omega, params)
    if spec.quantity == "lyapunov":
        lam, err, diverged = _largest_exponent(spec, omega, params)
        return {"lyapunov": np.where(diverged, np.nan, lam), "lyapunov_error": np.where(diverged, np.nan, err),
                "diverged": diverged}
    if spec.quantity == "poincare":
        sim = _newmark(spec, omega, params, max_harmonic=0)
        return {"poincare": np.ascontiguousarray(np.transpose(sim.poincare, (2, 0, 1))),
                "diverged": np.asarray(sim.diverged, dtype=bool)}
    return _motion(spec, omega, params)


def _newmark(spec, omega, params, max_harmonic):
    from qvsym.time.newmark import integrate

    names = spec.model.parameter_names
    return integrate(spec.model, omega, x0=spec.x0, v0=spec.v0,
                     params={name: params[i] for i, name in enumerate(names)},
                     periods=spec.periods, steps_per_period=spec.steps_per_period,
                     transient=spec.transient, max_harmonic=max_harmonic, backend=spec.engine)


def _amplitude(spec, omega, params):
    sim = _newmark(spec, omega, params, max_harmonic=1)
    diverged = np.asarray(sim.diverged, dtype=bool)
    return {"max_abs": np.where(diverged, np.nan, sim.max_abs[spec.dof]),
            "a1": np.where(diverged, np.nan, sim.harmonics[spec.dof, 1]),
            "diverged": diverged}


def _largest_exponent(spec, omega, params):
    """Largest exponent (B,) and its error (B,), 1/s, and diverged (B,) of the motion reached from (x0, v0)."""
    from qvsym.codegen.loader import time_domain
    from qvsym.dynamics.lyapunov import integrate_variational, spectrum_from_logs

    tm = time_domain(spec.model)
    n = spec.model.n_dof
    B = omega.size
    lam = np.full(B, np.nan)
    err = np.full(B, np.nan)
    diverged = np.zeros(B, dtype=bool)
    q0 = np.zeros(n) if spec.x0 is None else np.array(spec.x0)
    v0 = np.zeros(n) if spec.v0 is None else np.array(spec.v0)
    y0 = np.concatenate([q0, v0])
    masses = tm.mass(params)  # (n, n, B)
    # integrate_variational takes one frequency and one mass matrix per call
    keys = [(omega[b], masses[:, :, b].tobytes()) for b in range(B)]
    for key in sorted(set(keys)):
        idx = np.array([b for b in range(B) if keys[b] == key])
        w = float(key[0])
        y = np.repeat(y0[:, None], idx.size, axis=1)
        P = np.ascontiguousarray(params[:, idx])
        bad = np.zeros(idx.size, dtype=bool)
        if spec.transient > 0:
            pre = integrate_variational(spec.model, w, y, 0.0, spec.transient, spec.steps_per_period, params=P,
                                        tangent=False, backend=spec.engine)
            bad |= np.asarray(pre.diverged, dtype=bool)
            y = np.where(bad, 0.0, pre.final)
        t0 = spec.transient * 2 * math.pi / w
        run = integrate_variational(spec.model, w, y, t0, spec.periods - spec.transient, spec.steps_per_period,
                                    params=P, tangent=True, backend=spec.engine)
        bad |= np.asarray(run.diverged, dtype=bool)
        for j, b in enumerate(idx):
            if not bad[j]:
                est = spectrum_from_logs(run.logs[:, :, j:j + 1], 2 * math.pi / w, estimator="slope")
                lam[b], err[b] = est.largest, est.largest_error
        diverged[idx] = bad
    return lam, err, diverged


def _motion(spec, omega, params):
    from qvsym.dynamics.classify import classify

    B = omega.size
    names = spec.model.parameter_names
    out = {"motion": np.zeros(B, dtype=np.int16), "period": np.zeros(B, dtype=np.int16),
           "lyapunov": np.full(B, np.nan), "lyapunov_error": np.full(B, np.nan), "zero_one_K": np.full(B, np.nan),
           "diverged": np.zeros(B, dtype=bool)}
    for b in range(B):
        c = classify(spec.model, float(omega[b]), x0=spec.x0, v0=spec.v0,
                     params={name: float(params[i, b]) for i, name in enumerate(names)},
                     transient=spec.transient, periods=spec.periods - spec.transient,
                     steps_per_period=spec.steps_per_period, max_period=spec.max_period, backend=spec.engine)
        out["motion"][b] = _CODES[c.motion] if c.period is None else int(c.period)
        out["period"][b] = 0 if c.period is None else int(c.period)
        out["lyapunov"][b] = float(c.lyapunov[0]) if len(c.lyapunov) else np.nan
        out["lyapunov_error"][b] = float(c.lyapunov_error[0]) if len(c.lyapunov_error) else np.nan
        out["zero_one_K"][b] = c.zero_one_K
        out["diverged"][b] = c.motion == "unbounded"
    return out


# ----------------------------------------------------------------------------- reporting

def axis_label(spec, axis) -> str:
    """Axis title with unit, for example ``"exciter frequency omega (rad/s)"``."""
    if axis.name == "omega":
        return "exciter frequency ω (rad/s)"
    unit = dict(spec.model.units).get(axis.name, "")
    return f"{axis.name} ({unit})" if unit else axis.name


def field_label(spec, name):
    if name in ("max_abs", "a1"):
        coord = spec.model.coordinates[spec.dof]
        unit = "rad" if coord.startswith(("th", "phi", "psi")) else "m"
        what = "steady-state max |{}|" if name == "max_abs" else "first-harmonic amplitude of {}"
        return f"{what.format(coord)} ({unit})"
    if name == "lyapunov":
        return "largest Lyapunov exponent (1/s)"
    return name



def result_json(result) -> dict:
    """JSON data of a :class:`qvsym.sweep.SweepResult` (NaN written as null)."""
    spec = result.spec
    data = {
        "quantity": spec.quantity,
        "model": spec.model.name,
        "shape": list(spec.shape),
        "x": {"name": spec.x.name, "label": axis_label(spec, spec.x), "values": spec.x.values.tolist()},
        "y": None if spec.y is None else {"name": spec.y.name, "label": axis_label(spec, spec.y),
                                          "values": spec.y.values.tolist()},
        "fields": {k: to_jsonable(v) for k, v in result.fields.items()},
        "units": {k: v["unit"] for k, v in quantity_fields(spec.quantity).items()},
        "chunks": {"total": spec.n_chunks, "computed": len(result.computed), "reused": len(result.reused)},
        "store": result.store,
        **status_fields(result),
        "spec": spec.to_json(),
    }
    if spec.quantity == "motion":
        codes = sorted(set(np.unique(result.fields["motion"]).tolist()))
        data["motion_labels"] = {str(c): motion_label(c) for c in codes}
        data["motion"] = np.vectorize(motion_label, otypes=[object])(result.fields["motion"]).tolist()
        counts = {motion_label(c): int(np.sum(result.fields["motion"] == c)) for c in codes}
        data["motion_counts"] = counts
    return data


