"""Waterfall: water pours off a rock ledge, breaks on a boulder and into a pool, throwing up spray and lit mist."""

import math
from pathlib import Path

from engine import (
    Air,
    Box,
    Camera,
    Contact,
    CurlNoise,
    Curve,
    Directional,
    Drag,
    Emitter,
    Floor,
    Heightfield,
    InCone,
    KillBox,
    Light,
    MeshProp,
    ParticleKind,
    Scene,
    Segment,
    Solid,
    Spawn,
    Sprite,
    Streak,
    Stripes,
    Uniform,
)

BOULDER = Path(__file__).parent / "assets" / "boulder.obj"

#: The ledge's lip: the water leaves its top (y = LIP_HEIGHT) at z = LIP_Z, across |x| < LIP_HALF_WIDTH [m].
LIP_HEIGHT, LIP_Z, LIP_HALF_WIDTH = 2.6, 0.0, 1.1
#: The pool's surface [m]: water that reaches it is gone, in spray and mist.
POOL_LEVEL = 0.05

#: A 3 mm drop: mass ρ (4/3) π r³ [kg] and cross-section π r² [m²].
DROP_RADIUS = 0.003
DROP_MASS = 1000.0 * 4.0 / 3.0 * math.pi * DROP_RADIUS**3
DROP_DRAG = Drag(coefficient=0.47, area=math.pi * DROP_RADIUS**2)

#: The cliff's strata: bands of weathered stone, one uv unit (the cliff's height) across them all.
STRATA = Stripes(((0.19, 0.17, 0.15), (0.17, 0.16, 0.14), (0.2, 0.18, 0.16), (0.16, 0.15, 0.14),
                  (0.18, 0.17, 0.15), (0.2, 0.19, 0.16), (0.15, 0.14, 0.13)), count=23, along="v")

#: Air pushed out and up from the foot of the fall, stirred by eddies: it lifts and swirls the mist and
#: leaves the drops (a hundred times heavier for their drag) all but alone.
AIR = Air(wind=(0.1, 0.55, 0.35), flows=(CurlNoise(scale=1.5, strength=0.5, speed=0.5, seed=5),))


def _smoothstep(t: float) -> float:
    t = min(max(t, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def _basin(n: int = 49, half: float = 6.0) -> list[list[float]]:
    """Heights [m] of the ground over [-half, half]²: the basin (an oval about (0, 1.2), 3.25 m across the
    fall and 2.6 m along it) 0.2 m under the water, a bank 0.3 m high around it, and the bank sloping
    down to the floor (0) at the edges."""
    rows = []
    for r in range(n):
        z = -half + 2.0 * half * r / (n - 1)
        row = []
        for c in range(n):
            x = -half + 2.0 * half * c / (n - 1)
            reach = math.hypot(x / 1.25, z - 1.2) / 2.6
            bank = -0.2 + 0.5 * _smoothstep((reach - 0.8) / 0.4)
            edge = half - max(abs(x), abs(z))  # [m] to the rectangle's rim
            row.append(bank * _smoothstep(edge / 1.5))
        rows.append(row)
    return rows


def scene() -> Scene:
    pool = Contact(elasticity=0.0, friction=0.6)
    water = ParticleKind(
        "water",
        lifespan=3.0,
        mass=DROP_MASS,
        color=Uniform((0.55, 0.68, 0.78), (0.8, 0.88, 0.95)),
        size=Uniform(0.003, 0.006),
        drag=DROP_DRAG,
        die_on_contact=True,
        # Each drop that breaks on the boulder or the pool throws up spray in its own colour, and now and
        # then a puff of mist.
        on_contact=(Spawn("spray", count=Uniform(1, 4), inherit=0.12, inherit_color=True,
                          velocity=Directional(InCone((0.0, 1.0, 0.0), 60.0), Uniform(0.6, 2.4))),
                    Spawn("mist", count=1, probability=0.15, inherit=0.02,
                          velocity=Directional(InCone((0.0, 1.0, 0.3), 50.0), Uniform(0.3, 0.9)),
                          colliders=("pool",))),
        look=Streak(intensity=0.45, fade=0.0),
    )
    spray = ParticleKind(
        "spray",
        lifespan=Uniform(0.4, 0.9),
        mass=DROP_MASS / 8,
        size=0.004,
        drag=DROP_DRAG,
        die_on_contact=True,
        look=Sprite(intensity=0.7, fade=1.2),
    )
    # Mist: slow translucent puffs lit by the sun, swelling as they rise from the foot of the fall.
    mist = ParticleKind(
        "mist",
        lifespan=Uniform(2.5, 4.0),
        mass=1e-5,
        color=(0.75, 0.8, 0.86),
        size=Uniform(0.15, 0.28),
        drag=Drag(coefficient=1.0, area=4e-3),
        collides=False,
        rotation=Uniform(0.0, 6.283),
        spin=Uniform(-0.4, 0.4),
        look=Sprite(shape="smoke", blend="over", fade=0.0, intensity=0.8, soft=0.3, lit=True,
                    opacity_over_life=Curve(((0.0, 0.0), (0.15, 0.16), (1.0, 0.0))),
                    size_over_life=Curve(((0.0, 0.6), (1.0, 2.2)))),
    )
    # The water slides off the lip forward at about 1.5 m/s, the sheet a little ragged.
    lip = Emitter(
        "water",
        shape=Segment((-LIP_HALF_WIDTH, LIP_HEIGHT + 0.02, LIP_Z), (LIP_HALF_WIDTH, LIP_HEIGHT + 0.02, LIP_Z)),
        velocity=Directional(InCone((0.0, -0.25, 1.0), 16.0), Uniform(1.0, 1.9)),
        rate=6000.0,
        name="lip",
    )
    return Scene(
        name="waterfall",
        description=__doc__.strip(),
        kinds=(water, spray, mist),
        emitters=(lip,),
        capacity=60_000,
        air=AIR,
        props=(
            # The cliff and its ledge: the water falls clear of its face (z < 0 is rock).
            Box((-3.5, 0.0, -2.5), (3.5, LIP_HEIGHT, LIP_Z - 0.05), STRATA, tile=LIP_HEIGHT, collide=True,
                name="cliff"),
            MeshProp(BOULDER, position=(0.45, 0.15, 0.95), scale=0.45, yaw=30.0, smooth=True,
                     pattern=Solid((0.22, 0.2, 0.18)), collide=Contact(0.1, 0.5), name="boulder"),
            Heightfield(_basin(), (-6.0, -6.0), (6.0, 6.0), pattern=Solid((0.12, 0.13, 0.1)), name="bank"),
            # The pool's surface, dark water with the sky in it.
            Box((-3.3, -0.3, LIP_Z - 0.05), (3.3, POOL_LEVEL, 3.9), Solid((0.05, 0.09, 0.11)), collide=pool,
                name="pool"),
        ),
        bounds=KillBox((-8.0, -1.0, -4.0), (8.0, 8.0, 8.0)),
        fps=30.0,
        substeps=4,
        duration=6.0,
        preroll=2.0,
        camera=Camera(position=(2.6, 1.3, 6.2), look_at=(0.0, 1.25, 0.4), fov=42.0),
        light=Light(direction=(-0.5, 0.8, 0.6), intensity=1.0, ambient=0.3),
        background=(0.25, 0.33, 0.42),
        background_top=(0.05, 0.1, 0.2),
        floor=Floor(pattern=Solid((0.12, 0.13, 0.1)), extent=20.0),
    )
