"""Force fields against closed forms: curl noise is divergence-free, the vortex follows
Lamb–Oseen, repellers push, and drag relaxes a particle to the air's velocity."""

import math

import numpy as np
import pytest
import taichi as ti

import engine
from engine import (
    Air,
    Attractor,
    Burst,
    CurlNoise,
    Drag,
    EmberError,
    Emitter,
    ParticleKind,
    Point,
    Repeller,
    Scene,
    Vortex,
)
from engine.sim.forces.vortex import lamb_oseen

vec3 = ti.math.vec3
EPS32 = float(np.finfo(np.float32).eps)


def evaluate(field, points, t=0.0):
    """(n, 3) values of ``field(x, t)`` (a Taichi function) at (n, 3) points, in float32."""
    n = len(points)
    x = ti.Vector.field(3, ti.f32, n)
    out = ti.Vector.field(3, ti.f32, n)
    x.from_numpy(np.asarray(points, np.float32))

    @ti.kernel
    def run(time: ti.f32):
        for i in range(n):
            out[i] = field(x[i], time)

    run(t)
    return out.to_numpy().astype(np.float64)


def test_curl_noise_is_divergence_free():
    """Central differences of the field: div u = Σ ∂u_i/∂x_i ≈ Σ (u_i(x + h e_i) − u_i(x − h e_i)) / 2h.
    Every wave term has k·c = 0, so the exact divergence is zero and what remains is
    the difference quotient's truncation error, |error| ≤ h² / 6 · Σ_k |k|³ |c_k|
    (Taylor's theorem: each term is c cos(k·x + ...), whose third derivative along
    e_i is bounded by |k|³ |c|), plus float64 rounding, about 3 ε₆₄ Σ |c| / h per
    quotient. The quotient of a single component, ∂u_x/∂x, is of order |k| |c|:
    more than 10⁵ times that bound with h = 1e-4 scale, so the test can tell."""
    noise = CurlNoise(scale=2.0, strength=1.5, speed=0.7, seed=11)
    ks, cs, _omegas, _phases = noise.waves()
    h = 1e-4 * noise.scale
    amplitude = np.linalg.norm(cs, axis=1)
    bound = h * h / 6.0 * (np.linalg.norm(ks, axis=1) ** 3 * amplitude).sum() + 9 * 2.0 ** -52 * amplitude.sum() / h
    x = np.random.default_rng(5).uniform(-5.0, 5.0, (500, 3))
    for t in (0.0, 1.3):
        div = sum((noise.velocity_numpy(x + h * e, t)[:, i] - noise.velocity_numpy(x - h * e, t)[:, i]) / (2 * h)
                  for i, e in enumerate(np.eye(3)))
        assert np.abs(div).max() <= bound
        ex = np.eye(3)[0]
        dudx = (noise.velocity_numpy(x + h * ex, t)[:, 0] - noise.velocity_numpy(x - h * ex, t)[:, 0]) / (2 * h)
        assert np.abs(dudx).max() > 1e5 * bound


def test_curl_noise_kernel_matches_its_closed_form_and_moves():
    """The Taichi field is the float32 evaluation of the same sum: each of its terms
    |c| cos(θ) carries the rounding of θ = k·x + ω t + φ, about ε |θ|, so the
    difference is within Σ |c| ε (|θ|max + 4). Its RMS over space is ``strength``
    (within sampling error, 5 % at 4000 points), and it changes with time."""
    noise = CurlNoise(scale=1.5, strength=2.0, speed=1.0, seed=2)
    ks, cs, omegas, phases = noise.waves()
    x = np.random.default_rng(1).uniform(-20.0, 20.0, (4000, 3))
    t = 2.5
    ti_u = evaluate(noise.field_func(), x, t)
    theta = np.abs(x @ ks.T + omegas * t + phases).max()
    assert np.abs(ti_u - noise.velocity_numpy(x, t)).max() <= np.linalg.norm(cs, axis=1).sum() * EPS32 * (theta + 4)
    assert math.sqrt((ti_u ** 2).sum(axis=1).mean()) == pytest.approx(2.0, rel=0.05)
    assert np.abs(evaluate(noise.field_func(), x, t + 0.5) - ti_u).mean() > 0.1


def test_vortex_follows_the_lamb_oseen_profile():
    """u_θ(r) = V (1 + 1/2α)(R/r)(1 − e^{−α r²/R²}), peak V at r = R, no radial or axial
    part without inflow and updraft, for points at any height and angle about a
    tilted axis. float32 evaluation: a few ε relative."""
    axis = np.array([0.3, 1.0, -0.2]) / np.linalg.norm([0.3, 1.0, -0.2])
    centre = np.array([1.0, -2.0, 0.5])
    vortex = Vortex(center=tuple(centre), axis=tuple(axis), strength=7.0, radius=0.8)
    rng = np.random.default_rng(4)
    e1 = np.cross(axis, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    r = np.concatenate([[0.8], rng.uniform(0.01, 6.0, 400)])
    phi, height = rng.uniform(0, 2 * np.pi, len(r)), rng.uniform(-3, 3, len(r))
    radial = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    u = evaluate(vortex.field_func(), centre + r[:, None] * radial + height[:, None] * axis)
    tangential = np.cross(axis, radial)
    expected = np.array([lamb_oseen(float(ri), 7.0, 0.8) for ri in r])
    assert np.allclose((u * tangential).sum(axis=1), expected, rtol=2e-5, atol=1e-5)
    assert np.abs((u * radial).sum(axis=1)).max() < 1e-5 * 7.0
    assert np.abs(u @ axis).max() < 1e-5 * 7.0
    assert expected[0] == pytest.approx(7.0, rel=1e-5)  # the peak is the strength, at the radius
    assert expected[1:].max() <= 7.0 * (1 + 1e-5)


def test_tornado_vortex_adds_inflow_and_updraft():
    """Inflow: the same profile pointing at the axis; updraft: V_z exp(−r²/R²) along it."""
    vortex = Vortex(strength=10.0, radius=1.0, inflow=3.0, updraft=5.0)
    r = np.array([0.5, 1.0, 2.0, 4.0])
    u = evaluate(vortex.field_func(), np.stack([r, np.full(4, 2.0), np.zeros(4)], axis=1))
    assert np.allclose(u[:, 0], [-lamb_oseen(ri, 3.0, 1.0) for ri in r], rtol=2e-5)
    assert np.allclose(u[:, 1], 5.0 * np.exp(-r * r), rtol=2e-5)
    assert np.allclose(u[:, 2], [-lamb_oseen(ri, 10.0, 1.0) for ri in r], rtol=2e-5)  # right-handed: y × x = −z


def test_repeller_is_an_attractor_turned_round():
    """a = +G M r / (|r|² + ε²)^{3/2} away from the centre."""
    points = np.array([[1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [1.0, 1.0, 1.0]])
    terms = [Repeller(center=(0.0, 0.0, 0.0), strength=3.0, softening=0.1).term(),
             Attractor(center=(0.0, 0.0, 0.0), strength=-3.0, softening=0.1).term()]
    values = [evaluate(_as_field(term.accelerate), points) for term in terms]
    s2 = (points ** 2).sum(axis=1) + 0.01
    assert np.allclose(values[0], 3.0 * points / s2[:, None] ** 1.5, rtol=1e-5)
    assert np.array_equal(values[0], values[1])


def _as_field(accelerate):
    @ti.func
    def field(x: vec3, t: ti.f32) -> vec3:
        return accelerate(x, vec3(0.0), 1.0, t)
    return field


def drag_world(air, position=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0), drag=Drag(1.0, 0.01), mass=0.01,
               fps=60.0, substeps=4):
    kind = ParticleKind("p", mass=mass, drag=drag)
    scene = Scene(name="air", description="", kinds=(kind,), capacity=1, gravity=(0.0, 0.0, 0.0), air=air,
                  emitters=(Emitter("p", shape=Point(position), velocity=velocity, bursts=(Burst(0.0, 1),)),),
                  fps=fps, substeps=substeps)
    world = engine.build(scene, 16, 9)
    world.lifecycle.run(0, 0.0, world.frame_dt)
    return world


def test_drag_relaxes_a_particle_to_a_uniform_air_flow():
    """In a steady wind w the slip u = v − w obeys du/dt = −k |u| u, whose solution along
    its fixed direction is u(t) = u0 / (1 + k |u0| t); the engine's exact drag sub-step
    composes to exactly that, so v(t) = w + u0 / (1 + k |u0| t) up to float32 rounding
    (a few ulp of |w| per step). k = ½ ρ c_d a / m = 0.6 /m here, so after 4 s the slip
    is 1/(1 + 0.6 · 3.2 · 4) = 12 % of its start, and falling."""
    wind = np.array([3.0, 0.0, -1.0])
    world = drag_world(Air(wind=tuple(wind)))
    k = 0.5 * 1.2 * 1.0 * 0.01 / 0.01
    u0 = -wind
    steps = 0
    for frame in range(240):
        world.free_motion.advance(world.time)
        world.time += world.frame_dt
        steps += world.scene.substeps
        t = steps * world.scene.dt
        v = world.pool.velocity.to_numpy()[0]
        expected = wind + u0 / (1.0 + k * np.linalg.norm(u0) * t)
        assert np.abs(v - expected).max() <= 4 * steps * EPS32 * np.linalg.norm(wind)
    assert np.linalg.norm(v - wind) < 0.13 * np.linalg.norm(u0)


def test_drag_carries_a_light_particle_with_a_vortex_flow():
    """A particle with strong drag in Air(flows=(Vortex,)) circles with the air: its slip
    balances the centripetal acceleration u_θ²/r of the flow, k s² ≈ u_θ² / r, so
    s ≈ u_θ / √(k r). Allowing twice that: s < 2 u_θ / √(k r), a few per cent of u_θ here."""
    vortex = Vortex(strength=4.0, radius=0.5)
    drag, mass = Drag(1.0, 0.01), 1e-4
    k = 0.5 * 1.2 * 1.0 * 0.01 / mass
    world = drag_world(Air(flows=(vortex,)), position=(1.0, 0.0, 0.0), drag=drag, mass=mass)
    for _ in range(90):
        world.step()
    x, v = world.pool.position.to_numpy()[:1], world.pool.velocity.to_numpy()[0]
    air = evaluate(vortex.field_func(), x)[0]
    r = math.hypot(x[0, 0], x[0, 2])
    u_theta = lamb_oseen(r, 4.0, 0.5)
    assert np.linalg.norm(v - air) < 2.0 * u_theta / math.sqrt(k * r)
    assert np.linalg.norm(air) == pytest.approx(u_theta, rel=1e-4)
    assert 0.5 < r < 2.0  # it went round, neither flung out nor sucked in


def test_bad_fields_are_refused():
    with pytest.raises(EmberError, match="vortex.axis"):
        Vortex(axis=(0.0, 0.0, 0.0))
    with pytest.raises(EmberError, match="vortex.radius"):
        Vortex(radius=0.0)
    with pytest.raises(EmberError, match="curl_noise.scale"):
        CurlNoise(scale=-1.0)
    with pytest.raises(EmberError, match="air.flows"):
        Air(flows=(1.0,))
    with pytest.raises(EmberError, match="strenght"):
        Vortex(strenght=1.0)


def test_cloth_triangles_feel_flow_fields_as_air():
    """A sheet at rest in a vortex's updraft, whose core (R = 200 m) dwarfs the 1 m sheet,
    feels the same air force as in a uniform wind of that updraft: the updraft varies
    by r²/R² < 1e-4 over the sheet, and the air force goes with its square."""
    def forces(air):
        sheet = engine.cloth_grid("cloth", (-0.5, 1.0, -0.5), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), 6, 6, 0.1,
                                  engine.SpringLayer(200.0, 0.0))
        scene = Scene(name="sheet", description="", kinds=(ParticleKind("cloth"),), emitters=(), capacity=36,
                      gravity=(0.0, 0.0, 0.0), air=air, networks=(sheet,))
        world = engine.build(scene, 16, 9)  # held: its fields live as long as it does
        return world.network_stage.node_forces(0.0)

    lifted = forces(Air(flows=(Vortex(center=(0.0, 0.0, 0.0), strength=0.0, radius=200.0, updraft=4.0),)))
    uniform = forces(Air(wind=(0.0, 4.0, 0.0)))
    assert np.allclose(lifted, uniform, rtol=3e-4, atol=1e-6)
    assert lifted[:, 1].sum() > 0.5 * 0.5 * 1.2 * 16.0 * 1.0  # ½ ρ |u|² c_d a, lift up, most of it
