"""The numba options every compiled function of the package uses."""

JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
"""On-disk cache (compiled once per install), no GIL (the live loop's thread runs beside
Zenoh's), numpy's error model (x / 0 gives inf, as the numpy reference does)."""
