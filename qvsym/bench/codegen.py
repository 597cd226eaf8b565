"""Bench group "codegen": generation time, and closed form against AFT on the same points.

Issue targets: generation of quarter-vehicle at most 10 s at H = 7 and 60 s at H = 10;
closed-form residual + Jacobian at least 3x faster than AFT for H <= 3 and never slower,
for one point and for a batch of 1000.
"""

from __future__ import annotations

import time

import numpy as np

from . import Row, timeit

MODEL = "quarter-vehicle"


def run(quick: bool):
    from qvsym.codegen.writer import harmonic_module_source
    from qvsym.hb.system import harmonic_system
    from qvsym.model.catalog import load_model
    from qvsym.model.eom import derive_equations

    model = load_model(MODEL)
    eom = derive_equations(model)
    rows = []
    hs_list = [1, 3, 7] if quick else [1, 3, 5, 7, 10]
    min_time = 0.05 if quick else 0.2
    rng = np.random.default_rng(1)
    for H in hs_list:
        t0 = time.perf_counter()
        text = harmonic_module_source(model, H, 1, eom)
        gen = time.perf_counter() - t0
        rows.append(Row("codegen", f"{MODEL} generate H={H}", gen, "s",
                        extra={"lines": text.count("\n"), "bytes": len(text)}))
        cf = harmonic_system(model, H)
        af = harmonic_system(model, H, method="aft")
        for B in (1, 1000):
            Q = rng.normal(size=(cf.size,) if B == 1 else (cf.size, B)) * 0.01
            w = 7.0 if B == 1 else np.linspace(3.0, 12.0, B)
            t_cf = timeit(lambda: cf.residual_jacobian(Q, w), min_time=min_time)
            t_af = timeit(lambda: af.residual_jacobian(Q, w), min_time=min_time)
            rows.append(Row("codegen", f"{MODEL} H={H} residual+jacobian batch={B} closed form",
                            t_cf, "s/call", baseline=t_af, baseline_name=f"AFT ({af.module.samples} samples)",
                            ratio=t_af / t_cf))
    return rows
