"""The floating-point precision of the simulation: float32 (default) or float64.

The precision is Taichi's ``default_fp``, chosen once by
:func:`engine.init` (``precision="f64"``). Simulation code writes ``float``,
``ti.math.vec3`` and ``ti.math.mat3``, which follow it, never ``ti.f32``;
host arrays uploaded into simulation fields use :func:`numpy_dtype` so that a
float64 run does not start from float32-rounded inputs.

The render layer's arithmetic follows the precision too (its kernels read
simulation fields, and a kernel mixing the two types casts at every read),
so under float64 its buffers take twice the memory, which the memory
estimate counts. What stays float32 whatever the precision: the images
handed to NumPy and the files (colour needs no more than 24 bits), and the
values that are sorted or packed as their float32 bits (depth keys, the tone
table's index, the Barnes-Hut opening radius), which are cast explicitly.

A Taichi program holds one ``default_fp``: fields and kernels of two
precisions cannot live in one runtime, so a program that wants both starts
Taichi again (:func:`engine.init`) between them.
"""

import numpy as np
import taichi as ti

#: Every value ``precision`` accepts, and its Taichi type.
PRECISIONS = {"f32": ti.f32, "f64": ti.f64}


def current() -> str:
    """The running program's precision, ``"f32"`` or ``"f64"`` (``"f32"`` before :func:`engine.init`)."""
    return "f64" if ti.lang.impl.get_runtime().default_fp == ti.f64 else "f32"


def numpy_dtype() -> type:
    """The NumPy type of one simulation float now: ``np.float32`` or ``np.float64``."""
    return np.float64 if current() == "f64" else np.float32


def epsilon() -> float:
    """Machine epsilon of the current precision (1.19e-7 or 2.22e-16)."""
    return float(np.finfo(numpy_dtype()).eps)
