"""The exact projection of switched polynomial forces (qvsym.piecewise).

References: a piecewise-linear stop integrated by hand (below, in the test); plain AFT of
tests/nonsmooth_reference.py (numpy FFT, force written by hand), which converges to the exact
projection as its samples grow; central finite differences of the exact residual for every
Jacobian; scipy's brentq for the switching instants.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import qvsym
from qvsym.codegen.switched import NotSwitched, switched_force
from qvsym.hb.method_choice import choose_method
from qvsym.hb.system import harmonic_system
from qvsym.piecewise.trig_roots import trig_roots

sys.path.insert(0, str(Path(__file__).parent))
from nonsmooth_reference import plain_aft_residual  # noqa: E402


def bump_model(**values):
    m = qvsym.Model(name="bump-stop", coordinates=("x",),
                    parameters=(("c", 0.05), ("kb", 20.0), ("g", 0.5), ("F", 0.1)),
                    kinetic="x_dot**2/2", potential="x**2/2 + kb*Max(0, x - g)**2/2",
                    dissipation="c*x_dot**2/2", forces=(("x", "F*cos(w*t)"),))
    return m.with_params(**values) if values else m


def jump_model():
    """Forces that jump: a step load F0 H(x - g) and Coulomb friction mu sign(x')."""
    return qvsym.Model(name="jump-forces", coordinates=("x",),
                       parameters=(("c", 0.1), ("F0", 0.3), ("g", 0.2), ("mu", 0.05), ("F", 0.5)),
                       kinetic="x_dot**2/2", potential="x**2/2", dissipation="c*x_dot**2/2",
                       forces=(("x", "F*cos(w*t) - F0*Heaviside(x - g) - mu*sign(x_dot)"),))


def two_dof_model():
    """Two masses, a clearance spring between them, an asymmetric damper, a one-sided tyre."""
    return qvsym.Model(name="two-dof-switched", coordinates=("zs", "zu"),
                       parameters=(("ms", 1.0), ("mu", 0.2), ("k", 1.0), ("kb", 8.0), ("g", 0.05), ("cc", 0.1),
                                   ("cr", 0.4), ("kt", 10.0), ("F0", 1.0), ("Y", 0.12)),
                       kinetic="ms*zs_dot**2/2 + mu*zu_dot**2/2",
                       potential="k*(zs - zu)**2/2 + kb*Max(0, zs - zu - g)**2/2 + kb*Min(0, zs - zu + g)**2/2",
                       dissipation="cc*(zs_dot - zu_dot)**2/2 + (cr - cc)*Max(0, zs_dot - zu_dot)**2/2",
                       forces=(("zu", "Max(0, F0 + kt*(Y*cos(w*t) - zu)) - F0"),))


def random_state(system, rng, size=1.0, spread=0.05):
    Q = spread * size * rng.standard_normal(system.size)
    Q[system.layout.index(0, 1, "c")] = size
    return Q


# ----------------------------------------------------------------------------- switching instants

def test_switching_instants_are_the_sign_changes_found_by_brentq(rng):
    # reference: brentq on a fine bracket grid of the same trigonometric polynomial
    for _ in range(5):
        D = 6
        a, b = rng.standard_normal(D + 1), rng.standard_normal(D + 1)
        a[0] *= 0.3
        th = 2 * np.pi * np.arange(64) / 64
        s = lambda t: a[0] + sum(a[k] * np.cos(k * t) + b[k] * np.sin(k * t) for k in range(1, D + 1))  # noqa: E731
        roots, slopes = trig_roots(np.fft.rfft(s(th))[:D + 1] / 64)
        grid = np.linspace(0, 2 * np.pi, 4001)
        vals = s(grid)
        ref = [brentq(s, grid[i], grid[i + 1]) for i in range(4000) if vals[i] * vals[i + 1] < 0]
        assert len(roots) == len(ref)
        assert np.allclose(roots, ref, atol=1e-12)
        assert np.all(np.sign(slopes) == np.sign(s(np.array(ref) + 1e-7) - s(np.array(ref) - 1e-7)))


def test_a_touch_is_no_crossing_and_a_short_contact_is_found():
    th = 2 * np.pi * np.arange(32) / 32
    touch = np.fft.rfft(1 - np.cos(th)) / 32
    assert trig_roots(touch)[0].size in (0, 2)   # a double root: nothing, or round-off's pair within 1e-7
    assert np.all(np.abs(np.angle(np.exp(1j * trig_roots(touch)[0]))) < 1e-7)
    short = np.fft.rfft(np.cos(th) - (1 - 1e-6)) / 32   # s > 0 on |theta| < 1.414e-3
    roots = trig_roots(short)[0]
    assert roots.size == 2
    assert np.allclose(np.sort(np.angle(np.exp(1j * roots))), [-math.acos(1 - 1e-6), math.acos(1 - 1e-6)], atol=1e-9)


# ----------------------------------------------------------------------------- exact projection

def _stop_integrals(A, g, k):
    """int_{-alpha}^{alpha} (A cos th - g) cos(k th) dth, alpha = arccos(g / A), by hand."""
    al = math.acos(g / A)
    if k == 0:
        return 2 * (A * math.sin(al) - g * al)
    if k == 1:
        return A * (al + math.sin(al) * math.cos(al)) - 2 * g * math.sin(al)
    return A * (math.sin((k - 1) * al) / (k - 1) + math.sin((k + 1) * al) / (k + 1)) - 2 * g * math.sin(k * al) / k


def test_stop_force_equals_the_hand_integrated_piecewise_linear_case():
    # x = A cos(th - phi): kb max(0, x - g) acts on |th - phi| < alpha; its projections are
    # kb/(2pi) I_0, and kb/pi I_k (cos k phi, sin k phi) with I_k from _stop_integrals
    H, A, g, kb, phi = 5, 0.9, 0.5, 20.0, 0.7
    w = 1.3
    system = harmonic_system(bump_model(c=0.0, F=0.0), H, method="piecewise")
    lay = system.layout
    Q = np.zeros(system.size)
    Q[lay.index(0, 1, "c")], Q[lay.index(0, 1, "s")] = A * math.cos(phi), A * math.sin(phi)
    R = system.residual(Q, w)
    linear = np.zeros(system.size)
    linear[lay.index(0, 1, "c")], linear[lay.index(0, 1, "s")] = (1 - w * w) * A * math.cos(phi), (1 - w * w) * A * math.sin(phi)
    expect = np.zeros(system.size)
    expect[0] = kb / (2 * math.pi) * _stop_integrals(A, g, 0)
    for k in range(1, H + 1):
        Ik = kb / math.pi * _stop_integrals(A, g, k)
        expect[lay.index(0, k, "c")] = Ik * math.cos(k * phi)
        expect[lay.index(0, k, "s")] = Ik * math.sin(k * phi)
    assert np.allclose(R - linear, expect, rtol=0, atol=1e-13)
    # dR_c1/dA at phi = 0 by hand: kb/pi (alpha + sin alpha cos alpha) (the boundary terms vanish)
    Q0 = np.zeros(system.size)
    Q0[lay.index(0, 1, "c")] = A
    J = system.jacobian(Q0, w)[0]
    al = math.acos(g / A)
    i = lay.index(0, 1, "c")
    assert J[i, i] == pytest.approx(1 - w * w + kb / math.pi * (al + math.sin(al) * math.cos(al)), abs=1e-13)


def _bump_force(x, v, t, w, c=0.05, kb=20.0, g=0.5, F=0.1):
    return c * v + x + kb * np.maximum(0.0, x - g) - F * np.cos(w * t)


def test_plain_aft_converges_to_the_exact_projection(rng):
    # the sampled residual differs by the kink between samples: O(M^-2) and falling
    H, w = 7, 1.3
    system = harmonic_system(bump_model(), H, method="piecewise")
    Q = random_state(system, rng)
    R = system.residual(Q, w)
    errors = [np.max(np.abs(plain_aft_residual(Q, w, lambda x, v, t: _bump_force(x, v, t, w), H, M) - R))
              for M in (128, 512, 2048, 8192, 32768)]
    assert errors[-1] < 1e-7 * np.max(np.abs(R))
    assert errors[-1] < errors[0] / 1e3
    assert all(b < a * 1.2 for a, b in zip(errors, errors[1:]))


def test_qvsym_aft_converges_to_the_exact_projection_on_two_dofs(rng):
    # clearance springs on both sides, asymmetric damper and a tyre that leaves the road
    H, w = 4, 2.0
    model = two_dof_model()
    system = harmonic_system(model, H, method="piecewise")
    Q = random_state(system, rng, 0.2, 0.3)
    R = system.residual(Q, w)
    errors = [np.max(np.abs(qvsym.harmonic_system(model, H, method="aft", samples=M).residual(Q, w) - R))
              for M in (256, 4096, 65536)]
    assert errors[-1] < 1e-8 and errors[-1] < errors[0] / 100


@pytest.mark.parametrize("which", ["bump", "jumps", "two-dof"])
def test_jacobians_equal_central_differences_of_the_exact_residual(which, rng):
    # h = 1e-6: truncation ~ h^2 |R'''| and rounding ~ 1e-16 / h; jump terms (boundary terms
    # of the Leibniz rule) are included for the step load and Coulomb friction
    model = {"bump": bump_model(), "jumps": jump_model(), "two-dof": two_dof_model()}[which]
    H, w = 5, 1.1
    system = harmonic_system(model, H, method="piecewise")
    Q = random_state(system, rng, 0.6 if which != "two-dof" else 0.2, 0.2)
    R, J, Jw = system.residual_jacobian(Q, w)
    h = 1e-6
    Jfd = np.column_stack([(system.residual(Q + h * e, w) - system.residual(Q - h * e, w)) / (2 * h)
                           for e in np.eye(system.size)])
    scale = max(1.0, np.max(np.abs(J)))
    assert np.max(np.abs(J - Jfd)) < 1e-7 * scale
    Jw_fd = (system.residual(Q, w + h) - system.residual(Q, w - h)) / (2 * h)
    assert np.max(np.abs(Jw - Jw_fd)) < 1e-7 * scale
    p = system.params
    Jp = system.jacobian_params(Q, w)
    Jp_fd = np.column_stack([(system.residual(Q, w, p + h * e) - system.residual(Q, w, p - h * e)) / (2 * h)
                             for e in np.eye(p.size)])
    assert np.max(np.abs(Jp - Jp_fd)) < 1e-7 * max(1.0, np.max(np.abs(Jp)))
    if which == "jumps":   # the jump terms matter: without them the Jacobian is off by O(1)
        assert system.module.jumps


def test_batched_calls_equal_single_ones(rng):
    system = harmonic_system(bump_model(), 3, method="piecewise")
    Q = np.stack([random_state(system, rng) for _ in range(3)], axis=1)
    w = np.array([0.9, 1.3, 1.7])
    R, J, Jw = system.residual_jacobian(Q, w)
    assert R.shape == (system.size, 3) and J.shape == (system.size, system.size, 3)
    for b in range(3):
        Rb, Jb, _ = system.residual_jacobian(Q[:, b], w[b])
        assert np.array_equal(R[:, b], Rb) and np.array_equal(J[:, :, b], Jb)


# ----------------------------------------------------------------------------- analysis and choice

def test_decomposition_of_the_switching_functions():
    eom = qvsym.derive_equations(two_dof_model())
    sw = switched_force(eom)
    # Max(0, s - g), Min(0, s + g), Max(0, s'), Max(0, F0 + kt (y - zu)): four switches
    assert len(sw.switches) == 4
    assert all(all(c) for c in sw.continuous)         # every switched force here is continuous
    jumps = switched_force(qvsym.derive_equations(jump_model()))
    assert not all(all(c) for c in jumps.continuous)  # a step load and Coulomb friction jump


def test_the_method_picks_itself():
    tanh = qvsym.Model(name="tanh-damper", coordinates=("x",), parameters=(("F", 0.1),),
                       kinetic="x_dot**2/2", potential="x**2/2", forces=(("x", "F*cos(w*t) - tanh(x_dot)"),))
    nested = qvsym.Model(name="nested-stop", coordinates=("x",), parameters=(("F", 0.1),),
                         kinetic="x_dot**2/2", potential="x**2/2",
                         forces=(("x", "F*cos(w*t) - Max(0, Max(0, x) - 1)"),))
    assert choose_method("duffing")[0] == "closed-form"
    assert choose_method(bump_model())[0] == "piecewise"
    method, why = choose_method(tanh)
    assert method == "aft" and "tanh" in why
    assert choose_method(nested)[0] == "aft"
    with pytest.raises(NotSwitched, match="nested"):
        switched_force(qvsym.derive_equations(nested))
    assert harmonic_system(bump_model(), 3).method == "piecewise"
    assert harmonic_system("duffing", 3).method == "closed-form"
    assert harmonic_system(tanh, 3).method == "aft"


@pytest.mark.slow   # compiles three models (about 5 min on a loaded 2-core machine)
def test_compiled_projection_equals_numpy_also_at_rest_and_with_jumps(rng):
    # reference: the numpy projection (companion-matrix roots) for the compiled kernel (root
    # exclusion); at Q = 0 a velocity switch is identically zero and has no instants
    for model, H in ((bump_model(), 5), (jump_model(), 5), (two_dof_model(), 4)):
        system = harmonic_system(model, H)
        assert system.compiled.prepare(), system.compiled.failure
        for Q in (np.zeros(system.size), random_state(system, rng, 0.6, 0.1)):
            for a, b in zip(system.module.residual_jacobian(Q, 1.3, system.params),
                            system.compiled.residual_jacobian(Q, 1.3, system.params)):
                assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, np.max(np.abs(a)))
            assert np.max(np.abs(system.module.jacobian_params(Q, 1.3, system.params)
                                 - system.compiled.jacobian_params(Q, 1.3, system.params))) < 1e-12
