"""The model files of examples/ load, and a short solve of each agrees with a closed form.

README shows examples/road-car-2dof.toml in full (tests/test_readme.py checks the copy);
these tests keep the files themselves working.
"""

from pathlib import Path

import numpy as np
import pytest

import qvsym
from qvsym.errors import GenerationError
from qvsym.hb.response import linear_curve_response

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
FILES = sorted(EXAMPLES.glob("*.toml"))


def test_the_examples_folder_has_the_road_car():
    assert {f.name for f in FILES} >= {"road-car-2dof.toml", "bump-stop-1dof.toml"}


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_every_example_loads_with_units_for_its_outputs(path):
    model = qvsym.load_model(str(path))
    assert model.name == path.stem and model.n_dof >= 1 and model.output_names
    units = dict(model.units)
    missing = [n for n in list(model.parameter_names) + list(model.output_names) if n not in units]
    assert not missing, f"{path.name}: no unit for {missing}"


def test_road_car_natural_frequencies_match_the_two_mass_formula():
    """Reference: the undamped 2-DOF quarter car, ms mu w^4 - (ms (ks + kt) + mu ks) w^2 + ks kt = 0."""
    model = qvsym.load_model(str(EXAMPLES / "road-car-2dof.toml"))
    p = dict(model.params)
    ms, mu, ks, kt = p["ms"], p["mu"], p["ks"], p["kt"]
    w2 = np.sort(np.roots([ms * mu, -(ms * (ks + kt) + mu * ks), ks * kt]).real)
    np.testing.assert_allclose(qvsym.modes(model).omega, np.sqrt(w2), rtol=1e-10)


def test_road_car_short_solve_meets_the_linear_car_at_small_travel():
    """A short frc (H = 3): at 3 rad/s the suspension travel is ~1 mm, where the cubic
    hardening ks3 s^3 is ~1e-3 of ks s, so the nonlinear car is within 1e-2 of the car
    linearized at rest (the exact linear FRF, closed form); the body resonance is near
    w_1 = 7.34 rad/s of the linear modes."""
    model = qvsym.load_model(str(EXAMPLES / "road-car-2dof.toml"))
    curve = qvsym.frc(model, omega=(3.0, 30.0), harmonics=3, stability=False)
    assert curve.status == 0 and curve.omega[0] == pytest.approx(3.0)
    travel = curve.output("travel")
    lin = linear_curve_response(model, "travel", curve.omega[:1])
    assert abs(travel.phasor()[0]) == pytest.approx(abs(lin.phasor()[0]), rel=1e-2)
    peak = curve.omega[int(np.argmax(curve.amplitudes("zs")[:, 1]))]
    assert 7.0 < peak < 9.0   # hardening: at or a little above the linear 7.34 rad/s


def test_bump_stop_needs_aft_and_is_linear_below_the_gap():
    """The stop is Max(y - zs - g, 0): no closed form (refused with a pointer to AFT), and
    while the travel stays inside the gap the stop never acts, so the AFT solution is the
    base-excited oscillator's: travel / y = ms w^2 / (ks - ms w^2 + i cs w) (reference: the
    closed-form linear FRF, written here independently of qvsym)."""
    model = qvsym.load_model(str(EXAMPLES / "bump-stop-1dof.toml"))
    with pytest.raises(GenerationError, match="aft"):
        qvsym.frc(model, omega=(3.0, 4.0), harmonics=3, method="closed-form")
    assert qvsym.harmonic_system(model, 3).method == "piecewise"   # the default projects the stop exactly
    curve = qvsym.frc(model, omega=(3.0, 4.0), harmonics=3, method="aft", stability=False)
    p = dict(model.params)
    w = curve.omega
    exact = p["ms"] * w ** 2 / (p["ks"] - p["ms"] * w ** 2 + 1j * p["cs"] * w) * p["Y"]
    travel = curve.output("travel")
    assert np.max(travel.amplitudes()[:, 1]) < p["g"]   # inside the gap: the claim applies
    np.testing.assert_allclose(travel.amplitudes()[:, 1], np.abs(exact), rtol=1e-8)


def test_linear_car_is_the_same_by_closed_form_and_by_aft():
    """The linearized car drawn beside a curve follows the curve's method (issue 28: it was
    always the closed form); on a polynomial model both methods give the same FRF (AFT with
    its default, exact sample count)."""
    model = qvsym.load_model(str(EXAMPLES / "road-car-2dof.toml"))
    omega = np.linspace(3.0, 90.0, 7)
    closed = linear_curve_response(model, "body_acc", omega, harmonics=3)
    aft = linear_curve_response(model, "body_acc", omega, harmonics=3, method="aft")
    np.testing.assert_allclose(aft.coefficients, closed.coefficients, rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(closed.coefficients)))


def test_full_car_example_is_the_preset_function_written_as_toml():
    # the README's command line file is what qvsym.full_car_7dof() writes, not a stale copy
    text = (EXAMPLES / "full-car-7dof.toml").read_text()
    assert text == qvsym.model_to_toml(qvsym.full_car_7dof())
    assert qvsym.load_model(str(EXAMPLES / "full-car-7dof.toml")).fingerprint == qvsym.full_car_7dof().fingerprint
