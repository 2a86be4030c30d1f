import os
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", deadline=None, print_blob=True)
settings.load_profile("ci")

DATA = Path(__file__).parent / "data"
#: tests/data holds reference data and the scripts that made it (some need LAMMPS): not tests, not doctests
collect_ignore = ["data"]


def traced_peak(run) -> int:
    """The peak of Python's traced allocations (bytes) while ``run()`` runs (the memory tests of the frame readers)."""
    import tracemalloc

    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"

#: ``GRANOGRAPH_TEST_REUSE_BUFFERS=1 python -m pytest tests`` runs every test inside
#: ``gg.reuse_buffers()``, with arrays pooled from 256 bytes (so that the small test
#: packings go through the scope too): the suite must pass with and without it.
REUSE_BUFFERS = os.environ.get("GRANOGRAPH_TEST_REUSE_BUFFERS", "") not in ("", "0")


@pytest.fixture(autouse=True)
def _reuse_buffers_scope(monkeypatch):
    if not REUSE_BUFFERS:
        yield
        return
    import granograph as gg
    from granograph import _pool

    monkeypatch.setattr(_pool, "MIN_BYTES", 256)
    with gg.reuse_buffers():
        yield


@pytest.fixture
def data_dir():
    return DATA


def lammps_reference(tag: str):
    """(Packing, reference dict) of a LAMMPS reference state, read with numpy only.

    Looks in tests/data/lammps/<tag>/ first, then ../shared/data/lammps/<tag>/.
    Used by tests that must not depend on the io module's readers.
    """
    import json

    import numpy as np

    import granograph as gg

    for root in (DATA / "lammps", SHARED / "lammps"):
        d = root / tag
        if (d / f"{tag}.dump").exists():
            break
    else:
        pytest.skip(f"reference data {tag} not available")
    lines = (d / f"{tag}.dump").read_text().splitlines()
    L = float(lines[5].split()[1])
    a = np.loadtxt(lines[9:])
    pk = gg.Packing(a[:, 2:4], a[:, 4], gg.Box(L, L), (a[:, 1] - 1).astype(int), {"potential": "linear-spring"})
    ref = json.loads((d / "reference.json").read_text())
    return pk, ref


def python_blocks(path):
    """The ```python blocks of a markdown file, dedented (blocks inside lists are indented)."""
    import re
    import textwrap

    return [textwrap.dedent(b) for b in re.findall(r"```python\n(.*?)```", Path(path).read_text(), flags=re.S)]
