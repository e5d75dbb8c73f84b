"""Gravitation between particles: Newton's third law to the bit, momentum, Kepler, reproducibility."""

import math
import subprocess
import sys

import numpy as np
import pytest
import taichi as ti

import engine
from engine import (
    Burst,
    Drag,
    EmberError,
    Emitter,
    Gravitation,
    KillBox,
    OrbitingDisk,
    ParticleKind,
    Plane,
    Point,
    Scene,
    Sphere,
    Uniform,
)
from engine.report.gravitation import disk_pair
from engine.sim.barnes_hut import GROUP_BODIES
from engine.sim.forces.gravitation import OPENING_ANGLE, TREE_FROM_BODIES, pair_force_scalar

vec3 = ti.math.vec3
U = 2.0 ** -24  # float32 unit roundoff


def body_scene(count, gravitation, kinds=None, emitters=None, fps=30.0, substeps=2, **extra):
    kinds = kinds or (ParticleKind("star", mass=Uniform(0.5, 2.0)),)
    emitters = emitters or (Emitter("star", shape=Sphere(radius=1.0, surface=False),
                                    velocity=Uniform((-0.5,) * 3, (0.5,) * 3), bursts=(Burst(0.0, count),)),)
    return Scene(name="bodies", description="", kinds=kinds, emitters=emitters, capacity=max(count, 1),
                 gravity=(0.0, 0.0, 0.0), gravitation=gravitation, fps=fps, substeps=substeps, **extra)


def direct_accelerations(x, m, eps, g=1.0):
    """(n, 3) float64 a_i = Σ_j G m_j r_ij / (|r_ij|² + ε²)^{3/2}, and (n,) Σ_j of the terms' magnitudes."""
    x, m = x.astype(np.float64), m.astype(np.float64)
    r = x[None, :, :] - x[:, None, :]
    s2 = (r * r).sum(-1) + eps * eps
    w = np.where(s2 > 0.0, g * m[None, :] / np.where(s2 > 0.0, s2, 1.0) ** 1.5, 0.0)
    return (w[..., None] * r).sum(1), (w * np.sqrt((r * r).sum(-1))).sum(1)


def state(world):
    mask = world.pool.live_mask()
    return (world.pool.position.to_numpy()[mask], world.pool.velocity.to_numpy()[mask],
            world.pool.mass.to_numpy()[mask])


def test_pair_forces_are_exactly_opposite():
    """Newton's third law bit for bit: F_ji == −F_ij for random pairs, because q is
    computed from |r|² and m_i m_j, which do not depend on the order of i and j."""
    rng = np.random.default_rng(1)
    n = 4096
    xa, xb = (ti.Vector.field(3, ti.f32, n) for _ in range(2))
    ma, mb = (ti.field(ti.f32, n) for _ in range(2))
    fab, fba = (ti.Vector.field(3, ti.f32, n) for _ in range(2))
    for f in (xa, xb):
        f.from_numpy(rng.normal(size=(n, 3)).astype(np.float32) * 10.0 ** rng.uniform(-3, 3, (n, 1)).astype(np.float32))
    for f in (ma, mb):
        f.from_numpy(10.0 ** rng.uniform(-3, 3, n).astype(np.float32))

    @ti.kernel
    def pairs():
        for k in range(n):
            r = xb[k] - xa[k]
            fab[k] = pair_force_scalar(r.dot(r), ma[k] * mb[k], 0.7, 1e-4) * r
            s = xa[k] - xb[k]
            fba[k] = pair_force_scalar(s.dot(s), mb[k] * ma[k], 0.7, 1e-4) * s

    pairs()
    assert np.array_equal(fab.to_numpy(), -fba.to_numpy())
    assert np.abs(fab.to_numpy()).max() > 0.0


def test_total_momentum_is_conserved_to_rounding():
    """Pair forces cancel exactly, so Σ m_i Δv_i comes only from rounding: each body's
    sum of N pair forces is within γ_N Σ_j |F_ij| of exact (γ_N = N u / (1 − N u),
    Higham, "Accuracy and Stability of Numerical Algorithms", 2002, eq. 4.4), then
    a / m, a dt and v + a dt round once more each (3u), and storing v rounds by u |v|.
    The bound sums that over bodies and steps. The impulses the bodies receive,
    Σ m_i |Δv_i|, are checked to be far larger, so the forces are not negligible."""
    n, eps, g = 512, 0.05, 1.0e-2
    world = engine.build(body_scene(n, Gravitation(("star",), constant=g, softening=eps, method="direct"), fps=60.0,
                                    substeps=1), 16, 9)
    world.step()
    x, v, m = (a.astype(np.float64) for a in state(world))
    p0 = (m[:, None] * v).sum(axis=0)
    bound, impulses = 0.0, 0.0
    gamma = (n + 3) * U / (1 - (n + 3) * U)
    for _ in range(20):
        r = x[None, :, :] - x[:, None, :]
        pair = g * m[:, None] * m[None, :] * np.sqrt((r * r).sum(-1)) / ((r * r).sum(-1) + eps * eps) ** 1.5
        bound += gamma * world.scene.dt * pair.sum() + U * (m * np.abs(v).max(axis=1)).sum()
        world.step()
        before = v
        x, v, m = (a.astype(np.float64) for a in state(world))
        impulses += (m * np.abs(v - before).max(axis=1)).sum()
    drift = np.abs((m[:, None] * v).sum(axis=0) - p0).max()
    assert drift <= bound
    assert impulses > 100 * bound


def two_body_world(integrator, substeps, a=1.0, e=0.5, m1=1.0, m2=0.5, g=1.0, fps=60.0):
    """Bodies at pericenter of an orbit of semi-major axis a [m] and eccentricity e, centre of mass at rest."""
    mu = g * (m1 + m2)
    rp, vp = a * (1 - e), math.sqrt(mu * (1 + e) / (a * (1 - e)))  # vis-viva at pericenter
    kinds = (ParticleKind("heavy", mass=m1), ParticleKind("light", mass=m2))
    share1, share2 = m2 / (m1 + m2), m1 / (m1 + m2)  # each body's part of the separation
    emitters = (Emitter("heavy", shape=Point((-rp * share1, 0.0, 0.0)), velocity=(0.0, -vp * share1, 0.0),
                        bursts=(Burst(0.0, 1),)),
                Emitter("light", shape=Point((rp * share2, 0.0, 0.0)), velocity=(0.0, vp * share2, 0.0),
                        bursts=(Burst(0.0, 1),)))
    scene = body_scene(2, Gravitation(("heavy", "light"), constant=g, softening=0.0), kinds=kinds, emitters=emitters,
                       fps=fps, substeps=substeps)
    return engine.build(scene, 16, 9, integrator=integrator), 2 * math.pi * math.sqrt(a ** 3 / mu)


def measured_period(world, periods):
    """Mean time between the separation's crossings of its starting direction (y = 0 upward, x > 0)."""
    world.step()  # the emission frame: bodies born at t = 0 and moved one frame
    times = []
    prev_t, prev_y = None, None
    while len(times) < periods + 1 and world.time < 100.0:
        x = world.pool.position.to_numpy()
        kinds = world.pool.kind.to_numpy()
        d = x[kinds == 1][0] - x[kinds == 0][0]
        if prev_y is not None and prev_y < 0.0 <= d[1] and d[0] > 0.0:
            times.append(prev_t + (world.time - prev_t) * (-prev_y) / (d[1] - prev_y))  # linear: y'' = 0 there
        prev_t, prev_y = world.time, d[1]
        world.step()
    return (times[-1] - times[0]) / (len(times) - 1) if len(times) > 1 else (times[0] if times else math.nan)


@pytest.mark.parametrize("integrator", ["velocity-verlet", "symplectic-euler"])
def test_two_body_period_follows_keplers_third_law(integrator):
    """T = 2π √(a³ / (G (m1 + m2))) for an e = 0.5 orbit. The first crossing is
    one period after the start at pericenter, so the mean of two periods is
    compared. Both methods are symplectic, so the orbit does not decay; their
    period error shrinks as dt² (for symplectic Euler too: its first-order error
    is a phase shift that cancels over a closed orbit). Measured at 60 fps with
    8 substeps (dt = T / 2460): 2.1e-5 T for velocity Verlet, 6.3e-5 T for
    symplectic Euler, and four times that at 4 substeps. The bound allows
    three times the measured error; halving the step must shrink it at least
    threefold (dt² gives four), which tells convergence from coincidence."""
    errors = []
    for substeps in (4, 8):
        world, period = two_body_world(integrator, substeps)
        errors.append(abs(measured_period(world, 2) - period) / period)
    assert errors[1] < 2e-4
    assert errors[1] < errors[0] / 3


def test_stage_state_is_identical_across_runs():
    """Two builds of one scene (bodies with lifespans, drag, a floor and a kill box)
    give the same bits: the body list is compacted in slot order and every body
    sums its pairs in that order, with no atomics."""
    kind = ParticleKind("star", mass=Uniform(0.5, 2.0), lifespan=Uniform(0.3, 2.0), drag=Drag(0.5, 0.01))
    emitter = Emitter("star", shape=Sphere(radius=1.0, surface=False), velocity=Uniform((-2.0,) * 3, (2.0,) * 3),
                      rate=300.0)
    scene = body_scene(400, Gravitation(("star",), constant=0.5, softening=0.05), kinds=(kind,), emitters=(emitter,),
                       colliders=(Plane((0.0, -0.8, 0.0), (0.0, 1.0, 0.0)),),
                       bounds=KillBox((-1.5, -2.0, -1.5), (1.5, 2.0, 1.5)))
    runs = []
    for _ in range(2):
        world = engine.build(scene, 16, 9)
        for _ in range(30):
            world.step()
        runs.append((world.pool.position.to_numpy(), world.pool.velocity.to_numpy(), world.pool.state.to_numpy(),
                     world.stats()))
    assert runs[0][3]["died"] > 0  # lifespans, the kill box or both took part
    for a, b in zip(runs[0][:3], runs[1][:3]):
        assert np.array_equal(a, b)
    assert runs[0][3] == runs[1][3]


STATE_HASH = """
import hashlib, sys
import engine
from engine import Burst, Emitter, Gravitation, ParticleKind, Scene, Sphere, Uniform
engine.init("cpu", threads=int(sys.argv[1]))
kind = ParticleKind("star", mass=Uniform(0.5, 2.0))
scene = Scene(name="bodies", description="", kinds=(kind,), capacity=700, gravity=(0.0, 0.0, 0.0),
              emitters=(Emitter("star", shape=Sphere(radius=1.0, surface=False),
                                velocity=Uniform((-0.5,) * 3, (0.5,) * 3), bursts=(Burst(0.0, 700),)),),
              gravitation=Gravitation(("star",), constant=0.05, softening=0.05, method=sys.argv[3]), substeps=3)
world = engine.build(scene, 16, 9, integrator=sys.argv[2])
for _ in range(10):
    world.step()
print(hashlib.sha256(world.pool.position.to_numpy().tobytes() + world.pool.velocity.to_numpy().tobytes()).hexdigest())
"""


@pytest.mark.parametrize("integrator, method", [("symplectic-euler", "direct"), ("velocity-verlet", "direct"),
                                                ("velocity-verlet", "tree")])
def test_stage_state_is_identical_with_one_and_two_threads(integrator, method):
    """700 bodies over 10 frames in separate processes with 1 and 2 worker threads:
    the same bits, because each body's sum has a fixed order whatever the schedule
    (the tree's too: a serial build, then each body's terms in the tree's order;
    velocity Verlet runs both of the stage's tree kernels, the force pass and the
    substep)."""
    hashes = [subprocess.run([sys.executable, "-c", STATE_HASH, str(threads), integrator, method], check=True,
                             capture_output=True, text=True).stdout.split()[-1] for threads in (1, 2)]
    assert hashes[0] == hashes[1]


@pytest.mark.parametrize("integrator", ["symplectic-euler", "velocity-verlet"])
def test_checkpoint_restore_continues_the_bodies_bit_for_bit(tmp_path, integrator):
    """The stage keeps nothing between frames that a checkpoint misses: a restored
    world retraces the same positions and velocities."""
    from engine.build import checkpoint

    world = engine.build(body_scene(300, Gravitation(("star",), constant=0.3, softening=0.05)), 16, 9,
                         integrator=integrator)
    for _ in range(4):
        world.step()
    path = checkpoint.save(world, tmp_path / "bodies.npz")
    runs = []
    for restore in (False, True):
        if restore:
            checkpoint.restore(world, path)
        for _ in range(4):
            world.step()
        runs.append(world.pool.position.to_numpy().tobytes() + world.pool.velocity.to_numpy().tobytes())
    assert runs[0] == runs[1]


@pytest.fixture(scope="module")
def disk_pair_at_rest():
    """A disk pair of 2 × 400 stars and its nuclei, emitted and not yet moved, under the tree:
    the world (which owns the fields), its gravitation stage, the exact (float64)
    accelerations and the sums of the pair terms' magnitudes."""
    world = engine.build(disk_pair(802, "tree", substeps=2), 16, 9)
    world.lifecycle.run(0, 0.0, world.frame_dt)
    stage = world.gravitation
    stage.force_pass(True)
    slots = stage.slots()
    exact, magnitudes = direct_accelerations(world.pool.position.to_numpy()[slots],
                                             world.pool.mass.to_numpy()[slots], 0.2)
    return world, stage, exact, magnitudes


def tree_accelerations(stage, theta):
    stage.tree.set_opening_angle(theta)
    try:
        return stage.force_pass(True).astype(np.float64)
    finally:
        stage.tree.set_opening_angle(stage.spec.opening_angle)


def relative_rms(a, exact):
    return math.sqrt(((a - exact) ** 2).sum() / (exact ** 2).sum())


def monopole_bounds(tree, g=1.0):
    """(n,) bound [m/s²] on each body's force error, in body order: the walk of the
    tree's groups, redone here, summing for every node a group accepts the bound of
    Salmon & Warren ("Skeletons from the treecode closet", J. Comput. Phys. 111, 136,
    1994, eq. 29 with p = 1: the monopole about the centre of mass has no dipole)

        |Δa| ≤ G / (d² (1 − b/d)²) · (3 B₂ / d² − 2 B₃ / d³),

    d the body's distance to the node's centre of mass, b the farthest of the
    node's bodies from it, B_k = Σ m_j |x_j − x_c|^k. It is Newton's kernel; the
    Plummer kernel's expansion is Newton's at √(d² + ε²) > d, so it holds there
    too (the test's ε = 0.2 is as large as the nodes). Opened leaves add nothing:
    their pairs are exact."""
    bodies, nodes = (int(c) for c in tree.tree_counts[None])
    source = tree.tree_source.to_numpy().astype(np.float64)
    point, body = source[:nodes], source[tree.first_body:tree.first_body + bodies]
    link = tree.node_link.to_numpy()[:nodes]
    opening2 = link[:, 3].view(np.float32)
    first = link[:, 1]
    end = np.where(link[:, 0] < nodes, first[np.minimum(link[:, 0], nodes - 1)], bodies)  # subtrees are runs
    moments = np.zeros((nodes, 3))  # b, B2, B3
    for j in range(nodes):
        members = body[first[j]:end[j]]
        distance = np.linalg.norm(members[:, :3] - point[j, :3], axis=1)
        moments[j] = distance.max(), (members[:, 3] * distance ** 2).sum(), (members[:, 3] * distance ** 3).sum()
    low, high = tree.group_low.to_numpy(), tree.group_high.to_numpy()
    sorted_bound = np.zeros(bodies)
    for group in range((bodies + GROUP_BODIES - 1) // GROUP_BODIES):
        rows = slice(group * GROUP_BODIES, min(bodies, (group + 1) * GROUP_BODIES))
        j = 0
        while j < nodes:
            centre = point[j, :3]
            gap = np.maximum(np.maximum(low[group] - centre, centre - high[group]), 0.0)
            if opening2[j] < gap @ gap:
                d = np.linalg.norm(centre - body[rows, :3], axis=1)
                b, b2, b3 = moments[j]
                assert np.all(b < d)  # the criterion keeps every accepted node's bodies closer to it than the body
                sorted_bound[rows] += g / (d * d * (1.0 - b / d) ** 2) * (3.0 * b2 / d ** 2 - 2.0 * b3 / d ** 3)
                j = link[j, 0]
            else:
                j = link[j, 0] if link[j, 2] > 0 else j + 1
    bound = np.zeros(bodies)
    bound[tree.tree_order.to_numpy()[:bodies]] = sorted_bound
    return bound


def test_tree_force_is_within_the_monopole_error_bound(disk_pair_at_rest):
    """At the default θ every body's force error is below the sum of the
    Salmon-Warren bounds of the nodes its group took as one body (see
    monopole_bounds), plus float32 rounding: a sum of K terms is within
    γ_K Σ |term| of exact (γ_K = K u / (1 − K u), Higham 2002, eq. 4.4), K at
    most the n bodies plus the few roundings of each term, doubled because a
    monopole term's own inputs (centre of mass, mass) are rounded sums too.
    Measured: errors 0.08 of the bound in the median, 0.32 at most; the bound
    is 0.35 % of |a| in the median, so it says something, and thirty times the
    rounding allowance, so the bound and not the allowance holds the errors."""
    _world, stage, exact, magnitudes = disk_pair_at_rest
    a = tree_accelerations(stage, OPENING_ANGLE)
    n = len(a)
    bound = monopole_bounds(stage.tree)
    rounding = 2.0 * (n + 8) * U / (1 - (n + 8) * U) * magnitudes
    error = np.linalg.norm(a - exact, axis=1)
    assert np.all(error <= bound + rounding)
    assert np.median(bound / np.linalg.norm(exact, axis=1)) < 0.01
    assert np.median(bound) > 10 * np.median(rounding)


def test_tree_converges_to_the_direct_sum_as_the_opening_angle_shrinks(disk_pair_at_rest):
    """The monopole's first neglected term is the quadrupole, of relative size
    (b/d)² ≤ θ² (b ≤ size for the nodes accepted at d > size / θ), so halving θ
    should cut the error about fourfold: measured 4.3, 4.8, 7.1 from θ = 0.8 to
    0.1 (RMS 4.4e-4 to 3.0e-6 of |a|). Each halving must cut it at least
    2.5-fold, and at θ = 0.01, where only nodes a hundred sizes away act as one
    body, the tree is the direct sum to float32 rounding (measured 2.4e-7)."""
    _world, stage, exact, _ = disk_pair_at_rest
    errors = [relative_rms(tree_accelerations(stage, theta), exact) for theta in (0.8, 0.4, 0.2, 0.1)]
    assert all(coarse > 2.5 * fine for coarse, fine in zip(errors, errors[1:]))
    assert relative_rms(tree_accelerations(stage, 0.01), exact) < 1e-6


def test_momentum_drift_under_the_tree_is_bounded():
    """A body and a distant node do not pull each other equally under the tree,
    so total momentum drifts, unlike the direct sum's (rounding only). Over 30
    frames (1 s) of the disk pair with 2 × 300 stars at the default θ, the
    largest |ΔP| was measured at 1.4e-3 of Σ m|v| (the galaxy preset, 7002
    bodies over its 12 s: see the README); the bound allows three times that.
    That it moves at all (above 1e-5, a hundred times the direct sum's
    rounding here) shows the test watches the tree."""
    world = engine.build(disk_pair(602, "tree", substeps=2), 16, 9)
    world.step()

    def momentum():
        mask = world.pool.live_mask()
        v, m = world.pool.velocity.to_numpy()[mask].astype(np.float64), world.pool.mass.to_numpy()[mask]
        return (m[:, None] * v).sum(axis=0), (m * np.linalg.norm(v, axis=1)).sum()

    p0, scale = momentum()
    drift = 0.0
    for _ in range(30):
        world.step()
        drift = max(drift, np.abs(momentum()[0] - p0).max() / scale)
    assert 1e-5 < drift < 3 * 1.4e-3


def test_auto_walks_the_tree_from_the_crossover_on():
    spec = Gravitation(("star",))
    assert spec.method == "auto" and spec.opening_angle == OPENING_ANGLE
    assert not spec.tree_for(TREE_FROM_BODIES - 1) and spec.tree_for(TREE_FROM_BODIES)
    assert not spec.uses_tree(TREE_FROM_BODIES - 1) and spec.uses_tree(TREE_FROM_BODIES)
    assert Gravitation(("star",), method="tree").tree_for(2)
    assert not Gravitation(("star",), method="direct").uses_tree(10 ** 6)


def test_lone_body_moves_exactly_like_a_free_particle():
    """The stage runs the solver's own per-particle substep: with no partner the
    gravitational kick is v += 0, so a body under gravity and drag bouncing on a
    floor follows the fused solver's free particle bit for bit."""
    def run(gravitation):
        kind = ParticleKind("p", drag=Drag(0.47, 0.01), mass=0.2, lifespan=1.5)
        scene = Scene(name="lone", description="", kinds=(kind,), capacity=1,
                      emitters=(Emitter("p", shape=Point((0.0, 1.0, 0.0)), velocity=(3.0, 4.0, -1.0),
                                        bursts=(Burst(0.0, 1),)),),
                      colliders=(Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), elasticity=0.6),), gravitation=gravitation)
        world = engine.build(scene, 16, 9)
        track = []
        for _ in range(50):
            world.step()
            track.append((world.pool.position.to_numpy().copy(), world.pool.state.to_numpy().copy()))
        return track

    free, body = run(None), run(Gravitation(("p",)))
    for (xf, sf), (xb, sb) in zip(free, body):
        assert np.array_equal(xf, xb) and np.array_equal(sf, sb)


def test_orbiting_disk_starts_on_circular_orbits():
    """Stars of an OrbitingDisk around a body of G·M with the same softening move with
    v_c(r) = √(G M r² / (r² + ε²)^{3/2}) perpendicular to r, plus the emitter's velocity."""
    gm, eps, bulk = 2.0, 0.1, np.array([0.3, 0.0, -0.2])
    disk = OrbitingDisk(center=(1.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), radius=2.0, inner=0.2, gm=gm, softening=eps)
    scene = Scene(name="disk", description="", kinds=(ParticleKind("s"),), capacity=256, gravity=(0.0, 0.0, 0.0),
                  emitters=(Emitter("s", shape=disk, velocity=tuple(bulk), bursts=(Burst(0.0, 256),)),))
    world = engine.build(scene, 16, 9)
    world.lifecycle.run(0, 0.0, world.frame_dt)
    x = world.pool.position.to_numpy().astype(np.float64) - [1.0, 0.0, 0.0]
    v = world.pool.velocity.to_numpy().astype(np.float64) - bulk
    r = np.linalg.norm(x, axis=1)
    expected = np.sqrt(gm * r * r / (r * r + eps * eps) ** 1.5)
    # float32 positions and velocities: a few ulp of values of order 1.
    assert np.allclose(np.linalg.norm(v, axis=1), expected, rtol=1e-5)
    assert np.abs((x * v).sum(axis=1)).max() < 1e-5 * (r * expected).max()
    assert np.all(np.cross(x, v)[:, 2] > 0)  # counter-clockwise about the normal
    assert r.min() >= 0.2 - 1e-6 and r.max() <= 2.0 + 1e-6


def test_bad_gravitation_is_refused_before_building():
    with pytest.raises(EmberError, match="at least one"):
        Gravitation(())
    with pytest.raises(EmberError, match="constant"):
        Gravitation(("a",), constant=-1.0)
    with pytest.raises(EmberError, match="softening"):
        Gravitation(("a",), softening=-0.1)
    with pytest.raises(EmberError, match="method must be one of auto, direct, tree, got 'treee'; did you mean"):
        Gravitation(("a",), method="treee")
    for theta in (0.0, 1.5, math.nan):
        with pytest.raises(EmberError, match="opening_angle"):
            Gravitation(("a",), opening_angle=theta)
    with pytest.raises(EmberError, match="unknown particle kind 'planet'"):
        body_scene(4, Gravitation(("planet",)))
    with pytest.raises(EmberError, match="supports the integrators"):
        engine.build(body_scene(4, Gravitation(("star",))), 16, 9, integrator="rk4")
