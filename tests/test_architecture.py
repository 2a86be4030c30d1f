"""The shape of the package, checked on its source (issue 23).

No function takes more than 8 positional parameters: arrays that travel
together (a box ``(lx, ly)``, a pair list, the half-edge arrays, output
buffers) come as one plain tuple, unpacked at the top of the kernel and
documented in its docstring; options come by keyword.
"""
import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "granograph"
MAX_POSITIONAL = 8


def _positional(node):
    """Positional parameters of a function definition, without a leading ``self`` or ``cls``."""
    args = node.args.posonlyargs + node.args.args
    if args and args[0].arg in ("self", "cls"):
        args = args[1:]
    return len(args)


def _offenders(root):
    out = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = _positional(node)
                if n > MAX_POSITIONAL:
                    out.append(f"{path.relative_to(root.parent)}:{node.lineno} {node.name} ({n})")
    return out


def test_the_check_sees_the_package():
    files = list(PACKAGE.rglob("*.py"))
    assert len(files) > 20 and (PACKAGE / "_kernels" / "cells.py") in files


def test_the_check_counts_positional_parameters(tmp_path):
    (tmp_path / "m.py").write_text(
        "def nine(a, b, c, d, e, f, g, h, i): pass\n"
        "def eight_and_options(a, b, c, d, e, f, g, h, *, i=0, j=1): pass\n"
        "class C:\n"
        "    def method(self, a, b, c, d, e, f, g, h): pass\n"
        "    def more(self, a, b, c, d, e, f, g, h, i): pass\n")
    assert [s.split(" ")[1] for s in _offenders(tmp_path)] == ["nine", "more"]


def test_no_function_takes_more_than_8_positional_parameters():
    offenders = _offenders(PACKAGE)
    assert not offenders, "functions with more than 8 positional parameters:\n" + "\n".join(offenders)
