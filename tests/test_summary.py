"""summarize(): the graph keys of ``info --json`` on jammed, unjammed, open and broken packings."""
import json
import subprocess
import sys

import numpy as np
import pytest

import granograph as gg
from force_networks import generated, lattice_network, loaded_patch

GRAPH_KEYS = {"n_voids", "euler", "closure_error", "torque_residual", "cell_area_error", "stress_identity_error",
              "kappa", "jump_vectors", "jump_error", "graph_error"}


@pytest.mark.parametrize("phi", [0.84, 1.0])
def test_jammed_packing(phi):
    net = generated(phi)
    info = gg.summarize(net.packing)
    assert GRAPH_KEYS <= set(info)
    json.dumps(info, allow_nan=False)
    v = gg.void_graph(net)
    assert info["graph_error"] is None
    assert info["n_voids"] == v.n_voids and info["euler"] == 0
    assert 0 <= info["closure_error"] < 1e-6
    assert info["cell_area_error"] < 1e-12
    assert info["stress_identity_error"] < 1e-6
    assert info["kappa"] == pytest.approx(np.linalg.det(gg.total_stress(net)), rel=1e-12)
    h = np.array(info["jump_vectors"])
    np.testing.assert_allclose(h, gg.expected_jumps(gg.total_stress(net), net.packing.box), rtol=1e-6, atol=1e-12)
    assert info["jump_error"] < 1e-6


def test_unjammed_packing_reports_instead_of_crashing():
    rng = np.random.default_rng(0)
    pk = gg.Packing(rng.uniform(0, 20, (50, 2)), np.full(50, 0.3), gg.Box(20.0, 20.0))
    info = gg.summarize(pk)
    json.dumps(info, allow_nan=False)
    assert info["jammed"] is False
    assert "no contacts" in info["graph_error"]
    assert all(info[k] is None for k in GRAPH_KEYS - {"graph_error"})


def test_open_packing_with_loads():
    info = gg.summarize(loaded_patch(3))
    json.dumps(info, allow_nan=False)
    assert info["graph_error"] is None and info["euler"] == 2
    assert info["jump_vectors"] is None and info["jump_error"] is None
    assert info["cell_area_error"] < 1e-12 and info["stress_identity_error"] < 1e-12


def test_unbalanced_network_reports_its_closure_error(recwarn):
    net = lattice_network(6, 6, rng=1)
    f = net.forces.copy()
    f[5] *= 1.05
    bad = gg.ContactNetwork.from_forces(net.packing, net.edges, f, net.shifts)
    info = gg.summarize(bad)
    assert info["closure_error"] > 1e-3
    assert info["stress_identity_error"] > 1e-6
    assert not [w for w in recwarn if issubclass(w.category, gg.ClosureWarning)]


def test_crossing_network_names_the_grains():
    net = lattice_network(6, 6, wheels=0)
    e = np.concatenate([net.edges, [[0, 7]]])
    s = np.concatenate([net.shifts, [[0, 0]]])
    bad = gg.ContactNetwork.from_forces(net.packing, e, np.zeros((len(e), 2)), s)
    info = gg.summarize(bad)
    assert "cross" in info["graph_error"] and info["n_voids"] is None


def test_cli_info_json(tmp_path):
    path = tmp_path / "p.npz"
    generated(0.92).packing.save(path)
    out = subprocess.run([sys.executable, "-m", "granograph", "info", str(path), "--json"], capture_output=True,
                         text=True, check=True)
    info = json.loads(out.stdout)
    assert info["euler"] == 0 and len(info["jump_vectors"]) == 2 and info["n_voids"] > 0


def test_open_packing_without_loads_and_frictional_network():
    pk = gg.Packing([[0.0, 0.0], [0.95, 0.0], [0.475, 0.82]], [0.5] * 3, gg.Box(9.0, 9.0, periodic=False))
    net = gg.ContactNetwork.from_forces(pk, [[0, 1], [1, 2], [0, 2]], np.zeros((3, 2)), rattler_threshold=0)
    info = gg.summarize(net)
    json.dumps(info, allow_nan=False)
    assert info["euler"] == 2 and info["n_voids"] == 2
    assert info["cell_area_error"] is None and info["jump_vectors"] is None
    from force_networks import frictional_lattice

    info = gg.summarize(frictional_lattice())
    assert info["torque_residual"] < 1e-12 and info["closure_error"] < 1e-12
    assert info["stress_identity_error"] < 1e-12 and info["jump_error"] < 1e-12


def test_energy_of_forces_without_a_potential_comes_from_the_file():
    net = generated(0.9)
    imported = gg.ContactNetwork.from_forces(net.packing.replace(metadata={}), net.edges, net.forces, net.shifts,
                                             metadata={"energy": 2.5})
    assert imported.potential is None
    assert gg.summarize(imported)["energy_per_grain"] == pytest.approx(2.5 / net.packing.n)
    bare = gg.ContactNetwork.from_forces(net.packing.replace(metadata={}), net.edges, net.forces, net.shifts)
    assert gg.summarize(bare)["energy_per_grain"] is None
