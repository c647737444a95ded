"""Exact analysis: orbits, roots, quadratures, Routh, Floquet, the rotating trap, Kepler."""
