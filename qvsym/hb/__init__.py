"""Stage 3, the harmonic-balance core: the harmonic system, continuation, stability and
bifurcations of periodic solutions.

:mod:`~qvsym.hb.system` binds a generated (or AFT) module to parameter values;
:mod:`~qvsym.hb.branch` is the continuation core (problem, predictor, corrector, tangent);
:mod:`~qvsym.hb.trace` is the state and step of one trace, :mod:`~qvsym.hb.continuation` its
loop (``continue_branch``), :mod:`~qvsym.hb.lanes` the same loop on the compiled core
(:mod:`~qvsym.hb.kernel`), and :mod:`~qvsym.hb.frc` the front doors (``frc``, ``frc_many``,
``continue_parameter``); :mod:`~qvsym.hb.detection` locates bifurcations on a branch,
:mod:`~qvsym.hb.switching` switches onto the period-doubled branch,
:mod:`~qvsym.hb.stability` gives Floquet multipliers (Hill, monodromy; exponents followed
along a branch by :mod:`~qvsym.hb.exponent_tracking`), :mod:`~qvsym.hb.curve` is the result,
and :mod:`~qvsym.hb.outputs` and :mod:`~qvsym.hb.response` the response quantities (outputs,
transmissibility) of any periodic result.

The capabilities built on this core live in packages of their own: two-parameter loci
(:mod:`qvsym.locus`), modes and backbones (:mod:`qvsym.modal`), vehicle quantities
(:mod:`qvsym.vehicle`).

Imports: :mod:`qvsym.codegen`, :mod:`qvsym.model` and the base modules.
"""
