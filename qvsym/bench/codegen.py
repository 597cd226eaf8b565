"""Bench group "codegen": generation time, and the closed form against AFT on the same points.

Rows for every committed module of quarter-vehicle (H = 1, 3, 5, 7, 10 with v = 1 and
H = 2, 6, 10 with v = 2; quick: H = 1, 3, 7):

- generation time of the module (SymPy, v = 1 only);
- ``HarmonicSystem.residual_jacobian`` (the generated closed form, compiled to machine code by
  :mod:`qvsym.hb.compiled`) at one point and on a batch of 1000, against the AFT evaluation
  of the same points: issue goal at least 10x at one point for H = 7 and never slower; the
  generated numpy function on the same points is in ``extra`` (the path before compilation).

Second-order modules (the exact second derivatives that bifurcation loci load):

- generation of a user model's module, ``examples/road-car-2dof.toml`` at H = 7 (and, not in
  --quick, the 7-DOF ``examples/full-car-7dof.toml`` at H = 3), each way in a fresh Python
  process so that neither inherits SymPy's cache: the generator against its ``legacy=True``
  path (dR/dw and dR/dp by ``sympy.diff`` per intermediate, canonical CSE and SymPy's printer;
  the same numbers to round-off). Issue goal: at least 3x at H = 7. The baseline shares this
  version's faster convolution (same expressions), so the ratio understates the gain over the
  generator before it;
- the first period-doubling locus of quarter-vehicle at H = 7 in a fresh cache (its modules are
  committed: no SymPy), in a fresh process, against the same locus called again in that process.
  Issue goal: the cold locus under 3 s; ``extra`` has the compile time of the closed forms and
  which functions were compiled (each on its first call, see :mod:`qvsym.hb.compiled`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import Row, timeit

MODEL = "quarter-vehicle"


# argv: model, H, v, legacy (0/1); prints {"seconds": generation time, "bytes": module size}
_GENERATE = ("import json, sys, time; from qvsym.model.catalog import load_model; "
             "from qvsym.model.eom import derive_equations; "
             "from qvsym.codegen.second_order_writer import second_order_module_source; "
             "m = load_model(sys.argv[1]); eom = derive_equations(m); t0 = time.perf_counter(); "
             "text = second_order_module_source(m, int(sys.argv[2]), int(sys.argv[3]), eom, legacy=sys.argv[4] == '1'); "
             "print(json.dumps({'seconds': time.perf_counter() - t0, 'bytes': len(text)}))")

# the cold and the warm period-doubling locus of quarter-vehicle at H = argv[1]
_LOCUS = ("import json, sys, time; from qvsym.locus.loci import loci; from qvsym.hb import compiled; "
          "H = int(sys.argv[1]); box = dict(omega=(5.0, 25.0), param={'me': (0.5, 8.0)}, kinds=('pd',), harmonics=H); "
          "t0 = time.perf_counter(); r = loci('quarter-vehicle', **box); cold = time.perf_counter() - t0; "
          "t0 = time.perf_counter(); loci('quarter-vehicle', **box); warm = time.perf_counter() - t0; "
          "print(json.dumps({'cold': cold, 'warm': warm, 'points': sum(len(l) for l in r.loci), "
          "'compile_s': sum(c.compile_seconds for c in compiled._MODULES.values() if c is not None), "
          "'compiled': sorted(f'{c.module.__name__.rsplit(\".\", 1)[-1]}.{n} {i[\"seconds\"]:.2f} s' "
          "for c in compiled._MODULES.values() if c is not None for n, i in c.compiled_functions.items())}))")


def _child(code, args, env=None):
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                         env=env, check=True, timeout=1800).stdout
    return json.loads(out.strip().splitlines()[-1])


def _second_order_rows(quick):
    examples = Path(__file__).resolve().parent.parent.parent / "examples"
    cases = [("road-car-2dof.toml", 7)] + ([] if quick else [("full-car-7dof.toml", 3)])
    rows = []
    for fname, H in cases:
        path = examples / fname
        if not path.is_file():
            print(f"qvsym bench: {path} not found (run from a checkout); second-order row skipped", file=sys.stderr)
            continue
        new = _child(_GENERATE, [path, H, 1, 0])
        old = _child(_GENERATE, [path, H, 1, 1])
        rows.append(Row("codegen", f"second-order module of examples/{fname}, H={H}: generation (fresh process)",
                        new["seconds"], "s", baseline=old["seconds"],
                        baseline_name="legacy generator (sympy.diff per intermediate, canonical CSE, SymPy printer)",
                        ratio=old["seconds"] / new["seconds"],
                        extra={"bytes": new["bytes"], "legacy_bytes": old["bytes"], "goal_ratio": 3.0}))
    with tempfile.TemporaryDirectory() as fresh:
        got = _child(_LOCUS, [7], env=dict(os.environ, QVSYM_CACHE_DIR=fresh))
    rows.append(Row("codegen", "quarter-vehicle period-doubling locus H=7 (w 5-25, me 0.5-8): first call, fresh cache",
                    got["cold"], "s", baseline=got["warm"], baseline_name="the same locus called again",
                    ratio=got["warm"] / got["cold"],
                    extra={"goal_s": 3.0, "closed_form_compile_s": round(got["compile_s"], 3),
                           "closed_forms_compiled": got["compiled"], "locus_points": got["points"]}))
    return rows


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
    return rows + _second_order_rows(quick)
