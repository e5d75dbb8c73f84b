"""Finding effect presets: every module in the ``effects`` package, in the user's
effect folders, or a user's file.

An effect module defines ``scene() -> engine.Scene`` and a docstring whose
first line describes it. No list of presets is kept by hand.

The user's effect folders are the ones given with ``--effects DIR`` (see
:func:`use_search_dirs`), then those of the ``EMBER_EFFECTS_PATH``
environment variable (separated by ``os.pathsep``, ``:`` on Linux and macOS;
folders that do not exist are skipped, as in ``PATH``). Every ``NAME.py`` in
them whose NAME is an identifier not starting with ``_`` is the effect NAME;
where two folders hold the same NAME the first wins. A user effect may not
take a built-in preset's name.

A user's file is read and run as a module of its own. If it fails, or its
``scene()`` does, the error is an :class:`EffectError` whose ``details`` is
the traceback cut to the user's own lines, and nothing of the module stays
behind in ``sys.modules``. No bytecode cache is written next to the file.
"""

from __future__ import annotations

import importlib
import keyword
import os
import pkgutil
import re
import sys
import traceback
from pathlib import Path
from types import ModuleType

import effects
from engine.checks import did_you_mean
from engine.errors import EffectError, EmberError
from engine.scene.spec import Scene

#: The environment variable listing the user's effect folders.
PATH_VARIABLE = "EMBER_EFFECTS_PATH"

_search_dirs: list[Path] = []  # from --effects, searched before PATH_VARIABLE


def use_search_dirs(dirs) -> None:
    """Search ``dirs`` (``--effects DIR`` values) for effects, before ``EMBER_EFFECTS_PATH``."""
    for text in dirs:
        path = Path(text)
        if not path.is_dir():
            raise EmberError(f"--effects {text}: no such folder")
        if path not in _search_dirs:
            _search_dirs.append(path)


def search_dirs() -> list[Path]:
    """The user's effect folders in search order: ``--effects`` ones, then ``EMBER_EFFECTS_PATH``'s."""
    from_env = [Path(p) for p in os.environ.get(PATH_VARIABLE, "").split(os.pathsep) if p]
    return list(dict.fromkeys(_search_dirs + [p for p in from_env if p.is_dir()]))


def is_effect_name(name: str) -> bool:
    """Whether ``name`` can name an effect: an identifier, not a keyword, not starting with ``_``."""
    return name.isidentifier() and not keyword.iskeyword(name) and not name.startswith("_")


def builtin_names() -> list[str]:
    """Names of the modules in the ``effects`` package, sorted."""
    return sorted(m.name for m in pkgutil.iter_modules(effects.__path__) if not m.name.startswith("_"))


def user_effects() -> dict[str, Path]:
    """The effects in the user's folders, name -> file, the first folder winning a name."""
    builtins = set(builtin_names())
    found: dict[str, Path] = {}
    for folder in search_dirs():
        for path in sorted(folder.glob("*.py")):
            if not is_effect_name(path.stem) or path.stem in found:
                continue
            if path.stem in builtins:
                raise EmberError(f"effect file {path} takes the name of the built-in preset {path.stem!r}; "
                                 f"rename it")
            found[path.stem] = path
    return found


def preset_names() -> list[str]:
    """Every effect found: the built-in presets and the user's, sorted."""
    return sorted(set(builtin_names()) | set(user_effects()))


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
    path = user_file(name_or_path)
    if path is not None:
        return _load_file(path)
    names = preset_names()
    if name_or_path not in names:
        hint = "" if search_dirs() else f" (your own effect folders go in {PATH_VARIABLE} or --effects DIR)"
        nearest = did_you_mean(name_or_path, names) or ";"
        raise EmberError(f"unknown preset {name_or_path!r}{nearest} known presets: {', '.join(names)}{hint}")
    return importlib.import_module(f"effects.{name_or_path}")


def user_file(name_or_path: str) -> Path | None:
    """The user's file behind ``name_or_path`` (a path, or an effect in their folders); ``None`` for a built-in."""
    if is_effect_file(name_or_path):
        return Path(name_or_path)
    if name_or_path in builtin_names():
        return None
    return user_effects().get(name_or_path)


def load_scene(name_or_path: str) -> Scene:
    """The :class:`Scene` an effect module declares."""
    module = load_module(name_or_path)
    make = getattr(module, "scene", None)
    if not callable(make):
        raise EmberError(f"effect {name_or_path!r} defines no scene() function")
    path = user_file(name_or_path)
    if path is not None:
        try:
            scene = make()
        except (Exception, SystemExit) as error:
            sys.modules.pop(module.__name__, None)
            raise user_error(path, "failed in scene()", error) from None
    else:
        scene = make()
    if not isinstance(scene, Scene):
        raise EmberError(f"effect {name_or_path!r}: scene() returned {type(scene).__name__}, not a Scene")
    return scene
