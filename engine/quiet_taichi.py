"""Taichi, imported first and without its banner.

Taichi prints a line of its version and build when it is first imported, on
every ``ember`` command, ``--help`` included, unless its own switch
``ENABLE_TAICHI_HEADER_PRINT`` says not to. Ember says what it runs itself
(``ember --verbose`` adds Taichi's start-up lines), so the package's first
import of Taichi is made here with that switch off, where the user has not
set it (set it to ``1`` to see the banner). Swallowing the print instead
would not do: Taichi takes a replaced ``sys.stdout`` at import for a
notebook's and buffers every kernel's output through it from then on.
"""

import os

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")

import taichi  # noqa: E402 - after its switch, which it reads at import

__all__ = ["taichi"]
