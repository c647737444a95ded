"""Fits: least squares, optimisers and model comparison."""
