"""Independent reference orbits for the classifier tests: scipy only, no qvsym integrator.

The equations of motion of three presets are written out here by hand (from the preset
definitions in docs/design.md, sections 1.2 and 2), integrated with
``scipy.integrate.solve_ivp(method="DOP853")`` at rtol = 1e-11 together with their
variational equations, and used for

- Newton shooting on the p-period stroboscopic map, G(y) = P^p(y) - y with the Jacobian
  M - I from the variational equations: exact periodic orbits, their Floquet multipliers
  (eigenvalues of M) and exponents log|mu| / (p T) (:func:`periodic_orbit`);
- period-doubling points: a real multiplier of a continued orbit crossing -1 (:func:`period_doubling`);
- trajectories and Benettin exponents for the long reference runs of ``__main__``.

Run ``python tests/reference_orbits.py CASE`` to recompute a stored reference value of
docs/references.md (section 7, "Classification"); ``python tests/reference_orbits.py`` lists
the cases.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

RTOL = 1e-11
ATOL = 1e-13

QUARTER_VEHICLE = dict(m=365.0, c1=250.0, c2=300.0, k1=17.9e3, k2=1.8e5, k3=7.2e6, me=5.5)
DUFFING = dict(m=1.0, c=0.3, k=1.0, k3=1.0, F=1.0)
QUARTER_CAR_2DOF = dict(ms=365.0, mu=40.0, ks=19.96e3, ks2=1.8e5, ks3=7.2e6, cs=600.0, cs2=300.0, kt=175.5e3,
                        ct=50.0, me=5.5)
PRESETS = {"quarter-vehicle": QUARTER_VEHICLE, "duffing": DUFFING, "quarter-car-2dof-exciter": QUARTER_CAR_2DOF}


def field(model, params):
    """(f(t, y, w) -> y', J(t, y, w) -> dy'/dy, d) of a preset with parameter overrides."""
    p = dict(PRESETS[model])
    unknown = set(params) - set(p)
    if unknown:
        raise KeyError(f"{model} has no parameters {sorted(unknown)}")
    p.update({k: float(v) for k, v in params.items()})
    if model == "quarter-vehicle":
        m, c1, c2, k1, k2, k3, me = (p[k] for k in ("m", "c1", "c2", "k1", "k2", "k3", "me"))

        def f(t, y, w):  # m x'' + c1 x' + c2 x'^2 + k1 x + k2 x^2 + k3 x^3 = me w^2 cos(w t)
            x, v = y
            return np.array([v, (me * w * w * math.cos(w * t) - c1 * v - c2 * v * v - k1 * x - k2 * x * x
                                 - k3 * x ** 3) / m])

        def J(t, y, w):
            x, v = y
            return np.array([[0.0, 1.0], [-(k1 + 2 * k2 * x + 3 * k3 * x * x) / m, -(c1 + 2 * c2 * v) / m]])
        return f, J, 2
    if model == "duffing":
        m, c, k, k3, F = (p[n] for n in ("m", "c", "k", "k3", "F"))

        def f(t, y, w):  # m x'' + c x' + k x + k3 x^3 = F cos(w t)
            x, v = y
            return np.array([v, (F * math.cos(w * t) - c * v - k * x - k3 * x ** 3) / m])

        def J(t, y, w):
            x, _ = y
            return np.array([[0.0, 1.0], [-(k + 3 * k3 * x * x) / m, -c / m]])
        return f, J, 2
    ms, mu, ks, ks2, ks3, cs, cs2, kt, ct, me = (p[n] for n in ("ms", "mu", "ks", "ks2", "ks3", "cs", "cs2", "kt",
                                                                "ct", "me"))

    def f(t, y, w):  # s = zs - zu; Fs = cs s' + cs2 s'^2 + ks s + ks2 s^2 + ks3 s^3
        zs, zu, vs, vu = y
        s, sd = zs - zu, vs - vu
        Fs = cs * sd + cs2 * sd * sd + ks * s + ks2 * s * s + ks3 * s ** 3
        return np.array([vs, vu, (me * w * w * math.cos(w * t) - Fs) / ms, (Fs - ct * vu - kt * zu) / mu])

    def J(t, y, w):
        zs, zu, vs, vu = y
        s, sd = zs - zu, vs - vu
        dk, dc = ks + 2 * ks2 * s + 3 * ks3 * s * s, cs + 2 * cs2 * sd
        return np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-dk / ms, dk / ms, -dc / ms, dc / ms],
                         [dk / mu, -(dk + kt) / mu, dc / mu, -(dc + ct) / mu]], dtype=float)
    return f, J, 4


class Flow:
    """Stroboscopic map of a preset at exciter frequency ``omega`` by scipy's DOP853."""

    def __init__(self, model, params, omega, rtol=RTOL, atol=ATOL):
        self.f, self.J, self.d = field(model, params)
        self.omega, self.T = float(omega), 2 * math.pi / float(omega)
        self.rtol, self.atol = rtol, atol

    def run(self, y0, periods, tangent=False, k0=0):
        """Poincare samples (d, periods), final state (d,) and (with ``tangent``) the monodromy (d, d)."""
        d, w = self.d, self.omega
        if tangent:
            def rhs(t, Y):
                return np.concatenate([self.f(t, Y[:d], w), (self.J(t, Y[:d], w) @ Y[d:].reshape(d, d)).ravel()])
            y = np.concatenate([np.asarray(y0, float), np.eye(d).ravel()])
        else:
            def rhs(t, Y):
                return self.f(t, Y, w)
            y = np.asarray(y0, float)
        samples = np.empty((d, periods))
        for k in range(periods):
            t = (k0 + k) * self.T
            sol = solve_ivp(rhs, (t, t + self.T), y, method="DOP853", rtol=self.rtol, atol=self.atol)
            y = sol.y[:, -1]
            samples[:, k] = y[:d]
        return samples, y[:d], (y[d:].reshape(d, d) if tangent else None)


def periodic_orbit(flow, y, periods, tol=1e-11, max_iter=20):
    """Newton shooting on P^periods from y: (point (d,), multipliers (d,), exponents (d,) 1/s,
    residual history). Raises RuntimeError without convergence."""
    y = np.asarray(y, dtype=float)
    scale = np.maximum(np.abs(y), 1e-6 * np.max(np.abs(y)))
    history = []
    for _ in range(max_iter):
        _, yp, M = flow.run(y, periods, tangent=True)
        G = yp - y
        history.append(float(np.max(np.abs(G) / scale)))
        if history[-1] < tol:
            mu = np.linalg.eigvals(M)
            mu = mu[np.argsort(-np.abs(mu))]
            lam = np.sort(np.log(np.abs(mu)) / (periods * flow.T))[::-1]
            return y, mu, lam, history
        step = np.linalg.solve(M - np.eye(y.size), -G)
        big = float(np.max(np.abs(step) / scale))
        y = y + step * min(1.0, 0.1 / big)
    raise RuntimeError(f"Newton shooting on P^{periods} did not converge: residuals {history}")


def period_doubling(model, params, name, lo, hi, omega, y, periods, xtol=1e-9):
    """Value of parameter ``name`` in (lo, hi) where a real Floquet multiplier of the
    period-``periods`` orbit through (near) y crosses -1 (the orbit continued in the parameter)."""
    state = {"y": np.asarray(y, float)}

    def gap(value):
        flow = Flow(model, {**params, name: value}, omega)
        point, mu, _, _ = periodic_orbit(flow, state["y"], periods)
        state["y"] = point
        real = mu[np.abs(mu.imag) < 1e-9].real
        return float(np.min(real) + 1.0) if real.size else 1.0

    return brentq(gap, lo, hi, xtol=xtol)


def benettin(flow, y0, transient, periods):
    """Largest Lyapunov exponent (1/s) by one tangent vector renormalised every period, with the
    window-halving error: (lambda_1, error)."""
    _, y, _ = flow.run(y0, transient)
    d = flow.d
    v = np.eye(d)[:, 0]
    logs = np.empty(periods)
    w = flow.omega
    for k in range(periods):
        def rhs(t, Y):
            return np.concatenate([flow.f(t, Y[:d], w), flow.J(t, Y[:d], w) @ Y[d:]])
        t = (transient + k) * flow.T
        sol = solve_ivp(rhs, (t, t + flow.T), np.concatenate([y, v]), method="DOP853", rtol=flow.rtol,
                        atol=flow.atol)
        y, v = sol.y[:d, -1], sol.y[d:, -1]
        nrm = np.linalg.norm(v)
        logs[k], v = math.log(nrm), v / nrm
    lam = logs.sum() / (periods * flow.T)
    h = periods // 2
    halves = logs[:h].sum() / (h * flow.T), logs[h:].sum() / ((periods - h) * flow.T)
    return lam, max(abs(lam - halves[0]), abs(lam - halves[1]))


def _settle(flow, y, periods, window=100):
    """Integrate ``periods`` periods (in windows) and return the final state."""
    done = 0
    while done < periods:
        _, y, _ = flow.run(y, min(window, periods - done), k0=done)
        done += window
    return y


def _from_rest(model, params, omega, periods, period):
    """The periodic orbit reached from rest: settle ``periods`` periods, then Newton on P^period;
    returns the cycle points (period, d) and the exponents."""
    flow = Flow(model, params, omega)
    y = _settle(flow, np.zeros(flow.d), periods)
    point, mu, lam, _ = periodic_orbit(flow, y, period)
    cycle = [point] + [flow.run(point, k)[1] for k in range(1, period)]
    return np.array(cycle), mu, lam


CASES = {
    "qv-me250-from-rest": "quarter-vehicle c1 = 102, me = 250: the period-2 orbits reached from rest at "
                          "w = 9.804109 and 9.96448 rad/s (300 periods each)",
    "aliases-from-rest": "quarter-vehicle c1 = 102: the orbits reached from rest at (me, w) = (9, 33), (12, 35), "
                         "(11, 36)",
    "twin-well": "twin-well Duffing F = 0.3 from (0.5, 0): Benettin lambda_1 over 4000 periods",
    "chaos-band": "quarter-vehicle c1 = 102, me = 250, w = 9.96448 from CHAOS_EXAMPLE's chaotic state: Benettin "
                  "lambda_1 over 2000 periods (about 20 minutes)",
    "twin-well-doublings": "twin-well Duffing: F of the doublings 3 -> 6 and 6 -> 12 of the period-3 orbit",
    "ueda": "Ueda x'' + 0.05 x' + x^3 = 7.5 cos t from (1, 0): Benettin lambda_1 over 4000 periods",
    "torus-spreads": "quarter-car-2dof-exciter cs = 200, me = 2: settled spread of zs at 75.6, 75.8, 76.0, 77.0, 77.7 rad/s",
}


def _case(case):  # pragma: no cover - the long reference runs of docs/references.md
    if case == "qv-me250-from-rest":
        for w in (9.804109, 9.96448):
            cycle, mu, lam = _from_rest("quarter-vehicle", {"c1": 102.0, "me": 250.0}, w, 300, 2)
            print(w, "cycle", cycle.tolist(), "|mu|", np.abs(mu), "lambda", lam)
    elif case == "aliases-from-rest":
        for me, w, p in ((9.0, 33.0, 1), (12.0, 35.0, 1), (11.0, 36.0, 3)):
            cycle, mu, lam = _from_rest("quarter-vehicle", {"c1": 102.0, "me": me}, w, 1000, p)
            print(me, w, "cycle", cycle.tolist(), "|mu|", np.abs(mu), "lambda", lam)
    elif case == "chaos-band":
        flow = Flow("quarter-vehicle", {"c1": 102.0, "me": 250.0}, 9.96448, rtol=1e-10, atol=1e-12)
        print("lambda_1, halving error:", benettin(flow, np.array([0.17419395, 3.88987371]), 100, 2000))
    elif case == "twin-well":
        flow = Flow("duffing", {"k": -1.0, "c": 0.2, "k3": 1.0, "F": 0.3}, 1.0, rtol=1e-10, atol=1e-12)
        print("lambda_1, halving error:", benettin(flow, np.array([0.5, 0.0]), 200, 4000))
    elif case == "twin-well-doublings":
        tw = {"k": -1.0, "c": 0.2, "k3": 1.0}
        flow = Flow("duffing", {**tw, "F": 0.29}, 1.0)
        y = _settle(flow, np.array([1.0, 0.0]), 300)
        p3 = periodic_orbit(flow, y, 3)[0]
        f1 = period_doubling("duffing", tw, "F", 0.2905, 0.2925, 1.0, p3, 3)
        flow = Flow("duffing", {**tw, "F": f1 + 2e-4}, 1.0)
        y = _settle(flow, periodic_orbit(flow, p3, 3)[0] + 1e-4, 600)
        y = periodic_orbit(flow, y, 6)[0]
        for F in np.arange(f1 + 2e-4, 0.29244, 5e-5):   # continue the period-6 orbit towards its doubling
            y = periodic_orbit(Flow("duffing", {**tw, "F": F}, 1.0), y, 6)[0]
        print("3 -> 6 at F =", f1, "; 6 -> 12 at F =", period_doubling("duffing", tw, "F", 0.29243, 0.29253, 1.0, y, 6))
    elif case == "ueda":
        flow = Flow("duffing", {"m": 1.0, "c": 0.05, "k": 0.0, "k3": 1.0, "F": 7.5}, 1.0, rtol=1e-10, atol=1e-12)
        print("lambda_1, halving error:", benettin(flow, np.array([1.0, 0.0]), 200, 4000))
    else:
        for w in (75.6, 75.8, 76.0, 77.0, 77.7):
            flow = Flow("quarter-car-2dof-exciter", {"cs": 200.0, "me": 2.0}, w, rtol=1e-10, atol=1e-13)
            y = _settle(flow, np.zeros(4), 16000)
            P, _, _ = flow.run(y, 4000, k0=16000)
            print(w, "spread of zs", np.ptp(P[0]))


def main(argv):  # pragma: no cover
    if not argv or argv[0] not in CASES:
        for k, v in CASES.items():
            print(f"{k}: {v}")
        return 0
    _case(argv[0])
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(sys.argv[1:]))
