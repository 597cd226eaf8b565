"""Vehicle quantities: what a suspension engineer reads off a response.

:mod:`~qvsym.vehicle.comfort` holds the ISO 2631-1 frequency weightings and ride comfort and
road holding along periodic responses (``ride_comfort``).

Imports: the stages up to :mod:`qvsym.sweep` and :mod:`qvsym.modal` (the linearisation at
the static equilibrium).
"""
