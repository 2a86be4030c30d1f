"""LAMMPS readers and writers: reference runs, dump variants, data files, dump local."""
import json
import re
import warnings

import numpy as np
import pytest

import granograph as gg
from granograph import io

from conftest import DATA

pytestmark = pytest.mark.filterwarnings("ignore::granograph.errors.PrecisionWarning")

TAGS = ["N1024_phi0.84_s1", "N1024_phi0.95_s1"]
REL = 1e-10


def _files(tag):
    d = DATA / "lammps" / tag
    return d / f"{tag}.dump", d / f"{tag}_contacts.dump", d / f"{tag}.data", d / f"{tag}.log", d / "reference.json"


def _final(log):
    m = re.search(r"^FINAL pe_per_atom (\S+) pvir (\S+) press (\S+)", log.read_text(), re.M)
    return {"pe_per_atom": float(m.group(1)), "pvir": float(m.group(2))}


def _close(a, b, rel=REL):
    assert abs(a - b) <= rel * abs(b), (a, b, abs(a - b) / abs(b))


@pytest.mark.parametrize("tag", TAGS)
def test_dump_alone_matches_lammps(tag):
    dump, _, _, log, refj = _files(tag)
    ref = json.loads(refj.read_text())["ref"]
    fin = _final(log)
    pk = io.read(dump, potential="linear-spring")
    net = gg.contacts(pk)
    _close(net.pressure, fin["pvir"])
    _close(net.gamma, ref["gamma"])
    _close(net.energy / pk.n, fin["pe_per_atom"])
    assert net.n_contacts == ref["n_contacts"]
    assert net.n_rattlers == ref["n_rattlers"]
    src = pk.metadata["source"]
    assert src["program"] == "LAMMPS" and src["significant_digits"] >= 16
    assert src["timestep"] > 0


@pytest.mark.parametrize("tag", TAGS)
@pytest.mark.parametrize("potential", [None, "linear-spring"])
def test_dump_and_local_match_lammps(tag, potential):
    dump, local, _, log, refj = _files(tag)
    ref = json.loads(refj.read_text())
    fin = _final(log)
    net = io.read(dump, contacts=local, potential=potential)
    assert isinstance(net, gg.ContactNetwork)
    assert not net.frictional and net.rattler_threshold == 3
    _close(net.pressure, fin["pvir"])
    _close(net.gamma, ref["ref"]["gamma"])
    assert net.n_contacts == ref["vs_lammps_local"]["lammps_n_contacts"] == ref["ref"]["n_contacts"]
    assert net.n_rattlers == ref["ref"]["n_rattlers"]
    # f_ij = force i exerts on j: repulsive contacts point along b_ij
    assert np.all(net.normal_forces > 0)
    np.testing.assert_allclose(np.abs(net.tangential_forces), 0, atol=1e-12)
    same = gg.contacts(io.read(dump, potential="linear-spring"))
    np.testing.assert_array_equal(net.edges, same.edges)
    np.testing.assert_allclose(net.forces, same.forces, rtol=0, atol=1e-14)
    if potential:
        _close(net.energy / net.n_grains, fin["pe_per_atom"])
        _close(net.metadata["energy"] / net.n_grains, fin["pe_per_atom"])  # the eng column
    assert net.metadata["source"]["columns"]["fx"] == "c_pl[4]"


def test_info_json_matches_lammps(capsys):
    from granograph.cli import main

    dump, local, _, log, refj = _files(TAGS[0])
    fin = _final(log)
    for argv in ([str(dump), "--potential", "linear-spring"],
                 [str(dump), "--contacts", str(local), "--columns", "eng=c_pl[2]"]):
        assert main(["info", *argv, "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        _close(out["pressure"], fin["pvir"])
        _close(out["energy_per_grain"], fin["pe_per_atom"])
        assert out["n_contacts"] == 2035


def _dump(rows, cols="id type x y radius", box="pp pp pp", bounds=("0 10", "0 10", "-0.5 0.5"), ts=0, extra=""):
    head = f"{extra}ITEM: TIMESTEP\n{ts}\nITEM: NUMBER OF ATOMS\n{len(rows)}\nITEM: BOX BOUNDS {box}\n"
    return head + "\n".join(bounds) + f"\nITEM: ATOMS {cols}\n" + "".join(r + "\n" for r in rows)


ROWS = ["3 2 5.0000000000000000 1.5000000000000000 0.5", "1 1 1.2345678901234567 2.0000000000000000 0.35",
        "2 1 8.7654321098765432 9.1000000000000000 0.35"]


def test_dump_sorted_by_id_species_and_box(tmp_path):
    p = tmp_path / "a.dump"
    p.write_text(_dump(ROWS))
    pk = io.read_lammps_dump(p)
    np.testing.assert_array_equal(pk.positions[:, 0], [1.2345678901234567, 8.7654321098765432, 5.0])
    assert pk.species.tolist() == [0, 0, 1]
    assert pk.box == gg.Box(10.0, 10.0, True, (0.0, 0.0))
    p.write_text(_dump(ROWS, box="ff ff pp", bounds=("-1 9", "2 12", "-0.5 0.5")))
    b = io.read_lammps_dump(p).box
    assert (b.periodic, b.origin, b.lx) == (False, (-1.0, 2.0), 10.0)
    p.write_text(_dump(ROWS, box="pp fs pp"))
    with pytest.raises(gg.FormatError, match="mixed boundaries"):
        io.read_lammps_dump(p)


def test_dump_scaled_unwrapped_image_flags_and_diameter(tmp_path):
    p = tmp_path / "a.dump"
    ref = io.read_lammps_dump(_write(p, _dump(ROWS)))
    scaled = [f"{r.split()[0]} {r.split()[1]} {float(r.split()[2]) / 10!r} {float(r.split()[3]) / 10!r} 0.7000000000000000"
              for r in ROWS]
    pk = io.read_lammps_dump(_write(p, _dump(scaled, cols="id type xs ys diameter", bounds=("0 10", "0 10", "-1 1"))))
    np.testing.assert_allclose(pk.positions, ref.positions, rtol=1e-15)
    assert np.all(pk.radii == 0.35)
    imaged = [r + " 1 -2" for r in ROWS]
    pk = io.read_lammps_dump(_write(p, _dump(imaged, cols="id type x y radius ix iy")))
    np.testing.assert_allclose(pk.positions, ref.positions + [10.0, -20.0], rtol=1e-15)
    pk = io.read_lammps_dump(_write(p, _dump(ROWS, cols="id type xu yu radius")))
    np.testing.assert_array_equal(pk.positions, ref.positions)
    assert pk.metadata["source"]["coordinates"] == "xu"


def test_dump_type_radius_units_time_and_frames(tmp_path):
    p = tmp_path / "a.dump"
    rows = [" ".join(r.split()[:4]) for r in ROWS]
    text = (_dump(rows, cols="id type x y", ts=10, extra="ITEM: UNITS\nlj\nITEM: TIME\n0.5\n")
            + _dump(rows, cols="id type x y", ts=20))
    _write(p, text)
    with pytest.raises(gg.FormatError, match="type -> radius"):
        io.read_lammps_dump(p)
    last = io.read_lammps_dump(p, type_radius="1:0.35,2:0.5")
    assert last.metadata["source"]["timestep"] == 20 and last.metadata["source"]["n_frames"] == 2
    first = io.read_lammps_dump(p, frame=0, type_radius={1: 0.35, 2: 0.5})
    src = first.metadata["source"]
    assert (src["timestep"], src["units"], src["time"]) == (10, "lj", 0.5)
    assert io.read_lammps_dump(p, timestep=10, type_radius="1:0.35,2:0.5").radii.tolist() == [0.35, 0.35, 0.5]
    with pytest.raises(gg.FormatError, match="timestep 30"):
        io.read_lammps_dump(p, timestep=30, type_radius="1:0.35,2:0.5")
    with pytest.raises(gg.FormatError, match="frame 5"):
        io.read_lammps_dump(p, frame=5, type_radius="1:0.35,2:0.5")
    with pytest.raises(gg.FormatError, match="no radius"):
        io.read_lammps_dump(p, type_radius="1:0.35")
    with pytest.raises(gg.FormatError, match="atom type 1 has no radius") as e:
        io.read_lammps_dump(p, type_radius="2:0.5")
    assert e.value.line == 27  # the second row of the last frame, the first of type 1


def test_dump_triclinic(tmp_path):
    p = tmp_path / "a.dump"
    zero = ("0 10 0", "0 10 0", "-0.5 0.5 0")
    pk = io.read_lammps_dump(_write(p, _dump(ROWS, box="xy xz yz pp pp pp", bounds=zero)))
    assert pk.box.lx == 10.0
    tilted = ("0 10 1.5", "0 10 0", "-0.5 0.5 0")
    with pytest.raises(gg.FormatError, match="tilted") as e:
        io.read_lammps_dump(_write(p, _dump(ROWS, box="xy xz yz pp pp pp", bounds=tilted)))
    assert e.value.line == 5 and e.value.path == str(p)


def test_dump_atom_without_names(tmp_path):
    p = tmp_path / "a.dump"
    rows = ["1 1 0.1 0.2 0.5", "2 2 0.5 0.5 0.5"]
    pk = io.read_lammps_dump(_write(p, _dump(rows, cols="")), type_radius="1:0.3,2:0.4")
    np.testing.assert_allclose(pk.positions, [[1.0, 2.0], [5.0, 5.0]])


def test_dump_precision_warning(tmp_path):
    p = tmp_path / "a.dump"
    rows = ["1 1 1.23457 2.5 0.35", "2 1 8.76543 9.1 0.35"]
    with pytest.warns(gg.PrecisionWarning, match="6 significant digits"):
        pk = io.read_lammps_dump(_write(p, _dump(rows)))
    assert pk.metadata["source"]["significant_digits"] == 6
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        io.read_lammps_dump(_write(p, _dump(ROWS)))


def test_dump_round_trip(tmp_path):
    dump = _files(TAGS[0])[0]
    pk = io.read_lammps_dump(dump)
    pk = pk.replace(positions=pk.positions + [[3 * pk.box.lx, -pk.box.ly]])  # unwrapped
    io.write(pk, tmp_path / "o.dump")
    back = io.read(tmp_path / "o.dump")
    np.testing.assert_array_equal(back.positions, pk.positions)
    np.testing.assert_array_equal(back.radii, pk.radii)
    np.testing.assert_array_equal(back.species, pk.species)
    assert back.box == pk.box


@pytest.mark.parametrize("style", ["sphere", "atomic"])
def test_data_round_trip(tmp_path, style):
    dump = _files(TAGS[1])[0]
    pk = io.read_lammps_dump(dump)
    io.write(pk, tmp_path / "o.data", atom_style=style)
    back = io.read(tmp_path / "o.data")
    assert back.metadata["source"]["atom_style"] == style
    np.testing.assert_array_equal(back.positions, pk.positions)
    np.testing.assert_array_equal(back.radii, pk.radii)
    np.testing.assert_array_equal(back.species, pk.species)
    assert back.box == pk.box


def test_data_reference_initial_condition():
    data = _files(TAGS[0])[2]
    pk = io.read(data)
    assert pk.n == 1024 and abs(pk.phi - 0.84) < 1e-12
    assert sorted(set(pk.radii.tolist())) == [0.5 / 1.4, 0.5]
    assert pk.box.periodic and pk.metadata["source"]["atom_style"] == "sphere"


def test_data_variants(tmp_path):
    p = tmp_path / "a.data"
    head = "title\n\n2 atoms\n2 atom types\n0 10 xlo xhi\n0 10 ylo yhi\n-0.5 0.5 zlo zhi\n"
    _write(p, head + "\nAtoms\n\n1 1 1.0 2.0 0.0 1 0 0\n2 2 3.0 4.0 0.0 0 -1 0\n\nVelocities\n\n1 0 0 0\n2 0 0 0\n")
    pk = io.read_lammps_data(p, type_radius="1:0.3,2:0.4", periodic=False)
    np.testing.assert_array_equal(pk.positions, [[11.0, 2.0], [3.0, -6.0]])
    assert not pk.box.periodic and pk.radii.tolist() == [0.3, 0.4]
    with pytest.raises(gg.FormatError, match="atom type 2 has no radius") as e:
        io.read_lammps_data(p, type_radius="1:0.3,3:0.4")
    assert e.value.line == 12
    with pytest.raises(gg.ValidationError, match="type radius map"):  # the caller's map, not the file
        io.read_lammps_data(p, type_radius="1:-0.3,2:0.4")
    _write(p, p.read_text().replace("title", "written by granograph type_radius 1:0.3,2:zero", 1))
    with pytest.raises(gg.FormatError, match="type radius map") as e:  # the file's own map
        io.read_lammps_data(p)
    assert e.value.line == 1
    _write(p, head + "0.5 0.0 0.0 xy xz yz\n\nAtoms # sphere\n\n1 1 0.6 1 1.0 2.0 0.0\n2 2 0.8 1 3.0 4.0 0.0\n")
    with pytest.raises(gg.FormatError, match="tilted") as e:
        io.read_lammps_data(p)
    assert e.value.line == 8
    _write(p, head.replace("0 10 xlo", "10 10 xlo") + "\nAtoms # sphere\n\n1 1 0.6 1 1.0 2.0 0.0\n")
    with pytest.raises(gg.FormatError, match="empty box") as e:
        io.read_lammps_data(p)
    assert e.value.line == 5
    _write(p, head + "\nAtoms # molecular\n\n1 1 1 1.0 2.0 0.0\n")
    with pytest.raises(gg.FormatError, match="molecular"):
        io.read_lammps_data(p)


def _write(p, text):
    p.write_text(text)
    return p


def _local_file(tmp_path, net, cols="index c_pa[1] c_pa[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4] c_pl[5]",
                tangential=None, flip=False, ts=None):
    """A dump local file of ``net`` as LAMMPS writes it (fx fy = force on patom1 due to patom2)."""
    L = net.packing.box.lx
    ts = net.packing.metadata["source"]["timestep"] if ts is None else ts
    rows = []
    for c, ((i, j), f) in enumerate(zip(net.edges, net.forces)):
        a, b, on_a = (j, i, f) if (flip and c % 2) else (i, j, -f)
        r = net.distances[c]
        d = net.overlaps[c]
        fields = [c + 1, a + 1, b + 1] + [repr(float(v)) for v in (r, 0.5 * d * d, d, on_a[0], on_a[1])]
        if tangential is not None:
            fields += [repr(float(tangential[c][0])), repr(float(tangential[c][1]))]
        rows.append(" ".join(map(str, fields)))
    text = (f"ITEM: TIMESTEP\n{ts}\nITEM: NUMBER OF ENTRIES\n{len(rows)}\nITEM: BOX BOUNDS pp pp pp\n"
            f"0 {L!r}\n0 {L!r}\n-0.5 0.5\nITEM: ENTRIES {cols}\n" + "".join(r + "\n" for r in rows))
    return _write(tmp_path / "c.dump", text)


def test_local_orientation_and_duplicates(tmp_path):
    dump = _files(TAGS[1])[0]
    pk = io.read_lammps_dump(dump, potential="linear-spring")
    net = gg.contacts(pk)
    # pairs listed as (j, i) half of the time: f_ij must not change
    got = io.read_lammps_local(_local_file(tmp_path, net, flip=True), pk)
    np.testing.assert_allclose(got.forces, net.forces, atol=1e-15)
    lines = _local_file(tmp_path, net).read_text().splitlines()
    dup = lines[:3] + [str(net.n_contacts + 1)] + lines[4:] + [lines[-1]]
    got = io.read_lammps_local(_write(tmp_path / "d.dump", "\n".join(dup) + "\n"), pk)
    assert got.n_contacts == net.n_contacts
    bad = lines[-1].split()
    bad[6], bad[7] = repr(2 * float(bad[6])), repr(2 * float(bad[7]))
    with pytest.raises(gg.FormatError, match="twice") as e:
        io.read_lammps_local(_write(tmp_path / "d.dump", "\n".join(dup[:-1] + [" ".join(bad)]) + "\n"), pk)
    assert e.value.line == len(dup)


def test_local_named_and_tangential_columns(tmp_path):
    dump = _files(TAGS[1])[0]
    pk = io.read_lammps_dump(dump)
    net = gg.contacts(pk, "linear-spring")
    rng = np.random.default_rng(1)
    tang = rng.normal(scale=1e-3, size=(net.edges.shape[0], 2))
    p = _local_file(tmp_path, net, cols="index patom1 patom2 dist eng force fx fy fsx fsy", tangential=tang)
    got = io.read_lammps_local(p, pk)
    np.testing.assert_allclose(got.forces, net.forces - tang, atol=1e-15)
    assert got.frictional and got.rattler_threshold == 2
    p = _local_file(tmp_path, net, tangential=tang,
                    cols="index c_pa[1] c_pa[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4] c_pl[5] c_s[1] c_s[2]")
    with pytest.raises(gg.FormatError, match="not recognised"):
        io.read_lammps_local(p, pk)
    got = io.read(dump, contacts=p, columns="fx=c_pl[4],fy=c_pl[5],ftx=c_s[1],fty=c_s[2]")
    np.testing.assert_allclose(got.forces, net.forces - tang, atol=1e-15)


def test_local_mismatches(tmp_path):
    dump = _files(TAGS[1])[0]
    pk = io.read_lammps_dump(dump)
    net = gg.contacts(pk, "linear-spring")
    p = _local_file(tmp_path, net, ts=99)
    with pytest.raises(gg.FormatError, match="timestep"):
        io.read_lammps_local(p, pk)
    assert io.read_lammps_local(p, pk, timestep=99).n_contacts == net.n_contacts
    other = io.read_lammps_dump(_files(TAGS[0])[0])
    with pytest.raises(gg.FormatError, match="box"):
        io.read_lammps_local(_local_file(tmp_path, net), other, timestep=pk.metadata["source"]["timestep"])
    with pytest.raises(gg.FormatError, match="dump local"):
        io.read(p)


def test_granular_lammps_run_tangential_forces():
    """A frictional LAMMPS run: the contacts read back add up to LAMMPS's per-atom forces and torques."""
    d = DATA / "lammps_granular"
    cols = "fx=c_pl[3],fy=c_pl[4],ftx=c_pl[5],fty=c_pl[6]"
    net = io.read(d / "granular.dump", contacts=d / "granular_contacts.dump", columns=cols)
    assert net.frictional and net.rattler_threshold == 2
    assert np.abs(net.tangential_forces).max() > 0.03 * np.abs(net.normal_forces).max()
    atoms = np.loadtxt((d / "granular.dump").read_text().splitlines()[9:])
    force, torque = atoms[:, 5:7], atoms[:, 7]
    scale = np.abs(force).max()
    np.testing.assert_allclose(net.net_forces(), force, rtol=0, atol=1e-12 * scale)
    # LAMMPS's torque arms are R_i n on atom i and -R_j n on atom j (no single contact point)
    cross = net.normals[:, 0] * net.forces[:, 1] - net.normals[:, 1] * net.forces[:, 0]
    r = net.packing.radii
    tq = np.zeros(net.n_grains)
    np.add.at(tq, net.edges[:, 0], -r[net.edges[:, 0]] * cross)
    np.add.at(tq, net.edges[:, 1], -r[net.edges[:, 1]] * cross)
    np.testing.assert_allclose(tq, torque, rtol=0, atol=1e-12 * np.abs(torque).max())
    # the anonymous p1 p2 columns are never guessed
    with pytest.raises(gg.FormatError, match="not recognised"):
        io.read(d / "granular.dump", contacts=d / "granular_contacts.dump")


def test_granular_initial_condition_is_a_granograph_data_file():
    """LAMMPS read the data file granograph wrote (init.data): the run started from exactly that packing."""
    d = DATA / "lammps_granular"
    pk = io.read(d / "init.data")
    assert pk.n == 64 and pk.metadata["source"]["atom_style"] == "sphere"
    assert "written by granograph" in pk.metadata["source"]["title"]


def _g_format(path, out):
    """The file with every float token rewritten as LAMMPS's default ``%g`` (6 significant digits)."""
    lines = []
    for ln in path.read_text().splitlines():
        toks = ln.split()
        if not ln.startswith("ITEM") and any("." in t or "e" in t for t in toks):
            toks = [f"{float(t):g}" if ("." in t or "e" in t) else t for t in toks]
        lines.append(" ".join(toks))
    out.write_text("\n".join(lines) + "\n")
    return out


@pytest.mark.parametrize("tag", TAGS)
def test_default_precision_lammps_output(tmp_path, tag):
    """``%g`` dumps (LAMMPS's default): a PrecisionWarning, columns still found by value, Gamma to ~1e-4."""
    dump, local, _, log, refj = _files(tag)
    ref = json.loads(refj.read_text())["ref"]
    gd, gl = _g_format(dump, tmp_path / "g.dump"), _g_format(local, tmp_path / "g_contacts.dump")
    with pytest.warns(gg.PrecisionWarning, match="6 significant digits"):
        net = io.read(gd, contacts=gl, potential="linear-spring")
    assert net.metadata["source"]["columns"]["fx"] == "c_pl[4]"
    assert net.n_contacts == ref["n_contacts"]
    assert abs(net.gamma - ref["gamma"]) < 1e-4 * ref["gamma"]


@pytest.mark.parametrize("tag", TAGS)
def test_dump_local_matches_reference_json(tag):
    """The dump local numbers reference.json recorded (LAMMPS's own contact list): Gamma and energy to 1e-10."""
    dump, local, _, _, refj = _files(tag)
    ref = json.loads(refj.read_text())
    net = io.read(dump, contacts=local, potential="linear-spring")
    vs = ref["vs_lammps_local"]
    assert vs["same_contact_set"] and net.edges.shape[0] == vs["lammps_n_contacts"]
    _close(net.gamma, vs["lammps_gamma_from_local"])
    _close(net.metadata["energy"], vs["lammps_energy_from_local"])
    _close(net.energy, ref["ref"]["energy"])
    _close(net.energy / net.n_grains, ref["ref"]["energy_per_particle"])
    _close(net.z, ref["ref"]["z"])
    assert net.n_nonrattlers == ref["ref"]["n_nonrattlers"]
    _close(net.packing.phi, ref["ref"]["phi"])
    _close(net.packing.box.lx, ref["ref"]["L"])


def test_real_lammps_dump_layouts():
    """The same packing as LAMMPS writes it in every layout: the same grains, to the layout's precision."""
    d = DATA / "lammps_granular"
    start = io.read(d / "init.data")
    moved = start.positions + [3.25, -2.5]
    unwrapped = io.read(d / "v_unwrapped.dump")
    np.testing.assert_allclose(unwrapped.positions, moved, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(unwrapped.radii, start.radii)  # from the diameter column
    np.testing.assert_array_equal(unwrapped.species, start.species)
    assert unwrapped.box == start.box
    for name in ("v_atom.dump", "v_image.dump"):  # scaled + image flags, and x y + image flags
        pk = io.read(d / name, type_radius={1: 0.5 / 1.4, 2: 0.5})
        np.testing.assert_allclose(pk.positions, moved, rtol=0, atol=1e-13, err_msg=name)
        np.testing.assert_allclose(pk.radii, start.radii, rtol=1e-15)
    tri = io.read(d / "v_triclinic.dump")
    assert tri.box == start.box
    np.testing.assert_allclose(tri.positions, start.box.wrap(moved), rtol=0, atol=1e-13)
    with pytest.warns(gg.PrecisionWarning, match="6 significant digits"):
        low = io.read(d / "v_default.dump")
    np.testing.assert_allclose(low.positions, start.box.wrap(moved), rtol=1e-5)
    assert low.metadata["source"]["significant_digits"] == 6
    # LAMMPS's write_data of the same state: sphere atoms, image flags, a zero "xy xz yz" line, Velocities
    written = io.read(d / "v_written.data")
    assert written.metadata["source"]["atom_style"] == "sphere" and written.box == start.box
    np.testing.assert_allclose(written.positions, moved, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(written.radii, start.radii)
