"""Curl-noise turbulence: a divergence-free, animated, deterministic flow.

Bridson, Houriham and Nordenstam, "Curl-noise for procedural fluid flow",
SIGGRAPH 2007: the curl of a smooth vector potential ψ has zero divergence,
∇·(∇×ψ) = 0, so particles advected by it neither bunch up nor thin out, as in
an incompressible fluid. Here ψ is a sum of travelling plane waves,

    ψ(x, t) = Σ_k a_k sin(k·x + ω_k t + φ_k),
    u = ∇×ψ = Σ_k (k × a_k) cos(k·x + ω_k t + φ_k),

whose curl is exact and analytic: every term of u is perpendicular to its
wave vector k, so the divergence Σ_k −(k·(k × a_k)) sin(...) is zero
term by term. Three octaves (wavelengths ``scale``, ``scale``/2,
``scale``/4, amplitudes 1, 1/2, 1/4) of random directions give a
turbulent look; amplitudes are normalised so that the root-mean-square of
one component of u over space is ``strength`` / √3, i.e. ⟨|u|²⟩ = strength².
The pattern evolves with ω_k = ``speed`` |k| (each wave moves at ``speed``).
Wave vectors, amplitudes and phases come from ``engine.sim.rng``'s hash of
``seed``, so the field is the same in every run and on every thread.

As air (:class:`engine.Air` flows) its value is a velocity [m/s]; in
``Scene.forces`` an acceleration [m/s²]. Jacobian taken as zero.
"""

import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine import checks
from engine.sim.forces.terms import AccelerationTerm, flow_term

vec3 = ti.math.vec3

#: Plane waves per octave, and octaves (wavelength halves each octave).
WAVES_PER_OCTAVE = 4
OCTAVES = 3


def _mix32(x: int) -> int:
    """engine.sim.rng's lowbias32 in Python (Wellons, nullprogram.com/blog/2018/07/31)."""
    x &= 0xFFFFFFFF
    x ^= x >> 16
    x = (x * 0x7FEB352D) & 0xFFFFFFFF
    x ^= x >> 15
    x = (x * 0x846CA68B) & 0xFFFFFFFF
    return x ^ (x >> 16)


def _hash_uniform(seed: int, stream: int) -> float:
    """Uniform in [0, 1) from engine.sim.rng's hash3(seed, key = 0, stream), evaluated at build time."""
    x = _mix32((_mix32(_mix32(seed)) + stream * 0x9E3779B9) & 0xFFFFFFFF)
    return (x >> 8) / float(1 << 24)


def wave_table(scale: float, strength: float, speed: float, seed: int):
    """(wave vectors k [1/m], curl amplitudes k × a [m/s], ω [1/s], phases [rad]) as float64 arrays."""
    draws = iter(_hash_uniform(seed, key) for key in range(10 * WAVES_PER_OCTAVE * OCTAVES))
    ks, cs, omegas, phases = [], [], [], []
    for octave in range(OCTAVES):
        wavenumber = 2.0 * math.pi / (scale / 2 ** octave)
        for _ in range(WAVES_PER_OCTAVE):
            z, phi = 2.0 * next(draws) - 1.0, 2.0 * math.pi * next(draws)  # uniform direction on the sphere
            k_hat = np.array([math.sqrt(1 - z * z) * math.cos(phi), math.sqrt(1 - z * z) * math.sin(phi), z])
            k = k_hat * wavenumber * (0.8 + 0.4 * next(draws))
            a = np.array([next(draws), next(draws), next(draws)]) * 2.0 - 1.0
            c = np.cross(k, a)
            c *= 0.5 ** octave / max(np.linalg.norm(c), 1e-12)
            ks.append(k)
            cs.append(c)
            sign = 1.0 if next(draws) < 0.5 else -1.0
            omegas.append(sign * speed * np.linalg.norm(k))
            phases.append(2.0 * math.pi * next(draws))
    cs = np.array(cs)
    # ⟨cos²⟩ = 1/2 over space, the waves are uncorrelated: ⟨|u|²⟩ = Σ |c|² / 2.
    cs *= strength / math.sqrt(0.5 * (cs * cs).sum())
    return np.array(ks), cs, np.array(omegas), np.array(phases)


@checks.suggest_keywords
@dataclass(frozen=True)
class CurlNoise:
    """Turbulence: the curl of travelling plane waves (Bridson et al. 2007).

    Attributes:
        scale: the largest eddies' wavelength [m].
        strength: root-mean-square magnitude of the field [m/s as air, m/s² as a force].
        speed: how fast the pattern changes [m/s]: each wave travels at this speed.
        seed: picks the wave directions and phases.
        name: shown in the stage list.
    """

    scale: float = 1.0
    strength: float = 1.0
    speed: float = 0.5
    seed: int = 0
    name: str = "curl noise"

    def __post_init__(self):
        checks.positive("curl_noise.scale", self.scale)
        checks.non_negative("curl_noise.strength", self.strength)
        checks.non_negative("curl_noise.speed", self.speed)
        checks.count("curl_noise.seed", self.seed, maximum=checks.MAX_SEED)

    def waves(self):
        """See :func:`wave_table`."""
        return wave_table(self.scale, self.strength, self.speed, self.seed)

    def velocity_numpy(self, x: np.ndarray, t: float = 0.0) -> np.ndarray:
        """(n, 3) float64 field values at (n, 3) positions x [m], time t [s], in NumPy."""
        ks, cs, omegas, phases = self.waves()
        arg = np.asarray(x, np.float64) @ ks.T + omegas * t + phases  # (n, waves)
        return np.cos(arg) @ cs

    def field_func(self):
        """``field(x, t) -> vec3``: the turbulence at position x [m], time t [s]."""
        ks, cs, omegas, phases = self.waves()
        waves = [(tuple(map(float, k)), tuple(map(float, c)), float(w), float(p))
                 for k, c, w, p in zip(ks, cs, omegas, phases)]

        @ti.func
        def field(x: vec3, t: float) -> vec3:
            u = vec3(0.0)
            for k, c, omega, phase in ti.static(waves):
                u += vec3(c) * ti.cos(x.dot(vec3(k)) + omega * t + phase)
            return u
        return field

    def term(self) -> AccelerationTerm:
        """The turbulence as a force field: acceleration = the field's value [m/s²]."""
        return flow_term(self.name, self.field_func())
