"""Counter-based random numbers, reproducible whatever the thread count.

Every random draw is a pure function of ``(seed, key, stream)``: the scene's
seed, a per-particle key (its spawn serial, or the serial of the event it was
born in) and a stream number fixed at build time for each attribute and
component. No generator state is shared between threads, so the result does
not depend on scheduling (``ti.random`` does; see ``shared/NOTES.md``).

The mixing function is Chris Wellons' ``lowbias32`` integer hash
(https://nullprogram.com/blog/2018/07/31/), applied three times to fold the
three words together.
"""


import math

import taichi as ti

_INV_2_24 = 1.0 / 16777216.0


@ti.func
def mix32(x: ti.u32) -> ti.u32:
    """lowbias32: a bijective 32-bit hash with low avalanche bias."""
    x ^= x >> ti.u32(16)
    x *= ti.u32(0x7FEB352D)
    x ^= x >> ti.u32(15)
    x *= ti.u32(0x846CA68B)
    x ^= x >> ti.u32(16)
    return x


@ti.func
def hash3(seed: ti.u32, key: ti.u32, stream: ti.u32) -> ti.u32:
    """One 32-bit word from three: ``mix32(mix32(mix32(seed) ^ key) + stream · φ)``.

    Written out rather than calling :func:`mix32` three times: every Taichi
    function call is inlined by the Python front end, and this one sits in
    every random draw, so nesting would multiply the scenes' compile time.
    """
    x = seed
    x ^= x >> ti.u32(16)
    x *= ti.u32(0x7FEB352D)
    x ^= x >> ti.u32(15)
    x *= ti.u32(0x846CA68B)
    x ^= x >> ti.u32(16)
    x ^= key
    x ^= x >> ti.u32(16)
    x *= ti.u32(0x7FEB352D)
    x ^= x >> ti.u32(15)
    x *= ti.u32(0x846CA68B)
    x ^= x >> ti.u32(16)
    x += stream * ti.u32(0x9E3779B9)
    x ^= x >> ti.u32(16)
    x *= ti.u32(0x7FEB352D)
    x ^= x >> ti.u32(15)
    x *= ti.u32(0x846CA68B)
    x ^= x >> ti.u32(16)
    return x


@ti.func
def uniform01(seed: ti.u32, key: ti.u32, stream: ti.u32) -> float:
    """Uniform on [0, 1) with 24 bits of resolution (exact in float32)."""
    return ti.cast(hash3(seed, key, stream) >> ti.u32(8), float) * _INV_2_24


@ti.func
def standard_normal(seed: ti.u32, key: ti.u32, stream: ti.u32) -> float:
    """N(0, 1) by Box-Muller from streams ``stream`` and ``stream + 1``."""
    u1 = 1.0 - uniform01(seed, key, stream)  # (0, 1]: the log stays finite
    u2 = uniform01(seed, key, stream + ti.u32(1))
    return ti.sqrt(-2.0 * ti.log(u1)) * ti.cos(2.0 * math.pi * u2)


class StreamAllocator:
    """Hands out disjoint stream numbers to samplers at build time.

    Each sampler asks for the number of draws it makes per particle; the
    numbers depend only on the order of the scene's declaration, so the same
    scene always draws from the same streams.
    """

    def __init__(self) -> None:
        self._next = 1

    def take(self, count: int) -> int:
        """Reserve ``count`` consecutive streams and return the first."""
        first = self._next
        self._next += count
        return first
