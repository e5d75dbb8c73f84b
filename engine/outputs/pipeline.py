"""The optional studio-pipeline packages: OpenEXR for frames, USD for caches (``pip install 'ember[pipeline]'``).

Both are imported only when a render asks for them; :func:`require` turns
their absence into one line naming the install command, checked with the
other problems of a command line before anything is built or written.
"""

from __future__ import annotations

from importlib import import_module
from importlib.util import find_spec

from engine.errors import EmberError

#: The command that installs what EXR frames and USD caches need.
INSTALL_HINT = "pip install 'ember[pipeline]'"

#: The module each pipeline feature imports, and the package that provides it.
PACKAGES = {"exr": ("OpenEXR", "openexr"), "usd": ("pxr.Usd", "usd-core")}


def available(feature: str) -> bool:
    """Whether the package of ``feature`` (a key of :data:`PACKAGES`) is installed."""
    module = PACKAGES[feature][0]
    try:
        return find_spec(module) is not None
    except ModuleNotFoundError:  # the parent package (pxr) is missing
        return False


def require(feature: str, what: str):
    """The module of ``feature``, imported; else raise a one-line :class:`EmberError` saying ``what`` needs it."""
    module, package = PACKAGES[feature]
    if not available(feature):
        raise EmberError(f"{what} needs the {package} package: {INSTALL_HINT}")
    return import_module(module)
