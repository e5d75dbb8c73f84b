"""Spring-damper networks: cloth, ropes, soft solids, or any network from arrays."""

from .network import Keyframes, Oscillation, Pin, SpringLayer, SpringNetwork
from .self_collision import SelfCollision
from .topology import cloth_grid, grid_index, rope, soft_lattice

__all__ = ["Keyframes", "Oscillation", "Pin", "SelfCollision", "SpringLayer", "SpringNetwork", "cloth_grid", "grid_index", "rope",
           "soft_lattice"]
