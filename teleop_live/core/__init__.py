"""The base layer: errors, parameters declared once, numba's options, the package's resources,
flat-array block layouts and random streams, a rate limiter and a wall-clock pacer. Imports
nothing of the package above it."""
