"""The isola example of issue 25: a damping that is small at mid amplitude,

    x'' + (c0 - c2 x^2 + c4 x^4) x' + k x + k3 x^3 = F cos(w t),

with c0 = 0.12, c2 = 0.4, c4 = 0.2, k = 1, k3 = 0.1, F = 0.04. Continuation from the low end
finds one solution near w = 1.05 rad/s, where three coexist: the other two lie on an isola
(a closed loop of periodic solutions, about 1.04 to 1.09 rad/s, amplitudes 1.1 to 1.5) with a
stable part. ``docs/models/isola-damping.toml`` is the same model for the command line.
"""

from __future__ import annotations

from qvsym.model.core import Model

__all__ = ["isola_model", "ISOLA_EXAMPLE"]


def isola_model() -> Model:
    """The model of :data:`ISOLA_EXAMPLE`."""
    return Model(name="isola-damping", coordinates=("x",),
                 parameters=(("m", 1.0), ("c0", 0.12), ("c2", 0.4), ("c4", 0.2), ("k", 1.0), ("k3", 0.1),
                             ("F", 0.04)),
                 kinetic="m*x_dot**2/2", potential="k*x**2/2 + k3*x**4/4",
                 dissipation="(c0 - c2*x**2 + c4*x**4)*x_dot**2/2", forces=(("x", "F*cos(w*t)"),),
                 description="x'' + (c0 - c2 x^2 + c4 x^4) x' + k x + k3 x^3 = F cos(w t): an isola near w = 1.05",
                 units=(("m", "kg"), ("c0", "N s/m"), ("c2", "N s/m^3"), ("c4", "N s/m^5"), ("k", "N/m"),
                        ("k3", "N/m^3"), ("F", "N")))


#: the isola example: the model, the frequency range of its complete response (rad/s), H, and
#: the frequency where three solutions coexist
ISOLA_EXAMPLE = {"model": isola_model, "omega": (0.8, 1.3), "harmonics": 5, "frequency": 1.05}
