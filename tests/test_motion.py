"""Free flight, drag and the plane collider against closed forms and hand-computed cases."""

import math

import numpy as np
import pytest
import taichi as ti

import engine
from engine import Burst, Drag, Emitter, ParticleKind, Plane, Point, Scene, Uniform

vec3 = ti.math.vec3


def ballistic_world(velocities, gravity, kind=None, colliders=(), fps=30.0, substeps=4):
    """One particle per row of ``velocities`` [m/s], all starting at (0, 1, 0) at t = 0."""
    velocities = np.asarray(velocities, dtype=np.float64)
    kind = kind or ParticleKind("p", attributes={"v0": Uniform((-50.0,) * 3, (50.0,) * 3)})
    emitter = Emitter("p", shape=Point((0.0, 1.0, 0.0)), velocity=Uniform((-20.0,) * 3, (20.0,) * 3),
                      bursts=(Burst(0.0, len(velocities)),))
    scene = Scene(name="flight", description="", kinds=(kind,), emitters=(emitter,), capacity=len(velocities),
                  gravity=gravity, colliders=colliders, fps=fps, substeps=substeps)
    world = engine.build(scene, 16, 9)
    world.lifecycle.run(0, 0.0, world.frame_dt)
    world.pool.velocity.from_numpy(velocities.astype(np.float32))
    return world


def test_free_flight_has_exactly_the_symplectic_euler_error():
    """Symplectic Euler under constant a: v_n = v0 + a n h exactly, and
    x_n = x0 + v0 t + a h^2 n (n + 1) / 2 = exact + (1/2) a h t, with t = n h.
    The O(h) term is the method's whole error here; what is left is float32
    rounding, at most one ulp of |x| per step, n ulp in all."""
    rng = np.random.default_rng(3)
    v0 = rng.uniform(-10.0, 10.0, size=(64, 3))
    g = np.array([0.5, -9.81, 1.5])
    world = ballistic_world(v0, tuple(g))
    frames = 60
    for _ in range(frames):
        world.free_motion.advance(0.0)
    h = world.scene.dt
    n = frames * world.scene.substeps
    t = n * h
    x0 = np.array([0.0, 1.0, 0.0])
    exact = x0 + v0 * t + 0.5 * g * t**2
    predicted = exact + 0.5 * g * h * t
    x = world.pool.position.to_numpy()
    v = world.pool.velocity.to_numpy()
    rounding = n * np.spacing(np.float32(np.abs(x).max()))
    assert np.abs(x - predicted).max() <= rounding
    # The method error (1/2 g h t = 0.08 m here) is ~90 times the rounding
    # bound, so the check above can tell symplectic Euler from other methods.
    assert np.abs(x - exact).max() > 10 * rounding
    assert np.abs(v - (v0 + g * t)).max() <= n * np.spacing(np.float32(np.abs(v).max()))


def test_quadratic_drag_reaches_terminal_velocity():
    """A falling body under drag tends to v_t = sqrt(m g / (1/2 rho c_d a)),
    from below (v = v_t tanh(g t / v_t)) and from above alike.

    The split step (kick v += g h, then the exact drag solve) has its fixed
    point where k v (v + g h) = g with k = g / v_t^2, i.e. at
    v_h = (sqrt(g^2 h^2 + 4 v_t^2) - g h) / 2 = v_t - g h / 2 + O(h^2):
    the first-order splitting error, 0.04 m/s here."""
    drag = Drag(coefficient=0.5, area=0.01)
    mass, g = 0.2, 9.81
    kind = ParticleKind("p", mass=mass, drag=drag)
    world = ballistic_world([[0.0, 0.0, 0.0], [0.0, -100.0, 0.0]], (0.0, -g, 0.0), kind=kind)
    terminal = math.sqrt(mass * g / drag.factor(world.scene.air))
    h = world.scene.dt
    fixed_point = (math.sqrt(g**2 * h**2 + 4 * terminal**2) - g * h) / 2
    for _ in range(600):  # 20 s, 7.7 time constants v_t / g: tanh is within 4e-7 of 1
        world.free_motion.advance(0.0)
    v = -world.pool.velocity.to_numpy()[:, 1]
    assert np.allclose(v, fixed_point, rtol=1e-5)
    assert abs(fixed_point - (terminal - g * h / 2)) < 1e-3


def test_extreme_drag_step_only_slows():
    """Explicit drag reverses v once k |v| dt > 1; the exact sub-step cannot."""
    kind = ParticleKind("p", mass=1e-4, drag=Drag(coefficient=1.0, area=1.0))
    v0 = [[1e4, 0.0, 0.0], [0.0, 3e3, -3e3], [1e-3, 0.0, 0.0]]
    world = ballistic_world(v0, (0.0, 0.0, 0.0), kind=kind, fps=24.0, substeps=1)
    k_v_dt = world.scene.kinds[0].drag.factor(world.scene.air) / 1e-4 * 1e4 * world.scene.dt
    assert k_v_dt > 1e5, "the case must be far past the explicit limit"
    world.free_motion.advance(0.0)
    v = world.pool.velocity.to_numpy()
    assert np.all(np.isfinite(v))
    assert np.all(np.sign(v) * np.sign(v0) >= 0), "no component reversed"
    assert np.all(np.linalg.norm(v, axis=1) < np.linalg.norm(v0, axis=1))


@ti.kernel
def _collide_once(collide: ti.template(), x: ti.types.ndarray(dtype=vec3), v: ti.types.ndarray(dtype=vec3),
                  hit: ti.types.ndarray()):
    for i in range(x.shape[0]):
        xi, vi, h = collide(x[i], v[i])
        x[i], v[i], hit[i] = xi, vi, h


def collide(plane, position, velocity):
    x = np.array([position], dtype=np.float32)
    v = np.array([velocity], dtype=np.float32)
    hit = np.zeros(1, dtype=np.int32)
    _collide_once(plane.collide_func(), x, v, hit)
    return x[0], v[0], bool(hit[0])


@pytest.mark.parametrize("e, mu, v_in, v_out", [
    # Head-on: j = -(1 + e) m v_close n, so v_n -> -e v_n.
    (0.5, 0.0, (0.0, -2.0, 0.0), (0.0, 1.0, 0.0)),
    # Sliding: Coulomb friction removes mu (1 + e) |v_close| = 0.2 * 1.5 * 2 = 0.6 of the 3 m/s slide.
    (0.5, 0.2, (3.0, -2.0, 0.0), (2.4, 1.0, 0.0)),
    # Sticking: the friction limit 0.5 * 1.5 * 2 = 1.5 m/s exceeds the 0.1 m/s slide, which stops.
    (0.5, 0.5, (0.1, -2.0, 0.0), (0.0, 1.0, 0.0)),
    # Inelastic, frictionless: the normal motion stops, the slide is kept.
    (0.0, 0.0, (1.0, -5.0, -2.0), (1.0, 0.0, -2.0)),
])
def test_plane_impulse_and_friction(e, mu, v_in, v_out):
    x, v, hit = collide(Plane(elasticity=e, friction=mu), (0.0, -0.1, 0.0), v_in)
    assert hit
    assert np.allclose(v, v_out, atol=1e-6)
    # Mirrored back above the plane, scaled by e: y = -(1 + e) * depth + depth = 0.1 e.
    assert x[1] == pytest.approx(0.1 * e, abs=1e-7)


def test_tilted_plane_and_no_contact_cases():
    n = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    plane = Plane(point=(0.0, 0.0, 0.0), normal=tuple(n), elasticity=1.0, friction=0.0)
    x, v, hit = collide(plane, (-0.1, 0.0, 0.0), (-1.0, 0.0, 0.0))
    assert hit
    assert np.allclose(v, [0.0, 1.0, 0.0], atol=1e-6), "a perfect mirror about the tilted normal"
    x, v, hit = collide(plane, (1.0, 1.0, 0.0), (-1.0, -1.0, 0.0))
    assert not hit and np.allclose(v, [-1.0, -1.0, 0.0])
    # Below but already leaving: position corrected, velocity kept.
    x, v, hit = collide(Plane(), (0.0, -0.1, 0.0), (0.0, 2.0, 0.0))
    assert hit and np.allclose(v, [0.0, 2.0, 0.0]) and x[1] >= 0.0


def test_bouncing_ball_rebound_heights_fall_by_e_squared():
    """Each bounce returns speed e |v|, so the apex height falls by e^2."""
    e = 0.8
    world = ballistic_world([[0.0, 0.0, 0.0]], (0.0, -9.81, 0.0), fps=60.0, substeps=16,
                            colliders=(Plane(elasticity=e, friction=0.0),))
    world.pool.position.from_numpy(np.array([[0.0, 5.0, 0.0]], np.float32))
    heights, rising, last = [], False, 5.0
    for _ in range(60 * 6):
        world.free_motion.advance(0.0)
        y, vy = world.pool.position.to_numpy()[0, 1], world.pool.velocity.to_numpy()[0, 1]
        if rising and vy <= 0:
            heights.append(y)
        rising = vy > 0
        last = y
    assert len(heights) >= 3 and last >= 0.0
    ratios = np.array(heights[1:3]) / np.array(heights[0:2])
    first = heights[0] / 5.0
    # Apexes are sampled once a frame (1/60 s); that and the contact's
    # position correction bias each ratio by a few percent at most.
    assert np.allclose([first, *ratios], e**2, rtol=0.05)


def test_sphere_and_box_colliders_push_out_along_the_nearest_surface():
    from engine import BoxCollider, SphereCollider

    sphere = SphereCollider(center=(0.0, 0.0, 0.0), radius=1.0, elasticity=0.0, friction=0.0)
    x, v, hit = collide(sphere, (0.0, 0.9, 0.0), (0.5, -1.0, 0.0))
    assert hit and np.allclose(x, [0.0, 1.0, 0.0], atol=1e-6) and np.allclose(v, [0.5, 0.0, 0.0], atol=1e-6)
    box = BoxCollider(low=(-1.0, 0.0, -1.0), high=(1.0, 1.0, 1.0), elasticity=1.0, friction=0.0)
    # 0.1 below the top face, 0.9 from the others: out through the top, bounced.
    x, v, hit = collide(box, (0.5, 0.9, 0.0), (0.0, -2.0, 1.0))
    assert hit and x[1] == pytest.approx(1.1, abs=1e-6) and np.allclose(v, [0.0, 2.0, 1.0], atol=1e-6)
    # Nearest is the -x face.
    x, v, hit = collide(box, (-0.95, 0.5, 0.0), (1.0, 0.0, 0.0))
    assert hit and x[0] < -1.0 and np.allclose(v, [-1.0, 0.0, 0.0]), "moving in through -x: bounced"
    x, v, hit = collide(box, (-0.95, 0.5, 0.0), (-1.0, 0.0, 0.0))
    assert hit and np.allclose(v, [-1.0, 0.0, 0.0]), "moving out already: no impulse"
    x, v, hit = collide(box, (2.0, 0.5, 0.0), (-1.0, 0.0, 0.0))
    assert not hit
