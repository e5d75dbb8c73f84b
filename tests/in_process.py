"""``ember`` run in the test's own process, for the tests that are not about the process itself."""

import contextlib
import io
from typing import NamedTuple

from engine.app.cli import main


class Result(NamedTuple):
    returncode: int
    stdout: str
    stderr: str


def ember(*args):
    """``ember ARGS`` in this process: its exit code and what it printed."""
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(list(args))
    return Result(code, stdout.getvalue(), stderr.getvalue())


def assert_refused(args, message: str, folder, capsys, preset: str = "fountain") -> None:
    """``ember render PRESET ARGS`` exits 2 with one ``error:`` line per problem, one of them holding
    ``message``, and writes nothing into ``folder`` (``{tmp}`` in ``args`` stands for it)."""
    args = [a.replace("{tmp}", str(folder)) for a in args]
    before = sorted(p.name for p in folder.iterdir())
    assert main(["render", preset, "--arch", "cpu", "--quiet", *args]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert any(line.startswith("error: ") and message in line for line in lines), lines
    assert all(line.startswith("error: ") for line in lines), "one line per problem, no traceback"
    assert sorted(p.name for p in folder.iterdir()) == before, "nothing written"
