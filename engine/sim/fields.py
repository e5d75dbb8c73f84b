"""Allocating a build's Taichi fields together, in one memory tree per world.

Taichi places every field declared after a kernel has run into a tree of its
own, and a process can hold only 512 trees on the CPU backend: a build that
interleaved allocation and uploads used about a dozen, so a process that
built some forty worlds (a test session, the integrator report) crashed.
Inside a :class:`FieldArena` every field goes into the arena's one tree, and
uploads (:func:`fill`) wait until the tree is finalised; the world destroys
its tree when it is garbage-collected.

Outside an arena the functions allocate and upload at once, as Taichi does.

A stage that knows its fields before allocating them lists them as a layout,
(:class:`FieldSpec`, shape) pairs: :func:`allocate` declares them and
:func:`layout_bytes` counts them, so a memory estimate made from the same
layout is the memory allocated. An arena records every field's bytes
(:attr:`FieldArena.allocated_bytes`).
"""

import contextvars
import math
import weakref
from dataclasses import dataclass

import numpy as np
import taichi as ti

_current: contextvars.ContextVar = contextvars.ContextVar("field_arena", default=None)


def itemsize(dtype) -> int:
    """Bytes of one value of a Taichi ``dtype`` (ti.f32: 4, ti.u8: 1; ``float``: the running
    program's precision, 4 or 8, :mod:`engine.sim.precision`)."""
    if dtype is float:
        dtype = ti.lang.impl.get_runtime().default_fp
    return np.dtype(ti.lang.util.to_numpy_type(dtype)).itemsize


def _place(field, shape, element_bytes: int):
    arena = _current.get()
    if arena is None:
        return field
    arena.place(field, shape, element_bytes)
    return field


def _shape(shape):
    if shape is None or shape == ():
        return ()
    return (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)


def scalar(dtype, shape=()):
    """A scalar field of ``shape`` (an int or a tuple; () for a 0-d field)."""
    if _current.get() is None:
        return ti.field(dtype, shape=_shape(shape))
    return _place(ti.field(dtype), _shape(shape), itemsize(dtype))


def vector(n: int, dtype, shape=()):
    """A field of ``n``-vectors."""
    if _current.get() is None:
        return ti.Vector.field(n, dtype, shape=_shape(shape))
    return _place(ti.Vector.field(n, dtype), _shape(shape), n * itemsize(dtype))


def matrix(n: int, m: int, dtype, shape=()):
    """A field of ``n`` × ``m`` matrices."""
    if _current.get() is None:
        return ti.Matrix.field(n, m, dtype, shape=_shape(shape))
    return _place(ti.Matrix.field(n, m, dtype), _shape(shape), n * m * itemsize(dtype))


@dataclass(frozen=True)
class FieldSpec:
    """One field of a stage, named as the stage's attribute that holds it.

    ``components``: () for a scalar, (n,) for an n-vector, (n, m) for an
    n × m matrix, each component a ``dtype``.
    """

    name: str
    dtype: object
    components: tuple[int, ...] = ()

    @property
    def element_bytes(self) -> int:
        """Bytes of one element (one slot, node or pixel)."""
        return math.prod(self.components) * itemsize(self.dtype)

    def allocate(self, shape=()):
        """A new field of ``shape`` (an int or a tuple; () for a 0-d field)."""
        if not self.components:
            return scalar(self.dtype, shape)
        if len(self.components) == 1:
            return vector(self.components[0], self.dtype, shape)
        return matrix(*self.components, self.dtype, shape)


def element_bytes(specs) -> int:
    """Bytes of one element of every field in ``specs`` together."""
    return sum(spec.element_bytes for spec in specs)


def allocate(owner, layout) -> None:
    """Set ``owner.<spec.name>`` to a new field for each (:class:`FieldSpec`, shape) of ``layout``."""
    for spec, shape in layout:
        setattr(owner, spec.name, spec.allocate(shape))


def layout_bytes(layout) -> int:
    """Bytes the fields of ``layout``, (:class:`FieldSpec`, shape) pairs, take."""
    return sum(spec.element_bytes * math.prod(_shape(shape)) for spec, shape in layout)


def fill(field, array) -> None:
    """Upload ``array`` into ``field``: now, or when the current arena is finalised."""
    arena = _current.get()
    if arena is None:
        field.from_numpy(array)
    else:
        arena.pending.append((field, np.asarray(array)))


class FieldArena:
    """Collects the fields allocated inside ``with arena:`` into one tree."""

    def __init__(self):
        self.builder = ti.FieldsBuilder()
        self.pending = []
        self.tree = None
        self._token = None
        self._empty = True
        #: Bytes of every field placed so far (element bytes × elements).
        self.allocated_bytes = 0

    def place(self, field, shape, element_bytes: int) -> None:
        """Put ``field`` of ``shape`` into the tree, each element ``element_bytes`` bytes."""
        self._empty = False
        self.allocated_bytes += element_bytes * math.prod(shape)
        if shape == ():
            self.builder.place(field)
        else:
            axes = ti.axes(*range(len(shape)))
            self.builder.dense(axes, shape).place(field)

    def __enter__(self) -> "FieldArena":
        self._token = _current.set(self)
        return self

    def __exit__(self, *exc) -> None:
        _current.reset(self._token)
        if exc[0] is None:
            self.finalize()

    def finalize(self) -> None:
        """Build the tree and run the deferred uploads."""
        if self._empty:
            return
        self.tree = self.builder.finalize()
        for field, array in self.pending:
            field.from_numpy(array)
        self.pending.clear()

    def release_with(self, owner) -> None:
        """Destroy the tree once ``owner`` is garbage-collected, if the Taichi program it was built in
        still runs (``ti.reset`` or ``ti.init`` free a program's trees with it, and a tree of a
        program gone must not be destroyed in the next, which numbers its trees afresh)."""
        if self.tree is not None:
            weakref.finalize(owner, _destroy_in, self.tree, ti.lang.impl.get_runtime().prog)


def _destroy_in(tree, program) -> None:
    """Destroy ``tree`` if ``program``, the program it was built in, is the running one."""
    if program is not None and ti.lang.impl.get_runtime().prog is program:
        tree.destroy()
