"""Taichi's front end as :func:`engine.init` leaves it: compile errors keep the file and line of the
failing statement (the full source excerpt where asked for), and a function's source is read once."""

import inspect

import pytest
import taichi as ti

from engine.app import taichi_frontend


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
    taichi_frontend.use_short_positions(False)
    try:
        broken, line = broken_kernel()
        message = compile_error(broken)
    finally:
        taichi_frontend.use_short_positions(True)
    assert f'File "{__file__}", line {line}' in message and "^^^" in message


def test_a_function_s_source_is_read_once_and_is_the_same_text():
    lines, first = inspect.getsourcelines(broken_kernel)
    assert taichi_frontend._source_lines(broken_kernel) == (lines, first)
    taichi_frontend._source_lines(broken_kernel)[0].append("not in the source")  # a copy each time
    assert taichi_frontend._source_lines(broken_kernel) == (lines, first)
    assert taichi_frontend._source_of.cache_info().hits >= 2
