"""Time integrators, one module each, all with the same interface."""

from .backward_euler import BackwardEuler
from .forward_euler import ForwardEuler
from .rk4 import RK4
from .symplectic_euler import SymplecticEuler
from .velocity_verlet import VelocityVerlet

#: ``--integrator`` names, in the order the report lists them.
INTEGRATORS = {
    "forward-euler": ForwardEuler,
    "symplectic-euler": SymplecticEuler,
    "velocity-verlet": VelocityVerlet,
    "rk4": RK4,
    "backward-euler": BackwardEuler,
}

__all__ = ["BackwardEuler", "ForwardEuler", "INTEGRATORS", "RK4", "SymplecticEuler", "VelocityVerlet"]
