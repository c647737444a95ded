"""Surfaces: profiles z = f(rho), height fields z = f(x, y), grids and moving surfaces."""
