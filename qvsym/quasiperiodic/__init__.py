"""Quasi-periodic responses in the frequency domain: two-frequency (hypertime) harmonic
balance, invariant 2-tori born at Neimark-Sacker points, two-tone forced responses
(docs/design.md, section "Quasi-periodic responses")."""
