"""Less work for Taichi's front end, which turns kernels into IR: a second off a first frame.

Taichi compiles a kernel from its Python source in every process, even when
the offline cache then spares it the machine code: the cache key is made
from the IR, so the AST must be walked first. Two parts of that walk cost
more than they give here, measured with cProfile over the fireworks' first
1280x720 frame (warm cache):

- at every node it formats the node's position for the error it would raise
  there: the file and line, then the source line and a caret line under the
  node's columns, each wrapped at 80 columns by ``textwrap`` (29,514 nodes);
- for every call of a ``ti.func`` it reads the function's source again with
  ``inspect.getsourcelines``, which tokenises the whole file up to it
  (546 reads, 0.7 s);
- and then passes each line of that source through ``textwrap.fill``
  (a no-op at its width of 9999 columns, but a regex split and a wrap loop
  per line: 10,405 lines over the fountain's first 128x72 frame).

:func:`lighten` keeps only the file and line of each position, reads
each function's source once per process (the fireworks read 100 functions
546 times), and fills each distinct line once. Side by side on one core, the first frame took 4.76 CPU-s with
Taichi's own front end and 3.91 with short positions (means of three), and
reading each source once took a further 0.1 s off (medians of five, 3.19
to 3.09 CPU-s).

Effects never hold kernels (they are declarative), so the excerpts would
only serve someone changing the engine's own kernels; ``engine.init(debug=True)``
keeps Taichi's full messages for that. The file and line stay in every
message. Values, IR and machine code are unchanged: positions are message
text, and the source read is the same text. Either part is left as Taichi
has it where this Taichi lacks the function it replaces (another version).
"""

import functools
import textwrap
import types

from taichi.lang import kernel_impl
from taichi.lang.ast import ast_transformer_utils

_FULL_POSITIONS = getattr(ast_transformer_utils.ASTTransformerContext, "get_pos_info", None)
_READ_SOURCE = getattr(kernel_impl, "getsourcelines", None)
_TEXTWRAP = getattr(kernel_impl, "textwrap", None)


def _file_and_line(context, node) -> str:
    """The head of Taichi's position text, without the source excerpt."""
    return (f'File "{context.file}", line {node.lineno + context.lineno_offset}, '
            f"in {context.func.func.__name__}:\n")


@functools.cache
def _source_of(code) -> tuple[tuple[str, ...], int]:
    lines, first = _READ_SOURCE(code)
    return tuple(lines), first


def _source_lines(function):
    """``inspect.getsourcelines(function)``, read once per code object."""
    code = getattr(function, "__code__", None)
    if code is None:
        return _READ_SOURCE(function)
    lines, first = _source_of(code)
    return list(lines), first


@functools.cache
def _fill(line: str, **options) -> str:
    """``textwrap.fill(line, **options)``, worked out once per distinct line and options."""
    return textwrap.fill(line, **options)


#: What the front end sees as ``textwrap``: the same functions, ``fill`` remembered.
_TEXTWRAP_ONCE = types.SimpleNamespace(fill=_fill, dedent=textwrap.dedent)


def use_short_positions(short: bool = True) -> None:
    """Have Taichi keep only the file and line of each node it compiles (``short``), or its full excerpt."""
    if _FULL_POSITIONS is not None:
        ast_transformer_utils.ASTTransformerContext.get_pos_info = _file_and_line if short else _FULL_POSITIONS


def lighten(full_positions: bool = False) -> None:
    """Read each function's source and fill each line once, and keep short positions unless
    ``full_positions``."""
    use_short_positions(not full_positions)
    if _READ_SOURCE is not None:
        kernel_impl.getsourcelines = _source_lines
    if _TEXTWRAP is textwrap:
        kernel_impl.textwrap = _TEXTWRAP_ONCE
