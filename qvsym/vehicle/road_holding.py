"""Road holding and suspension working space from a road response.

- **Dynamic tyre load**: the RMS of the dynamic tyre force over the static wheel load (the
  presets declare this ratio as the outputs ``tire_load_ratio``, ``tire_load_ratio_f``, ...,
  positive in compression). The wheel lifts off where the dynamic load pulls more than the
  static load pushes, ratio < -1: the probability of lift-off is the fraction of the time
  spent there (counted in a simulation), or for a Gaussian response of standard deviation
  sigma about the mean mu, Phi((-1 - mu) / sigma) (the linear estimate).
- **Suspension travel**: its RMS, and the probability of reaching a bump stop at a rattle space
  r (|travel - static travel| >= r): counted, or 2 Phi(-r / sigma) for a Gaussian response.

Phi is the standard normal distribution function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qvsym.errors import InputError

__all__ = ["LIFT_OFF", "gaussian_exceedance", "lift_off_probability", "rattle_probability", "RoadHolding"]

#: tyre load ratio at which the wheel leaves the road (dynamic load = - static load)
LIFT_OFF = -1.0


def _phi(x):
    """Standard normal distribution function, elementwise."""
    from scipy.special import ndtr

    return ndtr(np.asarray(x, dtype=float))


def gaussian_exceedance(sigma, level, mean=0.0, two_sided=False):
    """P(X > level) for X ~ N(mean, sigma^2) (P(|X - mean| > level) if ``two_sided``)."""
    sigma = np.asarray(sigma, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        if two_sided:
            return np.where(sigma > 0, 2 * _phi(-np.asarray(level, dtype=float) / sigma), 0.0)
        return np.where(sigma > 0, _phi((np.asarray(mean, dtype=float) - level) / sigma), 0.0)


def lift_off_probability(ratio, axis=-1):
    """Fraction of samples of a tyre load ratio record below :data:`LIFT_OFF`."""
    return np.mean(np.asarray(ratio, dtype=float) < LIFT_OFF, axis=axis)


def rattle_probability(travel, rattle_space, static=None, axis=-1):
    """Fraction of samples with |travel - static| >= ``rattle_space`` (m); ``static`` is the
    static travel (default the record's mean)."""
    r = float(rattle_space)
    if not (math.isfinite(r) and r > 0):
        raise InputError(f"rattle_space must be a positive distance (m), got {rattle_space!r}")
    x = np.asarray(travel, dtype=float)
    ref = np.mean(x, axis=axis, keepdims=True) if static is None else np.asarray(static, dtype=float)
    return np.mean(np.abs(x - ref) >= r, axis=axis)


@dataclass(frozen=True)
class RoadHolding:
    """Road holding and working space of every member of a road response.

    Attributes
    ----------
    tire_load : dict name -> ndarray (B,)
        RMS of each dynamic tyre load ratio output (dynamic over static load).
    lift_off : dict name -> ndarray (B,)
        Fraction of the time each wheel is off the road (ratio below -1), counted.
    lift_off_gaussian : dict name -> ndarray (B,)
        The Gaussian estimate of the same from the mean and standard deviation.
    travel_rms : dict name -> ndarray (B,)
        RMS of each suspension travel output about its mean (m).
    rattle : dict name -> ndarray (B,)
        Fraction of the time |travel - mean| >= rattle_space, counted (empty without a rattle space).
    rattle_gaussian : dict name -> ndarray (B,)
    rattle_space : float or None
        The rattle space (m).
    """

    tire_load: dict
    lift_off: dict
    lift_off_gaussian: dict
    travel_rms: dict
    rattle: dict
    rattle_gaussian: dict
    rattle_space: float | None = None

    def to_json(self):
        def lists(d):
            return {k: np.asarray(v).tolist() for k, v in d.items()}

        return {"tire_load": lists(self.tire_load), "lift_off": lists(self.lift_off),
                "lift_off_gaussian": lists(self.lift_off_gaussian), "travel_rms": lists(self.travel_rms),
                "rattle": lists(self.rattle), "rattle_gaussian": lists(self.rattle_gaussian),
                "rattle_space": self.rattle_space}

    @classmethod
    def from_records(cls, records, tire_load, travel, rattle_space=None):
        """From window records (name -> array (S, B)) of the tyre load ratio and travel outputs."""
        tl, lo, log, tr, ra, rag = {}, {}, {}, {}, {}, {}
        for name in tire_load:
            x = records[name]
            tl[name] = np.sqrt(np.mean(x ** 2, axis=0))
            lo[name] = lift_off_probability(x, axis=0)
            log[name] = gaussian_exceedance(np.std(x, axis=0), -LIFT_OFF, -np.mean(x, axis=0))
        for name in travel:
            x = records[name]
            sd = np.std(x, axis=0)
            tr[name] = sd
            if rattle_space is not None:
                ra[name] = rattle_probability(x, rattle_space, axis=0)
                rag[name] = gaussian_exceedance(sd, float(rattle_space), two_sided=True)
        return cls(tl, lo, log, tr, ra, rag, None if rattle_space is None else float(rattle_space))
