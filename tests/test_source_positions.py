"""Taichi's compile errors keep the file and line of the failing statement with the short positions
:func:`engine.init` chooses, and its full source excerpt where asked for (``debug``)."""

import inspect

import pytest
import taichi as ti

from engine.app import source_positions


def broken_kernel():
    @ti.kernel
    def broken() -> ti.i32:
        return not_defined_anywhere + 1  # noqa: F821 - the error under test

    line = inspect.getsourcelines(broken_kernel)[1] + 3
    return broken, line


def compile_error(broken) -> str:
    with pytest.raises(Exception) as caught:
        broken()
    return str(caught.value)


def test_a_compile_error_names_the_file_and_line_of_the_statement():
    broken, line = broken_kernel()
    message = compile_error(broken)
    assert f'File "{__file__}", line {line}' in message and "not_defined_anywhere" in message
    assert "^^^" not in message  # the excerpt and its caret line are left out


def test_the_full_excerpt_comes_back_where_asked_for():
    source_positions.use_short_positions(False)
    try:
        broken, line = broken_kernel()
        message = compile_error(broken)
    finally:
        source_positions.use_short_positions(True)
    assert f'File "{__file__}", line {line}' in message and "^^^" in message
