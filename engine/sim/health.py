"""A scene's health while it runs: non-finite particles, spring stretch, energy.

Non-finite state is caught every substep by the stages themselves, each
through :func:`is_finite_state` (the particle is culled and counted, never
drawn). For spring networks this
monitor also samples, every :data:`EVERY` frames, the largest spring
stretch and the network's energy (kinetic + spring + gravity), and flags a
runaway when the energy exceeds :data:`RUNAWAY` times its start (plus one
joule, so that a network starting at rest can still gain the energy of
falling).
"""

import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

#: Frames between samples: each costs a copy of the nodes to the host.
EVERY = 10
#: Energy, relative to the start, that counts as a blow-up. A symplectic method
#: near its limit ω dt = 2 swings its energy by 1 / (1 − (ω dt / 2)²): 100
#: admits that up to ω dt = 1.99.
RUNAWAY = 100.0


@ti.func
def is_finite_state(x, v):
    """Whether a position ``x`` [m] and a velocity ``v`` [m/s] (vec3 each) hold no NaN and no Inf."""
    return not (ti.math.isnan(x).any() or ti.math.isinf(x).any() or ti.math.isnan(v).any()
                or ti.math.isinf(v).any())


@dataclass
class Health:
    start_energy: float | None = None
    last_energy: float | None = None
    peak_energy: float | None = None
    max_stretch: float = 0.0
    runaway: bool = False

    def sample(self, world) -> None:
        """Take a sample now (only scenes with spring networks have anything to sample)."""
        if world.network_stage is None:
            return
        with np.errstate(all="ignore"):  # a blowing-up state overflows float64 too: that is the finding
            energy = world.network_stage.energy()
            self.max_stretch = max(self.max_stretch, world.max_spring_stretch())
        if not math.isfinite(energy):
            self.runaway = True
            return
        if self.start_energy is None:
            self.start_energy = self.peak_energy = energy
        self.last_energy = energy
        self.peak_energy = max(self.peak_energy, energy)
        if energy > RUNAWAY * abs(self.start_energy) + 1.0:
            self.runaway = True

    def line(self, nonfinite: int) -> str:
        parts = []
        if self.start_energy is not None:
            parts.append(f"network energy {self.start_energy:.4g} J -> {self.last_energy:.4g} J "
                         f"(peak {self.peak_energy:.4g} J{', RUNAWAY' if self.runaway else ''})")
            parts.append(f"max spring stretch {100 * self.max_stretch:.1f} %")
        parts.append(f"{nonfinite} non-finite")
        return "health        " + ", ".join(parts)
