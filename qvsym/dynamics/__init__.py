"""Stage 5, nonlinear-dynamics analysis of simulated motion.

Poincare sections, spectra, Lyapunov exponents, the 0-1 test for chaos, classification of
steady motion, bifurcation diagrams and basins of attraction.

Imports: :mod:`qvsym.time` and the stages below it.
"""
