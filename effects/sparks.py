"""Sparks: a grinder throws white-hot sparks that light the floor, bounce on it in arcs, split and cool."""

from engine import (
    Camera,
    Checker,
    Curve,
    Directional,
    Drag,
    Emitter,
    Floor,
    Gaussian,
    Gradient,
    InCone,
    KillBox,
    Light,
    ParticleKind,
    ParticleLight,
    Plane,
    Point,
    Ribbon,
    Scene,
    Spawn,
    Streak,
    Uniform,
)

#: A 0.3 mm steel fleck: mass ρ (4/3) π r³ with ρ = 7800 kg/m³, cross-section π r².
SPARK_MASS = 7800.0 * 4.0 / 3.0 * 3.14159 * 0.0003**3
SPARK_DRAG = Drag(coefficient=0.47, area=3.14159 * 0.0003**2)

#: White-hot to orange to a dull red as a spark cools (linear RGB, HDR).
COOLING = Gradient(((0.0, (2.2, 1.9, 1.4)), (0.12, (2.4, 1.2, 0.38)), (0.6, (1.3, 0.35, 0.06)),
                    (1.0, (0.45, 0.06, 0.01))))

LEAVING = Curve(((0.0, 0.12), (0.15, 1.0)))


def scene() -> Scene:
    spark = ParticleKind(
        "spark",
        lifespan=Uniform(0.7, 1.5),
        mass=SPARK_MASS,
        color=(1.0, 1.0, 1.0),
        size=0.006,
        drag=SPARK_DRAG,
        # Each bounce breaks off two smaller, shorter-lived flecks.
        on_contact=(Spawn("fleck", count=2, velocity=Directional(InCone((0.0, 1.0, 0.0), 60.0), Uniform(0.5, 2.0)),
                          inherit=0.4),),
        # A ribbon through its last five frames draws each arc and bounce as the eye keeps it; dimmer
        # for its first frames, where every spark starts at the wheel and they pile up.
        look=Ribbon(length=5, intensity=1.0, fade=0.6, color_over_life=COOLING, opacity_over_life=LEAVING),
    )
    fleck = ParticleKind(
        "fleck",
        lifespan=Uniform(0.15, 0.45),
        mass=SPARK_MASS / 4,
        color=(1.0, 1.0, 1.0),
        size=0.004,
        drag=SPARK_DRAG,
        look=Streak(intensity=0.8, fade=1.0, color_over_life=COOLING),
    )
    wheel = Emitter(
        "spark",
        shape=Point((0.7, 0.6, 0.0)),
        # The fan leaves the wheel's rim tangentially: down and away, spread over a cone.
        velocity=Directional(InCone((-0.62, -0.72, -0.3), 20.0), Gaussian(8.0, 1.8)),
        rate=600.0,
        name="wheel",
    )
    return Scene(
        name="sparks",
        description=__doc__.strip(),
        kinds=(spark, fleck),
        emitters=(wheel,),
        capacity=20_000,
        colliders=(Plane(elasticity=0.55, friction=0.3, name="floor"),),
        bounds=KillBox((-8.0, -0.5, -8.0), (8.0, 4.0, 8.0)),
        fps=30.0,
        substeps=4,
        duration=4.0,
        camera=Camera(position=(0.9, 0.55, 2.4), look_at=(-0.4, 0.3, -0.2), fov=50.0),
        background=(0.004, 0.004, 0.006),
        light=Light(direction=(0.3, 1.0, 0.5), ambient=0.2),
        floor=Floor(pattern=Checker(((0.035, 0.033, 0.032), (0.028, 0.027, 0.026)), (2, 2)), tile=0.5, extent=8.0),
        # The sparks light the floor they fly over and land on, warm where they are hot.
        particle_light=ParticleLight(kinds=("spark", "fleck"), intensity=0.012, reach=0.35,
                                     low=(-3.0, -0.3, -3.0), high=(3.0, 1.5, 3.0)),
    )
