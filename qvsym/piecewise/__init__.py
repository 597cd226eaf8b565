"""The exact harmonic-balance projection of switched (piecewise-polynomial) forces: bump and
rebound stops, clearances, assistant springs, asymmetric dampers, tyre lift-off.

:mod:`~qvsym.piecewise.trig_roots` finds the switching instants of a periodic state (real
roots of a finite Fourier series), :mod:`~qvsym.piecewise.projection` integrates each
polynomial piece between them in closed form (``PiecewiseModule``, numpy),
:mod:`~qvsym.piecewise.kernel` is the same projection in numba and
:mod:`~qvsym.piecewise.compiled` binds it to one model's generated kernels with the C entry
points of the compiled closed form. The symbolic decomposition and its generated module are
in :mod:`qvsym.codegen.switched`; :mod:`qvsym.hb.method_choice` picks this method.

Imports: :mod:`qvsym.codegen`, :mod:`qvsym.model` and the base modules (the harmonic layout
is handed in by the caller, so the package sits beside the core, below it).
"""
