"""Figures of every result, apart from the solvers.

Plot functions take a result object and an optional matplotlib ``Axes`` and draw on the
current backend (they never switch it); result classes call them lazily from their
``plot`` methods, so no solver module imports matplotlib.

Imports: :mod:`qvsym.errors` and :mod:`qvsym.atomic` only; everything else arrives as an argument.
"""
