"""The python examples of the README and the docs run as written, and their assertions hold."""
from pathlib import Path

import pytest
from conftest import python_blocks

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("page, at_least", [("README.md", 2), ("docs/generate.md", 4), ("docs/graphs.md", 4),
                                            ("docs/plot.md", 8), ("docs/stats.md", 1), ("docs/tutorial.md", 3),
                                            ("docs/analysis.md", 1), ("docs/conventions.md", 2),
                                            ("docs/fne.md", 1), ("docs/cluster.md", 1), ("docs/hessian.md", 1),
                                            ("docs/friction.md", 1)])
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


def test_readme_main_job_is_the_quick_reproduction():
    # the first set-up command installs and runs `granograph reproduce` at its quick scale; its arguments parse
    from granograph.cli import build_parser
    from granograph.study import SCALES, reproduce

    readme = (ROOT / "README.md").read_text()
    setup = readme.split("## Set-up", 1)[1]
    first = next(line.strip() for line in setup.splitlines() if line.startswith("    ") and "pip install" in line)
    assert first.startswith("python3 -m venv .venv && . .venv/bin/activate && pip install -e . && ")
    job = first.split(" && ")[-1].split()
    assert job[:2] == ["granograph", "reproduce"] and "--scale" in job and "quick" in job
    args = build_parser().parse_args(job[1:])
    assert args.func.__module__ == "granograph.cli.reproduce" and args.scale == "quick"
    assert args.output + "/report.md" in setup and "quick" in SCALES and callable(reproduce)
