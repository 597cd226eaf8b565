"""Fresh-start bifurcation diagrams on the sweep engine (chunked, checkpointed, resumable)."""

from __future__ import annotations

import numpy as np

from qvsym.dynamics.diagram import BifurcationDiagram, steady_period, value_map
from qvsym.model.catalog import load_model
from qvsym.sweep.engine import Axis, SweepSpec, run_sweep

__all__ = ["sweep_diagram"]


def sweep_diagram(model, param, lo, hi, count, omega=None, x0=None, v0=None, transient=200, samples=64,
                  steps_per_period=128, rtol=1e-5, max_period=16, store=None, scheduler=None, workers=None,
                  chunk_size=None, progress=False):
    """A fresh-start bifurcation diagram on the chunked, checkpointed sweep engine.

    Every one of ``count`` evenly spaced values of ``param`` from ``lo`` to ``hi`` starts from
    (x0, v0) (a carried sweep is sequential and cannot be chunked); the chunks run on a local
    process pool or on the Dask cluster at ``scheduler``, and with ``store`` they are written
    as they finish, so an interrupted diagram resumes (see :mod:`qvsym.sweep.engine`). Returns a
    :class:`BifurcationDiagram` whose ``period`` and ``settled`` are the decisions of
    :func:`qvsym.dynamics.diagram.steady_period` (the rules of :func:`qvsym.classify`) on each
    value's samples, with Newton shooting on the Newmark map of that value.
    """
    model = load_model(model)
    n = model.n_dof
    settings = dict(quantity="poincare", omega=omega, periods=int(transient) + int(samples) - 1,
                    transient=int(transient), steps_per_period=int(steps_per_period),
                    x0=None if x0 is None else tuple(np.broadcast_to(np.asarray(x0, float), (n,))),
                    v0=None if v0 is None else tuple(np.broadcast_to(np.asarray(v0, float), (n,))))
    if chunk_size is not None:
        settings["chunk_size"] = int(chunk_size)
    spec = SweepSpec(model=model, x=Axis(param, lo, hi, int(count)), **settings)
    result = run_sweep(spec, store=store, scheduler=scheduler, workers=workers, progress=progress)
    P = np.asarray(result.fields["poincare"], dtype=float)            # (M, 2n, K)
    diverged = np.asarray(result.fields.get("diverged", ~np.isfinite(P).all(axis=(1, 2))), dtype=bool)
    values = np.linspace(float(lo), float(hi), int(count))
    period = np.zeros(len(values), dtype=int)
    settled = np.zeros(len(values), dtype=bool)
    name = "omega" if spec.x.name == "omega" else spec.x.name
    for i in range(len(values)):
        if diverged[i] or not np.all(np.isfinite(P[i])):
            period[i], diverged[i] = -1, True
            continue
        pmap = value_map(model, name, values[i], omega, int(steps_per_period))
        ok, p, _ = steady_period(P[i], pmap, max_period=max_period, rtol=rtol)
        settled[i] = ok
        period[i] = max(p, 0)
    return BifurcationDiagram(model=model, parameter=name, values=values,
                              poincare=[P[i].T for i in range(len(values))], direction="forward",
                              sweep=np.array(["forward"] * len(values)), period=period, settled=settled,
                              diverged=diverged, omega=omega,
                              extra={"engine": "sweep", "store": result.store, "computed": len(result.computed),
                                     "reused": len(result.reused)})
