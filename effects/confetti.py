"""Confetti: two cannons fire bundles of paper that burst into tumbling pieces, flutter down in a gusty breeze and
settle on the floor."""

import math

from engine import (
    Air,
    Burst,
    Camera,
    Checker,
    Choice,
    Directional,
    Disk,
    Drag,
    Emitter,
    Floor,
    Hidden,
    InCone,
    KillBox,
    Light,
    Mesh,
    OnSphere,
    ParticleKind,
    Plane,
    Scene,
    Spawn,
    Uniform,
)

#: Linear RGB of the paper colours: red, gold, blue, green, pink.
PALETTE = ((0.85, 0.05, 0.08), (1.0, 0.62, 0.04), (0.08, 0.25, 0.95), (0.08, 0.7, 0.25), (0.95, 0.28, 0.6))
#: A piece is a 7 cm x 4.2 cm card of 80 g/m² paper: half edge [m], aspect, mass [kg].
HALF_EDGE, ASPECT = 0.035, 0.6
AREA = 4.0 * HALF_EDGE**2 * ASPECT
PIECE_MASS = 0.08 * AREA
#: A square plate face-on to the flow has c_d ≈ 1.17 (Hoerner, "Fluid-Dynamic Drag", 1965); tumbling,
#: a piece shows about half its face on average. Terminal speed sqrt(2 m g / (ρ c_d A/2)) ≈ 1.5 m/s.
PIECE_DRAG = Drag(coefficient=1.2, area=0.5 * AREA)
PIECES_PER_BUNDLE = 30
#: The drawn floor is at 0; pieces rest on a collider 4 mm above it (paper on paper, no depth fight).
REST_HEIGHT = 0.004
PIECE = Mesh("quad", scale=(1.0, 1.0, ASPECT))


def _pieces() -> tuple[ParticleKind, ParticleKind]:
    """A piece in flight, and the same piece at rest, in its own colour: it lands as a child that takes it."""
    flying = ParticleKind(
        "piece", mass=PIECE_MASS, color=Choice(PALETTE), size=HALF_EDGE, drag=PIECE_DRAG, look=PIECE,
        rotation=Uniform(0.0, 2.0 * math.pi), spin=Uniform(5.0, 15.0),  # about a random axis each
        die_on_contact=True, on_contact=(Spawn("landed", 1, inherit=0.0, inherit_color=True),),
    )
    # At rest: flat on the floor (the quad's normal is its model y) with a random turn about the vertical.
    landed = ParticleKind(
        "landed", mass=PIECE_MASS, size=HALF_EDGE, look=PIECE,
        rotation=Uniform(0.0, 2.0 * math.pi), spin_axis=(0.0, 1.0, 0.0),
    )
    return flying, landed


def _cannon(side: float, times) -> Emitter:
    axis = (-side * math.sin(math.radians(18.0)), math.cos(math.radians(18.0)), 0.0)
    return Emitter(
        "bundle", shape=Disk((2.5 * side, 0.15, 0.0), radius=0.06, normal=axis),
        velocity=Directional(InCone(axis, 16.0), Uniform(9.0, 13.0)),
        bursts=tuple(Burst(t, 70) for t in times), name="left_cannon" if side < 0 else "right_cannon",
    )


def scene() -> Scene:
    # A bundle is a wad of paper that flies nearly ballistically, then bursts into pieces.
    bundle = ParticleKind(
        "bundle", lifespan=Uniform(0.22, 0.5), mass=0.004, drag=Drag(coefficient=0.5, area=0.0012), look=Hidden(),
        on_death=(Spawn("piece", PIECES_PER_BUNDLE, velocity=Directional(OnSphere(), Uniform(0.5, 3.5)),
                        inherit=0.6),),
    )
    kinds = (bundle, *_pieces())
    return Scene(
        name="confetti",
        description=__doc__.strip(),
        kinds=kinds,
        emitters=(_cannon(-1.0, (0.1, 1.9)), _cannon(1.0, (0.45, 2.3))),
        capacity=16_000,
        air=Air(wind=(0.35, 0.0, 0.1), gust=1.6, gust_period=2.2, gust_length=3.0),
        colliders=(Plane((0.0, REST_HEIGHT, 0.0), (0.0, 1.0, 0.0), elasticity=0.0, friction=1.0, name="floor"),),
        bounds=KillBox((-15.0, -1.0, -15.0), (15.0, 20.0, 15.0)),
        fps=30.0,
        substeps=4,
        duration=7.0,
        camera=Camera(position=(0.0, 1.6, 6.4), look_at=(0.0, 1.75, 0.0), fov=44.0),
        background=(0.03, 0.025, 0.05),
        background_top=(0.004, 0.004, 0.012),
        light=Light(direction=(0.35, 1.0, 0.55), intensity=1.25, ambient=0.35),
        floor=Floor(pattern=Checker(((0.13, 0.11, 0.12), (0.1, 0.085, 0.095)), (2, 2)), tile=1.2, extent=14.0),
    )
