"""PeGS image series: the frames of one particle table and one adjacency list, located and read one at a time.

The tables are written by hand here: a few frames of a small photoelastic-like packing (a jiggled triangular
patch of disks, ids shuffled, two of them against the side walls), every contact listed from both sides with
its contact angle, as PeGS writes them.
"""
import dataclasses
import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import granograph as gg
from granograph import io
from granograph.errors import DamagedFrameWarning, FormatError, ValidationError
from conftest import traced_peak

FUZZ_EXAMPLES = int(os.environ.get("GRANOGRAPH_FUZZ_EXAMPLES", "2000")) // 10
FRAMES = (1, 2, 3, 4, 5)


def _rot(e):
    return np.stack([-e[..., 1], e[..., 0]], axis=-1)


def _frame_rows(fnum, rng, side=3, beta=True, contacts=True):
    """(particle rows, adjacency rows) of frame ``fnum`` as text lines."""
    r = 40.0
    pos = np.array([[300 + 2 * r * i + r * (j % 2), 300 + math.sqrt(3) * r * j]
                    for i in range(side) for j in range(side)])
    pos = pos + rng.uniform(-0.5, 0.5, pos.shape)
    radii = r * (1 + rng.uniform(-0.01, 0.01, len(pos)))
    ids = rng.permutation(len(pos)) + 5
    edge = np.zeros(len(pos), int)
    edge[np.argmin(pos[:, 0])], edge[np.argmax(pos[:, 0])] = -1, 1
    parts = [f"{fnum},{ids[k]},{float(pos[k, 0])!r},{float(pos[k, 1])!r},{float(radii[k])!r},{edge[k]}"
             for k in range(len(pos))]
    rows = []
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            b = pos[j] - pos[i]
            if math.hypot(*b) > 2.2 * r:
                continue
            n = b / math.hypot(*b)
            f = rng.uniform(0.2, 1.0) * n + rng.normal(0, 0.1) * _rot(n)  # frictional: a tangential part
            for a, e, on_a in ((i, n, -f), (j, -n, f)):
                rows.append((ids[a], ids[j if a == i else i], float(on_a @ _rot(e)), float(-on_a @ e),
                             math.atan2(e[1], e[0])))
    for g in np.flatnonzero(edge):
        rows.append((ids[g], -1, 0.01, 0.5, 0.0 if edge[g] == 1 else math.pi))
    adj = [f"{fnum},{a},{b},{ft!r},{fn!r}" + (f",{be!r}" if beta else "") for a, b, ft, fn, be in rows]
    return parts, adj if contacts else []


def _series(tmp_path, frames=FRAMES, *, header=False, beta=True, without_contacts=(), side=3, name="s", seed=0):
    """Particle table and adjacency list of an image series; returns their paths."""
    rng = np.random.default_rng(seed)
    parts, adj = [], []
    if header:
        parts.append("frame,id,x,y,r,edge")
        adj.append("frame,id1,id2,tangential,normal" + (",beta" if beta else ""))
    for fnum in frames:
        p, a = _frame_rows(fnum, rng, side, beta, fnum not in without_contacts)
        parts += p
        adj += a
    pp, pa = tmp_path / f"{name}_centers.txt", tmp_path / f"{name}_adjacency.txt"
    pp.write_text("\n".join(parts) + "\n")
    pa.write_text("\n".join(adj) + "\n")
    return pp, pa


def _same_network(got, want, same_file=True):
    """Equal bit for bit (arrays) and in metadata (but the file names unless ``same_file``): networks or packings."""
    a, b = getattr(got, "packing", got), getattr(want, "packing", want)
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.radii.tobytes() == b.radii.tobytes()
    assert (a.box.lx, a.box.ly, a.box.periodic, tuple(a.box.origin)) == \
        (b.box.lx, b.box.ly, b.box.periodic, tuple(b.box.origin))
    assert _meta(a, same_file) == _meta(b, same_file)
    if isinstance(want, gg.ContactNetwork):
        for name in ("edges", "forces", "external_grains", "external_points", "external_forces"):
            assert getattr(got, name).tobytes() == getattr(want, name).tobytes(), name
        assert (got.contact_points is None) == (want.contact_points is None)
        if want.contact_points is not None:
            assert got.contact_points.tobytes() == want.contact_points.tobytes()
        assert got.mu == want.mu and got.frictional and _meta(got, same_file) == _meta(want, same_file)


def _meta(obj, same_file):
    meta = dict(obj.metadata)
    if not same_file:
        meta["source"] = {k: v for k, v in meta["source"].items() if k != "file"}
    return meta


def _iter(*args, **kw):
    """iter_frames with DamagedFrameWarnings recorded: (frames, warning messages)."""
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        got = list(io.iter_frames(*args, **kw))
    return got, [str(w.message) for w in record if issubclass(w.category, DamagedFrameWarning)]


# ---- every frame, as read_pegs reads it -----------------------------------------------------------------

@pytest.mark.parametrize("header, beta, scale, mu", [(False, True, 1.0, None), (True, True, 2.5e-4, 0.4),
                                                     (True, False, 0.5, None), (False, False, 1.0, 0.2)])
def test_every_frame_equals_read_pegs_bit_for_bit(tmp_path, header, beta, scale, mu):
    pp, pa = _series(tmp_path, header=header, beta=beta)
    got = list(io.iter_frames(pp, pa, scale=scale, mu=mu))
    assert [(fr.index, fr.timestep) for fr in got] == list(enumerate(FRAMES))
    for fr in got:
        assert fr.packing is fr.network.packing and fr.locator.format == "pegs"
        _same_network(fr.network, io.read_pegs(pp, pa, scale=scale, frame=fr.timestep, mu=mu))
        assert fr.network.n_contacts > 10 and fr.network.external_grains.size == 2


def test_frame_numbers_need_not_be_consecutive(tmp_path):
    pp, pa = _series(tmp_path, frames=(3, 7, 8, 12, 40))
    assert io.detect_format(pp) == "pegs"
    locs = io.index_frames(pp, pa)
    assert [(loc.index, loc.timestep, loc.damage) for loc in locs] == \
        [(0, 3, ""), (1, 7, ""), (2, 8, ""), (3, 12, ""), (4, 40, "")]
    for loc in reversed(locs):  # each read directly, in any order
        _same_network(io.read_frame(loc).network, io.read_pegs(pp, pa, frame=loc.timestep))


def test_particles_only(tmp_path):
    pp, _ = _series(tmp_path)
    got = list(io.iter_frames(pp, scale=0.1))
    assert [fr.timestep for fr in got] == list(FRAMES) and all(fr.network is None for fr in got)
    for fr in got:
        _same_network(fr.packing, io.read_pegs(pp, scale=0.1, frame=fr.timestep))
    assert io.index_frames(pp)[2].where[3:] == (-1, 0, 0)


@pytest.mark.parametrize("frames, want", [("1::2", [1, 3]), (slice(0, 2), [0, 1]), ("3:", [3, 4]),
                                          ("1:2", [1]), (":0", [])])
def test_selection_by_slice(tmp_path, frames, want):
    pp, pa = _series(tmp_path)
    got, damage = _iter(pp, pa, frames=frames, on_damage="skip")
    assert [fr.index for fr in got] == want and not damage
    for fr in got:
        _same_network(fr.network, io.read_pegs(pp, pa, frame=FRAMES[fr.index]))


def test_selection_by_timestep_range(tmp_path):
    pp, pa = _series(tmp_path, frames=(10, 20, 30, 40, 50))
    assert [fr.timestep for fr in io.iter_frames(pp, pa, timesteps=(20, 40))] == [20, 30, 40]
    assert [fr.timestep for fr in io.iter_frames(pp, pa, timesteps="35:")] == [40, 50]
    assert [fr.index for fr in io.iter_frames(pp, pa, frames="::2", timesteps=(None, 30))] == [0, 2]


def test_bad_options_are_refused(tmp_path):
    pp, pa = _series(tmp_path)
    with pytest.raises(ValidationError, match="scale"):
        io.index_frames(pp, pa, scale=-1.0)
    with pytest.raises(ValidationError, match="adjacency list"):
        io.index_frames(pp, mu=0.3)
    with pytest.raises(ValidationError, match="do not apply"):
        io.index_frames(pp, pa, type_radius="1:0.5")


def test_a_frame_without_contacts(tmp_path):
    """A frame the adjacency list skips (PeGS found no contact in that image) has a network without contacts."""
    pp, pa = _series(tmp_path, without_contacts=(1, 3, 5))
    got = list(io.iter_frames(pp, pa))
    assert [fr.network.n_contacts > 0 for fr in got] == [False, True, False, True, False]
    for fr in got:
        _same_network(fr.network, io.read_pegs(pp, pa, frame=fr.timestep))
    assert fr.network.external_grains.size == 0 and fr.network.contact_points.shape == (0, 2)


def test_no_frame_column_is_one_frame_at_timestep_0(tmp_path):
    parts = "100,200,50,-1\n199,200,50,0\n298,200,50,1\n"
    adj = "7,1,2,0,0.5\n7,2,1,0,0.5\n7,2,3,0,0.5\n7,3,2,0,0.5\n7,1,-1,0,0.5\n7,3,-1,0,0.5\n"
    (tmp_path / "c.txt").write_text(parts)
    (tmp_path / "a.txt").write_text(adj)
    got = list(io.iter_frames(tmp_path / "c.txt", tmp_path / "a.txt", scale=0.01))
    assert [(fr.index, fr.timestep) for fr in got] == [(0, 0)]
    _same_network(got[0].network, io.read_pegs(tmp_path / "c.txt", tmp_path / "a.txt", scale=0.01))
    assert got[0].packing.metadata["source"]["frame"] is None  # as read_pegs reads it: no frame number
    assert io.index_frames(tmp_path / "c.txt", timesteps=(1, None)) == []
    (tmp_path / "a.txt").write_text(adj + adj.replace("7,", "8,"))
    with pytest.raises(FormatError, match="no frame column") as e:
        io.index_frames(tmp_path / "c.txt", tmp_path / "a.txt")
    assert str(tmp_path / "c.txt") in str(e.value) and e.value.path == str(tmp_path / "a.txt")


def test_adjacency_list_without_frame_column(tmp_path):
    pp, pa = _series(tmp_path, frames=(4,), header=True)
    text = pa.read_text().splitlines()
    pa.write_text("\n".join(",".join(row.split(",")[1:]) for row in text) + "\n")  # drop the frame column
    got = list(io.iter_frames(pp, pa))
    assert [fr.timestep for fr in got] == [4]
    _same_network(got[0].network, io.read_pegs(pp, pa))
    pp2, _ = _series(tmp_path, frames=(4, 5), header=True, name="two")
    with pytest.raises(FormatError, match="no frame column"):
        io.index_frames(pp2, pa)


# ---- tables that do not go together -----------------------------------------------------------------------

def test_table_not_sorted_by_frame(tmp_path):
    pp, pa = _series(tmp_path, frames=(3, 4))
    rows = pp.read_text().splitlines()
    pp.write_text("\n".join(rows[:4] + rows[9:] + rows[4:9]) + "\n")  # frame 3, 4, then 3 again
    with pytest.raises(FormatError, match="sort the particle table by frame") as e:
        io.index_frames(pp)
    assert e.value.path == str(pp) and e.value.line == 14
    pp, pa = _series(tmp_path, frames=(3, 4), name="b")
    rows = pa.read_text().splitlines()
    pa.write_text("\n".join(rows[1:] + rows[:1]) + "\n")
    with pytest.raises(FormatError, match="sort the adjacency table by frame") as e:
        io.index_frames(pp, pa)
    assert e.value.path == str(pa)


@pytest.mark.parametrize("adj_frames, words", [((1, 2, 9), "frame 9 is not in the particle table"),
                                               ((1, 3, 2), "frame 2 comes after frame 3"),
                                               ((2, 1), "frame 1 comes after frame 2"),
                                               ((6,), "frame 6 is not in the particle table")])
def test_adjacency_frames_the_particle_table_lacks_name_both_files(tmp_path, adj_frames, words):
    pp, _ = _series(tmp_path, frames=(1, 2, 3))
    _, pa = _series(tmp_path, frames=adj_frames, name="other")
    with pytest.raises(FormatError, match=words) as e:
        io.index_frames(pp, pa)
    assert e.value.path == str(pa) and str(pp) in str(e.value) and e.value.line is not None
    with pytest.raises(FormatError, match=words):
        list(io.iter_frames(pp, pa, on_damage="skip"))


def test_a_stop_does_not_hide_a_mismatch_behind_frames_without_contacts(tmp_path):
    pp, _ = _series(tmp_path, frames=(1, 2, 3))
    _, pa = _series(tmp_path, frames=(9,), name="other")  # frames 0.. would read as "no contacts"
    with pytest.raises(FormatError, match="frame 9 is not in the particle table"):
        io.index_frames(pp, pa, frames=":1")


def test_read_pegs_reads_a_frame_without_adjacency_rows_only_from_matching_files(tmp_path):
    pp, _ = _series(tmp_path, frames=(1, 2))
    _, pa = _series(tmp_path, frames=(1,), name="a")
    assert io.read_pegs(pp, pa, frame=2).n_contacts == 0
    _, pa = _series(tmp_path, frames=(1, 7), name="b")
    with pytest.raises(FormatError, match=r"frame\(s\) \[7\] of this list are not in the particle table"):
        io.read_pegs(pp, pa, frame=2)


def test_file_changed_since_indexed(tmp_path):
    pp, pa = _series(tmp_path)
    locs = io.index_frames(pp, pa)
    _series(tmp_path, frames=(1, 2, 3, 4, 5, 6), side=4)  # rewritten in place: other offsets
    with pytest.raises(FormatError, match="changed since it was indexed"):
        io.read_frame(locs[3])


def test_a_locator_without_offsets_is_found_by_indexing(tmp_path):
    pp, pa = _series(tmp_path)
    loc = dataclasses.replace(io.index_frames(pp, pa)[3], where=())
    fr = io.read_frame(loc)
    assert (fr.index, fr.timestep) == (3, 4)
    _same_network(fr.network, io.read_pegs(pp, pa, frame=4))


# ---- damage ------------------------------------------------------------------------------------------------

def _lines_of(path):
    return path.read_text().splitlines(keepends=True)


def test_garbled_middle_frame_stop_and_skip(tmp_path):
    pp, pa = _series(tmp_path)
    want = [io.read_pegs(pp, pa, frame=f) for f in FRAMES]
    rows = _lines_of(pp)
    rows[2 * 9 + 4] = rows[2 * 9 + 4].replace(".", "x", 1)  # an x coordinate of frame 2 (frame number 3)
    pp.write_text("".join(rows))
    loc = io.index_frames(pp, pa)[2]
    assert loc.damage == ""  # indexing converts no coordinate
    stream = io.iter_frames(pp, pa)
    assert [next(stream).index for _ in range(2)] == [0, 1]  # the frames before it
    with pytest.raises(FormatError, match=r"frame 2 \(timestep 3\) is damaged: column 'x'") as e:
        next(stream)
    assert e.value.path == str(pp) and e.value.line == 2 * 9 + 5
    got, damage = _iter(pp, pa, on_damage="skip")
    assert [fr.index for fr in got] == [0, 1, 3, 4] and len(damage) == 1
    assert f"{pp}:{2 * 9 + 5}: frame 2 (timestep 3) is damaged" in damage[0]
    for fr in got:
        _same_network(fr.network, want[fr.index])


def test_garbled_frame_number_and_adjacency_row(tmp_path):
    pp, pa = _series(tmp_path)
    want = [io.read_pegs(pp, pa, frame=f) for f in FRAMES]
    rows = _lines_of(pp)
    rows[9 + 3] = "2x" + rows[9 + 3][1:]  # the frame number of a row of frame 1: it goes with its neighbours
    pp.write_text("".join(rows))
    adj = _lines_of(pa)
    k = next(k for k, t in enumerate(adj) if t.startswith("4,"))
    adj[k + 5] = adj[k + 5].rstrip("\n").rsplit(",", 1)[0] + "\n"  # a row of frame 4 lost a field
    pa.write_text("".join(adj))
    locs = io.index_frames(pp, pa)
    assert [loc.timestep for loc in locs] == list(FRAMES)
    assert [bool(loc.damage) for loc in locs] == [False, True, False, True, False]
    assert "column 'frame': expected an integer, got '2x'" in locs[1].damage
    assert "adjacency row: expected 6 fields, got 5" in locs[3].damage
    got, damage = _iter(pp, pa, on_damage="skip")
    assert [fr.index for fr in got] == [0, 2, 4] and len(damage) == 2
    assert f"{pp}: frame 3 (timestep 4) is damaged: {pa}:{k + 6}: adjacency row" in damage[1]
    for fr in got:
        _same_network(fr.network, want[fr.index])


def test_last_row_cut_short(tmp_path):
    pp, pa = _series(tmp_path)
    text = pp.read_text()
    pp.write_text(text[:-4])  # the writer killed inside the last row: no line end
    got, damage = _iter(pp, pa, on_damage="skip")
    assert [fr.index for fr in got] == [0, 1, 2, 3]
    assert len(damage) == 1
    assert f"{pp}: frame 4 (timestep 5) is damaged: line 45: the file ends inside this particle row" in damage[0]
    with pytest.raises(FormatError, match=r"frame 4 \(timestep 5\)"):
        list(io.iter_frames(pp, pa))


def test_adjacency_cut_short_loses_the_contacts_of_the_frames_after_it(tmp_path):
    pp, pa = _series(tmp_path)
    adj = pa.read_text()
    cut = adj.index("\n4,") + 20  # inside the first row of frame 4
    pa.write_text(adj[:cut])
    locs = io.index_frames(pp, pa)
    assert [loc.timestep for loc in locs] == list(FRAMES)
    assert [bool(loc.damage) for loc in locs] == [False, False, False, True, True]
    assert "the file ends inside this adjacency row" in locs[3].damage
    assert "ends cut short before this frame" in locs[4].damage and str(pa) in locs[4].damage
    pa.write_text(adj[:adj.index("\n4,") + 1])  # cut at a line end: frames 4 and 5 have no rows
    assert [fr.network.n_contacts > 0 for fr in io.iter_frames(pp, pa)] == [True, True, True, False, False]


def test_particle_table_cut_short_before_the_adjacency_frames(tmp_path):
    pp, pa = _series(tmp_path)
    text = pp.read_text()
    pp.write_text(text[:text.index("\n4,") + 10])
    locs = io.index_frames(pp, pa)
    assert [(loc.index, loc.timestep, bool(loc.damage)) for loc in locs] == \
        [(0, 1, False), (1, 2, False), (2, 3, False), (3, 4, True), (4, 5, True)]
    assert "particle table" in locs[4].damage and "ends cut short before this frame" in locs[4].damage
    pp.write_text(text[:text.index("\n4,") + 1])  # cut at a line end: the adjacency list has frames it lacks
    with pytest.raises(FormatError, match="frame 4 is not in the particle table"):
        io.index_frames(pp, pa)


def test_row_cut_inside_its_frame_number(tmp_path):
    """``"1"`` left of the next frame's ``"10,..."``: a damaged frame 10 (its number read from the adjacency
    list), not frame 9; ``"1"`` left after frame ``"12"``'s rows may be one of them: frame 12 is damaged."""
    pp, pa = _series(tmp_path, frames=(9, 10, 11))
    text = pp.read_text()
    pp.write_text(text[:text.index("\n10,") + 2])
    locs = io.index_frames(pp, pa)
    assert [(loc.timestep, bool(loc.damage)) for loc in locs] == [(9, False), (10, True), (11, True)]
    pp, pa = _series(tmp_path, frames=(11, 12, 13), name="b")
    text = pp.read_text()
    pp.write_text(text[:text.index("\n13,") + 2])
    locs = io.index_frames(pp, pa)
    assert [(loc.timestep, bool(loc.damage)) for loc in locs] == [(11, False), (12, True), (13, True)]


def test_blank_line_among_the_rows_damages_the_frame_before_it(tmp_path):
    pp, pa = _series(tmp_path)
    rows = _lines_of(pp)
    pp.write_text("".join(rows[:18] + ["\n"] + rows[18:]) + "\n\n")  # blank lines at the end are fine
    locs = io.index_frames(pp, pa)
    assert [bool(loc.damage) for loc in locs] == [False, True, False, False, False]
    assert locs[1].damage == "line 19: blank line inside the particle table"
    assert len(list(io.iter_frames(pp, pa, on_damage="skip", frames="2:"))) == 3


def test_binary_garbage_is_damage(tmp_path):
    pp, pa = _series(tmp_path)
    data = pp.read_bytes()
    k = data.index(b"\n3,") + 8
    pp.write_bytes(data[:k] + b"\xff\x00" + data[k + 2:])
    got, damage = _iter(pp, pa, on_damage="skip")
    assert [fr.timestep for fr in got] == [1, 2, 4, 5] and "frame 2 (timestep 3)" in damage[0]


# ---- memory ------------------------------------------------------------------------------------------------

def test_memory_does_not_grow_with_the_number_of_frames(tmp_path):
    one_p, one_a = _series(tmp_path, frames=(1,), side=7, name="one")
    many_p, many_a = _series(tmp_path, frames=range(1, 25), side=7, name="many")

    io.read_pegs(one_p, one_a)  # imports and caches outside the measurement
    list(io.iter_frames(one_p, one_a))
    single = traced_peak(lambda: io.read_pegs(one_p, one_a))
    n = [0]

    def stream():
        for fr in io.iter_frames(many_p, many_a):
            n[0] += fr.network.n_contacts > 0
    streamed = traced_peak(stream)
    whole = traced_peak(lambda: io.read_pegs(many_p, many_a, frame=20))
    assert n[0] == 24
    assert streamed < 2 * single, (streamed, single)
    assert whole > 10 * single  # the measurement sees a whole-file read


# ---- fuzz: the files cut at any byte ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def full_series(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("series")
    pp, pa = _series(tmp)
    frames = [io.read_pegs(pp, pa, frame=f) for f in FRAMES]
    return pp.read_bytes(), pa.read_bytes(), frames


def _frame_ends(data: bytes):
    """Byte offset just past the last row of each frame (its line end included)."""
    lines = data.splitlines(keepends=True)
    ends, pos = {}, 0
    for ln in lines:
        pos += len(ln)
        ends[int(ln.split(b",", 1)[0])] = pos
    return [ends[f] for f in FRAMES]


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
@given(which=st.sampled_from(["particles", "adjacency", "both"]), at=st.floats(0, 1))
@example(which="adjacency", at=0.5)
@example(which="particles", at=1.0)
def test_cut_at_any_byte_gives_the_complete_frames_and_damage(full_series, tmp_path_factory, which, at):
    p_data, a_data, frames = full_series
    files = {"particles": p_data, "adjacency": a_data}
    cuts = {k: (int(at * len(v)) if which in (k, "both") else len(v)) for k, v in files.items()}
    tmp = tmp_path_factory.mktemp("cut")
    pp, pa = tmp / "c.txt", tmp / "a.txt"
    pp.write_bytes(p_data[:cuts["particles"]])
    pa.write_bytes(a_data[:cuts["adjacency"]])
    # a frame is complete when its rows, line ends included, are all before the cut in both files
    complete = [k for k, (pe, ae) in enumerate(zip(_frame_ends(p_data), _frame_ends(a_data)))
                if pe <= cuts["particles"] and ae <= cuts["adjacency"]]
    assert complete == list(range(len(complete)))
    try:
        got, damage = _iter(pp, pa, on_damage="skip")
    except FormatError as exc:  # no frame to read, or a table cut at a line end: it lacks the other's frames
        assert exc.path in (str(pp), str(pa))
        return
    indices = [fr.index for fr in got]
    assert indices[:len(complete)] == complete
    for fr in got:
        assert fr.timestep == FRAMES[fr.index]
    for fr in got[:len(complete)]:
        _same_network(fr.network, frames[fr.index], same_file=False)
    reported = [m.split(": frame ")[1].split(" is damaged")[0].split(" (timestep ") for m in damage]
    reported, steps = [int(k) for k, _ in reported], [t.rstrip(")") for _, t in reported]
    # a particle table cut inside its first row may read as the headerless layout x, y, r, edge: timestep 0
    assert all(t in (str(FRAMES[k]), "unreadable", "0") for k, t in zip(reported, steps) if k < len(FRAMES))
    assert not set(reported) & set(indices)  # a frame is read or damaged, not both
    assert sorted(indices + reported) == list(range(len(indices) + len(reported)))
    if which != "both":
        assert len(indices) + len(reported) == len(FRAMES)
        data = files[which][:cuts[which]]
        if data[-1:] != b"\n" and complete != list(range(len(FRAMES))):
            assert reported[0] == len(complete)  # the frame cut short is damaged
        elif which == "adjacency":  # cut at a line end: the frames after it have no contacts
            assert all(fr.network.n_contacts == 0 for fr in got if fr.index > len(complete))
    if damage:
        with pytest.raises(FormatError, match=f"frame {reported[0]} "):
            list(io.iter_frames(pp, pa))


def test_a_stop_after_frames_without_contacts_that_were_then_found(tmp_path):
    pp, pa = _series(tmp_path, frames=(1, 2, 3, 4), without_contacts=(1, 4))
    for stop in (1, 2, 3, 4, 5):  # frame 1 has no contacts while the list waits at frame 2, which comes
        assert [loc.index for loc in io.index_frames(pp, pa, frames=f":{stop}")] == list(range(min(stop, 4)))
