"""Saving and loading models, fits and sweep configurations as data (JSON and arrays)."""
