"""A plain particle system from NumPy arrays, for checking physics.

    system = engine.System(positions, velocities, masses, springs=pairs, stiffness=k,
                           gravity=(0, -9.81, 0), integrator="rk4", dt=1e-3)
    system.advance(1000)
    x, v = system.positions(), system.velocities()    # (n, 3), insertion order

It builds an ordinary scene (one spring network holding every particle) and
drives its network stage directly, so what it measures is what scenes run.

``copies=N`` replicates the system N times in the same fields (each copy its
own particles and springs, the copies never interacting; copy c starts
displaced by c · :data:`COPY_OFFSET` m along x, pins included), so that one
launch does N times the work: the integrator report times the method that
way. Every reading (positions, velocities, energy) is of the first copy,
which starts exactly where asked.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import taichi as ti

from engine.build.world import build
from engine.errors import EmberError
from engine.render.looks import Hidden
from engine.scene.spec import ParticleKind, Scene
from engine.sim.collide import Plane
from engine.sim.forces import Air, Attractor, Drag
from engine.sim.integrate import DEFAULT_INTEGRATOR
from engine.sim.precision import current as current_precision
from engine.sim.precision import numpy_dtype
from engine.sim.springs.network import Pin, SpringNetwork

#: Displacement [m] along x between successive copies' starting states.
COPY_OFFSET = 1e-9


class System:
    """Particles, optional springs and simple forces, stepped by one integrator.

    Args:
        positions, velocities: (n, 3) [m], [m/s].
        masses: (n,) or scalar [kg].
        springs: (m, 2) index pairs; rest_lengths (default: initial
            distances), stiffness [N/m], damping [N·s/m]: (m,) or scalars.
        gravity: (3,) [m/s²].
        drag: ½ ρ c_d a of every particle [kg/m] (quadratic drag), or 0.
        attractors: :class:`engine.sim.forces.Attractor` values.
        planes: :class:`engine.sim.collide.Plane` values.
        pinned: indices of particles held in place.
        integrator: a name from :data:`engine.sim.integrate.INTEGRATORS`.
        dt: the step [s].
        copies: how many independent copies step together (see the module).
        precision: ``"f32"`` or ``"f64"``, the float type the system is
            expected to run in; it is the running program's
            (:func:`engine.init`), so a different one is refused. ``None``:
            whatever runs.
    """

    def __init__(self, positions, velocities=None, masses=1.0, springs=None, rest_lengths=None, stiffness=0.0,
                 damping=0.0, gravity=(0.0, 0.0, 0.0), drag=0.0, attractors=(), planes=(), pinned=(),
                 integrator=DEFAULT_INTEGRATOR, dt=1e-3, copies=1, precision=None):
        if not dt > 0:
            raise EmberError(f"dt must be > 0, got {dt}")
        if precision is not None and precision != current_precision():
            raise EmberError(f"System(precision={precision!r}) needs engine.init(precision={precision!r}) first; "
                             f"Taichi runs {current_precision()}")
        if int(copies) != copies or copies < 1:
            raise EmberError(f"copies must be a positive integer, got {copies}")
        copies = int(copies)
        springs = np.zeros((0, 2), np.int64) if springs is None else np.asarray(springs, np.int64).reshape(-1, 2)
        one = SpringNetwork("body", np.asarray(positions, float), springs, stiffness=stiffness, damping=damping,
                            rest_lengths=rest_lengths, masses=masses, velocities=velocities,
                            pins=(Pin(tuple(pinned)),) if len(pinned) else (), look=Hidden(), name="system")
        n = one.node_count
        network = one
        if copies > 1:
            shift = np.zeros((copies, 1, 3))
            shift[:, 0, 0] = COPY_OFFSET * np.arange(copies)
            ends = (one.springs[None] + n * np.arange(copies)[:, None, None]).reshape(-1, 2)
            held = (np.asarray(pinned, np.int64)[None] + n * np.arange(copies)[:, None]).ravel()
            network = SpringNetwork("body", (one.positions[None] + shift).reshape(-1, 3), ends,
                                    stiffness=np.tile(one.stiffness, copies), damping=np.tile(one.damping, copies),
                                    rest_lengths=np.tile(one.rest_lengths, copies), masses=np.tile(one.masses, copies),
                                    velocities=np.tile(one.velocities, (copies, 1)),
                                    pins=(Pin(tuple(int(i) for i in held)),) if len(pinned) else (), look=Hidden(),
                                    name="system")
        self.one = one
        self.copies = copies
        air = Air(density=1.0)
        kind = ParticleKind("body", look=Hidden(), drag=Drag(coefficient=1.0, area=2.0 * drag) if drag else None)
        self.network = network
        self.stiffness = one.stiffness.copy()  # (m,) N/m of one copy, as the kernels see them
        self.dt = float(dt)
        self.scene = Scene(name="system", description="a plain particle system", kinds=(kind,), emitters=(),
                           networks=(network,), capacity=network.node_count, gravity=gravity, air=air,
                           forces=tuple(attractors), colliders=tuple(planes), fps=1.0 / self.dt, substeps=1)
        self.world = build(self.scene, 8, 8, integrator=integrator)
        self.stage = self.world.network_stage
        self.integrator = self.world.integrator
        self.time = 0.0
        self.steps = 0
        for item in attractors:
            if not isinstance(item, Attractor):
                raise EmberError(f"attractors must be Attractor values, got {item!r}")
        for item in planes:
            if not isinstance(item, Plane):
                raise EmberError(f"planes must be Plane values, got {item!r}")

    def set_stiffness(self, stiffness) -> None:
        """Give every spring a new k_s [N/m] (scalar or (m,)); keeps the compiled kernels."""
        self.stiffness = np.broadcast_to(np.asarray(stiffness, float), self.stiffness.shape).copy()
        every = np.tile(self.stiffness, self.copies)
        padded = np.zeros(self.stage.spring_k.shape, numpy_dtype())
        padded[: len(every)] = every
        self.stage.spring_k.from_numpy(padded)

    def set_start(self, positions=None, velocities=None, masses=None) -> None:
        """A new initial state for every copy (positions (n, 3) [m], velocities (n, 3) [m/s], masses (n,)
        or scalar [kg]; ``None`` keeps one), taken by the next :meth:`reset`; keeps the compiled kernels."""
        changes = {k: v for k, v in (("positions", positions), ("velocities", velocities), ("masses", masses))
                   if v is not None}
        self.one = dataclasses.replace(self.one, **changes)
        shift = np.zeros((self.copies, 1, 3))
        shift[:, 0, 0] = COPY_OFFSET * np.arange(self.copies)
        dtype = numpy_dtype()
        for field, values in ((self.stage.node_home, (self.one.positions[None] + shift).reshape(-1, 3)),
                              (self.stage._node_velocity, np.tile(self.one.velocities, (self.copies, 1))),
                              (self.stage.node_mass, np.tile(self.one.masses, self.copies))):
            padded = np.zeros(field.shape + ((3,) if values.ndim == 2 else ()), dtype)
            padded[: len(values)] = values
            field.from_numpy(padded)
        self.reset()

    def set_springs(self, rest_lengths=None, damping=None) -> None:
        """New rest lengths [m] and damping [N·s/m] (scalar or (m,); ``None`` keeps one) for every copy."""
        changes = {k: v for k, v in (("rest_lengths", rest_lengths), ("damping", damping)) if v is not None}
        self.one = dataclasses.replace(self.one, **changes)
        dtype = numpy_dtype()
        for field, values in ((self.stage.spring_rest, self.one.rest_lengths),
                              (self.stage.spring_kd, self.one.damping)):
            padded = np.zeros(field.shape, dtype)
            padded[: len(values) * self.copies] = np.tile(values, self.copies)
            field.from_numpy(padded)

    def reset(self) -> None:
        """Back to the initial state at t = 0 (no recompilation)."""
        self.world.pool.reset(self.network.node_count)
        self.stage.restore_nodes()
        self.time = 0.0
        self.steps = 0

    def advance(self, steps: int) -> None:
        """Take ``steps`` steps of ``dt`` (small systems: one kernel launch)."""
        self._advance(steps, self.stage.run)

    def advance_in_one_launch(self, steps: int) -> None:
        """As :meth:`advance`, always in one launch on one thread (for timing the method's work)."""
        self._advance(steps, self.stage.run_in_one_launch)

    def _advance(self, steps: int, run) -> None:
        if steps <= 0:
            return
        run(self.time, self.dt, int(steps))
        self.steps += int(steps)
        self.time = self.steps * self.dt

    @property
    def precision(self) -> str:
        """``"f32"`` or ``"f64"``: the float type its state is stepped in."""
        return current_precision()

    def positions(self) -> np.ndarray:
        """(n, 3) float64 positions [m] of the first copy, in insertion order."""
        return self.stage.node_positions()[: self.one.node_count].astype(np.float64)

    def velocities(self) -> np.ndarray:
        """(n, 3) float64 velocities [m/s] of the first copy, in insertion order."""
        return self.world.pool.velocity.to_numpy()[: self.one.node_count].astype(np.float64)

    def all_positions(self) -> np.ndarray:
        """(copies, n, 3) float64 positions [m] of every copy."""
        return self.stage.node_positions().astype(np.float64).reshape(self.copies, self.one.node_count, 3)

    def energy(self) -> float:
        """Kinetic + gravitational + spring + attractor potential energy [J] of the first copy."""
        x, v, m = self.positions(), self.velocities(), self.one.masses
        energy = 0.5 * (m * (v * v).sum(axis=1)).sum()
        energy -= (m * (x @ np.asarray(self.scene.gravity.acceleration))).sum()
        if len(self.one.springs):
            a, b = self.one.springs.T
            stretch = np.linalg.norm(x[a] - x[b], axis=1) - self.one.rest_lengths
            energy += 0.5 * (self.stiffness * stretch**2).sum()
        for attractor in self.scene.forces:
            r = np.linalg.norm(x - np.asarray(attractor.center), axis=1)
            energy -= (attractor.strength * m / np.sqrt(r**2 + attractor.softening**2)).sum()
        return float(energy)

    def angular_momentum(self, about=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Σ m (x − about) × v [kg m²/s]."""
        x, v = self.positions() - np.asarray(about), self.velocities()
        return (self.one.masses[:, None] * np.cross(x, v)).sum(axis=0)

    def sync(self) -> None:
        """Wait for the device (for timing)."""
        ti.sync()
