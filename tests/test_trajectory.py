"""A run as an ensemble: open_trajectory, analyze over correlated frames, --group-by, and the run's CLI.

The runs are written by granograph's own writers (write_lammps_dump / write_lammps_local with append=True),
from independent packings (so that what is correlated is known: a frame written four times is one frame).
"""
import json
import os

import numpy as np
import pytest

import granograph as gg
from granograph import io
from granograph.cli import main
from granograph.errors import InsufficientDataError, ValidationError

N = 128
PHIS = np.linspace(0.86, 0.93, 40)


def _write_run(path, packings, timesteps=None):
    dump, local = path.with_suffix(".dump"), path.with_suffix(".local")
    for k, pk in enumerate(packings):
        t = 100 * k if timesteps is None else timesteps[k]
        io.write_lammps_dump(pk, dump, timestep=t, append=k > 0)
        io.write_lammps_local(gg.contacts(pk), local, timestep=t, append=k > 0)
    return dump, local


@pytest.fixture(scope="module")
def packings():
    """40 independent packings at packing fractions from 0.86 to 0.93, in a shuffled order."""
    order = np.random.default_rng(7).permutation(PHIS.size)
    return [gg.fixed_phi(N, float(PHIS[k]), rng=int(k)) for k in order]


@pytest.fixture(scope="module")
def runs(packings, tmp_path_factory):
    d = tmp_path_factory.mktemp("runs")
    shuffled = _write_run(d / "shuffled", packings)
    same_phi = [gg.fixed_phi(N, 0.9, rng=100 + k) for k in range(32)]
    fourfold = _write_run(d / "fourfold", [pk for pk in same_phi for _ in range(4)])
    single = d / "single"
    single.mkdir()
    for k, pk in enumerate(same_phi):
        io.write_lammps_dump(pk, single / f"p{k:02d}.dump")
        io.write_lammps_local(gg.contacts(pk), single / f"p{k:02d}_contacts.dump")
    return {"shuffled": shuffled, "fourfold": fourfold, "single": single, "dir": d}


def test_the_table_is_that_of_the_frames_as_files(runs, tmp_path):
    dump, local = runs["shuffled"]
    traj = gg.open_trajectory(dump, local, "::3")
    assert isinstance(traj, gg.Ensemble) and traj.format == "lammps-dump"
    assert traj.table["frame"].tolist() == list(range(0, 40, 3))
    assert traj.table["timestep"].tolist() == [100 * k for k in range(0, 40, 3)]
    assert traj.files[1] == "shuffled.dump#3" and bool(traj.usable.all())
    # split into files by convert --out-dir, the folder is the same ensemble, row for row
    assert main(["convert", str(dump), "--contacts", str(local), "--frames", "::3", "--out-dir",
                 str(tmp_path / "split")]) == 0
    ens = gg.open_ensemble(tmp_path / "split")
    for name in ("n", "n_nonrattlers", "phi", "gamma", "pressure", "z", "residual", "jammed"):
        assert traj.table[name].tobytes() == ens.table[name].tobytes(), name
    meta = ens.metadata[2]["trajectory"]
    assert (meta["frame"], meta["timestep"], meta["file"]) == (6, 600, str(dump))
    # workers read their frames from the byte offsets: the same table
    two = gg.open_trajectory(dump, local, "::3", workers=2)
    for name in gg.ensemble.TRAJECTORY_COLUMNS:
        a, b = two.table[name], traj.table[name]
        assert (np.array_equal(a, b, equal_nan=True) if a.dtype.kind == "f" else a.tolist() == b.tolist()), name
    frame = traj.frame(4)
    assert frame.index == 12 and frame.network.gamma == traj.table["gamma"][4]


def test_analyze_takes_the_run_file_and_the_trajectory_alike(runs):
    dump, local = runs["shuffled"]
    by_path = gg.analyze(str(dump), m=[8], contacts=local, frames=":20")
    by_value = gg.analyze(gg.open_trajectory(dump, local, ":20"), m=[8])
    assert by_path.to_dict() == by_value.to_dict()
    g = by_path.groups[0]
    assert g.label.startswith("run N=128") and g.n_packings == 20
    # frames of one run in a shuffled order: no correlation to speak of, blocks of ten autocorrelation times
    t = g.trajectory
    assert t["n_frames"] == 20 and t["frames"] == (0, 19)
    assert t["tau"] < 1.5 and t["block_length"] == gg.stats.block_length(t["tau"])
    assert t["n_blocks"] == 20 // t["block_length"] and t["errors"] == "blocks of frames"
    with pytest.raises(ValidationError, match="apply to a trajectory file"):
        gg.analyze(runs["single"], m=[8], frames="::2")


def test_a_frame_written_four_times_counts_once(runs):
    # 32 packings, each written four times in a row: the run holds 32 independent frames, not 128
    dump, local = runs["fourfold"]
    res = gg.analyze(str(dump), m=[8], contacts=local)
    ref = gg.analyze(runs["single"], m=[8])
    g, r = res.groups[0], ref.groups[0]
    assert g.n_packings == 128 and r.n_packings == 32
    # duplicating every sample changes no maximum-likelihood estimate
    np.testing.assert_allclose(g.a, r.a, rtol=1e-9)
    t = g.trajectory
    assert t["tau"] > 1.0 and t["n_effective"] < 64   # exactly fourfold frames: tau_int = 2 in the long run
    assert t["n_blocks"] >= 3 and t["errors"] == "blocks of frames"
    # the frames taken as independent would halve the error (four copies); the blocks of frames do not
    assert 0.35 < t["a_err_frames"] / r.a_err < 0.75
    assert 0.6 < g.a_err / r.a_err < 2.0, (g.a_err, r.a_err)


def test_a_damaged_last_frame_is_one_skipped_row(runs, tmp_path):
    dump, local = runs["shuffled"]
    cut = tmp_path / "cut.dump"
    text = dump.read_bytes()
    cut.write_bytes(text[: len(text) - 900])  # killed while writing the last frame's rows
    traj = gg.open_trajectory(cut, local)
    assert len(traj) == 40 and not traj.usable[39] and bool(traj.usable[:39].all())
    assert "frame 39 (timestep 3900) is damaged" in traj.table["error"][39]
    res = gg.analyze(traj, m=[8])
    assert "frame 39 (timestep 3900) is damaged" in res.skipped[39] and res.groups[0].n_packings == 39
    whole = gg.open_trajectory(dump, local)
    assert traj.table["gamma"][:39].tobytes() == whole.table["gamma"][:39].tobytes()


def test_group_by_bins_of_gamma_and_phi(runs):
    dump, local = runs["shuffled"]
    traj = gg.open_trajectory(dump, local)
    res = gg.analyze(traj, m=[8], group_by="gamma:3")
    rows = np.concatenate([g.rows for g in res.groups])
    assert sorted(rows.tolist()) == list(range(40)) and len(res.groups) <= 3
    per_grain = traj.table["gamma"] / traj.table["n_nonrattlers"]
    for g in res.groups:
        _, _, n, kind, i, lo, hi = g.key
        assert (kind, n) == ("gamma", N)
        assert np.all(per_grain[g.rows] >= lo * (1 - 1e-12)) and np.all(per_grain[g.rows] <= hi * (1 + 1e-12))
        d = g.to_dict()
        assert d["group_by"] == "gamma" and d["bin"] == pytest.approx([lo, hi]) and "Gamma_N/N'" in g.label
    # bins of phi: the packing fractions 0.86 .. 0.93 in 7 bins of 0.01
    by_phi = gg.analyze(traj, m=[8], group_by="phi:7")
    assert len(by_phi.groups) == 7 and sum(g.n_packings for g in by_phi.groups) == 40
    for g in by_phi.groups:
        lo, hi = g.key[5:7]
        assert hi - lo == pytest.approx(0.01) and np.all((traj.table["phi"][g.rows] >= lo - 1e-12)
                                                       & (traj.table["phi"][g.rows] <= hi + 1e-12))
    for bad in ("gamma", "gamma:0", "z:3", "phi:x"):
        with pytest.raises(ValidationError, match="group_by must be one of"):
            gg.analyze(traj, m=[8], group_by=bad)
    # an ensemble of independent packings takes the same rules; its default stays the protocol's
    assert gg.analyze(traj, m=[8], group_by="run").groups[0].key == ("run", "", N)


def test_b_from_a_run_has_errors_from_blocks_of_frames(runs):
    dump, local = runs["shuffled"]
    res = gg.analyze(str(dump), m=[8], contacts=local)
    g = res.groups[0]
    assert g.spans_gamma and np.isfinite(g.b)
    t = g.trajectory
    assert t["n_blocks"] >= 2 and np.isfinite(t["b_err_blocks"]) and g.b_err == t["b_err_blocks"]
    assert np.isfinite(t["b_err_frames"]) and t["b_err_frames"] > 0
    json.dumps(res.to_dict(), allow_nan=False)


def _compression(tmp_path, n=256):
    """A slow compression from phi 0.80 to 0.90 through jamming, each state relaxed."""
    pk = gg.fixed_phi(n, 0.80, rng=3)
    states = []
    for phi in np.linspace(0.80, 0.90, 21):
        s = np.sqrt(pk.phi / phi)
        pk = gg.relax(pk.replace(positions=pk.positions * s, box=gg.Box(pk.box.lx * s, pk.box.ly * s)))
        states.append(pk.replace(positions=np.asarray(pk.positions, np.float64)))
    return _write_run(tmp_path / "compression", states, [1000 * k for k in range(len(states))])


def test_a_run_through_jamming_at_a_glance(tmp_path):
    dump, local = _compression(tmp_path)
    traj = gg.open_trajectory(dump, local)
    jam = traj.table["jammed"]
    assert not jam[0] and jam[-1]
    phi_j = gg.plot.trajectory.phi_j_estimate(traj)
    assert traj.table["phi"][~jam].max() < phi_j < traj.table["phi"][jam].min()
    from matplotlib.figure import Figure

    fig = Figure()
    panels = gg.plot.trajectory_overview(traj, fig.subplots(2, 2).ravel(), x="timestep")
    assert [p.get_ylabel() for p in panels[:3]] == [r"$z$", r"$\Gamma_N$", r"pressure $\Gamma_N / (2 L_x L_y)$"]
    dz = panels[3].lines[0].get_ydata()
    assert dz.size == jam.sum() and np.all(dz > 0)  # z - z_iso of every jammed frame (all above phi_J)
    unjammed = {name: traj.table[name][~jam] for name in ("phi", "z", "gamma", "pressure", "jammed")}
    with pytest.raises(InsufficientDataError, match="no jammed frame"):
        gg.plot.jamming_scaling(unjammed)
    out = tmp_path / "run.png"
    assert main(["plot", str(dump), "--contacts", str(local), "--kind", "trajectory", "-o", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_info_frames_prints_and_writes_one_row_a_frame(runs, tmp_path, capsys):
    dump, local = runs["shuffled"]
    csv_path = tmp_path / "frames.csv"
    assert main(["info", str(dump), "--contacts", str(local), "--frames", "5:25:5", "--csv", str(csv_path)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split()[:4] == ["frame", "timestep", "phi", "z"] and len(lines) == 5
    assert [ln.split()[0] for ln in lines[1:]] == ["5", "10", "15", "20"]
    rows = csv_path.read_text().splitlines()
    assert rows[0] == "frame,timestep,phi,z,gamma,pressure,jammed,residual,n_nonrattlers,error" and len(rows) == 5
    assert main(["info", str(dump), "--contacts", str(local), "--timesteps", "1000:1200", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert [r["timestep"] for r in got] == [1000, 1100, 1200] and all(r["error"] == "" for r in got)
    traj = gg.open_trajectory(dump, local, timesteps=(1000, 1200))
    assert [r["gamma"] for r in got] == traj.table["gamma"].tolist()


def test_cli_analyze_a_run(runs, capsys):
    dump, local = runs["shuffled"]
    assert main(["analyze", str(dump), "--contacts", str(local), "--frames", "::2", "--m", "8", "--group-by",
                 "gamma:2", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["packings"]["total"] == 20 and {g["group_by"] for g in out["groups"]} == {"gamma"}
    assert all("trajectory" in g and g["trajectory"]["n_frames"] >= 1 for g in out["groups"])


@pytest.mark.parametrize("argv, message", [
    (["analyze", "{single}", "--frames", "::2"], "apply to one trajectory file"),
    (["info", "{npz}", "--frames", "::2"], "holds one packing, not a trajectory"),
    (["convert", "{dump}", "out.npz", "--out-dir", "x"], "--out-dir names the output files"),
    (["convert", "{dump}", "out.npz", "--frames", "::2"], "select the frames written with --out-dir"),
    (["info", "{dump}", "--frames", "::2", "--scale", "2"], "--scale does not apply to a lammps-dump"),
    (["info", "{dump}", "--frames=-5:"], "indices from the end"),
    (["plot", "{dump}", "--kind", "trajectory", "--timesteps", "5x:"], "timesteps: expected integers"),
])
def test_cli_refuses_bad_requests_with_one_line(runs, tmp_path, capsys, argv, message):
    npz = tmp_path / "one.npz"
    gg.fixed_phi(16, 0.9, rng=1).save(npz)
    names = {"single": runs["single"], "npz": npz, "dump": runs["shuffled"][0]}
    assert main([a.format(**names) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_convert_out_dir_writes_every_frame_with_provenance(runs, tmp_path):
    dump, _ = runs["shuffled"]
    out = tmp_path / "npz"
    assert main(["convert", str(dump), "--frames", "30:", "--out-dir", str(out), "--potential", "soft-sphere"]) == 0
    names = sorted(os.listdir(out))
    assert names == [f"shuffled_{k:06d}.npz" for k in range(30, 40)]
    pk = gg.Packing.load(out / names[3])
    assert dict(pk.metadata["trajectory"]) == {"file": str(dump), "contacts": None, "frame": 33, "timestep": 3300}
    same = io.read(dump, frame=33)
    assert pk.positions.tobytes() == same.positions.tobytes()


def test_a_gsd_run_is_a_trajectory_too(packings, tmp_path):
    pytest.importorskip("gsd")
    path = tmp_path / "run.gsd"
    for k, pk in enumerate(packings[:8]):
        io.write_gsd(pk, path, append=k > 0, step=10 * k)
    traj = gg.open_trajectory(path, frames="::2")
    assert traj.format == "gsd" and traj.table["timestep"].tolist() == [0, 20, 40, 60]
    expect = [gg.contacts(io.read_gsd(path, frame=k)) for k in (0, 2, 4, 6)]
    assert traj.table["gamma"].tolist() == [net.gamma for net in expect]
    # granograph's GSD frames carry their protocol (fixed-phi at four packing fractions): grouped by it
    res = gg.analyze(str(path), m=[8], frames="::2")
    assert [g.key[0] for g in res.groups] == ["fixed-phi"] * 4
    res = gg.analyze(str(path), m=[8], frames="::2", group_by="run")
    assert res.groups[0].n_packings == 4 and res.groups[0].trajectory["n_frames"] == 4


def test_a_pegs_image_series_is_a_trajectory_too(tmp_path):
    # three images of a chain of three disks between two walls, squeezed harder in each image
    centers, adjacency = tmp_path / "centers.txt", tmp_path / "adjacency.txt"
    c_rows, a_rows = [], []
    for f, load in ((1, 0.5), (2, 0.7), (3, 0.9)):
        c_rows += [f"{f},1,100,200,50,-1", f"{f},2,199,200,50,0", f"{f},3,298,200,50,1"]
        a_rows += [f"{f},1,2,0,{load}", f"{f},2,1,0,{load}", f"{f},2,3,0,{load}", f"{f},3,2,0,{load}",
                   f"{f},1,-1,0,{load}", f"{f},3,-1,0,{load}"]
    centers.write_text("\n".join(c_rows) + "\n")
    adjacency.write_text("\n".join(a_rows) + "\n")
    traj = gg.open_trajectory(centers, adjacency, scale=0.01)
    assert traj.format == "pegs" and traj.table["timestep"].tolist() == [1, 2, 3]
    for k, f in enumerate((1, 2, 3)):
        net = io.read(centers, contacts=adjacency, scale=0.01, frame=f)
        assert traj.table["gamma"][k] == net.gamma and traj.table["frictional"][k]
    assert traj.table["gamma"][2] > traj.table["gamma"][0]


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=300, deadline=None)
@given(text=st.text(alphabet="0123456789:-+ x.e", max_size=12))
def test_selection_and_grouping_texts_parse_or_fail_cleanly(text):
    # any text is a selection (or a rule) or one ValidationError naming the parameter, never another exception
    for parse, name in ((io.parse_frames, "frames"), (io.parse_timesteps, "timesteps"),
                        (gg.analysis.groups.group_by_arg, "group_by")):
        try:
            value = parse(text)
        except ValidationError as exc:
            assert name in str(exc)
            continue
        if parse is io.parse_frames:
            assert value.start >= 0 and value.step >= 1 and (value.stop is None or value.stop >= 0)
        elif parse is io.parse_timesteps:
            assert len(value) == 2


@settings(max_examples=200, deadline=None)
@given(start=st.integers(0, 30), stop=st.one_of(st.none(), st.integers(0, 30)), step=st.integers(1, 7),
       lo=st.one_of(st.none(), st.integers(0, 3000)), hi=st.one_of(st.none(), st.integers(0, 3000)))
def test_a_selection_is_python_s_slice_and_the_timestep_range(runs, start, stop, step, lo, hi):
    dump, local = runs["shuffled"]
    text = f"{start}:{'' if stop is None else stop}:{step}"
    got = [loc.index for loc in io.index_frames(dump, local, frames=text, timesteps=(lo, hi))]
    want = [k for k in range(40)[start:stop:step] if (lo is None or 100 * k >= lo) and (hi is None or 100 * k <= hi)]
    assert got == want
