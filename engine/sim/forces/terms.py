"""Compiled force terms, the interface between force specs and integrators.

An integrator sees two kinds of term:

- :class:`AccelerationTerm`: a(x, v, m, t) [m/s²] that does not depend on v
  (gravity, attractors, force fields), with its position Jacobian ∂a/∂x
  [1/s²] for implicit integration;
- :class:`DragTerm`: quadratic drag, which every integrator may treat
  explicitly while ``rate · dt`` is small and must treat through its exact
  sub-step ``relax`` beyond, so that no |v|·dt can make it unstable.
"""

from dataclasses import dataclass

import taichi as ti

vec3 = ti.math.vec3
mat3 = ti.math.mat3


@ti.func
def zero_jacobian(x: vec3, v: vec3, m: float, t: float) -> mat3:
    return mat3(0.0)


@dataclass
class AccelerationTerm:
    """``accelerate(x, v, m, t) -> vec3`` and ``jacobian_x(x, v, m, t) -> mat3``."""

    name: str
    accelerate: object
    jacobian_x: object = zero_jacobian


@dataclass
class DragTerm:
    """Quadratic drag: explicit, exact and linearised forms of the same force.

    Attributes:
        accelerate(x, v, m, t) -> vec3: −(k/m) |u| u with u = v − wind [m/s²].
        relax(x, v, m, t, dt) -> vec3: the exact sub-step wind + u / (1 + (k/m)|u| dt).
        rate(x, v, m, t) -> f32: (k/m) |u| [1/s]; explicit treatment is safe
            while rate · dt stays well below 1.
        jacobian_v(x, v, m, t) -> mat3: ∂a/∂v = −(k/m)(|u| I + u uᵀ / |u|) [1/s].
    """

    name: str
    accelerate: object
    relax: object
    rate: object
    jacobian_v: object


#: Above this rate · dt, explicit drag is replaced by the exact sub-step.
#: Explicit quadratic drag reverses the velocity at rate · dt = 1 and
#: diverges at 2 (shared/NOTES.md); 0.5 keeps a factor of two in hand.
EXPLICIT_DRAG_LIMIT = 0.5


def flow_term(name: str, field) -> AccelerationTerm:
    """A flow field ``field(x, t) -> vec3`` used as a force: its value is the acceleration [m/s²]."""

    @ti.func
    def accelerate(x: vec3, v: vec3, m: float, t: float) -> vec3:
        return field(x, t)
    return AccelerationTerm(name, accelerate)
