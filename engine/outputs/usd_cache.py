"""The USD cache of a render: one stage holding every frame's particles, networks, props and camera.

``ember render --cache usd`` writes ``NAME.usdc`` (``.usda`` with
``--cache-format usda``): into the folder of a PNG sequence, or beside a
single-file output (``shot.gif`` -> ``shot.usdc``). The stage is Y up, in
metres (``metersPerUnit`` 1), with ``timeCodesPerSecond`` and
``framesPerSecond`` the scene's fps; time code N is the state drawn in frame
N (``frame_NNNN.png``, simulation time (N + 1) / fps), from ``startTimeCode``
0 to ``endTimeCode`` the last frame written. Under the default prim
``/NAME``:

* ``/NAME/particles/KIND``: a ``UsdGeomPoints`` per particle kind that is not
  a network's, its point count changing from frame to frame, with
  time-sampled ``points`` [m], ``velocities`` [m/s], ``widths`` (twice the
  drawn radius [m]), ``ids`` (the spawn serial, int64: the same particle
  keeps its id across frames), ``primvars:displayColor`` (the drawn linear
  RGB, intensity included, so HDR) and ``primvars:displayOpacity`` (the
  drawn opacity: it scales the light of an additive kind and the coverage
  of an ``over`` one; :mod:`engine.render.drawn`), and, where the scene
  keeps them, ``primvars:age`` and ``primvars:lifespan`` [s]. Points are in
  slot order. A kind that is not drawn (``Hidden``) is ``invisible``. Each
  prim's ``customData`` holds ``ember:look`` (sprite, point, streak, mesh,
  hidden) and ``ember:blend`` (add, over).
* ``/NAME/networks/NETWORK``: a ``UsdGeomMesh`` for a network with triangles
  (cloth, soft solids; all its nodes as points, the triangles as faces, fixed
  topology) with time-sampled ``points`` and vertex ``normals`` (area-weighted),
  or a ``UsdGeomBasisCurves`` (linear) for one drawn as tubes (ropes), its
  width the tube's diameter.
* ``/NAME/props/...``: the floor (a square of the floor's extent at its
  height), each ball (a latitude-longitude sphere) and each emitter's
  ``MeshSurface``, as still meshes with their colour.
* ``/NAME/camera``: a ``UsdGeomCamera`` with the render's projection
  (perspective, vertical field of view, aspect ratio width / height, near
  plane :data:`engine.render.view.NEAR`), time-sampled when the camera moves.

The stage is kept in memory and written whole, to ``NAME.tmp.usdc`` (USD
picks the format by the suffix) and renamed: at every checkpoint, so the
file on disk then holds exactly the frames up to it, and when the render
ends (after a graceful stop, the frames so far). A render that fails leaves
the file as its last checkpoint wrote it and removes the temporary one. A
resumed render opens the file, drops the samples at and after the
checkpoint's frame and carries on: the result holds the same samples as an
uninterrupted render's.

Needs ``usd-core`` (``pip install 'ember[pipeline]'``), imported only here and
only when a cache is written.
"""

from __future__ import annotations

import math
import os
from importlib import import_module
from pathlib import Path

import numpy as np

from engine.errors import EmberError
from engine.outputs.pipeline import require
from engine.render.camera import Camera, camera_at
from engine.render.drawn import DrawnLooks
from engine.render.looks import Hidden, Sprite, Tube
from engine.render.view import NEAR
from engine.sim.emit import MeshSurface
from engine.sim.pool import SlotState

#: The cache formats ``--cache-format`` offers: binary crate files (the default) and text.
CACHE_FORMATS = ("usdc", "usda")
#: The pool attributes the cache reads that a scene may not allocate by itself.
NEEDED_ATTRIBUTES = ("serial",)
#: Vertical film aperture of the camera [tenths of a scene unit, by USD's convention]; the focal
#: length follows from the field of view, so only their ratio matters.
VERTICAL_APERTURE = 24.0
#: Far clipping distance of the camera [m]; the renderer has no far plane.
FAR = 1.0e5
#: Facets of a ball prop: around and from pole to pole.
BALL_SEGMENTS, BALL_RINGS = 32, 16


def _pxr():
    """``(Usd, UsdGeom, Sdf, Vt, Gf)``, or the one-line refusal naming the install command."""
    usd = require("usd", "--cache usd")  # an optional package: imported only when a cache is written
    return (usd, import_module("pxr.UsdGeom"), import_module("pxr.Sdf"), import_module("pxr.Vt"),
            import_module("pxr.Gf"))


def cache_path(out: Path, sequence: bool, scene_name: str, cache_format: str = "usdc") -> Path:
    """Where the cache goes: ``OUT/NAME.usdc`` for a folder of frames, ``shot.usdc`` beside ``shot.gif``."""
    out = Path(out)
    return out / f"{scene_name}.{cache_format}" if sequence else out.with_suffix(f".{cache_format}")


def partial_cache_path(path: Path) -> Path:
    """The temporary name a cache is written through: ``NAME.usdc`` -> ``NAME.tmp.usdc`` (the suffix
    tells USD the format)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.tmp{path.suffix}")


def resume_problems(path: Path, scene_name: str, frame: int) -> list[str]:
    """What stops the cache at ``path`` from continuing at ``frame``: missing, unreadable, another
    scene's, or short of frames before it."""
    if not Path(path).is_file():
        return [f"cannot resume the cache: {path} is missing; render again with --overwrite"]
    usd = _pxr()[0]
    try:
        stage = usd.Stage.Open(str(path))
    except Exception:  # pxr raises Tf.ErrorException
        return [f"cannot resume the cache: {path} is not a readable USD file; render again with --overwrite"]
    if not stage.GetPrimAtPath(f"/{scene_name}"):
        return [f"cannot resume the cache: {path} holds no /{scene_name}; render again with --overwrite"]
    if frame > 0 and stage.GetEndTimeCode() < frame - 1:
        return [f"cannot resume the cache: {path} ends at frame {stage.GetEndTimeCode():g}, before the "
                f"checkpoint's frame {frame}; render again with --overwrite"]
    return []


def vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(V, 3) float32 unit normals of ``points`` (V, 3) [m]: the sum of the adjacent triangles' area
    vectors, normalised (right-hand rule; a point on no triangle gets (0, 1, 0))."""
    p = np.asarray(points, np.float64)
    t = np.asarray(triangles)
    area = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])  # twice the area, along the normal
    total = np.zeros_like(p)
    for corner in range(3):
        np.add.at(total, t[:, corner], area)
    length = np.linalg.norm(total, axis=1, keepdims=True)
    out = np.where(length > 0, total / np.maximum(length, 1e-300), np.array([0.0, 1.0, 0.0]))
    return out.astype(np.float32)


def _chains(segments: np.ndarray) -> list[list[int]]:
    """Node indices of each curve: consecutive segments that meet end to start join into one."""
    curves: list[list[int]] = []
    for a, b in np.asarray(segments, np.int64).tolist():
        if curves and curves[-1][-1] == a:
            curves[-1].append(b)
        else:
            curves.append([a, b])
    return curves


def _pattern_color(pattern) -> tuple:
    """One linear RGB for a pattern: a Solid's colour, else its first colour."""
    return tuple(getattr(pattern, "color", None) or pattern.colors[0])


def _sphere(center, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """A latitude-longitude sphere: (V, 3) points [m] and (T, 3) outward-wound triangles."""
    rings, segments = BALL_RINGS, BALL_SEGMENTS
    theta = np.linspace(0.0, math.pi, rings + 1)[1:-1]  # from the north pole, poles apart
    phi = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    ring = np.stack([np.sin(theta)[:, None] * np.sin(phi), np.repeat(np.cos(theta)[:, None], segments, 1),
                     np.sin(theta)[:, None] * np.cos(phi)], axis=-1).reshape(-1, 3)
    points = np.concatenate([[(0.0, 1.0, 0.0)], ring, [(0.0, -1.0, 0.0)]]) * radius + np.asarray(center)
    south = len(points) - 1
    triangles = []
    for j in range(segments):
        k = (j + 1) % segments
        triangles.append((0, 1 + j, 1 + k))
        for r in range(rings - 2):
            a, b = 1 + r * segments + j, 1 + r * segments + k
            c, d = a + segments, b + segments
            triangles += [(a, c, d), (a, d, b)]
        last = 1 + (rings - 2) * segments
        triangles.append((last + j, south, last + k))
    return points, np.array(triangles, np.int64)


def _identifiers(names, fallback: str) -> list[str]:
    """USD prim names for ``names``, made valid and unique (``cloth``, ``cloth_1``, ...)."""
    out, taken = [], set()
    for name in names:
        base = "".join(c if c.isalnum() or c == "_" else "_" for c in (name or fallback))
        if not base or base[0].isdigit():
            base = f"_{base}"
        unique, n = base, 1
        while unique in taken:
            unique, n = f"{base}_{n}", n + 1
        taken.add(unique)
        out.append(unique)
    return out


class UsdCache:
    """Records a :class:`engine.build.world.World` frame by frame into one USD stage at ``path``.

    The frame loop (:func:`engine.app.frame_loop.render_sequence`, ``recorders``) enters it, calls
    :meth:`record` after every frame's step, :meth:`checkpoint` before it saves a checkpoint, and
    leaves it when the render ends. Build the world with ``attributes=NEEDED_ATTRIBUTES``.

    Args:
        path: the final file, ``.usdc`` or ``.usda``.
        resume_at: the frame a resumed render continues from: the file's samples at and after it
            are dropped; ``None`` for a new cache (an existing file is replaced when this one is
            first written).
    """

    def __init__(self, path: Path, resume_at: int | None = None):
        self.path = Path(path)
        self.partial = partial_cache_path(self.path)
        self.resume_at = resume_at
        self.frames = 0  # time samples the stage holds
        self.written = False
        self._usd, self._geom, self._sdf, self._vt, self._gf = _pxr()
        self._stage = None
        self._world = None

    # -- the frame loop's calls ---------------------------------------------------

    def __enter__(self) -> "UsdCache":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.partial.unlink(missing_ok=True)
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is not None:
            self.partial.unlink(missing_ok=True)
            return
        try:
            if self._stage is not None:
                self._write()
        except BaseException:
            self.partial.unlink(missing_ok=True)
            raise

    def record(self, world, index: int) -> None:
        """Add frame ``index``'s samples of ``world``'s state (after its step)."""
        if self._stage is None:
            self._open(world)
        usd = self._usd
        time = usd.TimeCode(index)
        pool = world.pool
        vt = self._vt
        alive = pool.state.to_numpy() == SlotState.ALIVE
        alive[:self._node_count] = False  # network nodes are the networks' points, not particles
        kinds = pool.kind.to_numpy() if pool.kind is not None else np.zeros(pool.capacity, np.uint8)
        position = pool.position.to_numpy()
        velocity = pool.velocity.to_numpy()
        serial = pool.serial.to_numpy()
        age = pool.age.to_numpy() if pool.age is not None else None
        lifespan = pool.lifespan.to_numpy() if pool.lifespan is not None else None
        color, opacity, radius = self._looks.read()
        for k, points in self._points.items():
            slots = np.flatnonzero(alive & (kinds == k))
            points.GetPointsAttr().Set(vt.Vec3fArray.FromNumpy(np.ascontiguousarray(position[slots])), time)
            points.GetVelocitiesAttr().Set(vt.Vec3fArray.FromNumpy(np.ascontiguousarray(velocity[slots])), time)
            points.GetWidthsAttr().Set(vt.FloatArray.FromNumpy(2.0 * radius[slots]), time)
            points.GetIdsAttr().Set(vt.Int64Array.FromNumpy(serial[slots].astype(np.int64)), time)
            primvars = self._primvars[k]
            primvars["displayColor"].Set(vt.Vec3fArray.FromNumpy(np.ascontiguousarray(color[slots])), time)
            primvars["displayOpacity"].Set(vt.FloatArray.FromNumpy(opacity[slots]), time)
            if age is not None:
                primvars["age"].Set(vt.FloatArray.FromNumpy(age[slots]), time)
                primvars["lifespan"].Set(vt.FloatArray.FromNumpy(lifespan[slots]), time)
        for network, offset, prim in self._networks:
            nodes = np.ascontiguousarray(position[offset:offset + network.node_count])
            if len(network.triangles):
                prim.GetPointsAttr().Set(vt.Vec3fArray.FromNumpy(nodes), time)
                normals = vertex_normals(nodes, network.triangles)
                prim.GetNormalsAttr().Set(vt.Vec3fArray.FromNumpy(normals), time)
            else:
                curve = np.ascontiguousarray(nodes[self._curve_nodes[id(network)]])
                prim.GetPointsAttr().Set(vt.Vec3fArray.FromNumpy(curve), time)
        if not isinstance(world.scene.camera, Camera):
            self._set_camera(camera_at(world.scene.camera, world.clip_time), world.width, world.height, time)
        self.frames = index + 1

    def checkpoint(self, frames: int) -> None:
        """Write the file now, atomically: it holds the samples of frames ``0 .. frames - 1``."""
        if self._stage is not None:
            self._write()

    def report(self) -> str:
        """One line for the render summary."""
        if not self.written:
            return f"cache         {self.path} not written"
        size = self.path.stat().st_size
        return f"cache         {self.path}: USD stage of {self.frames} frames, {size / 2**20:.2f} MiB"

    # -- the stage --------------------------------------------------------------

    def _open(self, world) -> None:
        """Make the stage (or open the one being resumed, without its samples from ``resume_at`` on)."""
        usd, sdf = self._usd, self._sdf
        if self.resume_at is not None and self.path.is_file():
            layer = sdf.Layer.OpenAsAnonymous(str(self.path))
            if layer is None:
                raise EmberError(f"cannot resume the cache: {self.path} is not a readable USD file")
            stage = usd.Stage.Open(layer)
            for prim in stage.Traverse():
                for attribute in prim.GetAttributes():
                    for t in attribute.GetTimeSamples():
                        if t >= self.resume_at:
                            attribute.ClearAtTime(t)
            self.frames = self.resume_at
        else:
            stage = usd.Stage.CreateInMemory()
        self._stage = stage
        self._define(world)

    def _define(self, world) -> None:
        """Author the stage's layout and everything that does not change (again, identically, on resume)."""
        usd, geom, sdf, vt, gf = self._usd, self._geom, self._sdf, self._vt, self._gf
        stage, scene = self._stage, world.scene
        geom.SetStageUpAxis(stage, geom.Tokens.y)
        geom.SetStageMetersPerUnit(stage, 1.0)
        stage.SetTimeCodesPerSecond(scene.fps)
        stage.SetFramesPerSecond(scene.fps)
        root = geom.Xform.Define(stage, f"/{scene.name}")
        stage.SetDefaultPrim(root.GetPrim())
        base = f"/{scene.name}"
        self._looks = DrawnLooks(world.appearance)
        stage_nodes = world.network_stage
        self._node_count = stage_nodes.node_count if stage_nodes is not None else 0

        network_kinds = scene.network_kinds
        kinds = [(k, kind) for k, kind in enumerate(scene.kinds) if kind.name not in network_kinds]
        self._points, self._primvars = {}, {}
        if kinds:
            geom.Scope.Define(stage, f"{base}/particles")
        for (k, kind), name in zip(kinds, _identifiers([kind.name for _, kind in kinds], "kind")):
            points = geom.Points.Define(stage, f"{base}/particles/{name}")
            api = geom.PrimvarsAPI(points)
            primvars = {
                "displayColor": points.CreateDisplayColorPrimvar(geom.Tokens.vertex),
                "displayOpacity": points.CreateDisplayOpacityPrimvar(geom.Tokens.vertex),
            }
            if world.pool.age is not None:
                for label in ("age", "lifespan"):
                    primvars[label] = api.CreatePrimvar(label, sdf.ValueTypeNames.FloatArray, geom.Tokens.vertex)
            self._primvars[k] = primvars
            look = kind.look
            prim = points.GetPrim()
            prim.SetCustomDataByKey("ember:look", look.name)
            prim.SetCustomDataByKey("ember:blend", look.blend if isinstance(look, Sprite) else "add")
            if isinstance(look, Hidden):
                points.CreateVisibilityAttr(geom.Tokens.invisible)
            self._points[k] = points

        self._networks, self._curve_nodes = [], {}
        offsets = stage_nodes.offsets if stage_nodes is not None else []
        if scene.networks:
            geom.Scope.Define(stage, f"{base}/networks")
        names = _identifiers([n.name for n in scene.networks], "network")
        for network, offset, name in zip(scene.networks, offsets, names):
            path = f"{base}/networks/{name}"
            look = network.look
            if len(network.triangles):
                prim = self._mesh(path, network.positions, network.triangles,
                                  _pattern_color(look.pattern) if hasattr(look, "pattern") else None)
            else:
                prim = geom.BasisCurves.Define(stage, path)
                prim.CreateTypeAttr(geom.Tokens.linear)
                chains = _chains(network.segments)
                self._curve_nodes[id(network)] = np.concatenate(chains)
                prim.CreateCurveVertexCountsAttr(vt.IntArray([len(c) for c in chains]))
                width = 2.0 * look.radius if isinstance(look, Tube) else 0.0
                prim.CreateWidthsAttr(vt.FloatArray([width]))
                prim.SetWidthsInterpolation(geom.Tokens.constant)
                if isinstance(look, Tube):
                    prim.CreateDisplayColorPrimvar(geom.Tokens.constant).Set(vt.Vec3fArray([gf.Vec3f(*look.color)]))
            if isinstance(look, Hidden):
                prim.CreateVisibilityAttr(geom.Tokens.invisible)
            self._networks.append((network, int(offset), prim))

        props = []
        if scene.floor is not None:
            e, h = scene.floor.extent, scene.floor.height
            props.append(("floor", np.array([(-e, h, -e), (-e, h, e), (e, h, e), (e, h, -e)]),
                          np.array([(0, 1, 2), (0, 2, 3)]), _pattern_color(scene.floor.pattern)))
        for prop in scene.props:
            mesh = prop.drawn_mesh()  # a ball is ray-traced, so it has none: a UV sphere stands for it
            shape = _sphere(prop.center, prop.radius) if mesh is None else (mesh.positions, mesh.triangles)
            props.append((prop.name, *shape, _pattern_color(prop.pattern)))
        seen = set()
        for number, emitter in enumerate(scene.emitters):
            shape = emitter.shape
            if isinstance(shape, MeshSurface) and id(shape) not in seen:
                seen.add(id(shape))
                props.append((emitter.name or f"{emitter.kind}_emitter_{number}", shape.vertices, shape.triangles,
                              None))
        if props:
            geom.Scope.Define(stage, f"{base}/props")
        for (_, points, triangles, color), name in zip(props, _identifiers([p[0] for p in props], "prop")):
            self._mesh(f"{base}/props/{name}", points, triangles, color)

        camera = geom.Camera.Define(stage, f"{base}/camera")
        camera.CreateProjectionAttr(geom.Tokens.perspective)
        camera.CreateClippingRangeAttr(gf.Vec2f(NEAR, FAR))
        camera.CreateVerticalApertureAttr(VERTICAL_APERTURE)
        camera.CreateHorizontalApertureAttr(VERTICAL_APERTURE * world.width / world.height)
        self._camera = camera
        ops = camera.GetOrderedXformOps()  # a resumed stage has its transform already
        self._camera_op = ops[0] if ops else camera.AddTransformOp()
        if isinstance(scene.camera, Camera):
            self._set_camera(scene.camera, world.width, world.height, usd.TimeCode.Default())

    def _mesh(self, path: str, points: np.ndarray, triangles: np.ndarray, color):
        """A ``UsdGeomMesh`` of (V, 3) ``points`` [m] and (T, 3) right-handed ``triangles``, two-sided."""
        geom, vt, gf = self._geom, self._vt, self._gf
        mesh = geom.Mesh.Define(self._stage, path)
        mesh.CreateSubdivisionSchemeAttr(geom.Tokens.none)
        mesh.CreateDoubleSidedAttr(True)
        mesh.CreateFaceVertexCountsAttr(vt.IntArray([3] * len(triangles)))
        mesh.CreateFaceVertexIndicesAttr(vt.IntArray.FromNumpy(np.asarray(triangles, np.int32).ravel()))
        still = np.ascontiguousarray(points, np.float32)
        mesh.CreatePointsAttr(vt.Vec3fArray.FromNumpy(still))
        mesh.CreateNormalsAttr(vt.Vec3fArray.FromNumpy(vertex_normals(still, triangles)))
        mesh.SetNormalsInterpolation(geom.Tokens.vertex)
        if color is not None:
            mesh.CreateDisplayColorPrimvar(geom.Tokens.constant).Set(vt.Vec3fArray([gf.Vec3f(*color)]))
        return mesh

    def _set_camera(self, camera: Camera, width: int, height: int, time) -> None:
        """The camera's transform (x right, y up, looking down −z in its frame) and focal length at ``time``."""
        frame = camera.basis(width, height)
        right, up, back, eye = frame["right"], frame["up"], -frame["forward"], frame["eye"]
        self._camera_op.Set(self._gf.Matrix4d(*right, 0.0, *up, 0.0, *back, 0.0, *eye, 1.0), time)
        focal = 0.5 * VERTICAL_APERTURE / math.tan(math.radians(camera.fov) / 2.0)
        self._camera.GetFocalLengthAttr().Set(focal, time)

    def _write(self) -> None:
        """The stage, whole, to the temporary name, flushed to disk, then renamed to the final one."""
        stage = self._stage
        stage.SetStartTimeCode(0)
        stage.SetEndTimeCode(max(self.frames - 1, 0))
        if not stage.GetRootLayer().Export(str(self.partial)):
            raise OSError(f"USD could not write {self.partial}")
        with open(self.partial, "rb") as written:
            os.fsync(written.fileno())
        os.replace(self.partial, self.path)
        self.written = True


__all__ = ["CACHE_FORMATS", "NEEDED_ATTRIBUTES", "UsdCache", "cache_path", "partial_cache_path",
           "resume_problems", "vertex_normals"]
