"""Property-based tests of model input: valid models round-trip and project exactly;
invalid ones give one clear qvsym error, never a traceback or a hang."""

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import qvsym
from qvsym.errors import GenerationError, ModelError, QvsymError
from qvsym.model.toml_format import model_from_toml, model_to_toml

COORDS = ["x", "y"]


@st.composite
def polynomial_models(draw):
    n = draw(st.integers(1, 2))
    coords = COORDS[:n]
    params = {"m0": draw(st.floats(0.5, 5.0)), "F": draw(st.floats(0.1, 2.0))}
    kinetic = " + ".join(f"m0*{c}_dot**2/2" for c in coords)
    pot, dis = [], []
    for i, c in enumerate(coords):
        params[f"k{i}"] = draw(st.floats(0.5, 10.0))
        pot.append(f"k{i}*{c}**2/2")
        params[f"c{i}"] = draw(st.floats(0.01, 1.0))
        dis.append(f"c{i}*{c}_dot**2/2")
    for j in range(draw(st.integers(0, 3))):
        exps = [draw(st.integers(0, 3)) for _ in coords]
        if sum(exps) < 2:
            exps[0] += 2
        name = f"a{j}"
        params[name] = draw(st.floats(-3.0, 3.0))
        pot.append(name + "*" + "*".join(f"{c}**{e}" for c, e in zip(coords, exps) if e))
    if draw(st.booleans()):
        params["d"] = draw(st.floats(0.0, 1.0))
        dis.append(f"d*{coords[0]}**2*{coords[0]}_dot**2/2")
    r = draw(st.sampled_from([1, 2]))
    model = qvsym.Model(
        "random-poly", tuple(coords), tuple(params.items()), kinetic=kinetic,
        potential=" + ".join(pot), dissipation=" + ".join(dis),
        forces=((coords[0], f"F*cos({r}*w*t)"),))
    return model


# "generated": the generated numpy functions, i.e. the projection itself; "compiled": the
# system's methods, which run the generated text compiled to machine code (a few seconds of
# LLVM per random model, so the slow twin; the compiled code equals the numpy functions on
# every preset in test_fast_paths.test_compiled_closed_form_equals_the_numpy_module).
@pytest.mark.parametrize("path", ["generated", pytest.param("compiled", marks=pytest.mark.slow)])
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(model=polynomial_models(), seed=st.integers(0, 2**31 - 1))
def test_random_polynomial_models_round_trip_and_closed_form_equals_aft(model, seed, path):
    back = model_from_toml(model_to_toml(model))
    assert back == model and back.params == model.params
    hs = qvsym.harmonic_system(back, 2)
    af = qvsym.harmonic_system(back, 2, method="aft")
    rng = np.random.default_rng(seed)
    Q = rng.normal(size=(hs.size, 3)) * 0.3
    w = rng.uniform(0.3, 3.0, 3)
    for fn in ("residual", "jacobian", "jacobian_params"):
        closed = getattr(hs, fn) if path == "compiled" else (
            lambda Q, w, f=getattr(hs.module, fn): f(Q, w, hs.params))
        a, b = closed(Q, w), getattr(af, fn)(Q, w)
        for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
            assert np.max(np.abs(x - y)) <= 1e-11 * max(np.max(np.abs(y)), 1e-300)


_pieces = st.sampled_from(["x", "x_dot", "k", "t", "w", "kk", "cos(w*t)", "cos(t)", "exp(t)", "x**2",
                           "1.5", "nan", "inf", "sqrt(x)", "foo(x)", "(", ")", "+", "*", "**", "^", "-",
                           "lambda", "__import__('os')", "x.real", "[1]", "'s'", "1e400", "x**70"])


@settings(max_examples=150, deadline=None)
@given(st.lists(_pieces, min_size=1, max_size=6))
def test_random_expressions_never_escape_as_non_qvsym_errors(parts):
    text = " ".join(parts)
    model = qvsym.Model("r", ("x",), (("m", 1.0), ("k", 1.0)), kinetic="m*x_dot**2/2",
                        potential="k*x**2/2", forces=(("x", text),))
    try:
        # the closed form's refusals (the default, "auto", would run sqrt(x) by AFT: nan at x < 0)
        hs = qvsym.harmonic_system(model, 1, method="closed-form")
    except (ModelError, GenerationError) as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    # accepted: then it must evaluate to finite numbers
    assert np.all(np.isfinite(hs.residual(np.zeros(3) + 0.1, 1.0)))


@settings(max_examples=60, deadline=None)
@given(st.binary(min_size=0, max_size=200))
def test_binary_garbage_is_a_model_error(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("garbage") / "g.toml"
    path.write_bytes(data)
    with pytest.raises(ModelError) as exc:
        qvsym.load_model(str(path))
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("toml_text,fragment", [
    ('[model]\nname = "t"\ncoordinates = "x"\n[energy]\nkinetic = 3\n', None),
    ('[model]\nname = 5\ncoordinates = ["x"]\n[energy]\nkinetic = "x_dot**2"\n', "name must be a string"),
    ('[model]\nname = "t"\ncoordinates = [1]\n[energy]\nkinetic = "x_dot**2"\n', "coordinates must be a list"),
    ('[model]\nname = "t"\ncoordinates = ["x"]\n[energy]\nkinetic = ["x_dot"]\n', "expression string"),
    ('[model]\nname = "t"\ncoordinates = ["x"]\nparameters = 3\n[energy]\nkinetic = "x_dot**2"\n', "unknown key"),
    ('[model]\nname = "t"\ncoordinates = ["x"]\n[parameters]\nm = inf\n[energy]\nkinetic = "m*x_dot**2"\n', "finite"),
    ('[model]\nname = "t"\ncoordinates = ["x"]\n[energy]\nkinetic = "x_dot**2"\npotential = "x**100"\n',
     "exponent 100 is too large"),
])
def test_wrong_types_in_toml_fields(tmp_path, toml_text, fragment):
    path = tmp_path / "m.toml"
    path.write_text(toml_text)
    with pytest.raises(QvsymError) as exc:
        qvsym.derive_equations(qvsym.load_model(str(path)))
    if fragment:
        assert fragment in str(exc.value)
    assert "\n" not in str(exc.value)


def test_oversized_generation_is_refused_quickly():
    model = qvsym.Model("big", ("x",), (("m", 1.0), ("k", 1.0), ("F", 1.0)), kinetic="m*x_dot**2/2",
                        potential="k*x**40/40", forces=(("x", "F*cos(w*t)"),))
    with pytest.raises(GenerationError, match="oversized module"):
        qvsym.harmonic_system(model, 20)
    af = qvsym.harmonic_system(model, 20, method="aft")   # the way out the message names
    assert af.module.samples >= 40 * 20


def test_cli_bad_model_file_gives_one_line_and_exit_2(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b"\x00\xff\xfe garbage")
    out = subprocess.run([sys.executable, "-m", "qvsym", "generate", str(path), "--harmonics", "3"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert "not UTF-8" in out.stderr or "TOML" in out.stderr
