"""hb.frc.solve_at at a parameter vector other than the system's: the Newton solution must be
the one of those parameters (a regression of session 24: the vector went positionally into the
problem's ``parameter`` field and was silently ignored). Reference: the same Newton on the
system rebuilt with those parameters (``with_params``), and the residual at those parameters."""

import numpy as np

from qvsym import harmonic_system
from qvsym.hb.frc import solve_at


def test_solve_at_uses_the_given_params_not_the_systems():
    system = harmonic_system("duffing", 3)
    names = list(system.model.parameter_names)
    params = np.array(system.params, dtype=float)
    params[names.index("F")] *= 2.0                     # twice the force
    omega = 0.5                                         # below resonance: one solution
    guess = np.zeros(system.layout.size)
    guess[system.layout.names.index("x__c1")] = 1.0 / (1.0 - omega**2)   # linear response F / (k - w^2)
    Q_given = solve_at(system, guess, omega, params=params)
    Q_reference = solve_at(system.with_params(F=float(params[names.index("F")])), guess, omega)
    Q_default = solve_at(system, guess, omega)
    assert np.max(np.abs(system.residual(Q_given, omega, params))) < 1e-10
    np.testing.assert_allclose(Q_given, Q_reference, rtol=0, atol=1e-12)
    assert np.max(np.abs(Q_given - Q_default)) > 0.1 * np.max(np.abs(Q_default))
