"""What a spring-network stage asks of an integrator: a solver that owns its scratch.

Each integrator's ``network_solver(stage)`` builds one for a
:class:`~engine.sim.springs.stage.NetworkStage`. The solver allocates only the
fields its own scheme needs (symplectic and forward Euler none, velocity
Verlet the drifted state, RK4 the stage state and slope sums, backward Euler
its conjugate-gradient vectors) and hands the stage one substep: a
``@ti.func`` the stage fuses with its own loops into its frame kernels, and
parallel substeps that decide how many launches each takes.
"""

import abc
from typing import ClassVar

import taichi as ti

from engine.sim import fields


@ti.data_oriented
class NetworkSolver(abc.ABC):
    """One integrator's substep over every node of a network stage.

    Args:
        stage: the :class:`~engine.sim.springs.stage.NetworkStage` whose nodes it moves;
            the solver reads the stage's forces, pins and colliders and writes its nodes.
    """

    #: Scratch the solver allocates per node and per spring, in floats of the
    #: precision (4 or 8 bytes) and in 4-byte integers; the memory estimate
    #: (:func:`engine.build.memory.estimate_bytes`) reads them before a build.
    node_scratch_floats: ClassVar[int] = 0
    node_scratch_ints: ClassVar[int] = 0
    spring_scratch_floats: ClassVar[int] = 0

    @classmethod
    def scratch_bytes(cls, nodes: int, springs: int) -> int:
        """Bytes of the solver's scratch for ``nodes`` nodes and ``springs`` springs in the running precision."""
        real = fields.itemsize(float)
        return (cls.node_scratch_floats * real + cls.node_scratch_ints * 4) * nodes \
            + cls.spring_scratch_floats * real * springs

    def __init__(self, stage):
        self.stage = stage

    @abc.abstractmethod
    def substep_func(self):
        """``substep(t [s], dt [s])``: a ``@ti.func`` that moves every node from t to t + dt."""

    def parallel_steps(self, t0: float, dt: float, count: int) -> None:
        """``count`` substeps of ``dt`` [s] from ``t0`` with parallel loops.

        One launch each: the stage's substep kernel, which fuses its own
        loops with :meth:`substep_func`.
        """
        for s in range(count):
            self.stage.substep(t0 + s * dt, dt, int(s == 0))
