"""Time integrators, one module each, all with the same interface."""

from .symplectic_euler import SymplecticEuler

#: ``--integrator`` names.
INTEGRATORS = {"symplectic-euler": SymplecticEuler}

__all__ = ["INTEGRATORS", "SymplecticEuler"]
