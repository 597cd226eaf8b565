"""Bench group "codegen": generation time, and the closed form against AFT on the same points.

Rows for every committed module of quarter-vehicle (H = 1, 3, 5, 7, 10 with v = 1 and
H = 2, 6, 10 with v = 2; quick: H = 1, 3, 7):

- generation time of the module (SymPy, v = 1 only);
- ``HarmonicSystem.residual_jacobian`` (the generated closed form, compiled to machine code by
  :mod:`qvsym.hb.compiled`) at one point and on a batch of 1000, against the AFT evaluation
  of the same points: issue goal at least 10x at one point for H = 7 and never slower; the
  generated numpy function on the same points is in ``extra`` (the path before compilation).
"""

from __future__ import annotations

import time

import numpy as np

from . import Row, timeit

MODEL = "quarter-vehicle"


def run(quick: bool):
    from qvsym.codegen.writer import harmonic_module_source
    from qvsym.codegen.committed import COMMITTED
    from qvsym.hb.system import harmonic_system
    from qvsym.model.catalog import load_model
    from qvsym.model.eom import derive_equations

    model = load_model(MODEL)
    eom = derive_equations(model)
    rows = []
    modules = [(H, v) for v, hs in COMMITTED[MODEL].items() for H in hs]
    if quick:
        modules = [(H, v) for H, v in modules if v == 1 and H in (1, 3, 7)]
    min_time = 0.05 if quick else 0.2
    rng = np.random.default_rng(1)
    for H, v in modules:
        if v == 1:
            t0 = time.perf_counter()
            text = harmonic_module_source(model, H, 1, eom)
            gen = time.perf_counter() - t0
            rows.append(Row("codegen", f"{MODEL} generate H={H}", gen, "s",
                            extra={"lines": text.count("\n"), "bytes": len(text)}))
        cf = harmonic_system(model, H, v, method="closed-form")
        af = harmonic_system(model, H, v, method="aft")
        tag = f"H={H}" + (f" v={v}" if v != 1 else "")
        for B in (1, 1000):
            Q = rng.normal(size=(cf.size,) if B == 1 else (cf.size, B)) * 0.01
            w = 7.0 if B == 1 else np.linspace(3.0, 12.0, B)
            cf.residual_jacobian(Q, w)  # compile (or load the cached machine code)
            t_cf = timeit(lambda: cf.residual_jacobian(Q, w), min_time=min_time)
            t_af = timeit(lambda: af.residual_jacobian(Q, w), min_time=min_time)
            t_np = timeit(lambda: cf.module.residual_jacobian(Q, w, cf.params), min_time=min_time)
            rows.append(Row("codegen", f"{MODEL} {tag} residual+jacobian batch={B} closed form",
                            t_cf, "s/call", baseline=t_af, baseline_name=f"AFT ({af.module.samples} samples)",
                            ratio=t_af / t_cf, extra={"numpy_generated_s": t_np, "compiled": cf.compiled is not None,
                                                      "goal_ratio": 10.0 if (H, v, B) == (7, 1, 1) else 1.0}))
    return rows
