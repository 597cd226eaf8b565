"""Stage 2, code generation: the exact Fourier-Galerkin projection and the generated modules.

:mod:`~qvsym.codegen.projection` projects the equations of motion onto the harmonic basis in
closed form, :mod:`~qvsym.codegen.second_order` its exact second derivatives;
:mod:`~qvsym.codegen.writer` prints residuals, Jacobians, second derivatives and time-domain
functions as numpy source; :mod:`~qvsym.codegen.loader` finds, checks and loads generated
modules (committed ones in ``generated/``, a user's in the cache) without SymPy.

Imports: :mod:`qvsym.model` and the base modules.
"""
