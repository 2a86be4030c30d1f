"""mkdocs hook: build the API page of a module only once the module exists.

Each page in docs/api/ documents one module, named by its first ``::: granograph.x``
line (the first directive of a page names a module, not a function or class).
Pages may be written before their module lands (other engineers add modules in
parallel); such a page would break ``mkdocs build --strict``
(mkdocstrings cannot find the module), so it is left out of the files and the
nav until granograph/x.py or granograph/x/__init__.py exists, and then appears
with no edit. The check is on the source tree, not an import, so a module that
exists but fails to import still breaks the build loudly.
"""
from __future__ import annotations

import logging
import re
from pathlib import Path

# A child of mkdocs' logger (so --strict counts its warnings) without importing
# mkdocs: tests/test_docs_build.py uses the page helpers where mkdocs is absent.
log = logging.getLogger("mkdocs.hooks.api_pages")

_DIRECTIVE = re.compile(r"^:::\s+([\w.]+)", re.M)
_FENCE = re.compile(r"^```.*?^```", re.M | re.S)


def page_module(page: Path) -> str | None:
    """The object named by the first ``:::`` directive of a page (None without one)."""
    # A directive shown inside a fenced code block (docs/api/index.md) is text, not a directive.
    m = _DIRECTIVE.search(_FENCE.sub("", page.read_text(encoding="utf-8")))
    return m.group(1) if m else None


def module_exists(root: Path, name: str) -> bool:
    """Whether the dotted module ``name`` has a source file under ``root`` (no import)."""
    base = root.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def pending_pages(docs_dir: Path, root: Path) -> list[str]:
    """docs_dir-relative paths (``api/stats.md``) of API pages whose module is absent."""
    pending = []
    for page in sorted((docs_dir / "api").glob("*.md")):
        name = page_module(page)
        if name is not None and not module_exists(root, name):
            pending.append(page.relative_to(docs_dir).as_posix())
    return pending


def _drop(nav, paths: set[str]):
    """The nav without the entries that point at ``paths`` (sections left empty go too)."""
    out = []
    for item in nav:
        if isinstance(item, str):
            if item not in paths:
                out.append(item)
            continue
        ((title, value),) = item.items()
        if isinstance(value, list):
            value = _drop(value, paths)
            if value:
                out.append({title: value})
        elif value not in paths:
            out.append(item)
    return out


def on_files(files, config):
    docs_dir = Path(config["docs_dir"])
    pending = set(pending_pages(docs_dir, Path(config["config_file_path"]).parent))
    for path in sorted(pending):
        log.info("api_pages: API page %s left out: its module is not in the source tree yet", path)
        files.remove(files.get_file_from_path(path))
    if config["nav"] is not None:
        config["nav"] = _drop(config["nav"], pending)
    return files
