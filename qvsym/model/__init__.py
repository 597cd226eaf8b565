"""Stage 1, the model: declaration, safe parsing, presets, equations of motion.

A :class:`~qvsym.model.core.Model` holds coordinates, parameter values, energies, a Rayleigh
dissipation function and periodic forces as text. :mod:`~qvsym.model.parse` turns that text
into SymPy without ``eval``; :mod:`~qvsym.model.eom` derives ``M q'' + f(q, q', t) = 0`` by
Lagrange's equations; :mod:`~qvsym.model.elements` writes suspension elements (stops, assistant
springs, asymmetric and blow-off dampers, a lift-off tyre) as energy text. Only :mod:`parse`,
:mod:`eom` and :mod:`nondimensional` import SymPy.

Imports: :mod:`qvsym.errors`, :mod:`qvsym.atomic` only.
"""
