"""Bench group "newmark": Newmark throughput of the public ``qvsym.simulate``.

Rows (steps/s = trajectory-steps per second, each step a full Newton solve):

- scalar (B = 1), batch 100 and batch 1000 on quarter-vehicle, numpy and numba, in one run;
  the ratio of each numba row is numba / numpy;
- the issue's case: ``qvsym.simulate`` with its defaults on 1000 frequencies x 300 periods x
  128 steps per period (3.84e7 steps), run in a fresh process and measured there: its own
  peak resident memory (``VmHWM``, see :mod:`qvsym.bench.memory`; ``ru_maxrss`` of a child
  would carry the bench process's high-water mark), the RSS before the call and the peak of
  what the call allocates (``tracemalloc``), with a verdict on the 300 MB goal; against a
  plain C -O2 loop of the same scheme and Newton test (hand-written quarter-vehicle force,
  compiled here when a C compiler is on PATH) in the same run: issue goal at least 0.5 of
  the C speed and under 300 MB. The ratio is of wall times; ``ratio_cpu_time`` is the same
  ratio of the CPU time of each process, less disturbed when other work shares the cores.
  The same batch with ``record="all"`` is reported by the memory it needs (not run: about 1 GB);
- the public path against the kernel alone on the same prepared batch (issue: as fast);
- a bump-stop (Max) model on the compiled kernel against the numpy engine.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time

import numpy as np

from . import Row

GROUP = "newmark"

_C_SOURCE = r"""
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
/* Newmark average acceleration + Newton (consistent tangent) on
   m x'' + c1 x' + c2 x'^2 + k1 x + k2 x^2 + k3 x^3 = me w^2 cos(w t), the qvsym scheme. */
int main(int argc, char **argv) {
    int B = atoi(argv[1]), periods = atoi(argv[2]), S = atoi(argv[3]);
    double m = 365, c1 = 250, c2 = 300, k1 = 17.9e3, k2 = 1.8e5, k3 = 7.2e6, me = 5.5;
    double beta = 0.25, gamma = 0.5, tol = 1e-10, sum = 0; long iters = 0, steps = 0;
    struct timespec t0, t1, u0, u1; clock_gettime(CLOCK_MONOTONIC, &t0); clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &u0);
    for (int b = 0; b < B; b++) {
        double w = 2.0 + 28.0 * b / (B > 1 ? B - 1 : 1), dt = 2 * M_PI / (w * S);
        double c0 = 1 / (beta * dt * dt), cc = gamma / (beta * dt);
        double q = 0, v = 0, a = me * w * w / m;
        for (long s = 1; s <= (long)periods * S; s++) {
            double t = s * dt, qs = q + dt * v + dt * dt * (0.5 - beta) * a, vs = v + dt * (1 - gamma) * a;
            double qn = q + dt * v + 0.5 * dt * dt * a, an, vn;
            for (int it = 0; it < 20; it++) {
                an = (qn - qs) * c0; vn = vs + gamma * dt * an;
                double f = c1 * vn + c2 * vn * vn + k1 * qn + k2 * qn * qn + k3 * qn * qn * qn - me * w * w * cos(w * t);
                double K = k1 + 2 * k2 * qn + 3 * k3 * qn * qn, C = c1 + 2 * c2 * vn;
                double dq = -(m * an + f) / (K + cc * C + c0 * m);
                qn += dq; iters++;
                if (fabs(dq) <= tol * (fabs(qn) + dt * fabs(vn))) break;
            }
            an = (qn - qs) * c0; vn = vs + gamma * dt * an; q = qn; v = vn; a = an; steps++;
        }
        sum += q;
    }
    clock_gettime(CLOCK_MONOTONIC, &t1); clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &u1);
    printf("%ld %ld %.9f %.17g %.9f\n", steps, iters, (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec), sum,
           (u1.tv_sec - u0.tv_sec) + 1e-9 * (u1.tv_nsec - u0.tv_nsec));
    return 0;
}
"""


def c_baseline(B=1000, periods=300, S=128):
    """Run the plain C loop: {"rate": steps per wall second, "cpu_rate": steps per CPU second of
    the process, "newton_per_step", "sum_final_q" (m, sum of the final states, to check that the
    loop integrates what qvsym does)}, or None without a C compiler."""
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        return None
    with tempfile.TemporaryDirectory() as d:
        src, exe = os.path.join(d, "nm.c"), os.path.join(d, "nm")
        with open(src, "w") as fh:
            fh.write(_C_SOURCE)
        try:
            subprocess.run([cc, "-O2", "-o", exe, src, "-lm"], check=True, capture_output=True, timeout=60)
            out = subprocess.run([exe, str(B), str(periods), str(S)], check=True, capture_output=True,
                                 text=True, timeout=600).stdout.split()
        except (subprocess.SubprocessError, OSError):  # fallback: no C baseline; the row says so ('no C compiler')
            return None
    steps, iters, seconds, cpu = int(out[0]), int(out[1]), float(out[2]), float(out[4])
    return {"rate": steps / seconds, "cpu_rate": steps / cpu, "newton_per_step": iters / steps,
            "sum_final_q": float(out[3])}


def _throughput(model, B, periods, S, backend):
    from qvsym.time.newmark import integrate

    omega = np.linspace(2.0, 30.0, B)
    t0 = time.perf_counter()
    sim = integrate(model, omega, periods=periods, steps_per_period=S, backend=backend)
    dt = time.perf_counter() - t0
    return sim.steps / dt, sim.newton_iterations / max(sim.steps, 1), dt


_SUBPROCESS = r"""
import json, sys, time
import numpy as np
import qvsym
from qvsym.bench.memory import peak_rss_mb, rss_mb, traced
from qvsym.time.newmark import simulate
B, periods, S = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
model = qvsym.load_model("quarter-vehicle")
simulate(model, [5.0, 7.0], periods=2, steps_per_period=S)  # load the kernel (warm disk cache)
omega = np.linspace(2.0, 30.0, B)
report = {"rss_before_mb": rss_mb(), "peak_rss_before_mb": peak_rss_mb()[0]}
with traced(report):
    t0, c0 = time.perf_counter(), time.process_time()
    sim = simulate(model, omega, periods=periods, steps_per_period=S)
    report["seconds"], report["cpu_seconds"] = time.perf_counter() - t0, time.process_time() - c0
report["peak_rss_mb"], report["peak_source"] = peak_rss_mb()
report.update(steps=sim.steps, iterations=sim.newton_iterations, backend=sim.backend)
print(json.dumps(report))
"""


def _simulate_in_fresh_process(B, periods, S):
    """qvsym.simulate with its defaults in a new interpreter, measured there (see
    :mod:`qvsym.bench.memory`): seconds, steps, peak RSS, RSS before the call, traced peak."""
    from .memory import run_child

    return run_child(_SUBPROCESS, B, periods, S)


def _memory_extra(fresh, goal_mb=300.0):
    """The memory fields of the simulate row, with a plain verdict on the issue's goal."""
    peak = fresh["peak_rss_mb"]
    met = peak < goal_mb
    return {"peak_rss_mb": round(peak, 1), "peak_rss_source": fresh["peak_source"],
            "rss_before_call_mb": round(fresh["rss_before_mb"], 1) if fresh["rss_before_mb"] is not None else None,
            "call_allocated_peak_mb": round(fresh["traced_peak_mb"], 1), "memory_goal_mb": goal_mb,
            "memory_goal_met": met,
            "memory_verdict": f"peak RSS {peak:.0f} MB {'<' if met else '>='} {goal_mb:.0f} MB goal: "
                              f"{'met' if met else 'NOT met'} (the call itself allocates "
                              f"{fresh['traced_peak_mb']:.1f} MB)"}


def _bump_stop():
    """A quarter-vehicle with a one-sided bump stop (Max): kernel against numpy engine."""
    import qvsym

    return qvsym.Model(
        "quarter-vehicle-bumpstop-max", ("x",),
        (("m", 365.0), ("c1", 250.0), ("k1", 17.9e3), ("kb", 2.0e5), ("gap", 0.02), ("me", 5.5)),
        kinetic="m*x_dot**2/2", potential="k1*x**2/2", dissipation="c1*x_dot**2/2",
        forces=(("x", "me*w**2*cos(w*t) - kb*Max(x - gap, 0)"),))


def run(quick=False):
    import qvsym
    from qvsym.time import kernel as newmark_kernel
    from qvsym.time.newmark import simulate

    model = qvsym.load_model("quarter-vehicle")
    tm = qvsym.time_domain(model)
    rows = []
    # first use of a model: compile into an empty cache; later processes load from the disk cache
    saved = os.environ.get("QVSYM_CACHE_DIR")
    with tempfile.TemporaryDirectory() as fresh:
        os.environ["QVSYM_CACHE_DIR"] = fresh
        newmark_kernel._KERNELS.pop((model.fingerprint, False), None)
        t0 = time.perf_counter()
        kernel, why = newmark_kernel.get_kernel(model, tm)
        compile_s = time.perf_counter() - t0
        if saved is None:
            del os.environ["QVSYM_CACHE_DIR"]
        else:
            os.environ["QVSYM_CACHE_DIR"] = saved
        newmark_kernel._KERNELS.pop((model.fingerprint, False), None)
    rows.append(Row(GROUP, "numba kernel compile, empty cache (quarter-vehicle)", compile_s, "s",
                    extra={"available": kernel is not None, "why": why}))
    if kernel is not None:
        newmark_kernel.get_kernel(model, tm)  # writes the user cache if it is not there yet
        newmark_kernel._KERNELS.pop((model.fingerprint, False), None)
        t0 = time.perf_counter()
        kernel, why = newmark_kernel.get_kernel(model, tm)
        rows.append(Row(GROUP, "numba kernel load, warm disk cache", time.perf_counter() - t0, "s",
                        baseline=compile_s, baseline_name="compile", ratio=compile_s / (time.perf_counter() - t0)))
    S = 128
    sizes = [(1, 20 if quick else 60), (100, 4 if quick else 10), (1000, 1 if quick else 3)]
    for B, periods in sizes:
        np_rate, np_it, _ = _throughput(model, B, periods, S, "numpy")
        rows.append(Row(GROUP, f"numpy engine, batch {B}", np_rate, "steps/s",
                        extra={"newton_per_step": np_it, "periods": periods, "steps_per_period": S}))
        if kernel is not None:
            nb_periods = periods * (50 if B == 1 else 20)
            nb_rate, nb_it, _ = _throughput(model, B, nb_periods, S, "numba")
            rows.append(Row(GROUP, f"numba kernel, batch {B}", nb_rate, "steps/s", baseline=np_rate,
                            baseline_name=f"numpy engine, batch {B}", ratio=nb_rate / np_rate,
                            extra={"newton_per_step": nb_it, "periods": nb_periods, "steps_per_period": S}))
    B, periods = (1000, 300) if not quick else (200, 300)
    if kernel is None:
        rate, it, wall = _throughput(model, 100, 30, S, "numpy")
        rows.append(Row(GROUP, "floor case extrapolated from numpy (no numba)", B * periods * S / rate, "s",
                        baseline=20.0, baseline_name="floor", ratio=20.0 / (B * periods * S / rate)))
        return rows
    fresh = _simulate_in_fresh_process(B, periods, S)
    rate = fresh["steps"] / fresh["seconds"]
    base = c_baseline(B, periods, S)
    stored_gb = (periods * S + 1) * B * 3 * 8 / 1e9
    extra = {"wall_s": round(fresh["seconds"], 3), **_memory_extra(fresh),
             "record_all_would_store_gb": round(stored_gb, 3), "backend": fresh["backend"],
             "newton_per_step": fresh["iterations"] / max(fresh["steps"], 1), "goal_ratio": 0.5}
    if base is not None:
        c_rate = base["rate"]
        cpu_ratio = fresh["steps"] / fresh["cpu_seconds"] / base["cpu_rate"]
        extra.update(c_newton_per_step=base["newton_per_step"], cpu_seconds=round(fresh["cpu_seconds"], 3),
                     ratio_cpu_time=round(cpu_ratio, 3), speed_goal_met=bool(rate / c_rate >= 0.5))
        rows.append(Row(GROUP, f"qvsym.simulate {B} freq x {periods} periods x {S} steps vs plain C -O2 loop", rate,
                        "steps/s", baseline=c_rate, baseline_name="C -O2 loop (same scheme)", ratio=rate / c_rate,
                        extra=extra))
    else:
        rows.append(Row(GROUP, f"qvsym.simulate {B} freq x {periods} periods x {S} steps (no C compiler)", rate,
                        "steps/s", extra=extra))
    rows.append(_public_vs_kernel(model, tm, kernel, 200 if quick else 1000, 30 if quick else 100, S))
    rows.append(_bump_stop_row(quick))
    return rows


def _public_vs_kernel(model, tm, kernel, B, periods, S):
    """qvsym.simulate against the kernel alone on the same batch (the overhead of the front door)."""
    from qvsym.time import kernel as newmark_kernel
    from qvsym.time.newmark import simulate
    from qvsym.time.plan import NewmarkPlan

    omega = np.linspace(2.0, 30.0, B)
    # the plan and batch simulate builds from its defaults (average acceleration, H = 10)
    plan = NewmarkPlan(S, periods, periods // 2, 0.25, 0.5, 1e6, 1e-10, 20, 1, "summary", 10, 1)
    n = model.n_dof
    p = np.repeat(np.asarray(model.parameter_vector(), dtype=float)[:, None], B, axis=1)
    t0 = time.perf_counter()
    newmark_kernel.run(kernel, tm, plan, omega, np.zeros((n, B)), np.zeros((n, B)), p)
    t_kernel = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(model, omega, periods=periods, steps_per_period=S)
    t_public = time.perf_counter() - t0
    return Row(GROUP, f"qvsym.simulate vs the kernel alone, batch {B} x {periods} periods", t_public, "s",
               baseline=t_kernel, baseline_name="kernel on the prepared batch", ratio=t_kernel / t_public)


def _bump_stop_row(quick):
    from qvsym.time.newmark import simulate

    model = _bump_stop()
    B, periods, S = (20, 40, 128) if quick else (50, 100, 128)
    omega = np.linspace(3.0, 20.0, B)
    simulate(model, omega[:2], periods=2, steps_per_period=S)  # compile the kernel
    t0 = time.perf_counter()
    sim = simulate(model, omega, periods=periods, steps_per_period=S)
    t_kernel = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = simulate(model, omega, periods=periods, steps_per_period=S, backend="numpy")
    t_numpy = time.perf_counter() - t0
    gap = float(np.nanmax(np.abs(sim.poincare - ref.poincare)) / np.nanmax(np.abs(ref.poincare)))
    return Row(GROUP, f"bump-stop (Max) model, batch {B} x {periods} periods: kernel vs numpy engine", t_kernel, "s",
               baseline=t_numpy, baseline_name="numpy engine", ratio=t_numpy / t_kernel,
               extra={"backend": sim.backend, "poincare_max_rel_difference": gap})
