"""Every script in examples/ runs end to end in a fresh interpreter and writes the figures it promises.

The scripts assert the physics identities they print (boundary sum = bulk sum, heights vs forces,
Gamma_N / 2A = LAMMPS's virial pressure, ...), so a broken library fails them here with their own
message. Each script runs with ``--out`` a temporary folder and a temporary working directory.
"""
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

#: The files each script promises under --out (figures first).
OUTPUTS = {
    "generated_packing.py": ["generated_height_map.png"],
    "lammps_import.py": ["lammps_force_chains.png"],
    "photoelastic_window.py": ["photoelastic_window.png", "synthetic_centers.txt", "synthetic_Adjacency.txt"],
    "graph_queries.py": ["graph_queries.png"],
    "ensemble_analysis.py": ["ensemble_collapse.png", "packings.csv", "alphas.csv", "pairs.csv", "histograms.csv",
                             "results.json"],
    "force_network.py": ["force_network.png"],
    "fne_compare.py": ["fne_compare.png", "fne_compare.json"],
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_every_script_is_listed():
    """A new example must say here what it writes (and a removed one must leave the list)."""
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(OUTPUTS)


def test_readme_lists_every_script():
    readme = (EXAMPLES / "README.md").read_text()
    for name in OUTPUTS:
        assert f"examples/{name}" in readme, name


@pytest.mark.parametrize("name", sorted(OUTPUTS))
def test_example_runs(name, tmp_path):
    out = tmp_path / "out"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    run = subprocess.run([sys.executable, str(EXAMPLES / name), "--out", str(out)], capture_output=True, text=True,
                         cwd=tmp_path, env=env, timeout=300)
    assert run.returncode == 0, f"{name} failed:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    # nothing the library warns about (closure, precision) and no stray matplotlib warning
    assert "Warning" not in run.stderr, run.stderr[-3000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing written outside --out
    for file in OUTPUTS[name]:
        path = out / file
        assert path.is_file() and path.stat().st_size > 0, f"{name} did not write {file}"
        if file.endswith(".png"):
            assert path.read_bytes()[:8] == PNG_MAGIC
            assert f"wrote {path}" in run.stdout
