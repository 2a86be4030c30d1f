"""Mutation fuzzing of every parser: a damaged file gives a FormatError naming the file (and line), never
another exception; a mutated file that is still valid gives a valid value.

Each format starts from small valid files; hypothesis applies 1-4 random mutations (delete a line or a
token, duplicate or swap lines, replace a token with garbage / NaN / inf / a huge or negative number /
another id, insert a line, truncate at a byte, flip bytes) and reads the result.
"""
import math
import os
import tempfile
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import granograph as gg
from granograph import io

EXAMPLES = int(os.environ.get("GRANOGRAPH_FUZZ_EXAMPLES", "2000"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))

GARBAGE = ["nan", "NaN", "inf", "-inf", "1e999", "-1", "0", "-0.0", "2", "7", "999999999999999999999", "1e308",
           "x", "", "#", ",", "ITEM:", "ITEM: ATOMS", "ITEM: TIMESTEP", "Atoms", "atoms", "1.5", "0x10", "1_0",
           "\u00e9", "\u0661", "1e-320", "-7", "3", "pp", "ff", "xy xz yz", "-1,-1", "periodic"]
KINDS = ["del_line", "del_token", "dup_line", "swap_lines", "replace_token", "insert_line", "truncate",
         "flip_byte", "empty_line", "dup_token"]

mutation = st.tuples(st.sampled_from(KINDS), st.integers(0, 2**31), st.integers(0, 2**31),
                     st.sampled_from(GARBAGE))
mutations = st.lists(mutation, min_size=1, max_size=4)


def _split_tokens(line):
    """(pieces, separators) so that ''.join(interleave) == line; tokens split on commas and spaces."""
    out, cur = [], ""
    for ch in line:
        if ch in ", \t":
            out.append(cur)
            out.append(ch)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    return out  # even positions: tokens, odd positions: separators


def mutate(data: bytes, muts) -> bytes:
    """Apply mutations to the bytes of a file (text mutations work on lines and tokens)."""
    for kind, a, b, junk in muts:
        if kind == "truncate":
            data = data[: a % (len(data) + 1)]
            continue
        if kind == "flip_byte":
            if data:
                buf = bytearray(data)
                buf[a % len(buf)] = b % 256
                data = bytes(buf)
            continue
        lines = data.decode("utf-8", "replace").split("\n")
        k = a % len(lines)
        if kind == "del_line":
            del lines[k]
        elif kind == "dup_line":
            lines.insert(k, lines[k])
        elif kind == "empty_line":
            lines.insert(k, "")
        elif kind == "insert_line":
            lines.insert(k, junk)
        elif kind == "swap_lines":
            q = b % len(lines)
            lines[k], lines[q] = lines[q], lines[k]
        else:
            parts = _split_tokens(lines[k])
            t = 2 * ((b // 2) % ((len(parts) + 1) // 2))
            if kind == "del_token":
                del parts[t: t + 2]
            elif kind == "dup_token":
                parts[t: t] = [parts[t], " "]
            else:
                parts[t] = junk
            lines[k] = "".join(parts)
        data = "\n".join(lines).encode("utf-8")
    return data


class Scratch:
    """A folder for one test's files (hypothesis examples overwrite the same files)."""

    def __init__(self, folder):
        self.dir = str(folder)

    def write(self, name, data: bytes) -> str:
        p = os.path.join(self.dir, name)
        with open(p, "wb") as fh:
            fh.write(data)
        return p


def n_lines(path):
    with open(path, "rb") as fh:
        return fh.read().count(b"\n") + 1


def check_error(exc, paths, text=True):
    """The exception is a FormatError naming one of the files (and a line inside it for text formats)."""
    assert isinstance(exc, gg.FormatError), repr(exc)
    assert exc.path in paths, (exc.path, paths, str(exc))
    assert str(exc).startswith(exc.path)
    if text:
        assert exc.line is not None, str(exc)
        assert 1 <= exc.line <= n_lines(exc.path) + 1, (exc.line, str(exc))


def check_packing(pk):
    assert isinstance(pk, gg.Packing)
    assert pk.n >= 1
    assert np.all(np.isfinite(pk.positions)) and pk.positions.shape == (pk.n, 2)
    assert np.all(np.isfinite(pk.radii)) and np.all(pk.radii > 0)
    assert pk.species.shape == (pk.n,)
    assert math.isfinite(pk.box.lx) and math.isfinite(pk.box.ly)


def check_network(net):
    assert isinstance(net, gg.ContactNetwork)
    check_packing(net.packing)
    m = net.edges.shape[0]
    assert net.forces.shape == (m, 2) and np.all(np.isfinite(net.forces))
    assert np.all(np.isfinite(net.contact_points))
    if m:
        assert net.edges.min() >= 0 and net.edges.max() < net.n_grains
        assert np.all(net.edges[:, 0] < net.edges[:, 1])
    assert np.all(np.isfinite(net.external_forces))
    assert net.external_grains.shape[0] == net.external_forces.shape[0]


def run_reader(read, paths, text=True):
    """Call the reader; FormatError (checked) or a valid value. Anything else fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", gg.PrecisionWarning)
        warnings.simplefilter("error", RuntimeWarning)  # numpy overflow / invalid: a sign of unchecked values
        try:
            obj = read()
        except gg.FormatError as exc:
            check_error(exc, paths, text)
            return None
    if isinstance(obj, gg.ContactNetwork):
        check_network(obj)
    else:
        check_packing(obj)
    return obj


# ---- valid seed files -------------------------------------------------------------------------------

def _grains():
    """Four overlapping disks in a 6 x 6 periodic box (a chain across the boundary)."""
    pos = np.array([[0.3, 3.0], [1.1, 3.1], [1.95, 2.9], [5.6, 3.05]])
    rad = np.array([0.45, 0.45, 0.5, 0.45])
    return gg.Packing(pos, rad, gg.Box(6.0, 6.0), np.array([0, 0, 1, 0]), {"potential": "linear-spring"})


PK = _grains()
NET = gg.contacts(PK)


def _dump_text(pk, ts, cols="id type x y radius", flags="pp pp pp", order=None, image=False):
    order = np.arange(pk.n) if order is None else order
    rows = []
    for k in order:
        p = pk.positions[k]
        f = [str(k + 1), str(int(pk.species[k]) + 1), repr(float(p[0])), repr(float(p[1])), repr(float(pk.radii[k]))]
        if image:
            f += ["0", "0"]
        rows.append(" ".join(f))
    return (f"ITEM: TIMESTEP\n{ts}\nITEM: NUMBER OF ATOMS\n{pk.n}\nITEM: BOX BOUNDS {flags}\n0 6.0\n0 6.0\n-0.5 0.5\n"
            f"ITEM: ATOMS {cols}\n" + "\n".join(rows) + "\n")


DUMPS = [
    _dump_text(PK, 100),
    "ITEM: UNITS\nlj\nITEM: TIME\n0.5\n" + _dump_text(PK, 5, order=[2, 0, 3, 1]) + _dump_text(PK, 100),
    _dump_text(PK, 100, cols="id type xu yu radius ix iy", image=True),
]


def _local_text(net, ts=100, named=False):
    rows = []
    for c, ((i, j), f) in enumerate(zip(net.edges, net.forces)):
        r, d = net.distances[c], net.overlaps[c]
        rows.append(" ".join([str(c + 1), str(i + 1), str(j + 1)] +
                             [repr(float(v)) for v in (r, 0.5 * d * d, d, -f[0], -f[1])]))
    cols = ("index patom1 patom2 dist eng force fx fy" if named
            else "index c_pa[1] c_pa[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4] c_pl[5]")
    return (f"ITEM: TIMESTEP\n{ts}\nITEM: NUMBER OF ENTRIES\n{len(rows)}\nITEM: BOX BOUNDS pp pp pp\n"
            f"0 6.0\n0 6.0\n-0.5 0.5\nITEM: ENTRIES {cols}\n" + "\n".join(rows) + "\n")


LOCALS = [_local_text(NET), _local_text(NET, named=True)]


def _data_text(style):
    with tempfile.TemporaryDirectory() as folder:
        p = os.path.join(folder, "seed.data")
        io.write_lammps_data(PK.replace(radii=np.where(PK.species == 1, 0.5, 0.45)), p, atom_style=style)
        with open(p) as fh:
            return fh.read()


DATAS = [_data_text("sphere"), _data_text("atomic"),
         "title\n\n2 atoms\n2 atom types\n0 10 xlo xhi\n0 10 ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n"
         "1 1 0.9 1 1.0 2.0 0.0 1 0 0\n2 2 1.0 1 3.0 4.0 0.0 0 -1 0\n\nVelocities\n\n1 0 0 0\n2 0 0 0\n"]

GRAINS_CSV = ["# box 6.0 6.0 periodic\nid,x,y,radius,species\n" +
              "".join(f"{k + 1},{p[0]!r},{p[1]!r},{r!r},{s}\n" for k, (p, r, s) in
                      enumerate(zip(PK.positions, PK.radii, PK.species))),
              "# box 6 6 open -1 -1\n# potential soft-sphere\nid x y diameter\n10 0.3 3.0 0.9\n4 1.1 3.1 0.9\n"]
CONTACTS_CSV = ["# frictional false\ni,j,fx,fy\n" +
                "".join(f"{i + 1},{j + 1},{f[0]!r},{f[1]!r}\n" for (i, j), f in zip(NET.edges, NET.forces)),
                "# frictional true\n# rattler_threshold 2\ni,j,fx,fy,px,py,sx,sy\n1,2,0.1,0.01,0.7,3.05,0,0\n"
                "-1,3,0.2,0.0,2.45,2.9,0,0\n1,4,-0.05,0.0,0.0,3.0,-1,0\n"]

# PeGS: three disks in a row pressed between two walls (pixels), balanced
PEGS_PARTICLES = ["100,200,50,-1\n199,200,50,0\n298,200,50,1\n",
                  "frame,id,x,y,r,edge\n1,7,100,200,50,-1\n1,8,199,200,50,0\n1,9,298,200,50,1\n"]
PEGS_ADJ = ["1,1,2,0,0.5\n1,2,1,0,0.5\n1,2,3,0,0.5\n1,3,2,0,0.5\n1,1,-1,0,0.5\n1,3,-1,0,0.5\n",
            "frame,id1,id2,tangential,normal,beta\n1,7,8,0.01,0.5,0\n1,8,7,0.01,0.5,3.141592653589793\n"
            "1,8,9,0.0,0.5,0\n1,7,-1,0,0.5,3.141592653589793\n1,9,-1,0,0.5,0\n"]


# ---- the fuzz tests -----------------------------------------------------------------------------------

def _fuzz_text(folder, seeds, name, read_with):
    s = Scratch(folder)

    @FUZZ
    @given(st.sampled_from(range(len(seeds))), mutations)
    def run(k, muts):
        p = s.write(name, mutate(seeds[k].encode(), muts))
        run_reader(lambda: read_with(p), [p])

    run()


def test_fuzz_lammps_dump(tmp_path):
    _fuzz_text(tmp_path, DUMPS, "a.dump", lambda p: io.read_lammps_dump(p, type_radius="1:0.45,2:0.5"))


def test_fuzz_lammps_dump_by_detection(tmp_path):
    _fuzz_text(tmp_path, DUMPS, "a.dump", io.read)


def test_fuzz_lammps_local(tmp_path):
    pk_path = Scratch(tmp_path).write("atoms.dump", DUMPS[0].encode())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", gg.PrecisionWarning)
        pk = io.read_lammps_dump(pk_path, potential="linear-spring")
    # the seeds themselves are valid and give the network of the packing
    for text in LOCALS:
        p = Scratch(tmp_path).write("c.dump", text.encode())
        got = io.read_lammps_local(p, pk)
        np.testing.assert_allclose(got.forces, NET.forces, rtol=1e-15, atol=1e-17)
    _fuzz_text(tmp_path, LOCALS, "c.dump", lambda p: io.read_lammps_local(p, pk))


def test_fuzz_lammps_data(tmp_path):
    _fuzz_text(tmp_path, DATAS, "a.data", lambda p: io.read_lammps_data(p))


def test_fuzz_csv_grains(tmp_path):
    _fuzz_text(tmp_path, GRAINS_CSV, "a.csv", lambda p: io.read_csv(p))


def test_fuzz_csv_contacts(tmp_path):
    s = Scratch(tmp_path)
    grains = s.write("g.csv", GRAINS_CSV[0].encode())

    @FUZZ
    @given(st.sampled_from(range(len(CONTACTS_CSV))), mutations)
    def run(k, muts):
        p = s.write("c.csv", mutate(CONTACTS_CSV[k].encode(), muts))
        run_reader(lambda: io.read_csv(grains, contacts=p), [p, grains])

    run()


def test_fuzz_pegs_particles(tmp_path):
    _fuzz_text(tmp_path, PEGS_PARTICLES, "centers.txt", lambda p: io.read_pegs(p, scale=0.01))


def test_fuzz_pegs_adjacency(tmp_path):
    s = Scratch(tmp_path)
    parts = [s.write(f"centers{k}.txt", t.encode()) for k, t in enumerate(PEGS_PARTICLES)]
    for k in range(2):  # the seeds are valid, balanced networks
        net = io.read_pegs(parts[k], contacts=s.write("adj.txt", PEGS_ADJ[k].encode()))
        assert net.n_contacts == 2 and net.external_grains.size == 2

    @FUZZ
    @given(st.sampled_from(range(2)), mutations)
    def run(k, muts):
        p = s.write("adj.txt", mutate(PEGS_ADJ[k].encode(), muts))
        run_reader(lambda: io.read_pegs(parts[k], contacts=p), [p, parts[k]])

    run()


def test_fuzz_detect_and_read_any_text(tmp_path):
    """Format detection on mutated files of every text format: a FormatError or a valid value."""
    seeds = DUMPS + DATAS + GRAINS_CSV + PEGS_PARTICLES
    _fuzz_text(tmp_path, seeds, "any.txt", io.read)


def _gsd_seed(folder):
    pytest.importorskip("gsd")
    s = Scratch(folder)
    p = s.write("seed.gsd", b"")
    io.write_gsd(PK, p)
    return s, open(p, "rb").read()


def test_fuzz_gsd_bytes(tmp_path):
    """Byte-level damage (truncation, flipped bytes): the layout check keeps gsd from huge allocations."""
    s, raw = _gsd_seed(tmp_path)
    byte_mut = st.lists(st.tuples(st.sampled_from(["truncate", "flip_byte"]), st.integers(0, 2**31),
                                  st.integers(0, 2**31), st.just("")), min_size=1, max_size=6)

    @FUZZ
    @given(byte_mut)
    def run(muts):
        p = s.write("m.gsd", mutate(raw, muts))
        run_reader(lambda: io.read_gsd(p), [p], text=False)

    run()


def test_fuzz_gsd_content(tmp_path):
    """Well-formed GSD files with bad content: wrong N, wrong shapes, NaN, tilted or bad boxes, bad logs."""
    pytest.importorskip("gsd")
    import gsd.fl

    s = Scratch(tmp_path)
    n = PK.n
    good = {
        "particles/N": np.array([n], np.uint32),
        "particles/position": np.c_[PK.positions - 3.0, np.zeros(n)].astype(np.float32),
        "particles/diameter": (2 * PK.radii).astype(np.float32),
        "particles/typeid": PK.species.astype(np.uint32),
        "configuration/box": np.array([6, 6, 1, 0, 0, 0], np.float32),
        "log/granograph/positions": PK.positions.copy(),
        "log/granograph/radii": PK.radii.copy(),
        "log/granograph/box": np.array([6.0, 6.0, 0.0, 0.0, 1.0]),
        "log/granograph/metadata": np.frombuffer(b'{"potential": "linear-spring"}', np.uint8).copy(),
    }
    bad_values = st.sampled_from([np.nan, np.inf, -1.0, 0.0, 1e30, -1e30, 3.0])
    edit = st.tuples(st.sampled_from(sorted(good)), st.sampled_from(["drop", "value", "shrink", "grow", "dtype"]),
                     st.integers(0, 100), bad_values)

    @FUZZ
    @given(st.lists(edit, max_size=3), st.integers(1, 2))
    def run(edits, n_frames):
        chunks = {k: v.copy() for k, v in good.items()}
        for name, how, at, value in edits:
            if name not in chunks:
                continue
            a = chunks[name]
            if how == "drop":
                del chunks[name]
            elif how == "value" and not a.size:
                continue
            elif how == "value":
                flat = a.reshape(-1)
                whole = min(int(abs(value)), 2**62) if math.isfinite(value) else 7
                flat[at % flat.size] = value if a.dtype.kind == "f" else np.array(whole).astype(a.dtype)
            elif how == "shrink":
                chunks[name] = a[: max(a.shape[0] - 1, 1)] if a.shape[0] > 1 else a[:0]
            elif how == "grow":
                chunks[name] = np.concatenate([a, a[:1]])
            else:
                chunks[name] = (a.astype(np.float64) if a.dtype.kind != "f"
                                else np.clip(np.nan_to_num(a, posinf=7, neginf=-7), -2**62, 2**62).astype(np.int64))
        p = os.path.join(s.dir, "c.gsd")
        with gsd.fl.open(p, mode="w", application="fuzz", schema="hoomd", schema_version=[1, 4]) as fl:
            for _ in range(n_frames):
                for name, a in chunks.items():
                    if a.size:
                        fl.write_chunk(name, a)
                fl.end_frame()
        run_reader(lambda: io.read_gsd(p), [p], text=False)

    run()
