"""Benchmarks of the running service (real processes on loopback), for ``make bench``."""
