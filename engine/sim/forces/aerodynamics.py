"""Aerodynamic force on a triangle (seed, "Cloth Simulation" and "Aerodynamic Drag").

With v the triangle's velocity relative to the air (the mean of its three
vertices' velocities minus the wind), n its unit normal and a0 its area, the
exposed area is a = a0 (v̂ · n) and

    f = −½ ρ |v|² c_d a n,

shared equally by the three vertices. The sign of v̂ · n makes the force
oppose the motion through the surface whichever side faces the wind.
"""

import taichi as ti

vec3 = ti.math.vec3


@ti.func
def triangle_air_force(x1: vec3, x2: vec3, x3: vec3, v_rel: vec3, density: float, cd: float) -> vec3:
    """The whole triangle's aerodynamic force [N] (give each vertex a third)."""
    normal_scaled = (x2 - x1).cross(x3 - x1)  # |.| = 2 a0
    twice_area = normal_scaled.norm()
    speed = v_rel.norm()
    f = vec3(0.0)
    if twice_area > 0.0 and speed > 0.0:
        n = normal_scaled / twice_area
        exposed = 0.5 * twice_area * v_rel.dot(n) / speed
        f = -0.5 * density * speed * speed * cd * exposed * n
    return f
