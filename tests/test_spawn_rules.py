"""Spawn rules: children that take the parent's colour, size and own attributes, counts drawn per
parent, a share of parents a rule fires for, contact rules for named colliders, and rules at an age."""

import numpy as np
import pytest

import engine
from engine import Burst, Choice, Emitter, ParticleKind, Plane, Point, Scene, Spawn, Sprite, Trail, Uniform
from engine.errors import EmberError

PARENTS = 400


def family() -> Scene:
    parent = ParticleKind(
        "parent", lifespan=Uniform(0.1, 0.2), color=Uniform((0.1, 0.1, 0.1), (1.0, 1.0, 1.0)),
        size=Uniform(0.05, 0.2), attributes={"heat": Uniform(100.0, 900.0)}, look=Sprite(),
        on_death=(Spawn("child", 3, inherit_color=True, inherit_size=0.5, inherit_attributes=("heat",)),
                  Spawn("counted", Uniform(1.0, 5.0)),  # 1 to 4 a parent, 2.5 on average
                  Spawn("rare", 1, probability=0.3)),
        trails=(Trail("trailing", rate=40.0, inherit_color=True),),
    )
    kinds = (parent,) + tuple(ParticleKind(name, color=(0.5, 0.5, 0.5), size=0.3, look=Sprite())
                              for name in ("child", "counted", "rare", "trailing"))
    return Scene(name="family", description="", kinds=kinds, capacity=8_000, gravity=(0.0, 0.0, 0.0),
                 emitters=(Emitter("parent", shape=Point(), velocity=Uniform((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)),
                                   bursts=(Burst(0.0, PARENTS),)),))


@pytest.fixture(scope="module")
def grown():
    """The family after its parents' first frame (``parents``: their colour, size and heat) and after
    every parent has died (``world``)."""
    world = engine.build(family(), 32, 18, seed=7)
    world.step()
    pool = world.pool
    alive = pool.live_mask() & (pool.kind.to_numpy() == 0)
    parents = {"color": pool.color.to_numpy()[alive], "size": pool.size.to_numpy()[alive],
               "heat": pool.custom["heat"].to_numpy()[alive]}
    assert len(parents["color"]) == PARENTS
    for _ in range(9):  # 0.3 s: every parent (0.1 to 0.2 s) has died and its children are born
        world.step()
    return world, parents


def of_kind(world, index):
    pool = world.pool
    keep = pool.live_mask() & (pool.kind.to_numpy() == index)
    return {"color": pool.color.to_numpy()[keep], "size": pool.size.to_numpy()[keep],
            "heat": pool.custom["heat"].to_numpy()[keep]}


def test_children_take_their_parent_s_colour_size_and_heat(grown):
    world, parents = grown
    assert not (world.pool.live_mask() & (world.pool.kind.to_numpy() == 0)).any(), "every parent has died"
    children = of_kind(world, 1)
    assert len(children["color"]) == 3 * PARENTS
    # The parents' colours are continuous draws, so a colour names its parent: each one three times.
    index = {tuple(c): k for k, c in enumerate(parents["color"])}
    assert len(index) == PARENTS
    owners = np.array([index[tuple(c)] for c in children["color"]])
    assert np.bincount(owners, minlength=PARENTS).tolist() == [3] * PARENTS
    # Copies, not draws: exactly half the parent's size and the same heat.
    np.testing.assert_array_equal(children["size"], parents["size"][owners] * np.float32(0.5))
    np.testing.assert_array_equal(children["heat"], parents["heat"][owners])
    # A trail's children take the colour of the parent they rode on.
    trailing = of_kind(world, 4)
    assert len(trailing["color"]) > PARENTS
    assert all(tuple(c) in index for c in trailing["color"])


def test_drawn_counts_and_probability_have_their_expected_totals(grown):
    world, _ = grown
    counted = len(of_kind(world, 2)["color"])
    rare = len(of_kind(world, 3)["color"])
    # floor(U(1, 5)) is 1..4 with equal chances: mean 2.5, variance 1.25; five standard errors.
    assert abs(counted - 2.5 * PARENTS) < 5.0 * np.sqrt(1.25 * PARENTS)
    # Each parent fires with chance 0.3: binomial, five standard errors.
    assert abs(rare - 0.3 * PARENTS) < 5.0 * np.sqrt(0.3 * 0.7 * PARENTS)
    assert world.stats()["dropped"] == 0


def test_a_contact_rule_fires_for_the_colliders_it_names_and_an_age_rule_once():
    # Thrown sideways from 1 m up at 3 m/s, a piece reaches the wall at x = 0.5 m after 0.17 s, 0.14 m
    # lower; at 0.2 m/s it lands on the floor after 0.45 s, 9 cm out. Each dies at its first touch.
    thrown = ParticleKind(
        "thrown", die_on_contact=True, lifespan=3.0,
        on_contact=(Spawn("off_wall", 1, colliders=("wall",)), Spawn("off_floor", 1, colliders=("floor",)),
                    Spawn("off_any", 1)),
        on_age=(Spawn("at_tenth", 2, age=0.1),))
    kinds = (thrown,) + tuple(ParticleKind(name, look=Sprite(), collides=False) for name in
                              ("off_wall", "off_floor", "off_any", "at_tenth"))
    scene = Scene(name="walls", description="", kinds=kinds, capacity=4_000, gravity=(0.0, -9.81, 0.0),
                  colliders=(Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), name="floor"),
                             Plane((0.5, 0.0, 0.0), (-1.0, 0.0, 0.0), name="wall")),
                  emitters=(Emitter("thrown", shape=Point((0.0, 1.0, 0.0)), bursts=(Burst(0.0, 300),),
                                    velocity=Choice(((0.2, 0.0, 0.0), (3.0, 0.0, 0.0)))),))
    world = engine.build(scene, 32, 18, seed=3)
    world.step()
    fast = int((world.pool.velocity.to_numpy()[world.pool.live_mask()][:, 0] > 1.0).sum())
    assert 100 < fast < 200
    for _ in range(20):  # 0.7 s: every one has touched the wall or the floor
        world.step()
    live, kind = world.pool.live_mask(), world.pool.kind.to_numpy()
    wall, floor, anything, tenth = ((live & (kind == k)).sum() for k in (1, 2, 3, 4))
    assert not (live & (kind == 0)).any()
    assert (wall, floor, anything) == (fast, 300 - fast, 300), "a child per touch, of the collider touched"
    # At 0.1 s every one still flies: two children each, and only once.
    assert tenth == 2 * 300


@pytest.mark.parametrize("make, message", [
    (lambda: Spawn("p", 1, probability=1.5), "spawn.probability must be in [0, 1]"),
    (lambda: Spawn("p", Uniform(-2.0, 1.0)), "spawn.count must be >= 0"),
    (lambda: Spawn("p", 1, inherit_size=-1.0), "spawn.inherit_size must be >= 0"),
    (lambda: Spawn("p", 1, inherit_attributes="heat"), "spawn.inherit_attributes must be attribute names"),
    (lambda: Spawn("p", 1, colliders=5), "spawn.colliders must be collider names, got 5"),
    (lambda: Scene(name="s", description="", emitters=(),
                   kinds=(ParticleKind("p", attributes={"heat": 1.0},
                                       on_death=(Spawn("p", 1, inherit_attributes=("haet",)),)),)),
     "p spawn rule inherits unknown attribute 'haet'; did you mean 'heat'?"),
    (lambda: Scene(name="s", description="", emitters=(), colliders=(Plane(name="floor"),),
                   kinds=(ParticleKind("p", on_contact=(Spawn("p", 1, colliders=("flor",)),)),)),
     "p contact rule names unknown collider 'flor'; did you mean 'floor'? colliders: floor"),
    (lambda: ParticleKind("p", on_death=(Spawn("p", 1, colliders=("floor",)),)),
     "p.on_death: colliders= belongs to the rules in on_contact"),
    (lambda: ParticleKind("p", on_age=(Spawn("p", 1),)), "p.on_age: a rule in on_age needs its age="),
    (lambda: ParticleKind("p", on_death=(Spawn("p", 1, age=1.0),)), "p.on_death: age= belongs to the rules in"),
])
def test_bad_inheritance_is_refused_in_one_line(make, message):
    with pytest.raises(EmberError) as caught:
        make()
    assert message in str(caught.value) and "\n" not in str(caught.value)
