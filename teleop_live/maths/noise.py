"""Sensor noise for the compiled step: normals from a counter-based hash, no stream, no state.

A force sensor's noise at step k, component c is a function of (seed, k, c) alone: the
integer hash of T. Mueller (the 32-bit "hash32", multiplier 0x45d9f3b) mixed three times, two
uniforms from it and the Box-Muller transform. So it draws nothing from the channel's random
stream (whose sequence the paper's recordings fix), it needs no state to checkpoint, and it
is the same in the compiled step and in its interpreted copy (every product stays below
2^63: int64 in numba, exact in Python).
"""

from __future__ import annotations

import math

from numba import njit

from teleop_live.core.jit import JIT

MASK = 0xFFFFFFFF
MUL = 0x45D9F3B


@njit(**JIT)
def hash32(x):
    """T. Mueller's 32-bit integer hash of x in [0, 2^32)."""
    x = (((x >> 16) ^ x) * MUL) & MASK
    x = (((x >> 16) ^ x) * MUL) & MASK
    return (x >> 16) ^ x


@njit(**JIT)
def normal(seed, k, c):
    """A standard normal for (seed, step k, component c), all non-negative ints."""
    x = hash32(k & MASK)
    x = hash32(x ^ (seed & MASK))
    x = hash32(x ^ (c & MASK))
    y = hash32(x ^ 0x5BD1E995)
    u1 = (x + 0.5) / 4294967296.0  # in (0, 1)
    u2 = (y + 0.5) / 4294967296.0
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
