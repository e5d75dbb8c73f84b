"""Galaxy: two spinning disks of stars swing past each other and pull out long tidal tails."""

import math

from engine import Bloom, Burst, Camera, Emitter, Gravitation, OrbitingDisk, ParticleKind, Point, Scene, Sprite, Uniform

#: Units in which G = 1: lengths in kpc-like units, each nucleus of G·M = 4.
G, NUCLEUS_GM = 1.0, 4.0
#: Plummer softening [m]: smooths close passes of stars and nuclei alike.
SOFTENING = 0.2
#: Stars per galaxy, and the mass of all of them together (a fifth of a nucleus).
STARS, DISK_MASS = 3500, 0.8
#: The nuclei's orbit: pericentre distance, eccentricity (bound: they come back) and starting point.
PERICENTRE, ECCENTRICITY, START_ANOMALY = 1.8, 0.5, math.radians(-140.0)


def encounter():
    """Positions and velocities of the two nuclei on their Kepler orbit, centre of mass at rest.

    A conic of pericentre q and eccentricity e about μ = G (m1 + m2), with
    p = q (1 + e) (Murray & Dermott, "Solar System Dynamics", 1999, eqs. 2.20, 2.31):
    r = p / (1 + e cos f), v = √(μ / p) (−sin f, e + cos f) in the orbit's frame.
    The orbit lies in the horizontal plane, turning counter-clockwise about +y.
    """
    mu, e, f = 2.0 * G * NUCLEUS_GM, ECCENTRICITY, START_ANOMALY
    p = PERICENTRE * (1.0 + e)
    r, speed = p / (1.0 + e * math.cos(f)), math.sqrt(mu / p)
    rel_x = (r * math.cos(f), 0.0, -r * math.sin(f))
    rel_v = (-speed * math.sin(f), 0.0, -speed * (e + math.cos(f)))
    half = lambda vec, sign: tuple(sign * 0.5 * c for c in vec)  # noqa: E731
    return (half(rel_x, -1), half(rel_v, -1)), (half(rel_x, 1), half(rel_v, 1))


def galaxy(name, position, velocity, normal, color):
    """A nucleus and its disk of stars, emitted at t = 0."""
    nucleus = ParticleKind(f"{name}_nucleus", mass=NUCLEUS_GM / G, color=color, size=0.09,
                           look=Sprite(intensity=2.5, fade=0.0, shape="flare"))
    stars = ParticleKind(f"{name}_star", mass=DISK_MASS / STARS, color=color, size=Uniform(0.006, 0.016),
                         look=Sprite(intensity=2.6, fade=0.0))
    disk = OrbitingDisk(center=position, normal=normal, radius=1.6, inner=0.15, gm=G * NUCLEUS_GM,
                        softening=SOFTENING, thickness=0.02)
    emitters = (Emitter(nucleus.name, shape=Point(position), velocity=velocity, bursts=(Burst(0.0, 1),)),
                Emitter(stars.name, shape=disk, velocity=velocity, bursts=(Burst(0.0, STARS),)))
    return (nucleus, stars), emitters


def scene() -> Scene:
    (xa, va), (xb, vb) = encounter()
    tilt = math.radians(50.0)
    kinds_a, emit_a = galaxy("milky", xa, va, (0.0, 1.0, 0.0), (0.55, 0.7, 1.0))  # prograde, in the orbit plane
    kinds_b, emit_b = galaxy("andromeda", xb, vb, (math.sin(tilt), math.cos(tilt), 0.0), (1.0, 0.75, 0.45))
    kinds = kinds_a + kinds_b
    return Scene(
        name="galaxy",
        description=__doc__.strip(),
        kinds=kinds,
        emitters=emit_a + emit_b,
        capacity=2 * STARS + 2,
        gravity=(0.0, 0.0, 0.0),
        # 7002 bodies: the default method walks the Barnes-Hut tree, about a tenth of the direct sum's time
        gravitation=Gravitation(tuple(k.name for k in kinds), constant=G, softening=SOFTENING),
        fps=30.0,
        substeps=2,
        duration=12.0,
        camera=Camera(position=(0.0, 9.0, 6.6), look_at=(0.0, 0.0, 0.7), fov=50.0),
        background=(0.002, 0.002, 0.006),
        bloom=Bloom(threshold=0.8, strength=0.5, radius=0.01),
    )
