"""open_ensemble and Ensemble.samples: the table, the skip rules, and Gamma_m samples that obey the identities."""
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

import granograph as gg
from granograph.ensemble import TABLE_COLUMNS
from granograph.ensemble.reading import _pair_contacts

DATA = Path(__file__).resolve().parent / "data"
SHARED = DATA / "lammps"


@pytest.fixture(scope="module")
def ens_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("ens")
    gg.make_ensemble("fixed-phi", 3, d, seed=11, n=128, phi=0.92)
    return d


def test_table_matches_the_packings(ens_dir):
    ens = gg.open_ensemble(ens_dir)
    assert len(ens) == 3 and tuple(ens.table) == TABLE_COLUMNS
    for k, path in enumerate(ens.files):
        pk = gg.load(path)
        net = gg.contacts(pk)
        t = {c: ens.table[c][k] for c in TABLE_COLUMNS}
        assert t["file"] == path and t["n"] == pk.n and t["n_nonrattlers"] == net.n_nonrattlers
        assert t["phi"] == pk.phi and t["gamma"] == net.gamma and t["z"] == net.z
        assert t["jammed"] == net.jammed and t["status"] == "converged" and t["protocol"] == "fixed-phi"
        assert t["seed"] == pk.metadata["seed"] and t["potential"] == "soft-sphere" and t["error"] == ""
    assert ens.usable.all()
    with pytest.raises(ValueError):
        ens.table["phi"][0] = 1.0  # read-only columns


def test_unreadable_and_unjammed_files_are_rows_with_reasons(tmp_path, ens_dir):
    shutil.copy(next(Path(ens_dir).glob("*.npz")), tmp_path / "good.npz")
    (tmp_path / "broken.npz").write_bytes(b"PK\x03\x04 not a zip")
    (tmp_path / "notes.md").write_text("# not a packing\n")
    loose = gg.Packing(np.random.default_rng(0).uniform(0, 20, (16, 2)), [0.3] * 16, gg.Box(20.0, 20.0))
    loose.save(tmp_path / "loose.npz")
    ens = gg.open_ensemble(tmp_path)
    names = [os.path.basename(f) for f in ens.files]
    assert names == ["broken.npz", "good.npz", "loose.npz"]
    reasons = [ens.skip_reason(k) for k in range(3)]
    assert reasons[0].startswith("unreadable:") and "broken.npz" in reasons[0]
    assert reasons[1] is None and reasons[2] == "unjammed"
    assert np.isnan(ens.table["phi"][0]) and ens.usable.tolist() == [False, True, False]
    s = ens.samples(4)
    assert s.packings.tolist() == [1]


def test_lammps_dumps_pair_with_their_contacts(tmp_path):
    src = SHARED / "N1024_phi0.95_s1"
    if not src.exists():
        pytest.skip("shared reference data not present")
    for name in ("N1024_phi0.95_s1.dump", "N1024_phi0.95_s1_contacts.dump"):
        shutil.copy(src / name, tmp_path / name)
    ens = gg.open_ensemble(tmp_path)
    assert len(ens) == 1 and ens.contacts_files[0].endswith("_contacts.dump")
    net = gg.io.read(ens.files[0], contacts=ens.contacts_files[0])
    assert ens.table["gamma"][0] == net.gamma and bool(ens.table["jammed"][0])
    assert ens.network(0) == net  # the file's own forces, not the potential's


def test_pair_contacts_rule():
    packs, of = _pair_contacts(["a.dump", "a_contacts.dump", "b.csv", "b.contacts.csv", "c_contacts.dump"])
    assert packs == ["a.dump", "b.csv"] and of == {"a.dump": "a_contacts.dump", "b.csv": "b.contacts.csv"}


def test_samples_are_the_library_chain(ens_dir):
    ens = gg.open_ensemble(ens_dir)
    s8, s24 = ens.samples([8, 24])
    assert (s8.m, s24.m) == (8, 24) and len(s8) == 3
    for k, row in enumerate(s8.packings):
        net = gg.contacts(gg.load(ens.files[row]))
        voids = gg.void_graph(net)
        h = gg.height_field(voids)
        cs = gg.sample_clusters(voids, 8)
        np.testing.assert_array_equal(s8.gamma_of(k), gg.cluster_gamma(h, cs))
        np.testing.assert_array_equal(s8.kappa_of(k), gg.cluster_kappa(h, cs))
        assert s8.n_nonrattlers[k] == net.n_nonrattlers
        assert s8.gamma_n[k] == pytest.approx(np.trace(gg.total_stress(net)), rel=1e-13)
        b = s8.blocks_of(k)
        assert b.min() >= 0 and np.unique(b).size >= 4


def test_half_rule_grain_virials_add_to_gamma_n_and_tiles_have_mean_x_m(ens_dir):
    ens = gg.open_ensemble(ens_dir)
    s1 = ens.samples(1)  # one-grain clusters tile the packing
    for k in range(len(s1)):
        assert s1.gamma_of(k).sum() == pytest.approx(s1.gamma_n[k], rel=1e-12)
        assert s1.x_of(k).mean() == pytest.approx(1.0, rel=1e-12)
    sd = ens.samples(6, method="disjoint", rng=3)
    for k, row in enumerate(sd.packings):
        net = gg.contacts(gg.load(ens.files[row]))
        cs = gg.sample_clusters(net, 6, method="disjoint", rng=np.random.default_rng(np.random.SeedSequence([3, row])))
        virial = np.trace(gg.grain_stresses(net), axis1=1, axis2=2)
        assert sd.gamma_of(k).sum() == pytest.approx(virial[cs.members].sum(), rel=1e-10)


def test_workers_do_not_change_samples(ens_dir):
    ens = gg.open_ensemble(ens_dir, workers=2)
    a = ens.samples(8, workers=2)
    b = ens.samples(8, workers=1)
    np.testing.assert_array_equal(a.gamma, b.gamma)
    np.testing.assert_array_equal(a.offsets, b.offsets)


def test_bad_arguments(ens_dir, tmp_path):
    with pytest.raises(gg.ValidationError, match="no such folder"):
        gg.open_ensemble(tmp_path / "missing")
    with pytest.raises(gg.ValidationError, match="no packing files"):
        gg.open_ensemble(tmp_path)
    ens = gg.open_ensemble(ens_dir)
    for kw, word in ((dict(m=0), "m"), (dict(m=8, method="x"), "method"), (dict(m=8, boundary="x"), "boundary"),
                     (dict(m=8, block_size=-1.0), "block_size"), (dict(m=8, packings=[7]), "packings")):
        with pytest.raises(gg.ValidationError, match=word):
            ens.samples(**kw)
    s = ens.samples(10_000)
    assert len(s) == 0 and all(why.startswith("m > N'") for why in s.skipped.values())


def _same_samples(a, b):
    names = ("gamma", "kappa", "area", "shear", "normal_diff", "blocks", "offsets", "packings", "gamma_n",
             "n_nonrattlers", "closure_error")
    return all(np.array_equal(getattr(a, n), getattr(b, n)) for n in names) and a.skipped == b.skipped


@pytest.mark.parametrize("method", ["grow", "disjoint"])
def test_open_and_sample_is_open_ensemble_then_samples(tmp_path, ens_dir, method):
    # unreadable and unjammed rows are described but not sampled, as with the two steps apart
    for p in Path(ens_dir).glob("*.npz"):
        shutil.copy(p, tmp_path / p.name)
    (tmp_path / "broken.npz").write_bytes(b"PK\x03\x04 not a zip")
    loose = gg.Packing(np.random.default_rng(0).uniform(0, 20, (16, 2)), [0.3] * 16, gg.Box(20.0, 20.0))
    loose.save(tmp_path / "loose.npz")
    ens = gg.open_ensemble(tmp_path)
    ref = ens.samples([8, 200], method=method, rng=5)
    got_ens, got = gg.open_and_sample(tmp_path, m=[8, 200], method=method, rng=5)
    assert got_ens.files == ens.files and got_ens.metadata == ens.metadata
    for c in TABLE_COLUMNS:
        assert np.array_equal(got_ens.table[c], ens.table[c], equal_nan=ens.table[c].dtype.kind == "f"), c
    assert len(got) == 2 and all(_same_samples(a, b) for a, b in zip(got, ref))
    assert got[1].skipped and set(got[1].skipped) == set(ref[1].skipped)  # m = 200 > N' for every packing
    one = gg.open_and_sample(tmp_path, m=8, method=method, rng=5)[1]
    assert _same_samples(one, ref[0])
