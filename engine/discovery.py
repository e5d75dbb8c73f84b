"""Finding effect presets: every module in the ``effects`` package, or a user's file.

An effect module defines ``scene() -> engine.Scene`` and a docstring whose
first line describes it. No list of presets is kept by hand.

A user's file is read and run as a module of its own. If it fails, or its
``scene()`` does, the error is an :class:`EffectError` whose ``details`` is
the traceback cut to the user's own lines, and nothing of the module stays
behind in ``sys.modules``. No bytecode cache is written next to the file.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
import sys
import traceback
from pathlib import Path
from types import ModuleType

from .errors import EffectError, EmberError
from .spec import Scene


def preset_names() -> list[str]:
    """Names of the modules in the ``effects`` package, sorted."""
    import effects

    return sorted(m.name for m in pkgutil.iter_modules(effects.__path__) if not m.name.startswith("_"))


def describe(module: ModuleType) -> str:
    """The first line of an effect module's docstring."""
    return (module.__doc__ or "").strip().splitlines()[0] if module.__doc__ else ""


def is_effect_file(name_or_path: str) -> bool:
    """Whether ``name_or_path`` names a file rather than a preset."""
    return name_or_path.endswith(".py") or "/" in name_or_path


def user_error(path: Path, what: str, error: BaseException) -> EffectError:
    """An :class:`EffectError` for ``error`` raised by the user's file at ``path``."""
    shown = str(path)
    summary = traceback.TracebackException.from_exception(error)
    own = [frame for frame in summary.stack if frame.filename == shown]
    details = ""
    if own:
        details = "Traceback (most recent call last):\n" + "".join(traceback.StackSummary.from_list(own).format())
    details += "".join(summary.format_exception_only())
    text = (str(error).strip().splitlines() or [""])[0]
    if isinstance(error, SyntaxError):
        text = f"{error.msg} (line {error.lineno})"
    return EffectError(f"effect file {path} {what}: {type(error).__name__}{': ' + text if text else ''}",
                       details.rstrip("\n"))


def _load_file(path: Path) -> ModuleType:
    if not path.is_file():
        raise EmberError(f"no effect file at {path}")
    try:
        source = path.read_bytes()
    except OSError as error:
        raise EmberError(f"cannot read effect file {path}: {error.strerror or error}") from None
    module_name = "ember_user_effect_" + re.sub(r"\W", "_", path.stem)
    module = ModuleType(module_name)
    module.__file__ = str(path)
    previous = sys.modules.get(module_name)
    sys.modules[module_name] = module  # dataclasses look their module up while it runs
    sys.path.insert(0, str(path.parent.resolve()))  # so it can import files beside it
    try:
        exec(compile(source, str(path), "exec", dont_inherit=True), module.__dict__)
    except (Exception, SystemExit) as error:
        if previous is None:
            sys.modules.pop(module_name, None)
        else:
            sys.modules[module_name] = previous
        raise user_error(path, "failed to load", error) from None
    finally:
        if str(path.parent.resolve()) in sys.path:
            sys.path.remove(str(path.parent.resolve()))
    return module


def load_module(name_or_path: str) -> ModuleType:
    """Import a preset by name, or an effect module from a ``.py`` path."""
    if is_effect_file(name_or_path):
        return _load_file(Path(name_or_path))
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
    if is_effect_file(name_or_path):
        try:
            scene = make()
        except (Exception, SystemExit) as error:
            sys.modules.pop(module.__name__, None)
            raise user_error(Path(name_or_path), "failed in scene()", error) from None
    else:
        scene = make()
    if not isinstance(scene, Scene):
        raise EmberError(f"effect {name_or_path!r}: scene() returned {type(scene).__name__}, not a Scene")
    return scene
