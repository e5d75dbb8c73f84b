"""Implicit (backward) Euler, one linearised Newton step per substep.

Baraff and Witkin, "Large steps in cloth simulation", SIGGRAPH 1998, eq. 6:

    (M − h ∂f/∂v − h² ∂f/∂x) Δv = h (f₀ + h ∂f/∂x v₀),   v₁ = v₀ + Δv,  x₁ = x₀ + h v₁

For a spring-damper between a and b with e = (x_a − x_b)/L (their eq. for
the stiffness block, with the transverse term clamped at zero under
compression so the matrix stays symmetric positive definite):

    ∂f_a/∂x_a = −k_s [e eᵀ + max(1 − l/L, 0)(I − e eᵀ)],   ∂f_a/∂v_a = −k_d e eᵀ,

and the blocks for b and the off-diagonal ones follow by sign. Drag and
attractors add node-local blocks. The system is solved matrix-free by
Jacobi-preconditioned conjugate gradients on persistent fields, with
dot products summed per block and then in block order, so the result does
not depend on thread scheduling. First order; stable for any step on
springs, with strong artificial damping.
"""

from dataclasses import dataclass
from typing import ClassVar

import taichi as ti

from engine.sim import fields, precision
from engine.sim.integrate.common import drag_functions, summed_acceleration, summed_jacobian_x
from engine.sim.integrate.network_solver import NetworkSolver

vec3 = ti.math.vec3
mat3 = ti.math.mat3

#: CG stops when |r| < tolerance |b|, or after MAX_ITERATIONS: 1e-5 in float32 (about a hundred
#: times its rounding), 1e-12 in float64, so that the solve's residual stays below the method's own
#: error at every step the report sweeps.
TOLERANCES = {"f32": 1e-5, "f64": 1e-12}
MAX_ITERATIONS = 200
#: Nodes per partial sum of a dot product.
DOT_BLOCK = 256
#: Scalars of the solve, indices into ``BackwardEulerSolver.scalars``.
RZ, PQ, ALPHA, BETA, RR, BB, ITERATIONS = range(7)


@ti.data_oriented
class BackwardEulerSolver(NetworkSolver):
    """The persistent fields and loops of the implicit network step."""

    # Two 3 x 3 blocks per spring; per node two blocks and seven vectors
    # (and one float per DOT_BLOCK nodes for the partial sums).
    node_scratch_floats = 2 * 9 + 7 * 3
    spring_scratch_floats = 2 * 9

    def __init__(self, stage):
        super().__init__(stage)
        self.tolerance = TOLERANCES[precision.current()]
        n = stage.node_count
        m = max(stage.spring_count, 1)
        self.spring_dfdx = fields.matrix(3, 3, float, m)  # ∂f_a/∂x_a of each spring
        self.spring_dfdv = fields.matrix(3, 3, float, m)
        self.node_dfdx = fields.matrix(3, 3, float, n)  # node-local blocks (attractors)
        self.node_dfdv = fields.matrix(3, 3, float, n)  # (drag)
        self.diagonal = fields.vector(3, float, n)
        self.rhs = fields.vector(3, float, n)
        self.dv = fields.vector(3, float, n)
        self.r = fields.vector(3, float, n)
        self.z = fields.vector(3, float, n)
        self.p = fields.vector(3, float, n)
        self.q = fields.vector(3, float, n)
        self.blocks = (n + DOT_BLOCK - 1) // DOT_BLOCK
        self.partial = fields.scalar(float, self.blocks)
        self.scalars = fields.scalar(float, 8)
        self.done = fields.scalar(ti.i32, ())

    @ti.func
    def _dot(self, a: ti.template(), b: ti.template(), out: ti.template()):
        """a · b over the nodes into scalars[out], summed per block then in block order."""
        n = self.stage.node_count
        for k in range(self.blocks):
            s = 0.0
            for i in range(k * DOT_BLOCK, ti.min((k + 1) * DOT_BLOCK, n)):
                s += a[i].dot(b[i])
            self.partial[k] = s
        for _ in range(1):
            s = 0.0
            for k in range(self.blocks):
                s += self.partial[k]
            self.scalars[out] = s

    @ti.func
    def _free(self, i: ti.i32, t: float) -> ti.i32:
        return self.stage.alive(i) and not self.stage.driven(i, t)

    @ti.func
    def _coupled(self, i: ti.i32, h: float, vector: ti.template(), with_velocity: ti.i32) -> vec3:
        """Σ over node i's springs of (h ∂f/∂v + h² ∂f/∂x)(u_i − u_j), or h ∂f/∂x (u_i − u_j) alone."""
        st = self.stage
        out = vec3(0.0)
        if ti.static(st.has_springs):
            for k in range(st.node_spring_start[i], st.node_spring_start[i + 1]):
                s = st.node_spring[k]
                j = st.spring_ends[s][0] + st.spring_ends[s][1] - i
                difference = vector[i] - vector[j]
                if with_velocity:
                    out += (h * self.spring_dfdv[s] + h * h * self.spring_dfdx[s]) @ difference
                else:
                    out += self.spring_dfdx[s] @ difference
        return out

    @ti.func
    def _apply(self, i: ti.i32, h: float, vector: ti.template()) -> vec3:
        """(M − h ∂f/∂v − h² ∂f/∂x) applied to ``vector``, row i."""
        st = self.stage
        return (st.node_mass[i] * vector[i] - (h * self.node_dfdv[i] + h * h * self.node_dfdx[i]) @ vector[i]
                - self._coupled(i, h, vector, 1))

    @ti.func
    def prepare(self, t: float, h: float):
        st = self.stage
        p = st.pool
        st.compute_forces(p.position, p.velocity, t)
        if ti.static(st.has_springs):
            for s in range(st.spring_count):
                a, b = st.spring_ends[s][0], st.spring_ends[s][1]
                d = p.position[a] - p.position[b]
                length = d.norm()
                dfdx, dfdv = mat3(0.0), mat3(0.0)
                if length > 1e-9:
                    e = d / length
                    ee = e.outer_product(e)
                    transverse = ti.max(1.0 - st.spring_rest[s] / length, 0.0)
                    dfdx = -st.spring_k[s] * (ee + transverse * (ti.Matrix.identity(float, 3) - ee))
                    dfdv = -st.spring_kd[s] * ee
                self.spring_dfdx[s] = dfdx
                self.spring_dfdv[s] = dfdv
        for i in range(st.node_count):
            m = st.node_mass[i]
            x, v = p.position[i], p.velocity[i]
            self.node_dfdx[i] = m * st.field_jacobian(i, x, v, t)
            self.node_dfdv[i] = m * st.drag_jacobian(i, x, v, t)
        for i in range(st.node_count):
            b = vec3(0.0)
            diag = vec3(1.0)
            if self._free(i, t):
                m = st.node_mass[i]
                x, v = p.position[i], p.velocity[i]
                f0 = st.force_on(i, p.position, t) + m * st.drag_explicit(i, x, v, t)
                b = h * (f0 + h * (self.node_dfdx[i] @ v + self._coupled(i, h, p.velocity, 0)))
                block = m * ti.Matrix.identity(float, 3) - h * self.node_dfdv[i] - h * h * self.node_dfdx[i]
                if ti.static(st.has_springs):
                    for k in range(st.node_spring_start[i], st.node_spring_start[i + 1]):
                        s = st.node_spring[k]
                        block -= h * self.spring_dfdv[s] + h * h * self.spring_dfdx[s]
                diag = vec3(block[0, 0], block[1, 1], block[2, 2])
            self.rhs[i] = b
            self.diagonal[i] = diag
            self.dv[i] = vec3(0.0)
            self.r[i] = b
            self.z[i] = b / diag
            self.p[i] = b / diag
        self._dot(self.r, self.z, RZ)
        self._dot(self.rhs, self.rhs, BB)
        for _ in range(1):
            self.scalars[ITERATIONS] = 0
            self.done[None] = self.scalars[BB] == 0.0

    @ti.func
    def iterate(self, t: float, h: float):
        """One preconditioned CG iteration (a no-op once converged)."""
        st = self.stage
        for i in range(st.node_count):
            q = vec3(0.0)
            if self._free(i, t):
                q = self._apply(i, h, self.p)
            self.q[i] = q
        self._dot(self.p, self.q, PQ)
        for _ in range(1):
            alpha = 0.0
            if self.done[None] == 0 and self.scalars[PQ] > 0.0:
                alpha = self.scalars[RZ] / self.scalars[PQ]
            self.scalars[ALPHA] = alpha
        for i in range(st.node_count):
            self.dv[i] += self.scalars[ALPHA] * self.p[i]
            self.r[i] -= self.scalars[ALPHA] * self.q[i]
            self.z[i] = self.r[i] / self.diagonal[i]
        rz_old = self.scalars[RZ]
        self._dot(self.r, self.z, RZ)
        self._dot(self.r, self.r, RR)
        for _ in range(1):
            beta = 0.0
            if rz_old > 0.0:
                beta = self.scalars[RZ] / rz_old
            self.scalars[BETA] = beta
            if self.done[None] == 0:
                self.scalars[ITERATIONS] += 1
            if self.scalars[RR] <= ti.static(self.tolerance**2) * self.scalars[BB]:
                self.done[None] = 1
        for i in range(st.node_count):
            self.p[i] = self.z[i] + self.scalars[BETA] * self.p[i]

    @ti.func
    def _apply_dv(self, i: ti.i32, x: vec3, v: vec3, t: float, h: float):
        v += self.dv[i]
        return x + h * v, v

    @ti.func
    def finish(self, t: float, h: float):
        self.stage.update_nodes(t, h, self._apply_dv)

    def substep_func(self):
        """The whole step as one function: CG iterates until converged (serial frames)."""
        solver = self

        @ti.func
        def substep(t: float, dt: float):
            solver.prepare(t, dt)
            for _ in range(MAX_ITERATIONS):
                if solver.done[None] == 0:
                    solver.iterate(t, dt)
            solver.finish(t, dt)
        return substep

    @ti.kernel
    def _prepare(self, t: float, dt: float):
        self.prepare(t, dt)

    @ti.kernel
    def _iterate(self, t: float, dt: float):
        self.iterate(t, dt)

    @ti.kernel
    def _finish(self, t: float, dt: float):
        self.finish(t, dt)

    def parallel_steps(self, t0: float, dt: float, count: int) -> None:
        """Substeps with parallel loops: one launch per CG iteration, convergence checked
        every few, between the stage's own launches before and after each substep."""
        for s in range(count):
            t = t0 + s * dt
            self.stage.begin_substep(int(s == 0))
            self._prepare(t, dt)
            for iteration in range(MAX_ITERATIONS):
                self._iterate(t, dt)
                if iteration % 8 == 7 and self.done[None]:
                    break
            self._finish(t, dt)
            self.stage.end_substep(t0 + (s + 1) * dt, dt)

    def iterations(self) -> int:
        """CG iterations the last step took."""
        return int(self.scalars[ITERATIONS])


@dataclass(frozen=True)
class BackwardEuler:
    name: str = "backward-euler"
    order: int = 1
    force_evaluations: int = 1
    stability_limit: float | None = None  # unconditionally stable
    #: ``network_solver(stage)``: the solver of a spring-network stage.
    network_solver: ClassVar[type[NetworkSolver]] = BackwardEulerSolver

    def particle_step_func(self, accelerations: list, drags: list):
        """One linearised implicit step of an independent particle (a 3 × 3 solve)."""
        accelerate = summed_acceleration(accelerations)
        jacobian_x = summed_jacobian_x(accelerations)
        explicit, _stiff, _relax, jacobian_v = drag_functions(drags)

        @ti.func
        def step(x: vec3, v: vec3, m: float, t: float, dt: float):
            a0 = accelerate(x, v, m, t) + explicit(x, v, m, t)
            jx = jacobian_x(x, v, m, t)
            jv = jacobian_v(x, v, m, t)
            system = ti.Matrix.identity(float, 3) - dt * jv - dt * dt * jx
            dv = system.inverse() @ (dt * (a0 + dt * (jx @ v)))
            v += dv
            x += dt * v
            return x, v
        return step
