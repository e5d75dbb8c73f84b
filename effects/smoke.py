"""Smoke: a small fire sends up translucent puffs that rise on a warm updraft, swirl in turbulence and thin out."""

from engine import (
    Air,
    Camera,
    Choice,
    Constant,
    CurlNoise,
    Curve,
    Directional,
    Disk,
    Drag,
    Emitter,
    Floor,
    Gaussian,
    Gradient,
    InCone,
    KillBox,
    Light,
    ParticleKind,
    Scene,
    Solid,
    Sprite,
    Uniform,
)

#: The plume: air rising over the fire and drifting with a light breeze [m/s],
#: stirred by eddies of a few metres (curl noise: divergence-free, so puffs
#: swirl without bunching up or thinning out).
AIR = Air(wind=(0.35, 0.9, 0.0), flows=(CurlNoise(scale=3.0, strength=0.8, speed=0.4, seed=3),))


def scene() -> Scene:
    # Light and bulky: drag relaxes a puff to the air's velocity within a
    # fraction of a second, and its terminal fall speed is ~0.2 m/s.
    puff = ParticleKind(
        "puff",
        lifespan=Uniform(5.0, 7.0),
        mass=1e-4,
        # Lit by the sky light below (ambient 0.2 of it in the shadowed side), so paler than they look.
        color=Choice(((0.42, 0.42, 0.44), (0.52, 0.52, 0.54), (0.63, 0.62, 0.63), (0.73, 0.73, 0.73))),
        size=Uniform(0.25, 0.4),
        drag=Drag(coefficient=1.0, area=0.05),
        collides=False,
        rotation=Uniform(0.0, 6.283),
        spin=Uniform(-0.4, 0.4),
        look=Sprite(shape="smoke", blend="over", fade=0.0, soft=0.4, lit=True, self_shadow=0.5,
                    color_over_life=Gradient(((0.0, (1.3, 0.95, 0.7)), (0.12, (1.0, 1.0, 1.0)),
                                              (1.0, (1.1, 1.1, 1.15)))),
                    opacity_over_life=Curve(((0.0, 0.0), (0.08, 0.5), (0.5, 0.3), (1.0, 0.0))),
                    size_over_life=Curve(((0.0, 0.6), (1.0, 4.5)))),
    )
    flame = ParticleKind(
        "flame",
        lifespan=Uniform(0.35, 0.7),
        mass=1e-4,
        color=Constant((1.0, 1.0, 1.0)),
        size=Uniform(0.3, 0.45),
        drag=Drag(coefficient=1.0, area=0.02),
        collides=False,
        rotation=Uniform(0.0, 6.283),
        look=Sprite(shape="smoke", blend="add", fade=0.0, intensity=0.7,
                    color_over_life=Gradient(((0.0, (1.0, 0.75, 0.35)), (0.4, (1.0, 0.35, 0.08)),
                                              (1.0, (0.4, 0.06, 0.02)))),
                    opacity_over_life=Curve(((0.0, 0.0), (0.15, 1.0), (1.0, 0.0))),
                    size_over_life=Curve(((0.0, 1.0), (1.0, 0.35)))),
    )
    return Scene(
        name="smoke",
        description=__doc__.strip(),
        kinds=(puff, flame),
        emitters=(
            Emitter("puff", shape=Disk((0.0, 0.35, 0.0), radius=0.35),
                    velocity=Directional(InCone((0.0, 1.0, 0.0), 20.0), Uniform(0.5, 1.0)), rate=36.0, name="smoke"),
            Emitter("flame", shape=Disk((0.0, 0.1, 0.0), radius=0.4),
                    velocity=Gaussian((0.0, 1.6, 0.0), 0.3), rate=300.0, name="fire"),
        ),
        capacity=4_000,
        gravity=(0.0, -9.81, 0.0),
        air=AIR,
        bounds=KillBox((-30.0, -1.0, -30.0), (30.0, 40.0, 30.0)),
        fps=30.0,
        substeps=2,
        duration=10.0,
        camera=Camera(position=(1.2, 1.6, 9.0), look_at=(1.2, 3.6, 0.0), fov=55.0),
        background=(0.22, 0.15, 0.12),
        background_top=(0.03, 0.045, 0.09),
        floor=Floor(pattern=Solid((0.12, 0.1, 0.09)), extent=20.0),
        # Evening light from the upper left: the puffs' lit sides face it, their far sides keep a fifth.
        light=Light(direction=(-0.6, 1.0, 0.5), intensity=1.1, ambient=0.2),
    )
