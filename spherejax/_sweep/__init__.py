"""Sweeps: the driver, its store, outcomes and the Dask engine."""
