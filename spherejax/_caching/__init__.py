"""Caches: the process set-up, fingerprints and kept traces."""
