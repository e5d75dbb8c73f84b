"""Spring-damper networks: the seed's force, momentum, oscillation period, pins, statics, presets."""

import math

import numpy as np
import pytest

import engine
from engine import ParticleKind, Plane, Scene
from engine.app.discovery import load_scene
from engine.render.looks import Hidden
from engine.sim.springs import Pin, SpringLayer, SpringNetwork, cloth_grid, rope, soft_lattice

EPS32 = float(np.finfo(np.float32).eps)


def network_world(network, gravity=(0.0, 0.0, 0.0), fps=30.0, substeps=8, colliders=(), **scene):
    kind = ParticleKind(network.kind, look=Hidden())
    return engine.build(Scene(name="net", description="", kinds=(kind,), emitters=(), networks=(network,),
                              capacity=network.node_count, gravity=gravity, fps=fps, substeps=substeps,
                              colliders=colliders, **scene), 32, 18)


def random_network(seed=0, nodes=60, springs=240):
    rng = np.random.default_rng(seed)
    ends = rng.integers(0, nodes, size=(springs, 2))
    ends = ends[ends[:, 0] != ends[:, 1]]
    return SpringNetwork("node", positions=rng.normal(size=(nodes, 3)), springs=ends,
                         stiffness=rng.uniform(10, 1000, len(ends)), damping=rng.uniform(0, 5, len(ends)),
                         rest_lengths=rng.uniform(0.0, 2.0, len(ends)), masses=rng.uniform(0.1, 1.0, nodes),
                         velocities=rng.normal(size=(nodes, 3)))


def test_spring_forces_are_the_seeds_formula_and_sum_to_zero():
    network = random_network()
    world = network_world(network)
    forces = world.network_stage.node_forces()
    # The seed's f1 = -(k_s (|r1 - r2| - l) + k_d (v1 - v2) . e) e, in float64, gathered per node.
    x, v = network.positions, network.velocities
    d = x[network.springs[:, 0]] - x[network.springs[:, 1]]
    length = np.linalg.norm(d, axis=1)
    e = d / length[:, None]
    closing = np.einsum("ij,ij->i", v[network.springs[:, 0]] - v[network.springs[:, 1]], e)
    f1 = -(network.stiffness * (length - network.rest_lengths) + network.damping * closing)[:, None] * e
    expected = np.zeros_like(x)
    np.add.at(expected, network.springs[:, 0], f1)
    np.add.at(expected, network.springs[:, 1], -f1)
    scale = np.abs(f1).sum()
    assert np.allclose(forces, expected, atol=1e-5 * np.abs(f1).max())
    # Internal forces cancel: each spring adds +f and -f. What remains is float32
    # rounding, at most one eps per addition of each spring's force, twice.
    assert np.abs(forces.sum(axis=0)).max() <= 2 * EPS32 * scale


def test_zero_length_spring_gives_no_nan():
    network = SpringNetwork("node", positions=[(0, 0, 0), (0, 0, 0), (1, 0, 0)], springs=[(0, 1), (1, 2)],
                            stiffness=100.0, damping=1.0, rest_lengths=[0.0, 1.0])
    world = network_world(network)
    assert np.isfinite(world.network_stage.node_forces()).all()
    for _ in range(10):
        world.step()
    assert world.stats()["nonfinite"] == 0 and np.isfinite(world.network_stage.node_positions()).all()


def test_undamped_spring_period():
    """A mass m on a spring k to a fixed point oscillates with T = 2 pi sqrt(m / k).
    Symplectic Euler oscillates at omega_h with cos(omega_h h) = 1 - (omega h)^2 / 2:
    the period is longer by (omega h)^2 / 24 + O(h^4), 0.17 % here. Zero
    crossings found by linear interpolation between steps are exact to
    O(h^2) of the step: well below that."""
    m, k, amplitude = 0.5, 200.0, 0.1
    omega = math.sqrt(k / m)
    h = 0.005  # omega h = 0.1
    network = SpringNetwork("node", positions=[(0, 0, 0), (1 + amplitude, 0, 0)], springs=[(0, 1)],
                            stiffness=k, damping=0.0, rest_lengths=[1.0], masses=[1.0, m], pins=(Pin((0,)),))
    world = network_world(network, fps=1 / h, substeps=1)
    xs = []
    for _ in range(2000):  # 10 s, 14 periods
        world.step()
        xs.append(world.network_stage.node_positions()[1, 0] - 1.0)
    xs = np.array(xs)
    i = np.nonzero((xs[:-1] > 0) & (xs[1:] <= 0))[0]
    crossings = i + xs[i] / (xs[i] - xs[i + 1])
    period = np.diff(crossings).mean() * h
    discrete = 2 * math.pi * h / math.acos(1 - (omega * h) ** 2 / 2)
    assert period == pytest.approx(discrete, rel=2e-4)
    assert period == pytest.approx(2 * math.pi / omega, rel=(omega * h) ** 2 / 24 * 1.1)
    assert np.abs(xs).max() <= amplitude * 1.01, "symplectic Euler keeps the energy bounded"


def test_pinned_nodes_do_not_move_and_paths_are_followed():
    sheet = cloth_grid("node", (0, 2, 0), (1, 0, 0), (0, 0, 1), 8, 8, 0.1, SpringLayer(50, 0.1),
                       SpringLayer(10), SpringLayer(1), pins=(Pin((0, 7)),))
    world = network_world(sheet, gravity=(0, -9.81, 0), substeps=16)
    start = world.network_stage.node_positions().copy()
    for _ in range(30):
        world.step()
    now = world.network_stage.node_positions()
    assert np.array_equal(now[[0, 7]], start[[0, 7]])
    assert now[:, 1].min() < start[:, 1].min() - 0.1, "the rest of the sheet fell"


def static_heights(cord, g):
    """Equilibrium heights of a vertical rope pinned at node 0: along the line
    every spring is linear in the heights, so statics is one linear solve,
    K y = f, with the structural and the bending springs both included."""
    n = cord.node_count
    stiffness = np.zeros((n, n))
    load = -cord.masses * g
    for (a, b), k, rest in zip(cord.springs, cord.stiffness, cord.rest_lengths):
        # a above b: force on a is -k ((y_a - y_b) - rest), on b the opposite.
        stiffness[a, a] += k
        stiffness[a, b] -= k
        stiffness[b, b] += k
        stiffness[b, a] -= k
        load[a] += k * rest
        load[b] -= k * rest
    free = np.arange(1, n)
    y0 = cord.positions[0, 1]
    rhs = load[free] - stiffness[np.ix_(free, [0])][:, 0] * y0
    return np.concatenate([[y0], np.linalg.solve(stiffness[np.ix_(free, free)], rhs)])


def test_hanging_rope_stretches_by_its_static_extension():
    """At rest each link carries the weight below it, shared with the bending
    springs alongside; dampers at rest exert nothing. The simulated rope,
    settled by its dampers, must match the linear statics to 1e-4 of its
    length (float32 positions resolve 1e-7), and stay within 2 % of its
    rest length."""
    k, segments, mass, g = 2000.0, 20, 0.4, 9.81
    cord = rope("node", (0, 3, 0), (0, 1, 0), segments, mass, SpringLayer(k, 3.0), SpringLayer(5.0, 0.05),
                pins=(Pin((0,)),))
    world = network_world(cord, gravity=(0, -g, 0), fps=30, substeps=20)
    for _ in range(450):  # 15 s: the slowest mode has decayed
        world.step()
    x = world.network_stage.node_positions()
    expected = static_heights(cord, g)
    assert np.abs(x[:, 1] - expected).max() < 1e-4 * 2.0
    assert np.allclose(x[:, [0, 2]], 0.0)
    length = np.linalg.norm(np.diff(x, axis=0), axis=1).sum()
    assert (length - 2.0) / 2.0 < 0.02, "within 2 % of its rest length"


def test_soft_lattice_rests_on_the_ground():
    block = soft_lattice("node", (0, 0.5, 0), (0.4, 0.4, 0.4), (4, 4, 4), 1.0, SpringLayer(800, 2.0),
                         SpringLayer(400, 1.0), SpringLayer(50, 0.2))
    # 60 substeps: dt = 0.56 ms, inside the explicit limit of this lattice's stiffest mode (about 1.3 ms).
    world = network_world(block, gravity=(0, -9.81, 0), substeps=60, colliders=(Plane(elasticity=0.0),))
    for _ in range(90):
        world.step()
    x = world.network_stage.node_positions()
    assert x[:, 1].min() >= 0.0 and x[:, 1].max() < 0.45
    assert world.max_spring_stretch() < 0.1 and np.ptp(x[:, 1]) > 0.3, "still a block, not a puddle"


@pytest.mark.parametrize("name, bound", [("cloth", 0.15), ("rope", 0.08), ("flag", 0.15)])
def test_presets_run_ten_seconds_finite_with_bounded_stretch(name, bound):
    """Defaults for 10 simulated seconds: no NaN, springs held near their rest length.

    ``bound`` is for the 99th percentile over the frames of the most stretched
    spring (cloth and flag: 15 %; rope: 8 %, its peak while the swaying anchor
    whips it, 0.2 % hanging at rest), and twice ``bound`` for the single worst
    frame. The worst frame is a tail statistic of a chaotic motion: for the
    flag in its gusts, changing the wind by 1 to 5 mm/s moves it between 13 %
    and 19 % (0 to 2 of 300 frames above 15 %) while the 99th percentile stays
    between 11.5 % and 14.4 %; and a cloth that goes unstable stretches without
    bound, hundreds of per cent within frames, so 2 x ``bound`` still catches it.
    """
    scene = load_scene(name)
    world = engine.build(scene, 32, 18)
    stretch = []
    for _frame in range(round(10 * scene.fps)):
        world.step()
        stretch.append(world.max_spring_stretch())
    assert world.stats()["nonfinite"] == 0
    assert np.isfinite(world.network_stage.node_positions()).all()
    assert np.quantile(stretch, 0.99) < bound
    assert max(stretch) < 2 * bound


def test_network_positions_are_deterministic():
    runs = []
    for _ in range(2):
        world = engine.build(load_scene("cloth"), 32, 18)
        for _ in range(20):
            world.step()
        runs.append(world.network_stage.node_positions())
    assert np.array_equal(runs[0], runs[1])


def test_cloth_drapes_over_the_ball_without_passing_through():
    scene = load_scene("cloth")
    ball = next(c for c in scene.colliders if c.name == "ball")
    world = engine.build(scene, 32, 18)
    for _ in range(90):
        world.step()
    x = world.network_stage.node_positions()
    distance = np.linalg.norm(x - np.array(ball.center), axis=1)
    assert distance.min() >= ball.radius, "no node inside the ball"
    assert x[:, 1].max() < ball.center[1] + ball.radius + 0.05, "resting on top of it"


@pytest.mark.parametrize("bad, message", [
    (lambda: SpringNetwork("n", [(0, 0, 0)], [(0, 0)]), "joins a node to itself"),
    (lambda: SpringNetwork("n", [(0, 0, 0), (1, 0, 0)], [(0, 2)]), "index outside"),
    (lambda: SpringNetwork("n", [(0, 0, 0), (1, 0, 0)], [(0, 1)], stiffness=-1.0), "stiffness must be >= 0"),
    (lambda: SpringNetwork("n", [(0, 0, 0), (1, 0, 0)], [(0, 1)], masses=0.0), "masses must be > 0"),
    (lambda: SpringNetwork("n", [(0, 0, float("nan"))], []), "finite"),
])
def test_bad_networks_are_refused(bad, message):
    with pytest.raises(engine.EmberError, match=message):
        bad()


def test_a_rope_sheds_sparks_into_the_same_pool():
    """Network nodes and free particles share one pool: trails on the rope's
    kind emit sparks, which move in the particle stage and die, while the
    reserved node slots never enter the free list."""
    from engine import Gaussian, Trail

    cord = rope("cord", (0, 2, 0), (1, 2, 0), 10, 0.2, SpringLayer(2000, 1.0), pins=(Pin((0,)),))
    trail = Trail("spark", rate=25.0, velocity=Gaussian((0, 0, 0), 1.0))
    kinds = (ParticleKind("cord", look=Hidden(), trails=(trail,)),
             ParticleKind("spark", lifespan=0.3))
    world = engine.build(Scene(name="mixed", description="", kinds=kinds, emitters=(), networks=(cord,),
                               capacity=2000, fps=30, substeps=20), 32, 18)
    for _ in range(60):
        world.step()
        world.pool.check_invariants()
    stats = world.stats()
    sparks = stats["spawned"] - cord.node_count
    # The first frame places the nodes; after 59 more each has age 59/30 s.
    assert sparks == 11 * math.floor(25.0 * 59 / 30), "every node emitted floor(rate x age) sparks"
    # Slots: every one handed out and not yet released is held, the dying ones included ...
    assert world.pool.alive_count() == cord.node_count + sparks - stats["died"]
    # ... while the live count leaves out those that died in the last frame's motion.
    assert stats["alive"] == int(world.pool.live_mask().sum()) < world.pool.alive_count()
    assert (world.pool.state.to_numpy()[: cord.node_count] == 1).all(), "the nodes are all alive"
