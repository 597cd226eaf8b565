"""Every coexisting steady state: all periodic solutions at a frequency, complete response curves.

Harmonic balance of a model with polynomial forces is a polynomial system in the harmonic
coefficients Q; the closed form of :mod:`qvsym.hb` *is* that system, exactly. This package
uses its structure:

- :mod:`~qvsym.steady_states.polynomial`: the monomial coefficients of R(Q, w) at fixed w,
  recovered from the generated closed form by exact interpolation (no SymPy), evaluated in
  complex arithmetic, homogenized for the tracker;
- :mod:`~qvsym.steady_states.tracker`: a predictor-corrector path tracker in complex
  projective space;
- :mod:`~qvsym.steady_states.homotopy`: the total-degree homotopy with the gamma trick, of the
  system with a tiny top-degree perturbation (all roots finite), Newton on the exact system
  deciding each end (every path accounted for: finite, at infinity, or failed);
- :mod:`~qvsym.steady_states.parameter`: the coefficients as polynomials in w and the parameter
  homotopy from one solve at a complex frequency to every sample frequency;
- :mod:`~qvsym.steady_states.deflation`: Newton with deflation and the deflated multistart,
  the second net and the only net of non-polynomial (AFT) models;
- :mod:`~qvsym.steady_states.states`: :func:`solutions` at one frequency (``solutions_at``
  at many) and its result :class:`SteadyStates` with the evidence of completeness;
- :mod:`~qvsym.steady_states.complete`: :func:`complete_frc`, continuation seeded from every
  solution of a refined frequency sample, isolas included, ``complete_parameter`` the same in
  a model parameter, and the ``frc`` and ``continue_parameter`` front doors with
  ``complete=True``.

Imports :mod:`qvsym.hb` and below (floor {hb}); the package is not named ``solutions``
because ``qvsym.solutions`` is the function.
"""
