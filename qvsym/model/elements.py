"""Suspension elements: one-sided stops, assistant springs, asymmetric and blow-off dampers, a
tyre that can leave the road, written as the energy terms a :class:`~qvsym.model.core.Model` takes.

Each constructor returns an :class:`Element` whose ``potential`` (J) and ``dissipation``
(W/2, the Rayleigh function) are model text built from ``Max`` of polynomial switching
functions, the class the exact piecewise projection (:mod:`qvsym.piecewise`) integrates in
closed form. :func:`with_elements` adds them to a model. Plain text, no SymPy here.

Sign convention, for every element: ``compression`` is an expression in the coordinates and
inputs, in m, that grows when the element is compressed (for a suspension between body
``zs`` and wheel ``zu``, both positive up: ``"zu - zs"``; for a tyre on the road ``y``:
``"y - zu"``); ``velocity`` is its rate in m/s (``"zu_dot - zs_dot"``). Every value
(gap, stiffness, ...) is a number or an expression in the model's parameters, in SI units.
``force`` is the force the element exerts against compression (N), for reports and tests;
the generalised forces on the coordinates follow from the energies by Lagrange's equations.
"""

from __future__ import annotations

from dataclasses import dataclass

from qvsym.errors import ModelError
from qvsym.model.core import Model

__all__ = ["Element", "bump_stop", "rebound_stop", "assistant_spring", "asymmetric_damper",
           "blow_off_damper", "tyre", "with_elements", "element_from_table", "ELEMENT_KINDS"]


@dataclass(frozen=True)
class Element:
    """One suspension element as model text.

    Attributes
    ----------
    kind : str
        Constructor name (``"bump_stop"``, ...), also the ``kind`` of its TOML table.
    settings : tuple of (str, str)
        The constructor's arguments as text, in order (what the TOML table holds).
    potential, dissipation : str
        Energy terms added to the model's V (J) and Rayleigh function D (W/2).
    force : str
        Force against compression (N) as a function of ``compression`` or ``velocity``.
    """

    kind: str
    settings: tuple
    potential: str = "0"
    dissipation: str = "0"
    force: str = "0"


def _text(value, what, kind):
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ModelError(f"{kind}: {what} = {value!r} must be a number or an expression in the parameters")
    text = repr(float(value)) if not isinstance(value, str) else value.strip()
    if not text:
        raise ModelError(f"{kind}: {what} is empty: give a number or an expression in the parameters")
    return text


def _settings(kind, **values):
    """The settings as text; only ``progressive`` may be left out (None)."""
    return tuple((k, _text(v, k, kind)) for k, v in values.items() if v is not None or k != "progressive")


def _one_sided(s, engage, stiffness, progressive):
    """Spring on the overlap Max(0, s - engage): force k d + k3 d^3, energy k d^2/2 + k3 d^4/4."""
    d = f"Max(0, ({s}) - ({engage}))"
    potential = f"({stiffness})*{d}**2/2"
    force = f"({stiffness})*{d}"
    if progressive is not None:
        potential += f" + ({progressive})*{d}**4/4"
        force += f" + ({progressive})*{d}**3"
    return potential, force


def bump_stop(compression, gap, stiffness, progressive=None) -> Element:
    """Bump stop: engages when ``compression`` exceeds ``gap`` (m).

    Force against compression ``kb d + kb3 d**3`` with the overlap ``d = max(0, compression - gap)``;
    ``stiffness`` kb in N/m, optional ``progressive`` kb3 in N/m^3 (a rubber that stiffens).
    """
    st = _settings("bump_stop", compression=compression, gap=gap, stiffness=stiffness, progressive=progressive)
    v = dict(st)
    potential, force = _one_sided(v["compression"], v["gap"], v["stiffness"], v.get("progressive"))
    return Element("bump_stop", st, potential=potential, force=force)


def rebound_stop(compression, gap, stiffness, progressive=None) -> Element:
    """Rebound stop: engages when the extension ``-compression`` exceeds ``gap`` (m).

    Force against compression ``-(kr d + kr3 d**3)`` (it pulls back in extension) with
    ``d = max(0, -compression - gap)``; ``stiffness`` in N/m, ``progressive`` in N/m^3.
    """
    st = _settings("rebound_stop", compression=compression, gap=gap, stiffness=stiffness, progressive=progressive)
    v = dict(st)
    potential, force = _one_sided(f"-({v['compression']})", v["gap"], v["stiffness"],
                                  v.get("progressive"))
    return Element("rebound_stop", st, potential=potential, force=f"-({force})")


def assistant_spring(compression, engage, stiffness) -> Element:
    """Assistant (helper) spring: a second linear spring of ``stiffness`` (N/m) in parallel
    that engages at the travel ``engage`` (m) in compression, giving a piecewise-linear
    suspension (dominant spring below, dominant + assistant above)."""
    st = _settings("assistant_spring", compression=compression, engage=engage, stiffness=stiffness)
    v = dict(st)
    potential, force = _one_sided(v["compression"], v["engage"], v["stiffness"], None)
    return Element("assistant_spring", st, potential=potential, force=force)


def asymmetric_damper(velocity, compression, rebound) -> Element:
    """Damper with coefficient ``compression`` (N s/m) while ``velocity`` > 0 (compressing)
    and ``rebound`` (N s/m) while extending: force ``c(v) v``, kinked at v = 0, continuous."""
    st = _settings("asymmetric_damper", velocity=velocity, compression=compression, rebound=rebound)
    v = dict(st)
    u, cc, cr = v["velocity"], v["compression"], v["rebound"]
    dissipation = f"({cr})*({u})**2/2 + (({cc}) - ({cr}))*Max(0, {u})**2/2"
    force = f"({cr})*({u}) + (({cc}) - ({cr}))*Max(0, {u})"
    return Element("asymmetric_damper", st, dissipation=dissipation, force=force)


def blow_off_damper(velocity, damping, blow_off_velocity, blown_damping) -> Element:
    """Damper with blow-off valves: force ``damping * v`` (N s/m) for |v| below
    ``blow_off_velocity`` (m/s, > 0), and slope ``blown_damping`` (N s/m) beyond it in either
    direction (the valve opens: the force is piecewise linear in velocity, continuous)."""
    st = _settings("blow_off_damper", velocity=velocity, damping=damping, blow_off_velocity=blow_off_velocity,
                   blown_damping=blown_damping)
    v = dict(st)
    u, c, vb, c2 = v["velocity"], v["damping"], v["blow_off_velocity"], v["blown_damping"]
    up, down = f"Max(0, ({u}) - ({vb}))", f"Max(0, -({u}) - ({vb}))"
    dissipation = f"({c})*({u})**2/2 - (({c}) - ({c2}))*({up}**2 + {down}**2)/2"
    force = f"({c})*({u}) - (({c}) - ({c2}))*({up} - {down})"
    return Element("blow_off_damper", st, dissipation=dissipation, force=force)


def tyre(compression, stiffness, static_load) -> Element:
    """Tyre that can leave the road, with the coordinates measured from static equilibrium.

    ``compression`` is the tyre's deflection from its static value (m; ``"y - zu"`` for road
    ``y`` and wheel ``zu``), ``stiffness`` kt (N/m), ``static_load`` the static wheel load (N:
    the weight it carries, ``"(ms + mu)*grav"`` for a quarter car, from the static
    equilibrium). The contact force is ``kt max(0, d0 + compression)`` with the static
    deflection ``d0 = static_load/kt``: it drops to zero when the wheel leaves the road. The
    potential ``kt max(0, d0 + c)**2/2 - kt d0 c`` also carries the weight (gravity) the
    static load balances, so in contact it equals the linear tyre ``kt c**2/2`` up to a
    constant, and off the road the wheel falls under its load.
    """
    st = _settings("tyre", compression=compression, stiffness=stiffness, static_load=static_load)
    v = dict(st)
    c, kt, w = v["compression"], v["stiffness"], v["static_load"]
    d = f"Max(0, ({w})/({kt}) + ({c}))"
    potential = f"({kt})*{d}**2/2 - ({w})*({c})"
    force = f"({kt})*{d}"
    return Element("tyre", st, potential=potential, force=force)


ELEMENT_KINDS = {f.__name__: f for f in (bump_stop, rebound_stop, assistant_spring, asymmetric_damper,
                                         blow_off_damper, tyre)}


def element_from_table(kind, settings: dict, where: str = "element") -> Element:
    """An element from its kind and settings (a TOML ``[elements.<name>]`` table without ``kind``)."""
    if kind not in ELEMENT_KINDS:
        raise ModelError(f"{where}: unknown element kind {kind!r}; expected one of {', '.join(ELEMENT_KINDS)}")
    make = ELEMENT_KINDS[kind]
    names = make.__code__.co_varnames[:make.__code__.co_argcount]
    unknown = [k for k in settings if k not in names]
    if unknown:
        raise ModelError(f"{where}: unknown key {unknown[0]!r} for a {kind}; expected {', '.join(names)}")
    required = names[:len(names) - len(make.__defaults__ or ())]
    missing = [k for k in required if k not in settings]
    if missing:
        raise ModelError(f"{where}: missing key {missing[0]!r} for a {kind}; it needs {', '.join(required)}")
    return make(**settings)


def _join(base, terms):
    terms = [t for t in terms if t != "0"]
    if not terms:
        return base
    return " + ".join(([base] if base.strip() not in ("0", "0.0") else []) + terms)


def with_elements(model: Model, *elements: Element) -> Model:
    """``model`` with the elements' energies added to its potential and dissipation.

    The result is a plain :class:`~qvsym.model.core.Model` (its fingerprint is that of the
    same energies written out by hand).
    """
    for e in elements:
        if not isinstance(e, Element):
            raise ModelError(f"with_elements takes elements (qvsym.bump_stop(...), ...), not {type(e).__name__}")
    return Model(name=model.name, coordinates=model.coordinates, parameters=model.parameters,
                 kinetic=model.kinetic, potential=_join(model.potential, [e.potential for e in elements]),
                 dissipation=_join(model.dissipation, [e.dissipation for e in elements]),
                 forces=model.forces, description=model.description, units=model.units,
                 inputs=model.inputs, outputs=model.outputs)
