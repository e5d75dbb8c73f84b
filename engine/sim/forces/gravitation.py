"""Newtonian gravitation between particles (seed, "Gravity": f = G m1 m2 / d² along e).

Every pair of bodies (particles of the listed kinds) attracts with

    F_ij = G m_i m_j r_ij / (|r_ij|² + ε²)^{3/2},   r_ij = x_j − x_i,

the Plummer-softened force (Plummer 1911; Aarseth, "Gravitational N-Body
Simulations", 2003, §2.2): ε [m] removes the singularity of close encounters
without changing the force at |r| ≫ ε, as if each body were a Plummer sphere
of scale ε. The pair scalar q = G m_i m_j (|r|² + ε²)^{−3/2} is computed from
|r|² and m_i m_j, both bitwise symmetric in i and j, and r_ji = −r_ij exactly,
so F_ji = −F_ij to the last bit (Newton's third law) and total momentum
changes only by the rounding of each body's sum.

The stage sums the pairs directly, O(N²), or with a Barnes-Hut tree
(:mod:`engine.sim.barnes_hut`), O(N log N), where a distant group of bodies
acts as one softened body of their mass at their centre of mass (the
monopole): pairs inside a leaf still cancel exactly, a body and a distant
group do not, so under the tree total momentum drifts slowly.

The spec lives in ``Scene.gravitation``; :mod:`engine.sim.gravitation` is the stage.
"""

from dataclasses import dataclass

import taichi as ti

from engine import checks
from engine.errors import EmberError

vec3 = ti.math.vec3

#: How the stage sums the forces.
METHODS = ("auto", "direct", "tree")
#: "auto" sums directly below this many living bodies and walks the tree from it on: the
#: measured crossover (disk pairs, θ = 0.5, interleaved in one process on the 2 shared cores:
#: the two tie at 384 bodies, the tree is 1.2x faster at 512, 1.5x at 768, 3x at 2048).
TREE_FROM_BODIES = 512
#: The default opening angle θ: the knee of the measured error against time (README,
#: "Gravitation and force fields"). From 0.3 to 0.5 the time per substep falls by 30 to 40 %
#: for three times the error; from 0.5 to 0.7 by 10 to 30 % for twice the error again.
OPENING_ANGLE = 0.5


@checks.suggest_keywords
@dataclass(frozen=True)
class Gravitation:
    """Mutual attraction of every particle of ``kinds``.

    Attributes:
        kinds: names of the particle kinds that attract each other (and only
            each other); they move in the gravitation stage.
        constant: G [m³/(kg s²)] (SI: 6.674e-11; effects usually pick units
            in which G = 1).
        softening: Plummer ε [m] > 0 keeps close passes finite; 0 is pure
            Newton (coincident bodies then exert no force on each other).
        method: ``"direct"`` sums every pair, O(N²), exactly antisymmetric;
            ``"tree"`` walks a Barnes-Hut octree, O(N log N); ``"auto"``
            sums directly while fewer than ``TREE_FROM_BODIES`` bodies live
            and walks the tree from then on (the measured crossover).
        opening_angle: θ in (0, 1] (dimensionless: a node's size over its
            distance) of the tree: a node acts as one body when its centre of
            mass is farther than size / θ + δ from every body of the group
            asking; smaller is more exact and slower.
    """

    kinds: tuple[str, ...]
    constant: float = 1.0
    softening: float = 0.01
    method: str = "auto"
    opening_angle: float = OPENING_ANGLE

    def __post_init__(self):
        kinds = (self.kinds,) if isinstance(self.kinds, str) else tuple(self.kinds)
        if not kinds:
            raise EmberError("gravitation.kinds must name at least one particle kind")
        if len(set(kinds)) != len(kinds):
            raise EmberError(f"gravitation.kinds names a kind twice: {kinds}")
        object.__setattr__(self, "kinds", kinds)
        if checks.finite("gravitation.constant", self.constant) <= 0.0:
            raise EmberError(f"gravitation.constant must be > 0, got {self.constant:g}")
        checks.non_negative("gravitation.softening", self.softening)
        if self.method not in METHODS:
            raise EmberError(f"gravitation.method must be one of {', '.join(METHODS)}, got {self.method!r}"
                             f"{checks.did_you_mean(str(self.method), METHODS)}")
        theta = checks.finite("gravitation.opening_angle", self.opening_angle)
        if not 0.0 < theta <= 1.0:
            raise EmberError(f"gravitation.opening_angle must be in (0, 1], got {theta:g} "
                             "(above 1 a body may lie inside a node it takes as one body)")

    def uses_tree(self, capacity: int) -> bool:
        """Whether a scene of ``capacity`` slots can ever walk the tree (and so allocates it)."""
        return self.method == "tree" or (self.method == "auto" and capacity >= TREE_FROM_BODIES)

    def tree_for(self, bodies: int) -> bool:
        """Whether a force pass over ``bodies`` living bodies walks the tree."""
        return self.method == "tree" or (self.method == "auto" and bodies >= TREE_FROM_BODIES)


@ti.func
def pair_force_scalar(r2: float, mass_product: float, g: float, eps2: float) -> float:
    """q = G m_i m_j / (|r|² + ε²)^{3/2} [N/m], 0 for coincident unsoftened bodies.

    ``r2`` = |r|² [m²] and ``mass_product`` = m_i m_j [kg²] must be computed
    the same way for (i, j) and (j, i) so that q is bitwise symmetric.
    """
    s2 = r2 + eps2
    q = 0.0
    if s2 > 0.0:
        inv = 1.0 / ti.sqrt(s2)
        q = g * mass_product * (inv * inv * inv)
    return q
