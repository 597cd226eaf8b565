"""Compiled Newmark kernel of a car driven by sampled road profiles (numba).

The step is the one of :mod:`qvsym.time.newmark` (average acceleration by default, Newton on
the step equation with the consistent tangent K + gamma/(beta dt) C + M/(beta dt^2), the same
convergence and divergence tests). What differs is the input: before each step the kernel
evaluates, for every wheel i, the cubic Hermite spline of its track's profile (the spline of
:func:`qvsym.road.profile.hermite`) at the wheel's position s_i(t) = s0_i + V t, and
writes y = z(s), y' = V dz/ds and y'' = V^2 d2z/ds2 into the parameter slots of the model's
road-driven variant (:mod:`qvsym.vehicle.road_model`). No Python runs per step, and no input
array of the run's length is stored: the profile grids are the only input.

As for the periodic kernel, a small module is written once per model into the qvsym cache
(``<cache>/road/<model>_road_<hash>.py``) holding the variant's generated scalar force
kernel and the driver below, put together by :func:`qvsym.time.kernel.kernel_module_text` from
the text both kernels share (imports, the dense solve, the Newmark step); numba caches its
machine code next to it. Trajectories of a
batch (seeds, speeds, parameters) run one after the other, or over the cores with
``parallel=True``.
"""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["road_kernel", "run_road_kernel", "run_road_numpy", "compile_seconds", "OK", "NONFINITE", "BOUND", "NEWTON",
           "REASONS"]

_KERNELS = {}
_COMPILE = {}

#: failure codes of a trajectory (as :mod:`qvsym.time.newmark`)
OK, NONFINITE, BOUND, NEWTON = 0, 1, 2, 3
REASONS = {NONFINITE: "state became NaN or infinite", BOUND: "|q| exceeded the bound",
           NEWTON: "Newton iteration did not converge"}


def compile_seconds():
    """Seconds spent building road kernels in this process."""
    return float(sum(_COMPILE.values()))


def road_kernel(variant, tm, parallel=False):
    """The compiled road kernel of the road-driven ``variant`` (time module ``tm``), or
    (None, why not) when numba is unavailable or the force kernel does not compile."""
    from qvsym.time import kernel as newmark_kernel

    ok, why = newmark_kernel.available()
    if not ok:
        return None, why
    key = (variant.fingerprint, bool(parallel))
    if key in _KERNELS:
        return _KERNELS[key]
    t0 = time.perf_counter()
    try:
        kernel = _build(variant, tm, parallel)
        result = (kernel, "")
    except Exception as exc:  # fallback: numba cannot compile it; the numpy engine runs, messages say why
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        result = (None, f"the model's force kernel does not compile with numba ({type(exc).__name__}: {msg[:120]})")
    _COMPILE[key] = time.perf_counter() - t0
    _KERNELS[key] = result
    return result


def _build(variant, tm, parallel):
    import importlib.util
    import inspect

    from qvsym.atomic import write_text_atomic
    from qvsym.codegen.naming import cache_dir
    from qvsym.time.kernel import kernel_module_text, numba_source

    force = numba_source(inspect.getsource(tm.force_and_tangents_into))
    text = kernel_module_text(_MODULE.format(model=variant.name, fingerprint=variant.fingerprint), force, parallel,
                              variant.n_dof, _ROAD_SOURCE)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    folder = Path(cache_dir()) / "road"
    path = folder / f"{variant.module_stem}_kernel_{digest}.py"
    if not path.is_file() or path.read_text() != text:
        folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, text)
    spec = importlib.util.spec_from_file_location(f"qvsym_road_kernel_{variant.module_stem}_{digest}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # numba's cache finds functions through their module
    spec.loader.exec_module(mod)
    return mod.kernel


def run_road_kernel(kernel, tm, *, q0, v0, p, dt, nsteps, speed, s0, track, Z, Zs, ds, ng, periodic, slots, omega,
                    beta=0.25, gamma=0.5, bound=1e6, tol=1e-10, max_iter=20, decimate=1):
    """Run the road kernel on a prepared batch of B trajectories.

    Shapes: q0, v0 (n, B); p (P, B); dt, speed, ds, omega (B,); nsteps, ng, periodic (B,) int;
    s0 (NI, B) start position of each wheel (m); track (NI,) int, the track of each wheel;
    Z, Zs (NT, G, B) profile elevations and slopes of each track on its grid; slots (NI, 3).
    Returns a dict: ``q``, ``qd`` (n, S, B) every ``decimate``-th step from 0 (NaN after a
    failure or past a trajectory's end), ``inputs`` (NI, 3, S, B) the y, y', y'' each wheel
    saw at those steps, ``fail_step`` (B,) (-1: none), ``failure`` (B,), ``iterations`` (B,)."""
    n, B = q0.shape
    M = np.asarray(tm.mass(p), dtype=float).reshape(n, n, B)
    S = int(np.max(nsteps)) // int(decimate) + 1
    out_q = np.full((n, S, B), np.nan)
    out_v = np.full((n, S, B), np.nan)
    out_u = np.full((slots.shape[0], 3, S, B), np.nan)
    fail_step = np.full(B, -1, dtype=np.int64)
    failure = np.zeros(B, dtype=np.int64)
    iters = np.zeros(B, dtype=np.int64)

    def f64(x):
        return np.require(x, dtype=np.float64, requirements=["C", "W"])

    def i64(x):
        return np.require(x, dtype=np.int64, requirements=["C", "W"])

    kernel(f64(q0), f64(v0), f64(p), f64(M), f64(dt), i64(nsteps), f64(speed), f64(s0), i64(track), f64(Z), f64(Zs),
           f64(ds), i64(ng), i64(periodic), i64(slots), f64(omega), float(beta), float(gamma), float(bound), float(tol),
           int(max_iter), int(decimate), out_q, out_v, out_u, fail_step, failure, iters)
    return {"q": out_q, "qd": out_v, "inputs": out_u, "fail_step": fail_step, "failure": failure, "iterations": iters}


def _road_at(Z, Zs, tr, ds, ng, periodic, pos):
    """(z, dz/ds, d2z/ds2) of track ``tr`` for every member b at positions ``pos`` (B,)."""
    B = pos.shape[0]
    u = pos / ds
    cols = np.arange(B)
    wrap = periodic.astype(bool)
    uw = np.where(wrap, u - ng * np.floor(u / ng), np.clip(u, 0.0, ng - 1.0))
    j = np.floor(uw).astype(np.int64)
    j = np.where(wrap, np.minimum(j, ng - 1), np.minimum(j, ng - 2))
    j1 = np.where(wrap & (j + 1 == ng), 0, j + 1)
    x = uw - j
    z0, z1 = Z[tr, j, cols], Z[tr, j1, cols]
    m0, m1 = Zs[tr, j, cols] * ds, Zs[tr, j1, cols] * ds
    x2 = x * x
    x3 = x2 * x
    z = (2 * x3 - 3 * x2 + 1) * z0 + (x3 - 2 * x2 + x) * m0 + (3 * x2 - 2 * x3) * z1 + (x3 - x2) * m1
    dz = ((6 * x2 - 6 * x) * z0 + (3 * x2 - 4 * x + 1) * m0 + (6 * x - 6 * x2) * z1 + (3 * x2 - 2 * x) * m1) / ds
    ddz = ((12 * x - 6) * z0 + (6 * x - 4) * m0 + (6 - 12 * x) * z1 + (6 * x - 2) * m1) / (ds * ds)
    return z, dz, ddz


def _set_inputs(p, t, speed, s0, track, Z, Zs, ds, ng, periodic, slots):
    for i in range(s0.shape[0]):
        z, dz, ddz = _road_at(Z, Zs, int(track[i]), ds, ng, periodic, s0[i] + speed * t)
        p[slots[i, 0]] = z
        p[slots[i, 1]] = speed * dz
        p[slots[i, 2]] = speed * speed * ddz


def _solve(A, b):
    if A.shape[0] == 1:
        return b / A[0]
    return np.linalg.solve(np.moveaxis(A, -1, 0), np.moveaxis(b, -1, 0)[..., None])[..., 0].T


# long: one Newmark step loop with its Newton iteration and failure bookkeeping, the numpy twin of the kernel
def run_road_numpy(tm, *, q0, v0, p, dt, nsteps, speed, s0, track, Z, Zs, ds, ng, periodic, slots, omega,
                   beta=0.25, gamma=0.5, bound=1e6, tol=1e-10, max_iter=20, decimate=1, progress=False):
    """The road kernel's scheme in numpy, batched over the members (a Python loop over the
    steps: slow, for checks and for models whose force kernel numba cannot compile). Same
    arguments and result as :func:`run_road_kernel`; all members take the same step count."""
    n, B = q0.shape
    if np.ptp(nsteps) != 0 or np.ptp(dt) != 0:
        raise ValueError("the numpy road engine needs one step and one step count for the batch")
    total, h = int(nsteps[0]), float(dt[0])
    S = total // int(decimate) + 1
    out_q = np.full((n, S, B), np.nan)
    out_v = np.full((n, S, B), np.nan)
    out_u = np.full((slots.shape[0], 3, S, B), np.nan)
    fail_step = np.full(B, -1, dtype=np.int64)
    failure = np.zeros(B, dtype=np.int64)
    iters = np.zeros(B, dtype=np.int64)
    p = np.array(p, dtype=float)
    M = np.asarray(tm.mass(p), dtype=float).reshape(n, n, B)
    q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
    _set_inputs(p, 0.0, speed, s0, track, Z, Zs, ds, ng, periodic, slots)
    a = _solve(M, -np.asarray(tm.force(q, v, np.zeros(B), omega, p), dtype=float).reshape(n, B))
    out_q[:, 0], out_v[:, 0] = q, v
    out_u[:, :, 0] = p[slots]
    c0, c1 = 1.0 / (beta * h * h), gamma / (beta * h)
    alive = np.ones(B, dtype=bool)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc="road (numpy)", unit="step", leave=False)
    for s in range(1, total + 1):
        t = s * h
        _set_inputs(p, t, speed, s0, track, Z, Zs, ds, ng, periodic, slots)
        qs = q + h * v + h * h * (0.5 - beta) * a
        vs = v + h * (1 - gamma) * a
        qn = q + h * v + 0.5 * h * h * a
        conv = np.zeros(B, dtype=bool)
        todo = alive.copy()
        for _ in range(max_iter):
            an = (qn - qs) * c0
            vn = vs + gamma * h * an
            f, K, C = (np.asarray(x, dtype=float) for x in tm.force_and_tangents(qn, vn, np.full(B, t), omega, p))
            f, K, C = f.reshape(n, B), K.reshape(n, n, B), C.reshape(n, n, B)
            r = np.einsum("ijb,jb->ib", M, an) + f
            dq = _solve(K + c1 * C + c0 * M, -r)
            dq[:, ~todo] = 0.0
            qn = qn + dq
            iters += todo
            scale = np.max(np.abs(qn), axis=0) + h * np.max(np.abs(vn), axis=0)
            ok = np.max(np.abs(dq), axis=0) <= tol * scale
            conv |= ok & todo
            todo &= ~ok & np.all(np.isfinite(dq), axis=0)
            if not todo.any():
                break
        an = (qn - qs) * c0
        vn = vs + gamma * h * an
        finite = np.all(np.isfinite(qn), axis=0) & np.all(np.isfinite(vn), axis=0)
        code = np.where(~finite, NONFINITE, np.where(~conv, NEWTON, np.where(
            np.max(np.abs(np.where(finite, qn, 0.0)), axis=0) > bound, BOUND, OK)))
        new = alive & (code != OK)
        fail_step[new], failure[new] = s, code[new]
        alive &= code == OK
        q = np.where(alive, qn, q)
        v = np.where(alive, vn, v)
        a = np.where(alive, an, a)
        if s % decimate == 0:
            k = s // decimate
            out_q[:, k] = np.where(alive, q, np.nan)
            out_v[:, k] = np.where(alive, v, np.nan)
            out_u[:, :, k] = p[slots]
        if bar is not None and s % 1024 == 0:
            bar.update(1024)
        if not alive.any():
            break
    if bar is not None:
        bar.close()
    return {"q": out_q, "qd": out_v, "inputs": out_u, "fail_step": fail_step, "failure": failure, "iterations": iters}


_MODULE = '''"""Road Newmark kernel of model {model!r} (fingerprint {fingerprint}), written by
qvsym.vehicle.road_kernel; do not edit (it is rewritten whenever its text would change)."""
'''

_ROAD_SOURCE = '''@numba.njit(cache=True)
def road_at(Z, Zs, tr, b, ds, ng, periodic, pos):
    # cubic Hermite spline of track tr at pos: (z, dz/ds, d2z/ds2), as road_profile.hermite
    u = pos / ds
    if periodic:
        u = u - ng * math.floor(u / ng)
        j = int(math.floor(u))
        if j > ng - 1:
            j = ng - 1
        j1 = j + 1
        if j1 == ng:
            j1 = 0
    else:
        if u < 0.0:
            u = 0.0
        if u > ng - 1:
            u = ng - 1.0
        j = int(math.floor(u))
        if j > ng - 2:
            j = ng - 2
        j1 = j + 1
    x = u - j
    z0 = Z[tr, j, b]
    z1 = Z[tr, j1, b]
    m0 = Zs[tr, j, b] * ds
    m1 = Zs[tr, j1, b] * ds
    x2 = x * x
    x3 = x2 * x
    z = (2 * x3 - 3 * x2 + 1) * z0 + (x3 - 2 * x2 + x) * m0 + (3 * x2 - 2 * x3) * z1 + (x3 - x2) * m1
    dz = ((6 * x2 - 6 * x) * z0 + (3 * x2 - 4 * x + 1) * m0 + (6 * x - 6 * x2) * z1 + (3 * x2 - 2 * x) * m1) / ds
    ddz = ((12 * x - 6) * z0 + (6 * x - 4) * m0 + (6 - 12 * x) * z1 + (6 * x - 2) * m1) / (ds * ds)
    return z, dz, ddz


@numba.njit(cache=True)
def set_inputs(pb, t, b, speed, s0, track, Z, Zs, ds, ng, periodic, slots):
    V = speed[b]
    for i in range(s0.shape[0]):
        z, dz, ddz = road_at(Z, Zs, track[i], b, ds[b], ng[b], periodic[b] != 0, s0[i, b] + V * t)
        pb[slots[i, 0]] = z
        pb[slots[i, 1]] = V * dz
        pb[slots[i, 2]] = V * V * ddz


@numba.njit(cache=True, parallel=PARALLEL)
def kernel(q0, v0, p, M, dt_b, nsteps, speed, s0, track, Z, Zs, ds, ng, periodic, slots, omega, beta, gamma,
           bound, tol, max_iter, decimate, out_q, out_v, out_u, fail_step, failure, iters):
    n = N_DOF
    B = q0.shape[1]
    P = p.shape[0]
    for b in prange(B):
        q = np.empty(n)
        v = np.empty(n)
        a = np.empty(n)
        qs = np.empty(n)
        vs = np.empty(n)
        qn = np.empty(n)
        vn = np.empty(n)
        an = np.empty(n)
        f = np.empty(n)
        r = np.empty(n)
        dq = np.empty(n)
        K = np.empty((n, n))
        C = np.empty((n, n))
        Kt = np.empty((n, n))
        Mb = np.empty((n, n))
        pb = np.empty(P)
        for i in range(P):
            pb[i] = p[i, b]
        for i in range(n):
            q[i] = q0[i, b]
            v[i] = v0[i, b]
            for j in range(n):
                Mb[i, j] = M[i, j, b]
        w = omega[b]
        dt = dt_b[b]
        c0 = 1.0 / (beta * dt * dt)
        c1 = gamma / (beta * dt)
        h1 = dt * dt * (0.5 - beta)
        h2 = dt * (1.0 - gamma)
        h3 = 0.5 * dt * dt
        h4 = gamma * dt
        set_inputs(pb, 0.0, b, speed, s0, track, Z, Zs, ds, ng, periodic, slots)
        fat(q, v, 0.0, w, pb, f, K, C)
        for i in range(n):
            r[i] = -f[i]
        lin_solve(Mb, r, a, n)
        for i in range(n):
            out_q[i, 0, b] = q[i]
            out_v[i, 0, b] = v[i]
        for i in range(slots.shape[0]):
            for c in range(3):
                out_u[i, c, 0, b] = pb[slots[i, c]]
        nit = 0
        code = 0
        last = 0
        for s in range(1, nsteps[b] + 1):
            t = s * dt
            set_inputs(pb, t, b, speed, s0, track, Z, Zs, ds, ng, periodic, slots)
            NEWMARK_STEP
            last = s
            if not finite:
                code = 1
            elif not conv:
                code = 3
            elif big > bound:
                code = 2
            if code != 0:
                break
            if s % decimate == 0:
                k = s // decimate
                for i in range(n):
                    out_q[i, k, b] = q[i]
                    out_v[i, k, b] = v[i]
                for i in range(slots.shape[0]):
                    for c in range(3):
                        out_u[i, c, k, b] = pb[slots[i, c]]
        iters[b] = nit
        if code != 0:
            fail_step[b] = last
            failure[b] = code
'''
