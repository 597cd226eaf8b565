"""Model layer: presets, TOML, equations of motion, bad input."""

import math

import pytest
import sympy as sp

import qvsym
from qvsym.errors import ModelError
from qvsym.model.core import Model
from qvsym.model.eom import derive_equations
from qvsym.model.toml_format import model_from_toml, model_to_toml


def _symbols(eom):
    return eom.symbols.by_name | {q.name: q for q in eom.symbols.qdd}


def _hand_written(name, S):
    """The equations of each preset written out by hand (M q'' + f, as lists)."""
    g = S.get
    cos = sp.cos(g("w") * g("t"))
    if name == "quarter-vehicle":
        x, v, a = g("x"), g("x_dot"), g("x_ddot")
        return [g("m") * a + g("c1") * v + g("c2") * v**2 + g("k1") * x + g("k2") * x**2 + g("k3") * x**3
                - g("me") * g("w") ** 2 * cos]
    if name == "duffing":
        x, v, a = g("x"), g("x_dot"), g("x_ddot")
        return [g("m") * a + g("c") * v + g("k") * x + g("k3") * x**3 - g("F") * cos]
    if name in ("quarter-car-2dof", "quarter-car-2dof-exciter"):
        s = g("zs") - g("zu")
        sd = g("zs_dot") - g("zu_dot")
        Fs = g("cs") * sd + g("cs2") * sd**2 + g("ks") * s + g("ks2") * s**2 + g("ks3") * s**3
        if name == "quarter-car-2dof-exciter":
            return [g("ms") * g("zs_ddot") + Fs - g("me") * g("w") ** 2 * cos,
                    g("mu") * g("zu_ddot") - Fs + g("ct") * g("zu_dot") + g("kt") * g("zu")]
        # road y = Y cos(w t) under the tire: tire force kt (zu - y) + ct (zu' - y')
        y = g("Y") * cos
        yd = -g("Y") * g("w") * sp.sin(g("w") * g("t"))
        return [g("ms") * g("zs_ddot") + Fs,
                g("mu") * g("zu_ddot") - Fs + g("ct") * (g("zu_dot") - yd) + g("kt") * (g("zu") - y)]
    if name == "half-car-4dof":
        a, b, th = g("a"), g("b"), g("th")
        sf = g("z") - a * th - g("zf")
        sr = g("z") + b * th - g("zr")
        sfd = g("z_dot") - a * g("th_dot") - g("zf_dot")
        srd = g("z_dot") + b * g("th_dot") - g("zr_dot")
        Ff = g("ksf") * sf + g("ks3") * sf**3 + g("csf") * sfd + g("cs2") * sfd**2
        Fr = g("ksr") * sr + g("ks3") * sr**3 + g("csr") * srd + g("cs2") * srd**2
        # front road Y cos(w t); the rear wheel meets it (a + b) / V later
        phase = g("w") * g("t") - g("w") * (a + b) / g("V")
        yf, yfd = g("Y") * cos, -g("Y") * g("w") * sp.sin(g("w") * g("t"))
        yr, yrd = g("Y") * sp.cos(phase), -g("Y") * g("w") * sp.sin(phase)
        return [g("mb") * g("z_ddot") + Ff + Fr,
                g("Ib") * g("th_ddot") - a * Ff + b * Fr,
                g("mf") * g("zf_ddot") - Ff + g("ctf") * (g("zf_dot") - yfd) + g("ktf") * (g("zf") - yf),
                g("mr") * g("zr_ddot") - Fr + g("ctr") * (g("zr_dot") - yrd) + g("ktr") * (g("zr") - yr)]
    raise KeyError(name)


def test_preset_equations_match_hand_written(preset):
    eom = derive_equations(preset)
    expected = _hand_written(preset.name, _symbols(eom))
    derived = [e.lhs for e in eom.equations]
    assert len(derived) == len(expected)
    for d, e in zip(derived, expected):
        assert sp.expand(d - e) == 0


def test_preset_docstrings_document_parameters():
    for name, fn in qvsym.PRESETS.items():
        doc = fn.__doc__
        for p in fn().parameter_names:
            assert p in doc, f"{name} docstring does not mention parameter {p}"


def test_toml_and_python_models_give_identical_equations(tmp_path):
    text = """
[model]
name = "duffing-qdamper"
coordinates = ["x"]
[parameters]
m = 1.0
c = 0.05
k = 1.0
k3 = 0.5
d = 0.1
F = 0.3
[energy]
kinetic = "m*x_dot**2/2"
potential = "k*x**2/2 + k3*x**4/4"
dissipation = "c*x_dot**2/2 + d*x**2*x_dot**2/2"
[forces]
x = "F*cos(w*t)"
"""
    path = tmp_path / "m.toml"
    path.write_text(text)
    from_file = qvsym.load_model(str(path))
    in_python = Model("duffing-qdamper", ("x",),
                      (("m", 1.0), ("c", 0.05), ("k", 1.0), ("k3", 0.5), ("d", 0.1), ("F", 0.3)),
                      kinetic="m*x_dot**2/2", potential="k*x**2/2 + k3*x**4/4",
                      dissipation="c*x_dot**2/2 + d*x**2*x_dot**2/2", forces=(("x", "F*cos(w*t)"),))
    assert from_file == in_python
    assert from_file.fingerprint == in_python.fingerprint
    e1, e2 = derive_equations(from_file), derive_equations(in_python)
    assert [str(e) for e in e1.equations] == [str(e) for e in e2.equations]
    x, xd = e1.symbols.q[0], e1.symbols.qd[0]
    d = e1.symbols.params[4]
    # dD/dx_dot of d x^2 x_dot^2 / 2 is d x^2 x_dot
    assert sp.expand(e1.force[0]).coeff(d) == x**2 * xd


def test_toml_round_trip(preset):
    back = model_from_toml(model_to_toml(preset))
    assert back == preset and back.params == preset.params and back.fingerprint == preset.fingerprint


def test_with_params_is_new_immutable_and_keeps_fingerprint():
    m = qvsym.load_model("quarter-vehicle")
    m2 = m.with_params(c1=400.0)
    assert m2.params["c1"] == 400.0 and m.params["c1"] == 250.0
    assert m2 != m and hash(m2) != hash(m) and m2.fingerprint == m.fingerprint
    assert hash(m) == hash(qvsym.load_model("quarter-vehicle"))
    with pytest.raises(Exception):
        m.name = "other"


BAD_TOML = {
    "unknown symbol": ("potential = \"k*x**2/2 + kk*x**4\"", "unknown symbol 'kk'"),
    "syntax": ("potential = \"k*x**2/2 +* x\"", "cannot parse"),
    "non-periodic force": (None, "not periodic"),
    "no kinetic energy": (None, "has no kinetic energy"),
    "nan parameter": (None, "finite"),
    "negative mass": (None, "positive definite"),
    "missing table": (None, "missing table [energy]"),
    "misspelled key": (None, "unknown key 'potental'"),
    "duplicate coordinate": (None, "declared twice"),
    "configuration-dependent mass": (None, "configuration- or time-dependent mass matrix is unsupported"),
}


def _toml(potential='k*x**2/2', kinetic='m*x_dot**2/2', force='F*cos(w*t)', coords='["x"]',
          params='m = 1.0\nk = 1.0\nF = 1.0', energy_extra=''):
    return (f'[model]\nname = "t"\ncoordinates = {coords}\n[parameters]\n{params}\n'
            f'[energy]\nkinetic = "{kinetic}"\npotential = "{potential}"\n{energy_extra}'
            f'[forces]\nx = "{force}"\n')


@pytest.mark.parametrize("text,message", [
    (_toml(potential="k*x**2/2 + kk*x**4"), "unknown symbol 'kk'"),
    (_toml(potential="k*x**2/2 +* x"), "cannot parse"),
    (_toml(force="F*t*cos(w*t)"), "periodic"),
    (_toml(force="F*cos(t)"), "not periodic"),
    (_toml(force="F*exp(t)"), "periodic"),
    (_toml(kinetic="m*x_dot**2/2", coords='["x", "y"]', potential="k*x**2/2 + k*y**2/2"), "'y' has no kinetic energy"),
    (_toml(params="m = nan\nk = 1.0\nF = 1.0"), "finite"),
    (_toml(params="m = -1.0\nk = 1.0\nF = 1.0"), "positive definite"),
    ('[model]\nname = "t"\ncoordinates = ["x"]\n', "missing table [energy]"),
    (_toml().replace("potential", "potental"), "unknown key 'potental'"),
    (_toml(coords='["x", "x"]'), "declared twice"),
    (_toml(kinetic="m*(1 + x**2)*x_dot**2/2"), "configuration- or time-dependent mass matrix is unsupported"),
    (_toml(params='m = "heavy"\nk = 1.0\nF = 1.0'), "is not a number"),
    (_toml(potential="x**100000"), "exponent 100000 is too large"),
    (_toml(potential="__import__('os')"), "unknown function"),
    ("", "is empty"),
    ("\x00\x01garbage", "not valid TOML"),
])
def test_bad_model_files_give_one_clear_line(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as exc:
        derive_equations(qvsym.load_model(str(path)))
    msg = str(exc.value)
    assert message in msg
    assert "\n" not in msg


def test_bad_python_declarations():
    with pytest.raises(ModelError, match="finite"):
        qvsym.load_model("duffing").with_params(c=math.inf)
    with pytest.raises(ModelError, match="unknown parameter 'cc'"):
        qvsym.load_model("duffing").with_params(cc=1.0)
    with pytest.raises(ModelError, match="reserved"):
        Model("t", ("x",), (("w", 1.0),), kinetic="x_dot**2")
    with pytest.raises(ModelError, match="not a coordinate"):
        Model("t", ("x",), (), kinetic="x_dot**2", forces=(("y", "cos(w*t)"),))


def test_unknown_model_name():
    with pytest.raises(ModelError, match="unknown model 'quarter-vehicel'"):
        qvsym.load_model("quarter-vehicel")


# ----------------------------------------------------------------- prescribed inputs and outputs

ROAD_TOML = """
[model]
name = "road-quarter-car"
coordinates = ["zs", "zu"]
[parameters]
ms = 365.0
mu = 40.0
ks = 19960.0
cs = 600.0
kt = 175500.0
Y = 0.01
L = 2.6
V = 20.0
[energy]
kinetic = "ms*zs_dot**2/2 + mu*zu_dot**2/2"
potential = "ks*(zs - zu)**2/2 + kt*(zu - y)**2/2"
dissipation = "cs*(zs_dot - zu_dot)**2/2"
[inputs]
y = "Y*cos(w*t - w*L/V) + Y/4*sin(3*w*t + 1/2)"
[outputs]
travel = "zs - zu"
tire_force = "kt*(y - zu)"
body_acc = "zs_ddot"
jerk_proxy = "zu_ddot*y_dot + y_ddot"
[units]
tire_force = "N"
"""


def test_model_with_inputs_and_outputs_round_trips_through_toml(tmp_path):
    path = tmp_path / "road.toml"
    path.write_text(ROAD_TOML)
    model = qvsym.load_model(str(path))
    assert model.input_names == ("y",) and model.output_names == ("travel", "tire_force", "body_acc", "jerk_proxy")
    back = model_from_toml(model_to_toml(model))
    assert back == model and back.fingerprint == model.fingerprint and back.units == model.units
    in_python = Model("road-quarter-car", ("zs", "zu"), tuple(model.parameters),
                      kinetic=model.kinetic, potential=model.potential, dissipation=model.dissipation,
                      inputs=model.inputs, outputs=model.outputs)
    assert in_python == model and in_python.fingerprint == model.fingerprint
    # inputs and outputs are part of the fingerprint (they change the generated code) ...
    assert Model("road-quarter-car", ("zs", "zu"), tuple(model.parameters), kinetic=model.kinetic,
                 potential=model.potential, dissipation=model.dissipation, inputs=model.inputs).fingerprint \
        != model.fingerprint
    # ... and a model without them keeps the fingerprint it had before they existed (the value
    # recorded in the committed generated/quarter_vehicle_*.py modules; regression)
    assert qvsym.load_model("quarter-vehicle").fingerprint == "9010b27e3b9e8e5f"


def test_inputs_are_known_functions_of_time_in_lagranges_equations(tmp_path):
    path = tmp_path / "road.toml"
    path.write_text(ROAD_TOML)
    eom = derive_equations(qvsym.load_model(str(path)))
    S = _symbols(eom)
    g = S.get
    w, t = g("w"), g("t")
    y = g("Y") * sp.cos(w * t - w * g("L") / g("V")) + g("Y") / 4 * sp.sin(3 * w * t + sp.Rational(1, 2))
    assert eom.mass == sp.diag(g("ms"), g("mu"))            # constant: T does not see the input
    expected = [g("cs") * (g("zs_dot") - g("zu_dot")) + g("ks") * (g("zs") - g("zu")),
                -g("cs") * (g("zs_dot") - g("zu_dot")) - g("ks") * (g("zs") - g("zu")) + g("kt") * (g("zu") - y)]
    assert all(sp.simplify(f - e) == 0 for f, e in zip(eom.force, expected))
    assert sp.simplify(eom.inputs[0] - y) == 0
    travel, tire, acc, proxy = eom.outputs
    assert sp.simplify(tire - g("kt") * (y - g("zu"))) == 0
    # zs_ddot replaced through the first equation of motion: -f_1 / ms
    assert sp.simplify(acc + expected[0] / g("ms")) == 0
    assert sp.simplify(proxy - (-expected[1] / g("mu") * sp.diff(y, t) + sp.diff(y, t, 2))) == 0
    assert not (acc.free_symbols & set(eom.symbols.qdd))


@pytest.mark.parametrize("edit,message", [
    (("y = \"Y*cos(w*t - w*L/V) + Y/4*sin(3*w*t + 1/2)\"", "y = \"Y*t*cos(w*t)\""), "input y"),
    (("y = \"Y*cos(w*t - w*L/V) + Y/4*sin(3*w*t + 1/2)\"", "y = \"Y*cos(t)\""), "is not periodic in w*t"),
    (("y = \"Y*cos(w*t - w*L/V) + Y/4*sin(3*w*t + 1/2)\"", "y = \"Y*zs\""), "prescribed function of time"),
    (("travel = \"zs - zu\"", "travel = \"zs - zq\""), "output travel: unknown symbol 'zq'"),
    (("body_acc = \"zs_ddot\"", "body_acc = \"x_ddot\""), "unknown symbol 'x_ddot'"),
    (("kinetic = \"ms*zs_dot**2/2 + mu*zu_dot**2/2\"", "kinetic = \"ms*zs_dot**2/2 + mu*(zu_dot - y_dot)**2/2\""),
     "kinetic energy uses the input y_dot"),
    (("potential = \"ks*(zs - zu)**2/2 + kt*(zu - y)**2/2\"", "potential = \"ks*(zs - zu)**2/2 + kt*(zu - y_dot)**2/2\""),
     "potential energy uses y_dot"),
    (("[outputs]\n", "[outputs]\nzs = \"zu\"\n"), "clashes with a coordinate"),
    (("[outputs]\n", "[outputs]\ny = \"zu\"\n"), "clashes"),
    (("[inputs]\n", "[inputs]\nzs = \"Y\"\n"), "clashes"),
    (("[outputs]\n", "[outputs]\nbad = 3\n"), None),
    (("[inputs]\n", "[inputs]\nyy = true\n"), "must be an expression string"),
])
def test_bad_inputs_and_outputs_give_one_clear_line(tmp_path, edit, message):
    old, new = edit
    assert old in ROAD_TOML
    path = tmp_path / "bad.toml"
    path.write_text(ROAD_TOML.replace(old, new, 1))
    if message is None:   # a number is a valid (constant) expression
        assert qvsym.load_model(str(path)).outputs[0] == ("bad", "3")
        return
    with pytest.raises(ModelError) as exc:
        derive_equations(qvsym.load_model(str(path)))
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_road_potential_without_an_input_points_to_inputs():
    with pytest.raises(ModelError, match=r"declare a base motion in \[inputs\]"):
        derive_equations(Model("t", ("x",), (("m", 1.0), ("k", 1.0), ("Y", 0.1)), kinetic="m*x_dot**2/2",
                               potential="k*(x - Y*cos(w*t))**2/2"))
