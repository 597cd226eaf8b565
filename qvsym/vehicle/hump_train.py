"""A train of identical humps as a periodic input, for harmonic balance.

Humps every L metres passed at speed V are a periodic input of fundamental w = 2 pi V / L
(rad/s). :func:`hump_train_model` returns the model with every road input replaced by the
exact Fourier series of the train (:func:`qvsym.road.obstacles.train_fourier`, cosines about
an obstacle's centre), truncated at K harmonics::

    y_i(t) = a_0 + sum_k a_k cos(k w t - 2 pi k d_i / L)

d_i the wheel's distance behind the front axle (:func:`~qvsym.vehicle.road_model.wheel_layout`):
since the wheelbase delay d_i / V is 2 pi d_i / (w L) at w = 2 pi V / L, its phase k w d_i / V
= 2 pi k d_i / L does not depend on the speed. The coefficients are parameters ``hump_a0`` ..
``hump_aK`` (m), so ``with_params`` rescales or reshapes the train without new code. Every
front door then applies: ``qvsym.frc(train, omega=..., harmonics=H, method="aft")`` is the
steady response against w, that is against the speed V = w L / (2 pi) (:func:`speed_of`);
Newmark, the classifier and the bifurcation diagrams take the same model. H >= K keeps every
harmonic of the input in the ansatz; a half-cosine hump's coefficients fall as 1/k^2, a raised
cosine's as 1/k^3 (choose K from :func:`~qvsym.road.obstacles.train_fourier`).
"""

from __future__ import annotations

import math
from dataclasses import replace

from qvsym.errors import InputError

__all__ = ["hump_train_model", "speed_of", "omega_of"]


def speed_of(omega, spacing):
    """Speed V = w L / (2 pi) (m/s) at which humps every ``spacing`` m give the fundamental ``omega`` (rad/s)."""
    return omega * float(spacing) / (2 * math.pi)


def omega_of(speed, spacing):
    """Fundamental w = 2 pi V / L (rad/s) of humps every ``spacing`` m at ``speed`` (m/s)."""
    return 2 * math.pi * speed / float(spacing)


def hump_train_model(model, height, length, spacing, *, harmonics=12, shape="half-cosine", ramp=None, wheels=None):
    """``model`` with its road inputs replaced by a train of humps (module docstring).

    Parameters
    ----------
    model : Model or str
        A model with road inputs.
    height, length, spacing : float
        Hump height and length (m) and the distance between hump starts (m, >= length).
    harmonics : int
        K, harmonics of the truncated series.
    shape, ramp :
        As for :func:`qvsym.road.obstacles.obstacle_shape`.
    wheels : dict, optional
        input name -> (track, offset m), where the layout is not to be inferred. Both tracks
        see the same train.
    """
    from qvsym.model.catalog import load_model
    from qvsym.road.obstacles import train_fourier
    from qvsym.vehicle.road_model import road_variant, wheel_layout

    model = load_model(model)
    road_variant(model)                       # refuses a model without road inputs
    K = int(harmonics)
    if K < 1 or K > 64:
        raise InputError(f"harmonics must be between 1 and 64, got {harmonics}")
    a = train_fourier(height, length, spacing, K, shape, ramp)
    L = float(spacing)
    names = [f"hump_a{k}" for k in range(K + 1)]
    taken = set(model.parameter_names) | set(model.coordinates)
    clash = [n for n in names if n in taken]
    if clash:
        raise InputError(f"the model already has a name {clash[0]!r}, which the hump train needs: rename it")
    inputs = []
    for w in wheel_layout(model, wheels):
        terms = [names[0]]
        for k in range(1, K + 1):
            phase = 2 * math.pi * k * (w.offset / L % 1.0)
            arg = f"{k}*w*t" if phase == 0 else f"{k}*w*t - {phase!r}"
            terms.append(f"{names[k]}*cos({arg})")
        inputs.append((w.input, " + ".join(terms)))
    params = tuple(model.parameters) + tuple((n, float(v)) for n, v in zip(names, a))
    units = tuple(model.units) + tuple((n, "m") for n in names)
    return replace(model, name=f"{model.name}-humps{K}", parameters=params, inputs=tuple(inputs), units=units,
                   description=f"{model.description}; road: {shape} humps {float(height):g} m x {float(length):g} m "
                               f"every {L:g} m, {K} harmonics")
