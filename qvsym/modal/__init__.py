"""Modes: linear modal analysis at the static equilibrium, conservative backbones and damped
nonlinear modes.

:mod:`~qvsym.modal.linear` gives undamped and complex modes (``modes``),
:mod:`~qvsym.modal.autonomous` switches damping and forcing off by parameter values,
:mod:`~qvsym.modal.epmc` writes the extended periodic motion concept (EPMC) problem,
:mod:`~qvsym.modal.nonlinear` continues it into damped nonlinear modes (``nonlinear_mode``)
and :mod:`~qvsym.modal.backbone` traces conservative backbones across internal resonances
(``backbone``).

Imports: the harmonic-balance core :mod:`qvsym.hb` and the stages below it.
"""
