"""Round trips through every writer: read back == original to the format's precision.

Text formats write 17 significant digits (``repr``), so they are exact; npz is exact; GSD is exact
through granograph's float64 log chunks and float32-accurate without them.
"""
import os
import re
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import granograph as gg
from granograph import io

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def packings(draw, periodic=None):
    n = draw(st.integers(1, 12))
    lx = draw(st.floats(2.0, 50.0))
    ly = draw(st.floats(2.0, 50.0))
    per = draw(st.booleans()) if periodic is None else periodic
    origin = (draw(st.floats(-10, 10)), draw(st.floats(-10, 10)))
    pos = np.array(draw(st.lists(st.tuples(finite, finite), min_size=n, max_size=n)))
    species = np.array(draw(st.lists(st.integers(0, 3), min_size=n, max_size=n)))
    radii = np.array([0.5, 0.5 / 1.4, 0.3, 0.123456789012345])[species]
    meta = {"potential": draw(st.sampled_from(["soft-sphere", "linear-spring"])), "seed": draw(st.integers(0, 99))}
    return gg.Packing(pos, radii, gg.Box(lx, ly, per, origin), species, meta)


def _same_grains(a, b, bounds_only=False):
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.radii, b.radii)
    np.testing.assert_array_equal(a.species, b.species)
    if not bounds_only:
        assert a.box == b.box
        return
    # LAMMPS files store lo and hi, not the side length: L = hi - lo is exact to an ulp of hi
    assert a.box.periodic == b.box.periodic and a.box.origin == b.box.origin
    for u, v in ((a.box.lx, b.box.lx), (a.box.ly, b.box.ly)):
        assert abs(u - v) <= 4 * np.spacing(abs(b.box.origin[0]) + abs(b.box.origin[1]) + v)


ROUND = settings(max_examples=40, deadline=None)


@pytest.mark.parametrize("ext", [".npz", ".csv", ".dump", ".data", ".gsd"])
def test_round_trip_exact(tmp_path_factory, ext):
    if ext == ".gsd":
        pytest.importorskip("gsd")
    d = tmp_path_factory.mktemp("rt")

    @ROUND
    @given(packings())
    def run(pk):
        p = os.path.join(d, "a" + ext)
        io.write(pk, p)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", gg.PrecisionWarning)  # short reprs like 0.5 look like few digits
            back = io.read(p)
        _same_grains(back, pk, bounds_only=ext in (".dump", ".data"))
        if ext in (".npz", ".csv", ".gsd"):  # the formats that store metadata keep it
            assert back.metadata_dict() == pk.metadata_dict()

    run()


def test_lammps_data_atomic_round_trip(tmp_path):
    pk = gg.Packing([[0.25, 1.5], [3.75, 2.0]], [0.5 / 1.4, 0.5], gg.Box(5, 5), [0, 1])
    io.write(pk, tmp_path / "a.data", atom_style="atomic")
    text = (tmp_path / "a.data").read_text()
    assert "Atoms # atomic" in text and "Masses" in text
    with warnings.catch_warnings():
        warnings.simplefilter("error", gg.PrecisionWarning)  # granograph wrote it: exact, no warning
        _same_grains(io.read(tmp_path / "a.data"), pk)
    with pytest.raises(gg.ValidationError, match="several radii"):
        io.write(pk.replace(radii=[0.3, 0.4], species=[0, 0]), tmp_path / "b.data", atom_style="atomic")


def _frictional_network():
    """A hand-built frictional network with an image shift and two external loads."""
    pk = gg.Packing([[0.5, 2.0], [1.45, 2.1], [9.6, 2.0]], [0.5, 0.5, 0.5], gg.Box(10, 6), None,
                    {"potential": "linear-spring", "note": "x"})
    return gg.ContactNetwork.from_forces(
        pk, [[0, 1], [0, 2]], [[0.1, 0.02], [-0.07, 0.01]], shifts=[[0, 0], [-1, 0]],
        contact_points=[[0.97, 2.05], [0.05, 2.0]], external_grains=[1, 2], external_points=[[1.9, 2.1], [9.1, 2.0]],
        external_forces=[[-0.1, -0.02], [-0.07, 0.01]], rattler_threshold=1)


def test_csv_network_round_trip(tmp_path):
    net = _frictional_network()
    io.write(net, tmp_path / "n.csv")
    assert (tmp_path / "n.contacts.csv").exists()
    back = io.read(tmp_path / "n.csv", contacts=tmp_path / "n.contacts.csv")
    _same_grains(back.packing, net.packing)
    for name in ("edges", "shifts", "forces", "contact_points", "rattlers", "active", "external_grains",
                 "external_points", "external_forces"):
        np.testing.assert_array_equal(getattr(back, name), getattr(net, name), err_msg=name)
    assert (back.frictional, back.rattler_threshold, back.potential) == (True, 1, "linear-spring")
    assert back.gamma == net.gamma


def test_csv_network_of_a_packing_round_trip(tmp_path):
    """Unwrapped positions, shifts through the boundary and non-1..N ids survive the contacts table."""
    rng = np.random.default_rng(4)
    pos = rng.uniform(0, 6, size=(30, 2)) + rng.integers(-2, 3, size=(30, 2)) * 6.0
    pk = gg.Packing(pos, np.full(30, 0.7), gg.Box(6.0, 6.0), None, {"potential": "soft-sphere",
                                                                     "ids": list(range(100, 130))})
    net = gg.contacts(pk)
    assert np.any(net.shifts != 0)
    io.write(net, tmp_path / "n.csv", contacts_path=tmp_path / "c.csv")
    back = io.read(tmp_path / "n.csv", contacts=tmp_path / "c.csv")
    np.testing.assert_array_equal(back.edges, net.edges)
    np.testing.assert_array_equal(back.shifts, net.shifts)
    np.testing.assert_array_equal(back.forces, net.forces)
    assert back.packing.metadata["ids"][0] == 100
    assert back.energy == net.energy


@pytest.mark.filterwarnings("ignore::granograph.errors.PrecisionWarning")  # short coordinates like 0.5
def test_writers_warn_when_forces_are_dropped(tmp_path):
    net = _frictional_network()
    with pytest.warns(UserWarning, match="no contact forces"):
        io.write(net, tmp_path / "a.dump")
    _same_grains(io.read(tmp_path / "a.dump"), net.packing)


def test_gsd_float32_without_log_chunks(tmp_path):
    """A plain HOOMD file (float32, centred box): PrecisionWarning, float32 accuracy, frames."""
    hoomd = pytest.importorskip("gsd.hoomd")
    rng = np.random.default_rng(2)
    pos = rng.uniform(-4, 4, size=(20, 2))
    p = tmp_path / "h.gsd"
    with hoomd.open(p, mode="w") as traj:
        for k in range(3):
            fr = hoomd.Frame()
            fr.particles.N = 20
            fr.particles.position = np.c_[pos + 0.01 * k, np.zeros(20)].astype(np.float32)
            fr.particles.diameter = np.full(20, 0.7, np.float32)
            fr.particles.typeid = np.arange(20, dtype=np.uint32) % 2
            fr.particles.types = ["A", "B"]
            fr.configuration.box = [8.0, 8.0, 0.0, 0.0, 0.0, 0.0]
            fr.configuration.dimensions = 2
            traj.append(fr)
    with pytest.warns(gg.PrecisionWarning, match="float32"):
        pk = io.read(p, frame=1)
    np.testing.assert_allclose(pk.positions, pos + 0.01, atol=1e-6)
    np.testing.assert_allclose(pk.radii, 0.35, rtol=1e-7)
    assert pk.box == gg.Box(8.0, 8.0, True, (-4.0, -4.0))
    assert pk.species.tolist() == (np.arange(20) % 2).tolist()
    assert pk.metadata["source"]["precision"] == "float32"
    with pytest.raises(gg.FormatError, match="frame 3"):
        io.read_gsd(p, frame=3)


def test_gsd_log_chunks_ignored_when_the_frame_was_moved(tmp_path):
    """Another tool moved the float32 particles: the stale float64 copy must not be used."""
    hoomd = pytest.importorskip("gsd.hoomd")
    pk = gg.Packing([[0.5, 0.5], [2.0, 1.0]], [0.5, 0.5], gg.Box(4.0, 4.0))
    io.write_gsd(pk, tmp_path / "a.gsd")
    with hoomd.open(tmp_path / "a.gsd", mode="r") as traj:
        fr = traj[0]
    fr.particles.position = (fr.particles.position + np.float32(0.25)).astype(np.float32)
    with hoomd.open(tmp_path / "b.gsd", mode="w") as traj:
        traj.append(fr)
    with pytest.warns(gg.PrecisionWarning):
        moved = io.read_gsd(tmp_path / "b.gsd")
    np.testing.assert_allclose(moved.positions, pk.positions - 2.0 + 0.25, atol=1e-6)


def test_gsd_layout_check_rejects_damaged_index(tmp_path):
    pytest.importorskip("gsd")
    pk = gg.Packing([[0.5, 0.5]], [0.5], gg.Box(4.0, 4.0))
    io.write_gsd(pk, tmp_path / "a.gsd")
    raw = bytearray((tmp_path / "a.gsd").read_bytes())
    raw[16:24] = (2**60).to_bytes(8, "little")  # index_allocated_entries
    (tmp_path / "b.gsd").write_bytes(bytes(raw))
    with pytest.raises(gg.FormatError, match="damaged GSD") as e:
        io.read(tmp_path / "b.gsd")
    assert e.value.path == str(tmp_path / "b.gsd")



def _format_error(path, text, match, line=None, read=io.read):
    """Write ``text`` to ``path``; reading it must raise a FormatError matching ``match``, naming the file (and ``line``)."""
    path.write_text(text)
    with pytest.raises(gg.FormatError, match=match) as e:
        read(path)
    assert e.value.path == str(path)
    if line is not None:
        assert e.value.line == line


def test_a_contacts_file_given_as_the_grains_says_so(tmp_path):
    _format_error(tmp_path / "c.csv", "i,j,fx,fy\n1,2,0.1,0.0\n", "contacts table", line=1)
    _format_error(tmp_path / "a.txt", "frame,id1,id2,tangential,normal\n1,1,2,0,1\n", "adjacency list")


@pytest.mark.parametrize("bad", ["1", 1.5, True])
def test_frame_options_must_be_integers(tmp_path, bad):
    pk = gg.Packing([[0.5, 0.5]], [0.5], gg.Box(4.0, 4.0))
    io.write(pk, tmp_path / "a.dump")
    with pytest.raises(gg.ValidationError, match="frame"):
        io.read(tmp_path / "a.dump", frame=bad)
    with pytest.raises(gg.ValidationError, match="timestep"):
        io.read_lammps_dump(tmp_path / "a.dump", timestep=bad)


@pytest.mark.parametrize("token", ["1_0", "\u0661", "0x10", "1.0.0", "--1", "1e", ""])
def test_numbers_are_ascii_decimals(tmp_path, token):
    """Python's float() takes '1_0' and non-ASCII digits; a number in a file must be plain ASCII decimal."""
    _format_error(tmp_path / "a.csv", f"# box 4 4\nid,x,y,radius\n1,1.0,1.0,0.5\n2,{token},2.0,0.5\n",
                  "expected a number", line=4)
    _format_error(tmp_path / "a.csv", f"# box 4 4\nid,x,y,radius\n{token},1.0,1.0,0.5\n", "expected an integer",
                  line=3)


def test_gsd_open_box_holds_every_grain(tmp_path):
    """HOOMD has no open boxes: the HOOMD box written for an open packing contains all its grains."""
    hoomd = pytest.importorskip("gsd.hoomd")
    pk = gg.Packing([[0.5, 0.5], [9.0, -3.0], [2.0, 1.0]], [0.5, 0.4, 0.5], gg.Box(4.0, 4.0, False, (0.0, 0.0)))
    io.write(pk, tmp_path / "o.gsd")
    with hoomd.open(tmp_path / "o.gsd", mode="r") as traj:
        fr = traj[0]
    half = np.asarray(fr.configuration.box[:2]) / 2
    assert np.all(np.abs(fr.particles.position[:, :2]) + fr.particles.diameter[:, None] / 2 <= half + 1e-6)
    back = io.read(tmp_path / "o.gsd")
    assert back == pk and not back.box.periodic


def test_a_gap_inside_a_table_is_named_at_its_line(tmp_path):
    """Row k of a table is line first + k: a blank or comment line between rows is an error at that line."""
    _format_error(tmp_path / "a.csv", "# box 4 4\nid,x,y,radius\n1,1.0,1.0,0.5\n# note\n2,2.0,2.0,0.5\n",
                  "blank or comment line inside the grain table", line=4)
    _format_error(tmp_path / "c.txt", "1.0,1.0,0.5,0\n\n\n2.0,1.0,0.5,0\n", "blank line inside the particle table",
                  line=3, read=io.read_pegs)  # line 3: the last line of the gap
    (tmp_path / "c.txt").write_text("1.0,1.0,0.5,0\n2.0,1.0,0.5,0\n\n")  # trailing blank lines are no gap
    assert io.read_pegs(tmp_path / "c.txt").n == 2


@pytest.mark.filterwarnings("ignore::granograph.errors.PrecisionWarning")
def test_csv_contacts_of_external_loads_only(tmp_path):
    """A contacts table with no grain-grain rows: every row an external load on the grain it names."""
    (tmp_path / "a.csv").write_text("# box 4 4 open\nid,x,y,radius\n7,1.0,1.0,0.5\n9,3.0,1.0,0.5\n")
    (tmp_path / "c.csv").write_text("i,j,fx,fy\n-1,9,-0.5,0.0\n7,-1,-0.5,0.0\n")
    net = io.read(tmp_path / "a.csv", contacts=tmp_path / "c.csv")
    assert net.n_contacts == 0
    assert net.external_grains.tolist() == [1, 0]
    np.testing.assert_array_equal(net.external_forces, [[-0.5, 0.0], [0.5, 0.0]])


@pytest.mark.filterwarnings("ignore::granograph.errors.PrecisionWarning")
def test_a_size_that_is_not_positive_is_named_with_its_value_and_line(tmp_path):
    cases = [
        ("a.csv", "# box 4 4\nid,x,y,radius\n1,1.0,1.0,0.5\n2,2.0,2.0,-0.5\n", "radius must be > 0, got -0.5", 4),
        ("a.dump", "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 4\n0 4\n-0.5 0.5\n"
                   "ITEM: ATOMS id type x y diameter\n1 1 1.0 1.0 1.0\n2 1 2.0 2.0 -0\n",
         "radius must be > 0, got -0.0", 11),
        ("a.data", "t\n\n2 atoms\n1 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n"
                   "1 1 0.0 1 1.0 1.0 0.0\n2 1 1.0 1 2.0 2.0 0.0\n", "diameter must be > 0, got 0.0", 11),
        ("c.txt", "frame,id,x,y,r,edge\n1,1,1.0,1.0,0.5,0\n2,1,1.0,1.0,0.5,0\n1,2,2.0,2.0,-1e-3,0\n",
         "radius must be > 0, got -0.001", 4),
    ]
    for name, text, message, line in cases:
        (tmp_path / name).write_text(text)
        with pytest.raises(gg.FormatError, match=re.escape(message) + "$") as e:
            io.read(tmp_path / name, frame=1 if name == "c.txt" else None)
        assert e.value.line == line, name
