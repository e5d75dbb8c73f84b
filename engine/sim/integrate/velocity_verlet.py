"""Velocity Verlet (kick-drift-kick), second order also with velocity-dependent forces.

    v_½ = v_n + ½ a(x_n, v_n) dt
    x_{n+1} = x_n + v_½ dt
    v_{n+1} = v_½ + ½ a(x_{n+1}, v_{n+1}) dt

For velocity-independent forces this is the symplectic, time-reversible
Verlet scheme (stable for ω dt < 2, energy bounded). Forces that depend on
velocity make the last line implicit; evaluating them at v_½ instead drops
the method to first order (``shared/NOTES.md``). Here a predictor
v* = v_½ + ½ a(x_{n+1}, v_½) dt is used in the final kick, which restores
second order at one extra force evaluation; and quadratic drag on particles
is split off symmetrically (Strang: half an exact drag sub-step before and
after), which is second order and stable for any |v|·dt.
"""

from dataclasses import dataclass
from typing import ClassVar

import taichi as ti

from engine.sim import fields
from engine.sim.integrate.common import drag_functions, summed_acceleration
from engine.sim.integrate.network_solver import NetworkSolver

vec3 = ti.math.vec3


@ti.data_oriented
class VelocityVerletSolver(NetworkSolver):
    """Kick-drift-kick over the network, with the predictor for dampers and air.

    Scratch per node: the drifted position x_{n+1} and v_½ (m, m/s), and
    the predictor v* only where some force depends on velocity.
    """

    node_scratch_floats = 3 * 3  # at most: v* only with velocity-dependent forces

    def __init__(self, stage):
        super().__init__(stage)
        self.predict = stage.velocity_dependent
        self.node_drift_x = fields.vector(3, float, stage.node_count)  # x_{n+1} [m]
        self.node_half_v = fields.vector(3, float, stage.node_count)  # v_½ [m/s]
        if self.predict:
            self.node_predict_v = fields.vector(3, float, stage.node_count)  # v* [m/s]

    def substep_func(self):
        stage, solver = self.stage, self

        @ti.func
        def substep(t: float, dt: float):
            p = stage.pool
            stage.compute_forces(p.position, p.velocity, t)
            for i in range(stage.node_count):
                if stage.alive(i):
                    x, v = p.position[i], p.velocity[i]
                    if stage.driven(i, t):
                        x, v = stage.pin_target(i, t + dt)
                    else:
                        v = stage.drag_relax(i, x, v, t, 0.5 * dt)
                        v += 0.5 * dt * stage.force_on(i, p.position, t) / stage.node_mass[i]
                        x += v * dt
                    solver.node_drift_x[i] = x
                    solver.node_half_v[i] = v
            stage.compute_forces(solver.node_drift_x, solver.node_half_v, t + dt)
            if ti.static(solver.predict):
                for i in range(stage.node_count):
                    v = solver.node_half_v[i]
                    if stage.alive(i) and not stage.driven(i, t):
                        v += 0.5 * dt * stage.force_on(i, solver.node_drift_x, t + dt) / stage.node_mass[i]
                    solver.node_predict_v[i] = v
                stage.compute_forces(solver.node_drift_x, solver.node_predict_v, t + dt)
            for i in range(stage.node_count):
                if stage.alive(i):
                    x, v = solver.node_drift_x[i], solver.node_half_v[i]
                    if not stage.driven(i, t):
                        v += 0.5 * dt * stage.force_on(i, solver.node_drift_x, t + dt) / stage.node_mass[i]
                        v = stage.drag_relax(i, x, v, t + dt, 0.5 * dt)
                    stage.finish_node(i, x, v)
        return substep


@dataclass(frozen=True)
class VelocityVerlet:
    name: str = "velocity-verlet"
    order: int = 2
    force_evaluations: int = 2
    stability_limit: float | None = 2.0
    #: ``network_solver(stage)``: the solver of a spring-network stage.
    network_solver: ClassVar[type[NetworkSolver]] = VelocityVerletSolver

    def particle_step_func(self, accelerations: list, drags: list):
        accelerate = summed_acceleration(accelerations)
        _explicit, _stiff, relax, _jv = drag_functions(drags)

        @ti.func
        def step(x: vec3, v: vec3, m: float, t: float, dt: float):
            v = relax(x, v, m, t, 0.5 * dt)
            v += 0.5 * dt * accelerate(x, v, m, t)
            x += v * dt
            v += 0.5 * dt * accelerate(x, v, m, t + dt)
            v = relax(x, v, m, t + dt, 0.5 * dt)
            return x, v
        return step

