"""Classical fourth-order Runge-Kutta on y = (x, v), y' = (v, a(x, v, t)).

Four force evaluations per step; for an undamped spring stable for
ω dt < 2√2 with slow energy loss (``shared/NOTES.md``). Drag is part of the
right-hand side while it is not stiff (so the method keeps fourth order);
a particle whose drag is stiff at the start of a step has it split off
symmetrically as exact half sub-steps instead.
"""

from dataclasses import dataclass
from typing import ClassVar

import taichi as ti

from engine.sim import fields
from engine.sim.integrate.common import drag_functions, summed_acceleration
from engine.sim.integrate.network_solver import NetworkSolver

vec3 = ti.math.vec3

#: Stage times and weights of the classical scheme.
NODES = (0.0, 0.5, 0.5, 1.0)
WEIGHTS = (1.0 / 6.0, 2.0 / 6.0, 2.0 / 6.0, 1.0 / 6.0)


@ti.data_oriented
class RK4Solver(NetworkSolver):
    """Four stages over the network.

    Scratch per node: the state at the current stage (m, m/s), its slopes
    (m/s, m/s²), their weighted sums, and whether the node's drag is split off.
    """

    node_scratch_floats, node_scratch_ints = 6 * 3, 1

    def __init__(self, stage):
        super().__init__(stage)
        n = stage.node_count
        self.node_stage_x = fields.vector(3, float, n)
        self.node_stage_v = fields.vector(3, float, n)
        self.node_slope_x = fields.vector(3, float, n)
        self.node_slope_v = fields.vector(3, float, n)
        self.node_sum_x = fields.vector(3, float, n)
        self.node_sum_v = fields.vector(3, float, n)
        self.node_split = fields.scalar(ti.i32, n)

    @ti.func
    def _start(self, t: float, dt: float):
        """Stage 1 starts from the substep's state; the sums from zero."""
        st, p = self.stage, self.stage.pool
        for i in range(st.node_count):
            self.node_stage_x[i] = p.position[i]
            self.node_stage_v[i] = p.velocity[i]
            self.node_sum_x[i] = vec3(0.0)
            self.node_sum_v[i] = vec3(0.0)
            self.node_split[i] = st.drag_stiff(i, p.position[i], p.velocity[i], t, dt)

    @ti.func
    def _slopes(self, t: float, dt: float, k: ti.template()):
        """Stage k's slopes at t + NODES[k] dt, added with weight WEIGHTS[k] to the sums
        (nodes driven at the substep's start t follow their pins instead)."""
        st = self.stage
        t_stage = t + NODES[k] * dt
        st.compute_forces(self.node_stage_x, self.node_stage_v, t_stage)
        for i in range(st.node_count):
            if st.alive(i) and not st.driven(i, t):
                xs, vs = self.node_stage_x[i], self.node_stage_v[i]
                a = st.force_on(i, self.node_stage_x, t_stage) / st.node_mass[i]
                if not self.node_split[i]:
                    a += st.drag_explicit(i, xs, vs, t_stage)
                self.node_sum_x[i] += WEIGHTS[k] * vs
                self.node_sum_v[i] += WEIGHTS[k] * a
                self.node_slope_x[i] = vs
                self.node_slope_v[i] = a

    @ti.func
    def _advance_stage(self, t: float, dt: float, k: ti.template()):
        """The state of stage k + 1, at t + NODES[k + 1] dt; pinned nodes at their pins."""
        st, p = self.stage, self.stage.pool
        for i in range(st.node_count):
            if st.alive(i) and not st.driven(i, t):
                self.node_stage_x[i] = p.position[i] + NODES[k + 1] * dt * self.node_slope_x[i]
                self.node_stage_v[i] = p.velocity[i] + NODES[k + 1] * dt * self.node_slope_v[i]
            else:
                self.node_stage_x[i], self.node_stage_v[i] = st.pin_target(i, t + NODES[k + 1] * dt)

    @ti.func
    def _finish(self, t: float, dt: float):
        st, p = self.stage, self.stage.pool
        for i in range(st.node_count):
            if st.alive(i):
                x, v = p.position[i], p.velocity[i]
                if st.driven(i, t):
                    x, v = st.pin_target(i, t + dt)
                else:
                    x += dt * self.node_sum_x[i]
                    v += dt * self.node_sum_v[i]
                    if self.node_split[i]:
                        v = st.drag_relax(i, x, v, t + dt, dt)
                st.finish_node(i, x, v)

    def substep_func(self):
        solver = self

        @ti.func
        def substep(t: float, dt: float):
            solver._start(t, dt)
            for k in ti.static(range(4)):
                solver._slopes(t, dt, k)
                if ti.static(k < 3):
                    solver._advance_stage(t, dt, k)
            solver._finish(t, dt)
        return substep


@dataclass(frozen=True)
class RK4:
    name: str = "rk4"
    order: int = 4
    force_evaluations: int = 4
    stability_limit: float | None = 2.8284271  # 2 sqrt(2)
    #: ``network_solver(stage)``: the solver of a spring-network stage.
    network_solver: ClassVar[type[NetworkSolver]] = RK4Solver

    def particle_step_func(self, accelerations: list, drags: list):
        accelerate = summed_acceleration(accelerations)
        explicit, stiff, relax, _jv = drag_functions(drags)

        @ti.func
        def rhs(x: vec3, v: vec3, m: float, t: float, with_drag: ti.i32) -> vec3:
            a = accelerate(x, v, m, t)
            if with_drag:
                a += explicit(x, v, m, t)
            return a

        @ti.func
        def step(x: vec3, v: vec3, m: float, t: float, dt: float):
            split = stiff(x, v, m, t, dt)
            if split:
                v = relax(x, v, m, t, 0.5 * dt)
            with_drag = 1 - split
            k1x, k1v = v, rhs(x, v, m, t, with_drag)
            k2x, k2v = v + 0.5 * dt * k1v, rhs(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v, m, t + 0.5 * dt, with_drag)
            k3x, k3v = v + 0.5 * dt * k2v, rhs(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v, m, t + 0.5 * dt, with_drag)
            k4x, k4v = v + dt * k3v, rhs(x + dt * k3x, v + dt * k3v, m, t + dt, with_drag)
            x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            if split:
                v = relax(x, v, m, t + dt, 0.5 * dt)
            return x, v
        return step

