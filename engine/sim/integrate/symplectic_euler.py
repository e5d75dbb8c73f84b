"""Symplectic (semi-implicit) Euler, exactly the seed's ``Particle::Update``:

    v += (f / m) dt
    x += v dt          (with the *new* velocity)

First order; for an undamped spring stable for ω dt < 2 with bounded energy
(``shared/NOTES.md``). Drag is applied between the two lines as its exact
sub-step (Lie splitting), which keeps the method first order and makes drag
stable for any |v|·dt.
"""

from dataclasses import dataclass
from typing import ClassVar

import taichi as ti

from engine.sim.integrate.common import drag_functions, summed_acceleration
from engine.sim.integrate.network_solver import NetworkSolver

vec3 = ti.math.vec3


@ti.data_oriented
class SymplecticEulerSolver(NetworkSolver):
    """Kick then drift every node, from the forces of the substep's start; no scratch."""

    def substep_func(self):
        stage = self.stage

        @ti.func
        def kick_drift(i: ti.i32, x: vec3, v: vec3, t: float, dt: float):
            v += stage.force_on(i, stage.pool.position, t) / stage.node_mass[i] * dt
            v = stage.drag_relax(i, x, v, t, dt)
            return x + v * dt, v

        @ti.func
        def substep(t: float, dt: float):
            stage.compute_forces(stage.pool.position, stage.pool.velocity, t)
            stage.update_nodes(t, dt, kick_drift)
        return substep


@dataclass(frozen=True)
class SymplecticEuler:
    """The default integrator: one force evaluation per step."""

    name: str = "symplectic-euler"
    order: int = 1
    force_evaluations: int = 1
    #: ω dt bound of an undamped spring (None: unconditionally stable).
    stability_limit: float | None = 2.0
    #: ``network_solver(stage)``: the solver of a spring-network stage.
    network_solver: ClassVar[type[NetworkSolver]] = SymplecticEulerSolver

    def particle_step_func(self, accelerations: list, drags: list):
        """``step(x, v, m, t, dt) -> (x, v)`` for one independent particle."""
        accelerate = summed_acceleration(accelerations)
        _explicit, _stiff, relax, _jv = drag_functions(drags)

        @ti.func
        def step(x: vec3, v: vec3, m: float, t: float, dt: float):
            v += accelerate(x, v, m, t) * dt
            v = relax(x, v, m, t, dt)
            x += v * dt
            return x, v
        return step
