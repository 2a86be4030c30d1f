"""The python examples of the README and the docs run as written, and their assertions hold."""
from pathlib import Path

import pytest
from conftest import python_blocks

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("page, at_least", [("README.md", 2), ("docs/generate.md", 4), ("docs/graphs.md", 4),
                                            ("docs/plot.md", 8), ("docs/stats.md", 1), ("docs/tutorial.md", 3),
                                            ("docs/analysis.md", 1)])
def test_python_examples_run(page, at_least):
    blocks = python_blocks(ROOT / page)
    assert len(blocks) >= at_least, f"{page} lost its examples"
    for k, code in enumerate(blocks):
        exec(compile(code, f"{page}[{k}]", "exec"), {})


def test_readme_setup_commands_are_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pip install -e '.[test]'" in readme and "pip install -e '.[test]'" in ci
    assert "python -m pytest -q" in readme and "python -m pytest -q" in ci
