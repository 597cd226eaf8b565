"""Stage 4, time integration: the Newmark-beta scheme, batched, with a compiled kernel.

Imports: :mod:`qvsym.hb` (the harmonic layout, to express steady states as Fourier
coefficients), :mod:`qvsym.codegen`, :mod:`qvsym.model` and the base modules.
"""
