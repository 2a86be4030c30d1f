"""The documentation site: every public module has an API page, the docstring examples are
collected as doctests, and `mkdocs build --strict` passes without the network."""
import importlib.util
import os
import pkgutil
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
# Public modules documented elsewhere than docs/api/: the command line (docs/index.md and the
# pages of each subcommand) is a thin layer whose library calls have their own API pages.
NO_API_PAGE = {"cli"}


def _hook(name):
    spec = importlib.util.spec_from_file_location(f"_docs_hook_{name}", DOCS / "_hooks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


api_pages = _hook("api_pages")


def _documented_modules():
    """Top-level granograph modules named by some ``:::`` directive of docs/api/."""
    names = set()
    for page in (DOCS / "api").glob("*.md"):
        text = api_pages._FENCE.sub("", page.read_text(encoding="utf-8"))
        for ident in api_pages._DIRECTIVE.findall(text):
            parts = ident.split(".")
            if parts[0] == "granograph" and len(parts) > 1 and api_pages.module_exists(ROOT, f"granograph.{parts[1]}"):
                names.add(parts[1])
    return names


def test_every_public_module_has_an_api_page():
    public = {m.name for m in pkgutil.iter_modules([str(ROOT / "granograph")]) if not m.name.startswith("_")}
    missing = sorted(public - NO_API_PAGE - _documented_modules())
    assert not missing, (f"public modules without an API page: {missing}; add docs/api/<name>.md with "
                         f"'::: granograph.<name>' and one nav line in mkdocs.yml (see docs/api/index.md)")


def _nav_paths(nav):
    for item in nav:
        value = item if isinstance(item, str) else next(iter(item.values()))
        if isinstance(value, list):
            yield from _nav_paths(value)
        else:
            yield value


def test_every_api_page_is_in_the_nav():
    yaml = pytest.importorskip("yaml", reason="PyYAML (installed with mkdocs) is needed to read mkdocs.yml")
    nav = set(_nav_paths(yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"]))
    pages = {p.relative_to(DOCS).as_posix() for p in (DOCS / "api").glob("*.md")}
    assert not sorted(pages - nav), f"API pages missing from the nav of mkdocs.yml: {sorted(pages - nav)}"
    assert not sorted(p for p in nav if not (DOCS / p).exists()), "nav entries without a page"


def test_pending_pages_are_those_whose_module_is_absent(tmp_path):
    (tmp_path / "api").mkdir()
    (tmp_path / "api" / "index.md").write_text("# API\n\n```markdown\n::: granograph.not_a_module\n```\n")
    (tmp_path / "api" / "box.md").write_text("# box\n\n::: granograph.box\n")
    (tmp_path / "api" / "io.md").write_text("# io\n\n::: granograph.io\n")
    (tmp_path / "api" / "later.md").write_text("# later\n\n::: granograph.not_a_module_yet\n\n::: granograph.box\n")
    assert api_pages.pending_pages(tmp_path, ROOT) == ["api/later.md"]
    nav = [{"Home": "index.md"}, {"API": ["api/index.md", {"box": "api/box.md"}, {"later": "api/later.md"}]},
           {"Only later": [{"later": "api/later.md"}]}]
    assert api_pages._drop(nav, {"api/later.md"}) == [{"Home": "index.md"}, {"API": ["api/index.md", {"box": "api/box.md"}]}]


def test_docstring_examples_are_collected():
    opts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "granograph" in opts["testpaths"] and "--doctest-modules" in opts["addopts"].split()


def test_math_becomes_mathml(caplog):
    pytest.importorskip("latex2mathml", reason="latex2mathml is not installed (pip install -e '.[docs]')")
    mathml = _hook("mathml")
    html = ('<p>virial <span class="arithmatex">\\(\\Gamma_m &lt; x\\)</span></p>'
            '<div class="arithmatex">\\[ P_m(x) = C x^{m a} e^{-a x} \\]</div>')
    out = mathml.to_mathml(html, "page.md")
    assert "arithmatex" not in out and out.count("<math") == 2
    assert 'display="inline"' in out and 'display="block"' in out and "&#x0003C;" in out
    # A command latex2mathml does not know, and TeX it cannot parse: left as they were, with a warning.
    for tex in ["\\alpha \\notacommand x", "\\left( x"]:
        caplog.clear()
        bad = f'<span class="arithmatex">\\({tex}\\)</span>'
        with caplog.at_level("WARNING"):
            assert mathml.to_mathml(bad, "page.md") == bad
        assert "page.md" in caplog.text and caplog.records[0].levelname == "WARNING"


def test_sphinx_roles_become_code():
    roles = _hook("roles")
    html = "<p>see :func:<code>relax</code> and :class:<code>Box</code>, not :func: alone or a:b:<code>c</code></p>"
    assert roles.strip_roles(html) == "<p>see <code>relax</code> and <code>Box</code>, not :func: alone or a:b:<code>c</code></p>"


def test_mkdocs_build_strict_offline(tmp_path):
    for module, what in [("mkdocs", "mkdocs"), ("mkdocstrings_handlers.python", "mkdocstrings[python]"),
                         ("pymdownx", "pymdown-extensions"), ("latex2mathml", "latex2mathml")]:
        pytest.importorskip(module, reason=f"{what} is not installed: pip install -e '.[docs]' to build the docs")
    site = tmp_path / "site"
    # A proxy that refuses every connection: a build that tried to fetch anything (an
    # inventory, a theme asset) would fail here, and --strict turns the failure into an error.
    env = dict(os.environ, HTTP_PROXY="http://127.0.0.1:9", HTTPS_PROXY="http://127.0.0.1:9",
               http_proxy="http://127.0.0.1:9", https_proxy="http://127.0.0.1:9", NO_PROXY="", no_proxy="")
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
                          "-d", str(site)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    pending = api_pages.pending_pages(DOCS, ROOT)
    for page in sorted((DOCS / "api").glob("*.md")):
        rel = page.relative_to(DOCS).as_posix()
        assert (site / rel.replace(".md", ".html")).exists() == (rel not in pending), rel
    physics = (site / "physics.html").read_text(encoding="utf-8")
    assert physics.count("<math") > 50 and "arithmatex" not in physics
    api = (site / "api" / "heights.html").read_text(encoding="utf-8")
    assert "height_field" in api and "Examples" in api and ":class:<code>" not in api
    # No page loads a script or stylesheet from elsewhere.
    for html in site.rglob("*.html"):
        assert not re.search(r'<(script|link)[^>]+(src|href)="(https?:)?//', html.read_text(encoding="utf-8")), html
    if pending:
        print(f"API pages pending their module: {pending}")
