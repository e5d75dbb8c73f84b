"""The code in README.md and docs/writing-effects.md works as written.

Python blocks run, in the order of their document and in one namespace (a
block may use what one before it defined, as a reader following along
would), in an empty folder. A block the text marks ``<!-- fragment -->`` on
the line before it shows a piece that cannot run alone (``cloth_grid(...)``)
and is only compiled. Every ``ember`` command of a shell block is parsed by
ember's own parser, so a renamed option or a preset that is gone fails here;
they are not run (some render for minutes, some need a cluster). The guide's
steps also run as a reader runs them: its effect from step 3 in
``my_effects/rain.py``, then its test from step 5.
"""

import argparse
import ast
import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from engine.app import cli

ROOT = Path(__file__).resolve().parent.parent
DOCUMENTS = ("README.md", "docs/writing-effects.md")
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
FRAGMENT = "<!-- fragment -->"


def blocks(document: str, language: str) -> list[tuple[int, str, bool]]:
    """The ``language`` blocks of ``document``: (line, code, marked as a fragment)."""
    text = (ROOT / document).read_text()
    found = []
    for match in FENCE.finditer(text):
        if match.group(1) == language:
            line = text.count("\n", 0, match.start()) + 1
            before = text[:match.start()].rstrip().splitlines()
            found.append((line, match.group(2), bool(before) and before[-1].strip() == FRAGMENT))
    return found


def commands(document: str) -> list[tuple[int, list[str]]]:
    """Every ``ember`` command line of the shell blocks of ``document``, as (line, argv)."""
    found = []
    for line, code, _fragment in blocks(document, "sh"):
        for offset, text in enumerate(code.splitlines()):
            for part in text.split("&&"):
                words = shlex.split(part, comments=True)
                if words and words[0] == "ember":
                    found.append((line + 1 + offset, words[1:]))
    return found


class _Refused(Exception):
    pass


@pytest.mark.parametrize("document", DOCUMENTS)
def test_every_ember_command_parses(document, monkeypatch):
    def refuse(self, message):
        raise _Refused(message)

    monkeypatch.setattr(argparse.ArgumentParser, "error", refuse)
    parser = cli._parser()
    found = commands(document)
    assert found, "the document shows ember commands"
    for line, argv in found:
        try:
            parser.parse_args(argv)
        except _Refused as refused:
            pytest.fail(f"{document}:{line}: ember {shlex.join(argv)}: {refused}")


@pytest.mark.parametrize("document", DOCUMENTS)
def test_the_python_blocks_run_in_order(document, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(ROOT))  # `from effects import fountain`, as from the checkout
    namespace = {"__name__": "__docs__"}
    found = blocks(document, "python")
    assert found
    for line, code, fragment in found:
        tree = compile(code, f"{document}:{line}", "exec", ast.PyCF_ONLY_AST)
        if fragment:
            continue
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                exec(compile(tree, f"{document}:{line}", "exec"), namespace)
        except Exception as error:  # noqa: BLE001 - reported with the block's place
            pytest.fail(f"{document}:{line}: {type(error).__name__}: {error}")


def test_the_guide_s_effect_renders_and_its_test_passes(tmp_path, monkeypatch):
    """Step 3's effect, saved where step 1 put the skeleton, passes step 5's test."""
    steps = [code for _line, code, _fragment in blocks("docs/writing-effects.md", "python")]
    effect = next(code for code in steps if "def scene()" in code)
    test = next(code for code in steps if "def test_" in code)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "my_effects").mkdir()
    (tmp_path / "my_effects" / "rain.py").write_text(effect)
    namespace = {"__name__": "test_rain"}
    exec(compile(test, "test_rain.py", "exec"), namespace)
    tests = [value for name, value in namespace.items() if name.startswith("test_") and callable(value)]
    assert tests
    for run in tests:
        run()
