"""Reading a triangle mesh from one ``UsdGeomMesh`` prim of a USD file, strictly.

The points are the prim's ``points`` at the default time (its earliest
sample when it has only samples), taken to world space by the prim's
transform, to metres by the stage's ``metersPerUnit`` (where the stage
authors one: without it the numbers are taken as metres, as an OBJ file's
are, not as USD's fallback of centimetres) and to Y up from a
Z-up stage (x, y, z) -> (x, z, −y); polygons are fan-triangulated from their
first corner as in :mod:`engine.sim.emit.obj`, which keeps the winding, so
normals follow the right-hand rule (a ``leftHanded`` prim's faces are
reversed to match). Anything a mesh cannot be is refused in one line naming
the file and the prim: no such prim, a prim that is not a Mesh, no points or
faces, a face of fewer than three corners, counts that do not add up to the
indices, an index outside the points.

USD comes from the optional ``usd-core`` package, imported only here and only
when a mesh is read; its absence is one line naming the install command.
"""

from __future__ import annotations

from importlib import import_module
from importlib.util import find_spec
from pathlib import Path

import numpy as np

from engine.errors import EmberError
from engine.sim.emit.obj import ObjMesh

#: The install command of the optional packages USD comes with (as in :mod:`engine.outputs.pipeline`).
INSTALL_HINT = "pip install 'ember[pipeline]'"


def _pxr():
    """The modules of ``pxr`` this reader uses, or a one-line EmberError naming the install command."""
    try:
        found = find_spec("pxr.Usd") is not None
    except ModuleNotFoundError:  # no pxr package at all
        found = False
    if not found:
        raise EmberError(f"MeshSurface.from_usd needs the usd-core package: {INSTALL_HINT}")
    return import_module("pxr.Usd"), import_module("pxr.UsdGeom")


def _triangles(counts: np.ndarray, indices: np.ndarray, point_count: int, where: str) -> np.ndarray:
    """(T, 3) int32 fan triangles of the faces ``counts`` (F,) over ``indices``, checked."""
    if len(counts) == 0:
        raise EmberError(f"{where}: the mesh has no faces")
    small = np.flatnonzero(counts < 3)
    if len(small):
        raise EmberError(f"{where}: face {small[0]} has {counts[small[0]]} corners; a face needs at least 3")
    if counts.sum() != len(indices):
        raise EmberError(f"{where}: faceVertexCounts add up to {counts.sum()} corners, but faceVertexIndices "
                         f"holds {len(indices)}")
    bad = np.flatnonzero((indices < 0) | (indices >= point_count))
    if len(bad):
        raise EmberError(f"{where}: faceVertexIndices[{bad[0]}] = {indices[bad[0]]} is outside the "
                         f"{point_count} points")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    face = np.repeat(np.arange(len(counts)), counts - 2)  # face of each triangle
    k = np.arange(len(face)) - np.repeat(np.cumsum(counts - 2) - (counts - 2), counts - 2)  # fan step in face
    first = starts[face]
    return np.stack([indices[first], indices[first + 1 + k], indices[first + 2 + k]], axis=1).astype(np.int32)


def load_usd_mesh(path, prim: str) -> ObjMesh:
    """The mesh of the ``UsdGeomMesh`` at ``prim`` (an absolute prim path) in the USD file at ``path``,
    world space, metres, Y up: (V, 3) float64 vertices and (T, 3) int32 triangles."""
    usd, usd_geom = _pxr()
    path = Path(path)
    if not path.is_file():
        raise EmberError(f"no USD file at {path}")
    try:
        stage = usd.Stage.Open(str(path), usd.Stage.LoadAll)
    except Exception as error:  # pxr raises Tf.ErrorException, whose text spans lines
        first = str(error).strip().splitlines()[-1].strip() if str(error).strip() else type(error).__name__
        raise EmberError(f"cannot read USD file {path}: {first}") from None
    if not isinstance(prim, str) or not prim.startswith("/"):
        raise EmberError(f"{path}: the prim must be an absolute path such as '/root/mesh', got {prim!r}")
    where = f"{path}:{prim}"
    found = stage.GetPrimAtPath(prim)
    if not found or not found.IsValid():
        raise EmberError(f"{path}: no prim at {prim}")
    if not found.IsA(usd_geom.Mesh):
        raise EmberError(f"{where} is a {found.GetTypeName() or 'typeless prim'}, not a Mesh")
    mesh = usd_geom.Mesh(found)
    time = usd.TimeCode.Default()
    points_attr = mesh.GetPointsAttr()
    if not points_attr.HasAuthoredValue() and points_attr.GetTimeSamples():
        time = usd.TimeCode(points_attr.GetTimeSamples()[0])
    points = points_attr.Get(time)
    if points is None or len(points) == 0:
        raise EmberError(f"{where}: the mesh has no points")
    local = np.array(points, np.float64).reshape(-1, 3)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get(time) or [], np.int64)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get(time) or [], np.int64)
    triangles = _triangles(counts, indices, len(local), where)
    if mesh.GetOrientationAttr().Get() == usd_geom.Tokens.leftHanded:
        triangles = triangles[:, ::-1].copy()
    matrix = np.array(mesh.ComputeLocalToWorldTransform(time), np.float64)  # row vectors: p' = [p 1] M
    world = local @ matrix[:3, :3] + matrix[3, :3]
    if usd_geom.StageHasAuthoredMetersPerUnit(stage):
        world *= usd_geom.GetStageMetersPerUnit(stage)
    if usd_geom.GetStageUpAxis(stage) == usd_geom.Tokens.z:
        world = np.stack([world[:, 0], world[:, 2], -world[:, 1]], axis=1)
    if not np.isfinite(world).all():
        raise EmberError(f"{where}: the mesh has points that are not finite")
    return ObjMesh(world, triangles)


__all__ = ["load_usd_mesh"]
