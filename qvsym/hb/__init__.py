"""Stage 3, harmonic balance: the harmonic system, continuation, stability and bifurcations.

:mod:`~qvsym.hb.system` binds a generated (or AFT) module to parameter values;
:mod:`~qvsym.hb.branch` is the continuation core (problem, predictor, corrector, tangent);
:mod:`~qvsym.hb.continuation` traces branches (``frc``, ``continue_parameter``);
:mod:`~qvsym.hb.detection` locates bifurcations on a branch, :mod:`~qvsym.hb.switching`
switches onto the period-doubled branch, :mod:`~qvsym.hb.stability` gives Floquet multipliers
(Hill, monodromy), and :mod:`~qvsym.hb.curve` is the result. :mod:`~qvsym.hb.loci` continues
fold, period-doubling and Neimark-Sacker points in two parameters (augmented systems of
:mod:`~qvsym.hb.augmented`, traced by :mod:`~qvsym.hb.locus_tracer`).

Imports: :mod:`qvsym.codegen`, :mod:`qvsym.model` and the base modules.
"""
