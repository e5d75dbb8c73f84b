"""Finding effect presets: every module in the ``effects`` package, or a user's file.

An effect module defines ``scene() -> engine.Scene`` and a docstring whose
first line describes it. No list of presets is kept by hand.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import sys
from pathlib import Path
from types import ModuleType

from .errors import EmberError
from .spec import Scene


def preset_names() -> list[str]:
    """Names of the modules in the ``effects`` package, sorted."""
    import effects

    return sorted(m.name for m in pkgutil.iter_modules(effects.__path__) if not m.name.startswith("_"))


def describe(module: ModuleType) -> str:
    """The first line of an effect module's docstring."""
    return (module.__doc__ or "").strip().splitlines()[0] if module.__doc__ else ""


def load_module(name_or_path: str) -> ModuleType:
    """Import a preset by name, or an effect module from a ``.py`` path."""
    if name_or_path.endswith(".py") or "/" in name_or_path:
        path = Path(name_or_path)
        if not path.is_file():
            raise EmberError(f"no effect file at {name_or_path}")
        module_name = f"ember_user_effect_{path.stem}"
        spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module
        spec.loader.exec_module(module)
        return module
    names = preset_names()
    if name_or_path not in names:
        raise EmberError(f"unknown preset {name_or_path!r}; known presets: {', '.join(names)}")
    return importlib.import_module(f"effects.{name_or_path}")


def load_scene(name_or_path: str) -> Scene:
    """The :class:`Scene` an effect module declares."""
    module = load_module(name_or_path)
    make = getattr(module, "scene", None)
    if not callable(make):
        raise EmberError(f"effect {name_or_path!r} defines no scene() function")
    scene = make()
    if not isinstance(scene, Scene):
        raise EmberError(f"effect {name_or_path!r}: scene() returned {type(scene).__name__}, not a Scene")
    return scene
