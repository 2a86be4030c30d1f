"""The examples of docs/io.md run as written and print what their comments say."""
import contextlib
import io as stdio
import os
import re
import shlex
import warnings
from pathlib import Path

import pytest

from conftest import python_blocks

from granograph.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "io.md"


def _expected(code):
    """The ``# ...`` comment after each print, and lines that are only a comment (printed output)."""
    out = []
    for ln in code.splitlines():
        if ln.startswith("print(") and "#" in ln:
            out.append(ln.split("#", 1)[1].strip())
        elif ln.startswith("# ") and ln[2:].strip():
            out.append(ln[2:].strip())
    return out


@pytest.fixture
def in_root(monkeypatch):
    monkeypatch.chdir(ROOT)


def test_python_examples(in_root):
    blocks = python_blocks(DOC)
    assert len(blocks) >= 5
    for code in blocks:
        buf = stdio.StringIO()
        with warnings.catch_warnings(), contextlib.redirect_stdout(buf):
            warnings.simplefilter("ignore")
            exec(compile(code, str(DOC), "exec"), {})
        got = buf.getvalue().strip().splitlines()
        want = _expected(code)
        assert [g.strip() for g in got[: len(want)]] == want, code


def test_command_line_examples(in_root, capsys):
    text = DOC.read_text()
    section = text[text.index("## Command line"):]
    block = re.search(r"```\n(.*?)```", section, flags=re.S).group(1)
    commands = block.replace("\\\n", " ").splitlines()
    assert len(commands) >= 5
    for line in commands:
        argv = shlex.split(line)
        assert argv[0] == "granograph"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert main(argv[1:]) == 0, line
        capsys.readouterr()
    assert os.path.exists("/tmp/p.gsd")
