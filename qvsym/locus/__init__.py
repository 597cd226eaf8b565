"""Two-parameter bifurcation loci: fold, period-doubling and Neimark-Sacker points continued
in two parameters, their special points and the stability chart they bound.

:mod:`~qvsym.locus.augmented` writes the minimally augmented systems with exact second
derivatives, :mod:`~qvsym.locus.tracer` continues a locus inside a box and locates its
special points, :mod:`~qvsym.locus.regions` finds the faces the loci cut out of the box,
and :mod:`~qvsym.locus.loci` is the front door (``loci``, ``LociResult``).

Imports: the harmonic-balance core :mod:`qvsym.hb` and the stages below it.
"""
