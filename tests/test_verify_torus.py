"""qvsym.verify_torus: Newmark runs started on a torus against the invariant curve, the
rotation number and (optionally) the QR Lyapunov spectrum (the cheap linear two-tone case is
in test_two_tone_model.py)."""

import numpy as np
import pytest

import qvsym
from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as NS
from qvsym.studies.verify_torus import rotation_distance

R2 = np.sqrt(2.0)


def test_rotation_distance_is_modulo_one_and_either_sense():
    assert rotation_distance(0.414, R2) == pytest.approx(R2 - 1.414, abs=1e-12)
    assert rotation_distance(-0.586, R2) == pytest.approx(abs(-0.586 + 1 - (R2 - 1)), abs=1e-12)
    assert rotation_distance(0.25, 0.5) == pytest.approx(0.25)


def test_verify_torus_refuses_a_phase_parameter_model():
    model = qvsym.Model("phase-tone", ("x",), (("m", 1.0), ("k", 1.0), ("c", 0.5), ("phi", 0.0)),
                        "m*x_dot**2/2", "k*x**2/2", "c*x_dot**2/2", forces=(("x", "cos(w*t) + cos(phi)"),))
    branch = qvsym.two_tone_response(model, "phi", R2, omega=(1.3, 1.32), harmonics=(1, 1))
    with pytest.raises(qvsym.InputError, match="frequency_ratios"):
        qvsym.verify_torus(branch)


@pytest.mark.slow
def test_verify_the_exciter_car_torus():
    model = qvsym.load_model(NS["model"]).with_params(**NS["params"])
    curve = qvsym.frc(model, omega=(74.0, 79.0), harmonics=NS["harmonics"])
    lower = [b for b in curve.bifurcations if b.kind == "neimark-sacker"][0]
    branch = qvsym.tori(model, start=lower, omega=(74.0, 78.0), harmonics=(NS["harmonics"], 3))
    check = qvsym.verify_torus(branch, omega=[75.8], periods=3000, skip=1000, lyapunov_periods=16000)
    assert check.passed.all() and not check.forced, check.table()
    assert check.rotation_number[0] == pytest.approx(NS["rotation_number"], abs=1e-4)
    # the example's Benettin run over 65536 periods: lambda_2 = -0.024 1/s
    assert check.exponents[0, 1] == pytest.approx(-0.024, abs=0.008)
