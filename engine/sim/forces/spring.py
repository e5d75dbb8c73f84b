"""The spring-damper force between two particles (seed, "Springs", "Dampers").

    e = (r1 − r2) / |r1 − r2|           direction of displacement
    x = |r1 − r2| − l                   scalar displacement from the rest length
    v_close = v1 · e − v2 · e           closing velocity
    f1 = −(k_s x + k_d v_close) e,  f2 = −f1

Equal and opposite, so internal forces conserve momentum. At zero length the
direction is undefined and the force is taken as zero (no NaN).
"""

import taichi as ti

vec3 = ti.math.vec3

#: Below this length [m] a spring has no direction and exerts no force.
MIN_LENGTH = 1e-9


@ti.func
def spring_damper_force(x1: vec3, x2: vec3, v1: vec3, v2: vec3, rest: float, ks: float,
                        kd: float) -> vec3:
    """The force on particle 1 [N]; particle 2 receives its negative."""
    d = x1 - x2
    length = d.norm()
    f = vec3(0.0)
    if length > MIN_LENGTH:
        e = d / length
        f = -(ks * (length - rest) + kd * (v1 - v2).dot(e)) * e
    return f
