"""Comet: a comet swings past an unseen sun, its ion tail a long ribbon, shedding a dust tail and fragments."""

from engine import (
    Air,
    Attractor,
    Bloom,
    Burst,
    Camera,
    Constant,
    Curve,
    Directional,
    Dot,
    Drag,
    Emitter,
    Gradient,
    InCone,
    Noise,
    ParticleKind,
    Point,
    Ribbon,
    Scene,
    Spawn,
    Sphere,
    Sprite,
    Trail,
    Uniform,
)

#: The sun, off the frame below right [m], and its pull G·M [m³/s²]: it bends the comet's path.
SUN, SUN_PULL = (6.0, -7.0, -6.0), 60.0

#: The solar wind as the dust feels it [m/s]: away from the sun, which blows the dust tail aside.
SOLAR_WIND = Air(wind=(-1.8, 2.1, 0.8))


def scene() -> Scene:
    # The nucleus: unseen itself, it draws the ion tail, a ribbon of its last two seconds, white at the
    # head to blue, widening and fading toward the tail.
    nucleus = ParticleKind(
        "nucleus",
        color=(0.75, 0.85, 1.0),
        size=0.07,
        collides=False,
        trails=(Trail("coma", rate=300.0, inherit=1.0, velocity=Uniform((-0.08, -0.08, -0.08), (0.08, 0.08, 0.08))),
                Trail("dust", rate=500.0, inherit=0.6,
                      velocity=Directional(InCone((0.0, 1.0, 0.0), 180.0), Uniform(0.2, 0.9)))),
        on_age=(Spawn("fragment", count=Uniform(3, 6), age=3.2, inherit=1.0,
                      velocity=Directional(InCone((0.0, 1.0, 0.0), 180.0), Uniform(0.2, 0.5))),),
        look=Ribbon(length=60, intensity=1.6, fade=0.0,
                    color_over_length=Gradient(((0.0, (1.3, 1.3, 1.3)), (0.25, (0.7, 0.85, 1.2)),
                                                (1.0, (0.25, 0.4, 1.0)))),
                    width_over_length=Curve(((0.0, 1.0), (1.0, 5.0))),
                    opacity_over_length=Curve(((0.0, 1.0), (0.3, 0.5), (0.85, 0.0), (1.0, 0.0)))),
    )
    # The coma: a glow that rides on the nucleus, renewed every frame.
    coma = ParticleKind(
        "coma",
        lifespan=0.25,
        color=(0.8, 0.9, 1.0),
        size=Uniform(0.25, 0.5),
        collides=False,
        look=Sprite(intensity=0.25, fade=1.0),
    )
    # Dust: grains the nucleus sheds, slowed and blown aside by the solar wind into a broad, curved tail.
    dust = ParticleKind(
        "dust",
        lifespan=Uniform(3.0, 5.0),
        mass=1e-6,
        color=Uniform((1.0, 0.75, 0.45), (1.0, 0.9, 0.7)),
        size=Uniform(0.03, 0.07),
        drag=Drag(coefficient=1.0, area=2e-6),
        collides=False,
        look=Sprite(intensity=0.35, fade=1.5, opacity_noise=Noise(amplitude=0.6, frequency=5.0)),  # glints
    )
    # Fragments: pieces that break off part-way and trace their own ribbons, orange and short.
    fragment = ParticleKind(
        "fragment",
        lifespan=Uniform(3.0, 4.5),
        color=(1.0, 0.6, 0.3),
        size=0.02,
        collides=False,
        look=Ribbon(length=24, intensity=1.2, fade=1.0, width_over_length=Curve(((0.0, 1.0), (1.0, 0.3)))),
    )
    star = ParticleKind("star", color=Uniform((0.5, 0.55, 0.7), (1.0, 0.95, 0.9)), collides=False,
                        look=Dot(intensity=0.6, fade=0.0))
    return Scene(
        name="comet",
        description=__doc__.strip(),
        kinds=(nucleus, coma, dust, fragment, star),
        emitters=(
            Emitter("nucleus", shape=Point((-9.0, 4.5, -3.0)), velocity=Constant((3.4, -0.9, 0.4)),
                    bursts=(Burst(0.0, 1),), name="comet"),
            Emitter("star", shape=Sphere((0.0, 0.0, 0.0), 60.0, surface=True), bursts=(Burst(0.0, 600),),
                    name="stars"),
        ),
        capacity=4000,
        gravity=(0.0, 0.0, 0.0),
        forces=(Attractor(SUN, strength=SUN_PULL, softening=1.0, name="sun"),),
        air=SOLAR_WIND,
        fps=30.0,
        substeps=2,
        duration=8.0,
        preroll=1.5,
        camera=Camera(position=(0.0, 0.0, 14.0), look_at=(0.0, 0.5, 0.0), fov=55.0),
        background=(0.004, 0.006, 0.015),
        background_top=(0.0, 0.0, 0.004),
        bloom=Bloom(threshold=0.8, strength=0.5, radius=0.02),
    )
