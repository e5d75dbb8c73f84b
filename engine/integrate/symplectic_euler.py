"""Symplectic (semi-implicit) Euler, exactly the seed's ``Particle::Update``:

    v += (f / m) dt
    x += v dt          (with the *new* velocity)

First order, and for an undamped spring stable for ω dt < 2 with bounded
energy (``shared/NOTES.md``). Drag is applied between the two lines as its
exact sub-step (:mod:`engine.forces.drag`), so it stays stable for any
|v|·dt.
"""


from dataclasses import dataclass

import taichi as ti

vec3 = ti.math.vec3


@dataclass(frozen=True)
class SymplecticEuler:
    """The default integrator: one force evaluation per step."""

    name: str = "symplectic-euler"
    force_evaluations: int = 1

    def particle_step_func(self, accelerations: list, relaxations: list):
        """Compile a single-particle step.

        Args:
            accelerations: ``accelerate(x, v, m, t) -> vec3`` functions, summed.
            relaxations: ``relax(x, v, m, t, dt) -> vec3`` exact velocity sub-steps
                (drag), applied in order after the kick.

        Returns:
            ``step(x, v, m, t, dt) -> (x, v)``.
        """

        @ti.func
        def step(x: vec3, v: vec3, m: ti.f32, t: ti.f32, dt: ti.f32):
            a = vec3(0.0)
            for accelerate in ti.static(accelerations):
                a += accelerate(x, v, m, t)
            v += a * dt
            for relax in ti.static(relaxations):
                v = relax(x, v, m, t, dt)
            x += v * dt
            return x, v
        return step
