"""The shape of the package (docs/architecture.md): no import runs back up, the modules import in layers.

Read from the source with ``ast``: every ``import`` / ``from ... import`` of a granograph module, at module
level (what runs on import) and inside functions (what runs on call).
"""
import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "granograph"


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for p in sorted(ROOT.rglob("*.py")):
        parts = p.relative_to(ROOT.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


MODULES = _modules()


def _imports(name: str, top_level_only: bool):
    """``(line, target module, imported names)`` of each granograph import in module ``name``."""
    path = MODULES[name]
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    nodes = tree.body if top_level_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] == "granograph":
                yield node.lineno, target, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "granograph":
                    yield node.lineno, a.name, []


def _targets(name: str, top_level_only: bool):
    for line, target, names in _imports(name, top_level_only):
        subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
        yield from ((line, t) for t in (subs or [target]))


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_import_runs_back_up(name):
    # a module never takes a name from a package above it (its own package's __init__ or granograph's top):
    # what it needs lives in a module below it (the version in granograph._provenance, for example)
    for line, target in _targets(name, top_level_only=False):
        if target in MODULES and MODULES[target].name == "__init__.py" and name.startswith(target + "."):
            raise AssertionError(f"{MODULES[name]}:{line} imports from the package above it, {target}")


def test_module_level_imports_have_no_cycle():
    graph = {m: {t for _, t in _targets(m, top_level_only=True) if t in MODULES and t != m and
                 not m.startswith(t + ".")} for m in MODULES}
    # a package's __init__ re-exports its modules: an arrow from the package into its own module is no cycle
    graph = {m: {t for t in ts if not (MODULES[m].name == "__init__.py" and t.startswith(m + "."))}
             for m, ts in graph.items()}
    state, stack = {}, []

    def visit(v):
        state[v] = "open"
        stack.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == "open":
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(w):] + [w]))
            if w not in state:
                visit(w)
        stack.pop()
        state[v] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)


#: The only imports made at call time that point back at a module importing this one: the convenience
#: methods of the cluster values (Cluster.stress, .gamma, .area, ._groups) delegate to the sums, and those
#: of the ensemble value (Ensemble.samples, .network) to the sampling and the reading of its files; the
#: trajectory API of granograph.io.frames dispatches to the module of each trajectory format (which takes
#: the Frame and FrameLocator records from it).
CALL_TIME_BACK_EDGES = {("granograph.clusters.values", "granograph.clusters.sums"),
                        ("granograph.ensemble.values", "granograph.ensemble.sampling"),
                        ("granograph.ensemble.values", "granograph.ensemble.reading"),
                        ("granograph.io.frames", "granograph.io.lammps_frames"),
                        ("granograph.io.frames", "granograph.io.gsd"),
                        ("granograph.io.frames", "granograph.io.pegs")}


def test_call_time_imports_only_where_documented():
    top = {m: {t for _, t in _targets(m, True)} for m in MODULES}
    for m in MODULES:
        for line, t in _targets(m, top_level_only=False):
            if t in MODULES and m in top.get(t, ()) and (m, t) not in CALL_TIME_BACK_EDGES:
                raise AssertionError(f"{MODULES[m]}:{line} imports {t} at call time, which imports it back")
