"""Shorter source positions while Taichi turns kernels into its IR: a second off every first frame.

Taichi compiles a kernel from its Python source in every process, even when
the offline cache then spares it the machine code: the cache key is made
from the IR, so the AST must be walked first. At every node of that walk it
formats the node's position for the error it would raise there: the file
and line, then the source line and a caret line under the node's columns,
each wrapped at 80 columns by ``textwrap``. The walk of the fireworks'
kernels formats 29,514 of them for a first frame, and measured side by side
on one core (1280x720, warm cache) the first frame came 1.0-1.7 s sooner
(4.2-5.5 s to 3.3-3.8 s) with only the file and line kept.

Effects never hold kernels (they are declarative), so those excerpts would
only serve someone changing the engine's own kernels; ``engine.init(debug=True)``
keeps Taichi's full messages for that. The file and line stay in every
message. Values, IR and machine code are unchanged: the position is only
message text.
"""

from taichi.lang.ast import ast_transformer_utils


def _file_and_line(context, node) -> str:
    """The head of Taichi's position text, without the source excerpt."""
    return (f'File "{context.file}", line {node.lineno + context.lineno_offset}, '
            f"in {context.func.func.__name__}:\n")


_FULL = getattr(ast_transformer_utils.ASTTransformerContext, "get_pos_info", None)


def use_short_positions(short: bool = True) -> None:
    """Have Taichi keep only the file and line of each node it compiles (``short``), or its full excerpt.

    Does nothing where this Taichi has no ``ASTTransformerContext.get_pos_info``
    (another version): its own behaviour is then kept.
    """
    if _FULL is None:
        return
    ast_transformer_utils.ASTTransformerContext.get_pos_info = _file_and_line if short else _FULL
