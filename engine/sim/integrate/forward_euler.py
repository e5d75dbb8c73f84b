"""Forward (explicit) Euler in its textbook form:

    x_{n+1} = x_n + v_n dt
    v_{n+1} = v_n + a(x_n, v_n) dt

First order, and for an undamped spring never stable: each step multiplies
the energy by 1 + (ω dt)² (``shared/NOTES.md``). It is here as the baseline
the report measures the others against.
"""

from dataclasses import dataclass
from typing import ClassVar

import taichi as ti

from engine.sim.integrate.common import drag_functions, summed_acceleration
from engine.sim.integrate.network_solver import NetworkSolver

vec3 = ti.math.vec3


@ti.data_oriented
class ForwardEulerSolver(NetworkSolver):
    """Every node's position and velocity from the state at the substep's start; no scratch."""

    def substep_func(self):
        stage = self.stage

        @ti.func
        def euler(i: ti.i32, x: vec3, v: vec3, t: float, dt: float):
            a = stage.force_on(i, stage.pool.position, t) / stage.node_mass[i]
            too_stiff = stage.drag_stiff(i, x, v, t, dt)
            if not too_stiff:
                a += stage.drag_explicit(i, x, v, t)
            x_new = x + v * dt
            v_new = v + a * dt
            if too_stiff:
                v_new = stage.drag_relax(i, x, v_new, t, dt)
            return x_new, v_new

        @ti.func
        def substep(t: float, dt: float):
            stage.compute_forces(stage.pool.position, stage.pool.velocity, t)
            stage.update_nodes(t, dt, euler)
        return substep


@dataclass(frozen=True)
class ForwardEuler:
    name: str = "forward-euler"
    order: int = 1
    force_evaluations: int = 1
    stability_limit: float | None = 0.0  # grows at every ω dt > 0 without damping
    #: ``network_solver(stage)``: the solver of a spring-network stage.
    network_solver: ClassVar[type[NetworkSolver]] = ForwardEulerSolver

    def particle_step_func(self, accelerations: list, drags: list):
        accelerate = summed_acceleration(accelerations)
        explicit, stiff, relax, _jv = drag_functions(drags)

        @ti.func
        def step(x: vec3, v: vec3, m: float, t: float, dt: float):
            a = accelerate(x, v, m, t)
            too_stiff = stiff(x, v, m, t, dt)
            if not too_stiff:
                a += explicit(x, v, m, t)
            x_new = x + v * dt
            v_new = v + a * dt
            if too_stiff:
                v_new = relax(x, v_new, m, t, dt)
            return x_new, v_new
        return step
