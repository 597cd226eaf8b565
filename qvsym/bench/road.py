"""Bench group "road": the car on an ISO 8608 road.

- one run: 300 s of a class D road at 25 m/s on the nonlinear quarter-car-2dof at the default
  step (compiled road kernel, warm), against (a) the numpy engine of the same scheme (a Python
  loop over the steps, batched numpy per step), timed on 10 s and scaled by the step count,
  and (b) the exact linear spectral answer of the same car (road_spectral), the cheapest
  number an engineer could get instead;
- the speed x class grid: 10 speeds x 8 classes x 3 seeds of 100 s each (quick: 3 x 2 x 3 of
  30 s) on a warm pool of 2 worker processes against the same grid in this process (the
  parallel speed-up; pool start and warm-up reported apart, and a control row of pure Python
  on 2 processes against 1 says what the machine gives right now). Runs that diverge (the
  nonlinear car leaves the road on the rough classes) count as runs.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor

from . import Row, burn, timed

GROUP = "road"
MODEL = "quarter-car-2dof"


def _warm(seconds):
    """Load the road kernel in a worker, then hold it so that the other worker warms up too."""
    from qvsym.vehicle.road_response import road_response

    road_response(MODEL, "C", 20.0, 1.0, seed=0)
    time.sleep(seconds)
    return True


def run(quick: bool):
    import numpy as np

    from qvsym.vehicle.road_response import road_response
    from qvsym.vehicle.road_spectral import road_spectral
    from qvsym.vehicle.road_study import road_grid

    rows = []
    road_response(MODEL, "D", 25.0, 5.0, seed=0)                      # generate and compile first
    duration = 300.0
    best, res = min((timed(lambda: road_response(MODEL, "D", 25.0, duration, seed=1)) for _ in range(3)),
                    key=lambda x: x[0])
    short = 2.0 if quick else 10.0
    t_numpy, slow = timed(lambda: road_response(MODEL, "D", 25.0, short, seed=1, backend="numpy", dt=res.dt))
    per_step = t_numpy / slow.steps
    rows.append(Row(GROUP, f"{duration:g} s class D at 25 m/s, nonlinear 2-DOF, dt {res.dt:.3g} s: kernel vs numpy",
                    best, "s", baseline=per_step * res.steps,
                    baseline_name=f"numpy engine, {short:g} s timed, scaled by steps",
                    ratio=per_step * res.steps / best,
                    extra={"steps": res.steps, "steps_per_s": res.steps / best, "status": res.message,
                           "rms_body_acc": res.rms("body_acc")}))
    road_spectral(MODEL, "D", 25.0)
    t_lin, lin = timed(lambda: road_spectral(MODEL, "D", 25.0))
    rows.append(Row(GROUP, f"{duration:g} s class D at 25 m/s, nonlinear 2-DOF: time domain vs linear spectral",
                    best, "s", baseline=t_lin, baseline_name="road_spectral (exact linear RMS)", ratio=t_lin / best,
                    extra={"rms_body_acc_time": res.rms("body_acc"), "rms_body_acc_linear": lin.rms("body_acc")}))
    speeds = list(np.linspace(10.0, 40.0, 3 if quick else 10))
    classes = "CD" if quick else "ABCDEFGH"
    seconds = 30.0 if quick else 100.0
    kw = dict(classes=classes, seeds=(0, 1, 2), duration=seconds)
    t1, serial = timed(lambda: road_grid(MODEL, speeds, backend="serial", **kw))
    ctx = multiprocessing.get_context("spawn")
    t_start, pool = timed(lambda: ProcessPoolExecutor(max_workers=2, mp_context=ctx))
    try:
        # every worker loads the generated module and the compiled kernel once (reported apart)
        t_warm, _ = timed(lambda: [f.result() for f in [pool.submit(_warm, 1.0) for _ in range(2)]])
        t2, pooled = timed(lambda: road_grid(MODEL, speeds, backend="processes", executor=pool, **kw))
        w1 = burn(1.0)
        w2 = sum(f.result() for f in [pool.submit(burn, 1.0) for _ in range(2)])
    finally:
        pool.shutdown()
    rows.append(Row(GROUP, "control: CPU-bound pure Python, 2 processes vs 1 (machine capacity)", w2 / w1, "x",
                    extra={"note": "about 2 on an idle 2-core machine; below, other load shares the cores"}))
    same = bool(np.array_equal(serial.fields["aw"], pooled.fields["aw"], equal_nan=True))
    n = serial.spec.n_points
    rows.append(Row(GROUP, f"grid {len(speeds)} speeds x {len(classes)} classes x 3 seeds of {seconds:g} s: "
                    "2 workers vs 1", t2, "s", baseline=t1, baseline_name="1 worker (in process)", ratio=t1 / t2,
                    extra={"runs": n, "diverged": int(np.count_nonzero(serial.fields["diverged"])),
                           "bit_identical": same, "pool_start_s": t_start,
                           "warm_up_s (per worker, in parallel)": t_warm}))
    return rows
