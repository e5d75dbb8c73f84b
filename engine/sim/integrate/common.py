"""Pieces every particle integrator shares: summing terms, and the drag policy.

Drag policy (all integrators): while the drag's rate · dt is below
:data:`~engine.sim.forces.terms.EXPLICIT_DRAG_LIMIT` it is part of the
integrator's own right-hand side, so the method keeps its order; beyond,
it is split off and applied as its exact sub-step, which never reverses a
velocity, so no |v|·dt can make drag unstable.
"""

import taichi as ti

from engine.sim.forces.terms import EXPLICIT_DRAG_LIMIT

vec3 = ti.math.vec3
mat3 = ti.math.mat3


def summed_acceleration(terms):
    """``a(x, v, m, t)``: the sum of the terms' accelerations [m/s²]."""

    @ti.func
    def accelerate(x: vec3, v: vec3, m: float, t: float) -> vec3:
        a = vec3(0.0)
        for term in ti.static(terms):
            a += term.accelerate(x, v, m, t)
        return a
    return accelerate


def summed_jacobian_x(terms):
    @ti.func
    def jacobian(x: vec3, v: vec3, m: float, t: float) -> mat3:
        j = mat3(0.0)
        for term in ti.static(terms):
            j += term.jacobian_x(x, v, m, t)
        return j
    return jacobian


def drag_functions(drags):
    """``(explicit(x, v, m, t) -> vec3, stiff(x, v, m, t, dt) -> i32, relax(x, v, m, t, dt) -> vec3,
    jacobian_v(x, v, m, t) -> mat3)`` over every drag term."""

    @ti.func
    def explicit(x: vec3, v: vec3, m: float, t: float) -> vec3:
        a = vec3(0.0)
        for d in ti.static(drags):
            a += d.accelerate(x, v, m, t)
        return a

    @ti.func
    def stiff(x: vec3, v: vec3, m: float, t: float, dt: float) -> ti.i32:
        rate = 0.0
        for d in ti.static(drags):
            rate += d.rate(x, v, m, t)
        return rate * dt > EXPLICIT_DRAG_LIMIT

    @ti.func
    def relax(x: vec3, v: vec3, m: float, t: float, dt: float) -> vec3:
        for d in ti.static(drags):
            v = d.relax(x, v, m, t, dt)
        return v

    @ti.func
    def jacobian_v(x: vec3, v: vec3, m: float, t: float) -> mat3:
        j = mat3(0.0)
        for d in ti.static(drags):
            j += d.jacobian_v(x, v, m, t)
        return j

    return explicit, stiff, relax, jacobian_v
