"""Bench group "newmark": Newmark throughput, numpy engine against the compiled kernel.

Rows (steps/s = trajectory-steps per second, each step a full Newton solve):

- scalar (B = 1), batch 100 and batch 1000 on quarter-vehicle, numpy and numba, in one run;
  the ratio of each numba row is numba / numpy;
- the issue's floor case: 1000 frequencies x 300 periods x 128 steps per period (3.84e7 steps)
  with the kernel, wall time in s (the floor is 20 s), compile time reported separately;
- a plain C -O2 loop of the same scheme and Newton test (hand-written quarter-vehicle force),
  compiled and run here when a C compiler is on PATH: the issue's goal is a quarter of its speed.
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
    struct timespec t0, t1; clock_gettime(CLOCK_MONOTONIC, &t0);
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
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%ld %ld %.9f %.17g\n", steps, iters, (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec), sum);
    return 0;
}
"""


def c_baseline(B=1000, periods=300, S=128):
    """Run the plain C loop; (steps/s, iterations per step) or None without a C compiler."""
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
        except (subprocess.SubprocessError, OSError):
            return None
    steps, iters, seconds = int(out[0]), int(out[1]), float(out[2])
    return steps / seconds, iters / steps


def _throughput(model, B, periods, S, backend):
    from qvsym.time.newmark import integrate

    omega = np.linspace(2.0, 30.0, B)
    t0 = time.perf_counter()
    sim = integrate(model, omega, periods=periods, steps_per_period=S, backend=backend)
    dt = time.perf_counter() - t0
    return sim.steps / dt, sim.newton_iterations / max(sim.steps, 1), dt


def run(quick=False):
    import qvsym
    from qvsym.time import kernel as newmark_kernel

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
    if kernel is not None:
        rate, it, wall = _throughput(model, B, periods, S, "numba")
        base = c_baseline(B, periods, S)
        rows.append(Row(GROUP, f"floor: {B} freq x {periods} periods x {S} steps, numba", wall, "s",
                        baseline=20.0 * B / 1000, baseline_name="floor (20 s per 1000 frequencies)",
                        ratio=20.0 * B / 1000 / wall,
                        extra={"steps_per_s": rate, "newton_per_step": it, "compile_s": compile_s}))
        if base is not None:
            c_rate, c_it = base
            rows.append(Row(GROUP, "numba kernel vs plain C -O2 loop (same scheme)", rate, "steps/s",
                            baseline=c_rate, baseline_name="C -O2 loop", ratio=rate / c_rate,
                            extra={"c_newton_per_step": c_it, "numba_newton_per_step": it,
                                   "goal_ratio": 0.25}))
    else:
        rate, it, wall = _throughput(model, 100, 30, S, "numpy")
        rows.append(Row(GROUP, "floor case extrapolated from numpy (no numba)", B * periods * S / rate, "s",
                        baseline=20.0, baseline_name="floor", ratio=20.0 / (B * periods * S / rate)))
    return rows
