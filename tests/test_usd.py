"""The USD cache and USD emitter meshes, read back with the official library (pxr).

One small effect has every prim the cache writes: two particle kinds (sprites and dots) emitted
from a mesh read with ``MeshSurface.from_usd``, a cloth, a rope, a floor, a ball and an orbiting
camera. It is recorded once in-process against the pool, frame by frame, and rendered through the
command line with and without the cache, interrupted and resumed, and without frames.
"""

from pathlib import Path

import numpy as np
import pytest

import engine
from engine.app.cli import main
from engine.app.discovery import load_scene
from engine.app.frame_loop import render_sequence
from engine.errors import EmberError
from engine.outputs import Outputs, pipeline
from engine.outputs.usd_cache import NEEDED_ATTRIBUTES, UsdCache, cache_path, partial_cache_path, vertex_normals
from engine.render.camera import camera_at
from engine.render.props import MeshProp
from engine.sim.emit import MeshSurface, usd_mesh
from engine.sim.pool import SlotState

pxr = pytest.importorskip("pxr", reason="the USD cache needs the pipeline extra (usd-core)")
from pxr import Gf, Usd, UsdGeom  # noqa: E402  (after the skip: an optional package)

WIDTH, HEIGHT, FRAMES = 160, 90, 6
HINT = "pip install 'ember[pipeline]'"

EFFECT = '''"""Every kind of USD prim: sparks and dots off a USD mesh, a cloth and a rope, a floor, a ball, an orbit."""

from engine import (Ball, Checker, Directional, Dot, Emitter, Floor, Gradient, Hidden, InCone, MeshSurface, Orbit,
                    ParticleKind, Pin, Plane, Scene, Solid, Sprite, SpringLayer, Surface, Tube, Uniform, cloth_grid,
                    rope)


def scene() -> Scene:
    surface = MeshSurface.from_usd({mesh!r}, "/shapes/quad")
    spark = ParticleKind("spark", lifespan=Uniform(0.1, 0.2), size=Uniform(0.01, 0.03), color=(1.0, 0.6, 0.2),
                         look=Sprite(intensity=2.0, fade=1.5, flash=0.3, shrink=0.5,
                                     color_over_life=Gradient(((0.0, (1.0, 1.0, 1.0)), (1.0, (0.5, 0.2, 0.1))))))
    mote = ParticleKind("mote", lifespan=Uniform(0.1, 0.3), color=Uniform((0.2, 0.2, 0.2), (1.0, 1.0, 1.0)),
                        look=Dot())
    sheet = cloth_grid("fabric", origin=(-0.4, 1.6, -0.2), width_axis=(0.8, 0.0, 0.0), height_axis=(0.0, 0.0, 0.4),
                       nx=5, ny=4, mass=0.2, structural=SpringLayer(stiffness=40.0, damping=0.02),
                       pins=(Pin((0, 4)),), look=Surface(Solid((0.7, 0.2, 0.2))), name="sheet")
    cord = rope("cord", start=(0.8, 1.6, 0.0), end=(1.4, 1.6, 0.0), segments=5, mass=0.1,
                stretch=SpringLayer(stiffness=60.0, damping=0.05), pins=(Pin((0,)),),
                look=Tube(radius=0.02, color=(0.6, 0.4, 0.2)), name="cord")
    return Scene(
        name="every_prim",
        description=__doc__,
        kinds=(spark, mote, ParticleKind("fabric", look=Hidden()), ParticleKind("cord", look=Hidden())),
        emitters=(Emitter("spark", shape=surface, velocity=Directional(InCone((0, 1, 0), 30.0), Uniform(0.5, 1.5)),
                          rate=400.0, name="quad"),
                  Emitter("mote", shape=surface, velocity=Directional(InCone((0, 1, 0), 60.0), 0.5), rate=150.0)),
        networks=(sheet, cord),
        capacity=500,
        colliders=(Plane(elasticity=0.2),),
        fps=24.0,
        substeps=4,
        duration=0.25,
        camera=Orbit(center=(0.0, 1.0, 0.0), radius=3.0, height=0.5, period=4.0),
        floor=Floor(pattern=Checker(((0.3, 0.3, 0.3), (0.2, 0.2, 0.2)), (2, 2)), extent=5.0),
        props=(Ball((0.0, 0.3, 0.6), 0.3, Solid((0.3, 0.4, 0.6))),),
    )
'''


def write_quad(path: Path, up: str = "Y", meters: float | None = None) -> Path:
    """A USD file with one quad under a translated Xform at /shapes/quad, and a Cube at /shapes/cube."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up == "Y" else UsdGeom.Tokens.z)
    if meters is not None:
        UsdGeom.SetStageMetersPerUnit(stage, meters)
    shapes = UsdGeom.Xform.Define(stage, "/shapes")
    shapes.AddTranslateOp().Set(Gf.Vec3d(0.0, 1.0, 0.0))
    quad = UsdGeom.Mesh.Define(stage, "/shapes/quad")
    quad.CreatePointsAttr([(-0.3, 0.0, -0.3), (0.3, 0.0, -0.3), (0.3, 0.0, 0.3), (-0.3, 0.0, 0.3)])
    quad.CreateFaceVertexCountsAttr([4])
    quad.CreateFaceVertexIndicesAttr([0, 3, 2, 1])  # counter-clockwise seen from +y: the normal points up
    UsdGeom.Cube.Define(stage, "/shapes/cube")
    stage.GetRootLayer().Save()
    return path


@pytest.fixture(scope="module")
def effect(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("effect")
    mesh = write_quad(folder / "emitter.usda")
    path = folder / "every_prim.py"
    path.write_text(EFFECT.format(mesh=str(mesh)))
    return path


class Probe:
    """A recorder beside the cache that copies the pool's state each frame, to check the cache against."""

    def __init__(self):
        self.frames = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def record(self, world, index):
        pool = world.pool
        nodes = world.network_stage.node_count
        alive = pool.state.to_numpy() == SlotState.ALIVE
        self.frames.append({
            "index": index, "time": world.time, "nodes": nodes, "alive": alive,
            "kind": pool.kind.to_numpy(), "position": pool.position.to_numpy(), "serial": pool.serial.to_numpy(),
            "size": pool.size.to_numpy(), "age": pool.age.to_numpy(), "lifespan": pool.lifespan.to_numpy(),
        })

    def checkpoint(self, frames):
        pass

    def report(self):
        return "probe"


@pytest.fixture(scope="module")
def recorded(effect, tmp_path_factory):
    """(scene, the probe's frames, the cache's stage) of FRAMES frames recorded in-process."""
    folder = tmp_path_factory.mktemp("recorded")
    scene = load_scene(str(effect))
    world = engine.build(scene, WIDTH, HEIGHT, seed=4, attributes=NEEDED_ATTRIBUTES)
    probe, cache = Probe(), UsdCache(folder / "every_prim.usdc")
    summary = render_sequence(world, FRAMES, folder, progress=False, output=Outputs(), recorders=[cache, probe],
                              images=False)
    assert summary.frames == FRAMES and "USD stage of 6 frames" in summary.outputs[-2]
    return scene, probe.frames, Usd.Stage.Open(str(folder / "every_prim.usdc"))


def points_of(stage, kind):
    return UsdGeom.Points(stage.GetPrimAtPath(f"/every_prim/particles/{kind}"))


def test_the_stage_is_y_up_in_metres_at_the_scenes_frame_rate(recorded):
    scene, _, stage = recorded
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == scene.fps
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, FRAMES - 1)
    assert stage.GetDefaultPrim().GetPath() == "/every_prim"
    types = {str(p.GetPath()): p.GetTypeName() for p in stage.Traverse()}
    assert {k: types[k] for k in ("/every_prim/particles/spark", "/every_prim/particles/mote",
                                  "/every_prim/networks/sheet", "/every_prim/networks/cord",
                                  "/every_prim/props/floor", "/every_prim/props/ball", "/every_prim/props/quad",
                                  "/every_prim/camera")} == {
        "/every_prim/particles/spark": "Points", "/every_prim/particles/mote": "Points",
        "/every_prim/networks/sheet": "Mesh", "/every_prim/networks/cord": "BasisCurves",
        "/every_prim/props/floor": "Mesh", "/every_prim/props/ball": "Mesh", "/every_prim/props/quad": "Mesh",
        "/every_prim/camera": "Camera"}


def test_point_counts_positions_and_ids_are_the_pools_every_frame(recorded):
    scene, frames, stage = recorded
    previous = None
    for frame in frames:
        t = frame["index"]
        live = frame["alive"].copy()
        live[:frame["nodes"]] = False
        total = 0
        for k, name in ((0, "spark"), (1, "mote")):
            slots = np.flatnonzero(live & (frame["kind"] == k))
            prim = points_of(stage, name)
            points = np.array(prim.GetPointsAttr().Get(t), np.float32).reshape(-1, 3)
            ids = np.array(prim.GetIdsAttr().Get(t), np.int64)
            assert len(points) == len(ids) == len(slots), f"frame {t} {name}: one point per live particle"
            # float32 in the pool, float32 in the file: the same bits.
            assert np.array_equal(points, frame["position"][slots])
            assert np.array_equal(ids, frame["serial"][slots].astype(np.int64))
            assert len(prim.GetVelocitiesAttr().Get(t)) == len(np.array(prim.GetWidthsAttr().Get(t))) == len(slots)
            total += len(slots)
        assert total == frame["alive"].sum() - frame["nodes"], "every live particle is a point, nodes are not"
        assert total > 0
        if previous is not None:
            # A particle never changes slot, so an id on both frames names the same slot: the id follows it.
            for k in (0, 1):
                before = {s: i for i, s in zip(np.flatnonzero(previous["alive"] & (previous["kind"] == k)),
                                               previous["serial"][previous["alive"] & (previous["kind"] == k)])}
                now = {s: i for i, s in zip(np.flatnonzero(frame["alive"] & (frame["kind"] == k)),
                                            frame["serial"][frame["alive"] & (frame["kind"] == k)])}
                kept = set(before) & set(now)
                assert kept, "some particles survive from frame to frame"
                assert all(before[s] == now[s] for s in kept)
        previous = frame
    counts = [len(points_of(stage, "spark").GetPointsAttr().Get(t)) for t in range(FRAMES)]
    assert len(set(counts)) > 1, "the count changes from frame to frame"


def test_the_drawn_look_is_stored(recorded):
    _, frames, stage = recorded
    frame = frames[-1]
    t = frame["index"]
    slots = np.flatnonzero(frame["alive"] & (frame["kind"] == 0))
    prim = points_of(stage, "spark")
    a = np.clip(frame["age"][slots] / frame["lifespan"][slots], 0.0, 1.0)
    widths = np.array(prim.GetWidthsAttr().Get(t))
    opacity = np.array(prim.GetDisplayOpacityPrimvar().Get(t))
    # The kernel's float32 arithmetic against float64 here: a few ulps of values near 1.
    np.testing.assert_allclose(widths, 2.0 * frame["size"][slots] * (1.0 - 0.5 * a), rtol=1e-5)
    np.testing.assert_allclose(opacity, (1.0 - a) ** 1.5, rtol=1e-4, atol=1e-6)
    assert np.array_equal(np.array(UsdGeom.PrimvarsAPI(prim).GetPrimvar("age").Get(t)), frame["age"][slots])
    color = np.array(prim.GetDisplayColorPrimvar().Get(t))
    assert color.shape == (len(slots), 3) and (color > 0).all()
    prim_customs = prim.GetPrim().GetCustomData()["ember"]
    assert prim_customs == {"look": "sprite", "blend": "add"}


def test_networks_are_meshes_and_curves_of_the_nodes(recorded):
    scene, frames, stage = recorded
    sheet, cord = scene.networks
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/every_prim/networks/sheet"))
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/every_prim/networks/cord"))
    assert np.array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3), sheet.triangles)
    assert list(curves.GetCurveVertexCountsAttr().Get()) == [cord.node_count]
    assert list(curves.GetWidthsAttr().Get()) == pytest.approx([0.04])
    for frame in frames:
        t, nodes = frame["index"], frame["position"]
        points = np.array(mesh.GetPointsAttr().Get(t), np.float32)
        assert np.array_equal(points, nodes[:sheet.node_count])
        normals = np.array(mesh.GetNormalsAttr().Get(t))
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-6)  # unit, to float32
        assert np.array_equal(np.array(curves.GetPointsAttr().Get(t), np.float32),
                              nodes[sheet.node_count:sheet.node_count + cord.node_count])
    assert len(mesh.GetPointsAttr().GetTimeSamples()) == FRAMES
    first = np.array(mesh.GetPointsAttr().Get(0))
    assert not np.array_equal(first, np.array(mesh.GetPointsAttr().Get(FRAMES - 1))), "the cloth moves"


def test_normals_follow_the_right_hand_rule():
    points = np.array([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (5.0, 5.0, 5.0)])
    normals = vertex_normals(points, np.array([(0, 1, 2)]))
    assert np.allclose(normals[:3], (0.0, 1.0, 0.0)) and np.allclose(normals[3], (0.0, 1.0, 0.0))


def test_props_are_still_meshes_facing_out(recorded):
    scene, _, stage = recorded
    quad = UsdGeom.Mesh(stage.GetPrimAtPath("/every_prim/props/quad"))
    emitter = scene.emitters[0].shape
    assert np.allclose(np.array(quad.GetPointsAttr().Get()), emitter.vertices, atol=1e-7)  # float32 of float64
    ball = UsdGeom.Mesh(stage.GetPrimAtPath("/every_prim/props/ball"))
    points = np.array(ball.GetPointsAttr().Get())
    faces = np.array(ball.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    corners = points[faces]
    outward = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    centre = np.array(scene.props[0].center)
    assert (np.einsum("ij,ij->i", outward, corners.mean(axis=1) - centre) > 0).all()
    np.testing.assert_allclose(np.linalg.norm(points - centre, axis=1), 0.3, rtol=1e-6)
    floor = UsdGeom.Mesh(stage.GetPrimAtPath("/every_prim/props/floor"))
    assert np.allclose(np.array(floor.GetNormalsAttr().Get()), (0.0, 1.0, 0.0))
    assert not floor.GetPointsAttr().GetTimeSamples()
    assert tuple(ball.GetDisplayColorPrimvar().Get()[0]) == pytest.approx((0.3, 0.4, 0.6))


def test_the_camera_projects_a_particle_onto_the_pixel_the_renderer_drew_it_at(recorded):
    scene, frames, stage = recorded
    camera = UsdGeom.Camera(stage.GetPrimAtPath("/every_prim/camera"))
    assert len(camera.GetPrim().GetAttribute("xformOp:transform").GetTimeSamples()) == FRAMES, "the orbit moves"
    for frame in frames:
        t = frame["index"]
        live = np.flatnonzero(frame["alive"])
        points = frame["position"][live].astype(np.float64)
        # Camera.project is the renderer's projection (engine/render/view.py: every pass projects through it).
        pixels, depth = camera_at(scene.camera, frame["time"]).project(points, WIDTH, HEIGHT)
        frustum = camera.GetCamera(Usd.TimeCode(t)).frustum
        matrix = frustum.ComputeViewMatrix() * frustum.ComputeProjectionMatrix()
        ndc = np.array([matrix.Transform(Gf.Vec3d(*p)) for p in points])
        usd_pixels = np.stack([(ndc[:, 0] + 1.0) * 0.5 * WIDTH, (1.0 - ndc[:, 1]) * 0.5 * HEIGHT], axis=1)
        # The camera's apertures and focal length are float32 in the file: a relative error of 1e-7
        # in the field of view moves a pixel of a 160-pixel image by about 1e-5 px.
        np.testing.assert_allclose(usd_pixels, pixels, atol=1e-3)
        assert (depth > 0).all()
        on_screen = (pixels[:, 0] >= 0) & (pixels[:, 0] < WIDTH) & (pixels[:, 1] >= 0) & (pixels[:, 1] < HEIGHT)
        assert on_screen.any()


# -- the command line -----------------------------------------------------------------

def render(effect, out, *args):
    argv = ["render", str(effect), "--size", f"{WIDTH}x{HEIGHT}", "--frames", str(FRAMES), "--seed", "2",
            "--arch", "cpu", "--quiet", "--out", str(out), *args]
    assert main(argv) == 0


def samples(path) -> dict:
    """Every authored value of a stage: (prim path, attribute) -> {time or 'default': value as text}."""
    stage = Usd.Stage.Open(str(path))
    out = {"meta": (stage.GetStartTimeCode(), stage.GetEndTimeCode())}
    for prim in stage.Traverse():
        for attribute in prim.GetAttributes():
            values = {t: str(attribute.Get(t)) for t in attribute.GetTimeSamples()}
            if attribute.HasAuthoredValue() and not values:
                values["default"] = str(attribute.Get())
            out[(str(prim.GetPath()), attribute.GetName())] = values
    return out


@pytest.fixture(scope="module")
def renders(effect, tmp_path_factory):
    """The same render without a cache, with one (checkpointed), and stopped after 3 frames then resumed."""
    root = tmp_path_factory.mktemp("renders")
    render(effect, root / "plain")
    render(effect, root / "cached", "--cache", "usd", "--checkpoint-every", "2")
    render(effect, root / "resumed", "--cache", "usd", "--checkpoint-every", "3", "--frames", "3")
    after_three = samples(root / "resumed" / "every_prim.usdc")
    render(effect, root / "resumed", "--resume", "--frames", str(FRAMES))
    return root, after_three


def test_the_cache_changes_no_frame(renders):
    root, _ = renders
    plain = sorted((root / "plain").glob("frame_*.png"))
    cached = sorted((root / "cached").glob("frame_*.png"))
    assert len(plain) == len(cached) == FRAMES
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(plain, cached)), "byte-identical PNGs"
    assert not list((root / "plain").glob("*.usd*")), "no cache unless asked for"
    assert not list((root / "cached").glob("*.tmp*")), "no temporary file left"


def test_a_resumed_cache_holds_the_samples_of_an_uninterrupted_one(renders):
    root, after_three = renders
    whole = samples(root / "cached" / "every_prim.usdc")
    assert samples(root / "resumed" / "every_prim.usdc") == whole
    # The interrupted render's file held exactly its three frames' samples.
    assert after_three["meta"] == (0, 2)
    spark = ("/every_prim/particles/spark", "points")
    assert sorted(after_three[spark]) == [0, 1, 2]
    assert {t: whole[spark][t] for t in (0, 1, 2)} == after_three[spark]


def test_no_frames_writes_only_the_cache_as_text(effect, renders, tmp_path):
    root, _ = renders
    out = tmp_path / "cache_only"
    render(effect, out, "--cache", "usd", "--cache-format", "usda", "--no-frames")
    assert sorted(p.name for p in out.iterdir()) == ["every_prim.usda"]
    assert (out / "every_prim.usda").read_text().startswith("#usda")
    assert samples(out / "every_prim.usda") == samples(root / "cached" / "every_prim.usdc")


def test_a_single_file_output_gets_its_cache_beside_it():
    assert cache_path(Path("shots/shot.gif"), False, "every_prim") == Path("shots/shot.usdc")
    assert cache_path(Path("shots/burst"), True, "every_prim", "usda") == Path("shots/burst/every_prim.usda")
    assert partial_cache_path(Path("shots/shot.usdc")) == Path("shots/shot.tmp.usdc")  # USD reads the suffix


def test_an_error_while_recording_keeps_no_partial_file(tmp_path):
    cache = UsdCache(tmp_path / "x.usdc")
    with pytest.raises(RuntimeError):
        with cache:
            partial_cache_path(cache.path).write_bytes(b"half")
            raise RuntimeError("a write failed")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("args, message", [
    (["--no-frames"], "--no-frames renders no images and writes only the cache; add --cache usd"),
    (["--no-frames", "--cache", "usd", "--contact-sheet"], "so --contact-sheet has nothing to draw on"),
    (["--no-frames", "--cache", "usd", "--format", "gif"], "there is no gif file to write"),
    (["--cache-format", "usda"], "--cache-format chooses the file of --cache; add --cache usd"),
])
def test_bad_cache_options_are_refused_in_one_line(effect, args, message, tmp_path, capsys):
    assert main(["render", str(effect), "--out", str(tmp_path / "out"), *args]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and message in errors[0], errors
    assert not (tmp_path / "out").exists()


def test_an_existing_cache_is_kept_without_overwrite(effect, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "every_prim.usdc").write_bytes(b"earlier")
    assert main(["render", str(effect), "--out", str(out), "--cache", "usd"]) == 2
    assert "cache file" in capsys.readouterr().err and (out / "every_prim.usdc").read_bytes() == b"earlier"


def test_resuming_needs_the_cache(effect, renders, tmp_path, capsys):
    root, _ = renders
    out = tmp_path / "out"
    out.mkdir()
    (out / "checkpoint.npz").write_bytes((root / "resumed" / "checkpoint.npz").read_bytes())
    for index in range(FRAMES):
        (out / f"frame_{index:04d}.png").write_bytes((root / "resumed" / f"frame_{index:04d}.png").read_bytes())
    assert main(["render", str(effect), "--out", str(out), "--resume"]) == 2
    assert "cannot resume the cache" in capsys.readouterr().err


def test_without_usd_core_the_cache_names_the_install_command(effect, tmp_path, capsys, monkeypatch):
    real = pipeline.available
    monkeypatch.setattr(pipeline, "available", lambda feature: feature != "usd" and real(feature))
    assert main(["render", str(effect), "--out", str(tmp_path / "out"), "--cache", "usd"]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert errors == [f"error: --cache usd needs the usd-core package: {HINT}"]


# -- MeshSurface.from_usd ---------------------------------------------------------------

def test_from_usd_reads_a_mesh_in_world_space_fan_triangulated(tmp_path):
    surface = MeshSurface.from_usd(write_quad(tmp_path / "quad.usda"), "/shapes/quad", scale=2.0, offset=(1, 0, 0))
    assert surface.triangles.tolist() == [[0, 3, 2], [0, 2, 1]]
    assert np.allclose(surface.vertices[0], (0.4, 2.0, -0.6))  # (-0.3, 0 + 1, -0.3) · 2 + (1, 0, 0)
    corners = surface.vertices[surface.triangles]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert (normals[:, 1] > 0).all(), "the winding, and so the normal, as written"
    z_up = MeshSurface.from_usd(write_quad(tmp_path / "z.usda", up="Z", meters=0.01), "/shapes/quad")
    # Z up to Y up: (x, y, z) -> (x, z, -y); centimetres to metres.
    assert np.allclose(z_up.vertices[0], (-0.003, -0.003, -0.01))


@pytest.mark.parametrize("prim, counts, indices, message", [
    ("/nothing", None, None, "no prim at /nothing"),
    ("/shapes/cube", None, None, "/shapes/cube is a Cube, not a Mesh"),
    ("/shapes/quad", [4], [0, 3, 2, 9], "faceVertexIndices[3] = 9 is outside the 4 points"),
    ("/shapes/quad", [2, 2], [0, 1, 2, 3], "face 0 has 2 corners; a face needs at least 3"),
    ("/shapes/quad", [4], [0, 1, 2], "faceVertexCounts add up to 4 corners, but faceVertexIndices holds 3"),
    ("relative", None, None, "the prim must be an absolute path"),
])
def test_from_usd_refuses_what_is_not_a_mesh_naming_the_prim(prim, counts, indices, message, tmp_path):
    path = write_quad(tmp_path / "bad.usda")
    if counts is not None:
        stage = Usd.Stage.Open(str(path))
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(prim))
        mesh.GetFaceVertexCountsAttr().Set(counts)
        mesh.GetFaceVertexIndicesAttr().Set(indices)
        stage.GetRootLayer().Save()
    with pytest.raises(EmberError) as error:
        MeshSurface.from_usd(path, prim)
    text = str(error.value)
    assert message in text and str(path) in text and "\n" not in text


def test_from_usd_refuses_a_missing_file_and_a_missing_package(tmp_path, monkeypatch):
    with pytest.raises(EmberError, match="no USD file at"):
        MeshSurface.from_usd(tmp_path / "none.usdc", "/mesh")
    monkeypatch.setattr(usd_mesh, "find_spec", lambda name: None)
    with pytest.raises(EmberError) as error:
        MeshSurface.from_usd(tmp_path / "none.usdc", "/mesh")
    assert str(error.value) == f"MeshSurface.from_usd needs the usd-core package: {HINT}"
    assert usd_mesh.INSTALL_HINT == pipeline.INSTALL_HINT


def test_a_mesh_prop_reads_a_usd_mesh_as_an_emitter_does_and_asks_for_its_prim(tmp_path):
    path = write_quad(tmp_path / "quad.usda")
    prop = MeshProp(path, prim="/shapes/quad", position=(1.0, 0.0, 0.0))
    surface = MeshSurface.from_usd(path, "/shapes/quad", offset=(1.0, 0.0, 0.0))
    np.testing.assert_allclose(prop.vertices, surface.vertices, atol=1e-12)
    assert prop.triangles.tolist() == surface.triangles.tolist()
    with pytest.raises(EmberError, match="prim= names the mesh to read from the USD file"):
        MeshProp(path)
    with pytest.raises(EmberError, match="prim= is read from a USD file"):
        MeshProp("effects/assets/torus.obj", prim="/torus")
