"""GSD trajectories: write_gsd(append=True) frame by frame, read back by iter_frames / index_frames / read_frame.

Each frame must equal ``read_gsd(path, frame=k)`` and the packing written, bit for bit; a frame whose chunks
were cut off or garbled is damaged on its own (the frames before it read as written); a file whose header or
chunk index is damaged is a FormatError as a whole.
"""
import os
import struct
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

pytest.importorskip("gsd")
import gsd.fl  # noqa: E402
import gsd.hoomd  # noqa: E402

import granograph as gg  # noqa: E402
from granograph import io  # noqa: E402
from granograph.errors import DamagedFrameWarning, FormatError, PrecisionWarning, ValidationError  # noqa: E402
from granograph.io import gsd as ggsd  # noqa: E402
from conftest import traced_peak  # noqa: E402

N_GRAINS = 24
FUZZ_EXAMPLES = max(int(os.environ.get("GRANOGRAPH_FUZZ_EXAMPLES", "2000")) // 20, 20)
FUZZ = settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
ENTRY = np.dtype([("frame", "<u8"), ("N", "<u8"), ("location", "<i8"), ("M", "<u4"), ("id", "<u2"),
                  ("type", "u1"), ("flags", "u1")])
TYPE_BYTES = (0, 1, 2, 4, 8, 1, 2, 4, 8, 4, 8, 1)
#: the chunks a granograph frame is read from (the others, e.g. particles/types, are not read)
READ = ("particles/N", "particles/position", "particles/diameter", "particles/typeid", "configuration/box",
        "configuration/step")


def _packing(k, n=N_GRAINS):
    """Frame k of a small 'run'. Every 5th frame from 2 on is frame 0 again (HOOMD then writes only its logs and
    step, the rest is frame 0's), 1 has more grains, 3 an open box, 4 a single species."""
    if k % 5 == 2:
        return _packing(0, n)
    n = n + 3 if k % 5 == 1 else n
    rng = np.random.default_rng(k)
    side = int(np.ceil(np.sqrt(n)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n] + 0.5
    pos = grid + rng.uniform(-0.05, 0.05, (n, 2))
    radii = np.where(np.arange(n) % 2 == 0, 0.52, 0.55)
    box = gg.Box(float(side), float(side), k % 5 != 3, (0.0, 0.0))
    species = np.zeros(n, int) if k % 5 == 4 else np.arange(n) % 2
    return gg.Packing(pos, radii, box, species, {"potential": "linear-spring", "frame": k})


def _write_run(path, n_frames, steps=None, n=N_GRAINS):
    steps = [100 * k for k in range(n_frames)] if steps is None else steps
    for k in range(n_frames):
        ggsd.write_gsd(_packing(k, n), path, append=True, step=steps[k])
    return [_packing(k, n) for k in range(n_frames)]


def _same(a, b):
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.radii.tobytes() == b.radii.tobytes()
    assert a.species.tobytes() == b.species.tobytes()
    assert (a.box.lx, a.box.ly, a.box.periodic, tuple(a.box.origin)) == \
        (b.box.lx, b.box.ly, b.box.periodic, tuple(b.box.origin))
    assert dict(a.metadata) == dict(b.metadata)


def _layout(raw):
    """The file's structure, parsed here independently of the reader under test.

    Returns ``(end of header + index + name list, (index start, end), (name list start, end), chunks)`` with
    ``chunks`` a list of ``(frame, name, first byte, end byte)``.
    """
    index_at, n_index, names_at, n_names = struct.unpack_from("<4Q", raw, 8)
    names = raw[names_at:names_at + 64 * n_names].split(b"\0\0", 1)[0].decode().split("\0")
    index = np.frombuffer(raw, ENTRY, n_index, index_at)
    chunks = [(int(e["frame"]), names[e["id"]], int(e["location"]),
               int(e["location"] + e["N"] * e["M"] * TYPE_BYTES[e["type"]])) for e in index if e["location"]]
    index_span, names_span = (index_at, index_at + 32 * n_index), (names_at, names_at + 64 * n_names)
    return max(index_span[1], names_span[1]), index_span, names_span, chunks


def _used_by(chunks, frame, name):
    """The frames that read chunk ``name`` of ``frame``: that frame, and for frame 0 the frames without their own."""
    if name not in READ and not name.startswith("log/granograph/"):
        return set()
    if frame != 0:
        return {frame}
    frames = {f for f, _, _, _ in chunks}
    have = {f for f, nm, _, _ in chunks if nm == name}
    return {0} | (frames - have)


def _collect(path, **kw):
    """``(frames, damage warnings)`` of ``iter_frames(path, on_damage="skip")``."""
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        got = list(io.iter_frames(path, on_damage="skip", **kw))
    others = [w for w in record if not issubclass(w.category, (DamagedFrameWarning, PrecisionWarning))]
    assert not others, [str(w.message) for w in others]
    return got, [str(w.message) for w in record if issubclass(w.category, DamagedFrameWarning)]


@pytest.fixture(scope="module", params=[3, 20], ids=["index-first", "index-moved"])
def run(request, tmp_path_factory):
    """A run written by write_gsd(append=True): 3 frames (the first index, before the data, holds them all) or
    20 (gsd moved its index after the data of the first frames: frames are written after it)."""
    p = tmp_path_factory.mktemp("run") / "run.gsd"
    packings = _write_run(p, request.param)
    raw = p.read_bytes()
    layout = _layout(raw)
    if request.param == 20:
        index_span, chunks = layout[1], layout[3]
        assert index_span[0] > chunks[0][2] and max(c[3] for c in chunks) > index_span[1]
    return (p, raw, packings) + layout


# ---- round trip ------------------------------------------------------------------------------------------

def test_each_frame_equals_read_gsd_and_the_packing_written(tmp_path):
    p = tmp_path / "run.gsd"
    packings = _write_run(p, 8)
    frames = list(io.iter_frames(p))
    assert [(fr.index, fr.timestep) for fr in frames] == [(k, 100 * k) for k in range(8)]
    for fr, pk in zip(frames, packings):
        _same(fr.packing, io.read_gsd(p, frame=fr.index))
        _same(fr.packing, pk)
        assert fr.network is None
        loc = fr.locator
        assert (loc.format, loc.path, loc.contacts, loc.index, loc.timestep, loc.where, loc.damage) == \
            ("gsd", str(p), None, fr.index, fr.timestep, (), "")
        again = io.read_frame(loc)
        _same(again.packing, pk)
        assert again.timestep == fr.timestep


def test_append_creates_and_a_plain_write_still_makes_one_frame(tmp_path):
    p = tmp_path / "new.gsd"
    ggsd.write_gsd(_packing(0), p, append=True)
    ggsd.write_gsd(_packing(1), p, append=True, step=7)
    with gsd.hoomd.open(p, mode="r") as traj:
        assert len(traj) == 2 and traj[1].configuration.step == 7
    ggsd.write_gsd(_packing(3), p)
    frames = list(io.iter_frames(p))
    assert [(fr.index, fr.timestep) for fr in frames] == [(0, 0)]
    _same(frames[0].packing, _packing(3))


def test_the_chunk_reader_agrees_with_gsd_fl_on_every_chunk(tmp_path):
    p = tmp_path / "any.gsd"
    with gsd.fl.open(p, mode="w", application="test", schema="hoomd", schema_version=[1, 4]) as fl:
        for k in range(3):
            fl.write_chunk("a/u8", np.arange(5, dtype=np.uint8) + k)
            fl.write_chunk("a/i16x3", np.arange(12, dtype=np.int16).reshape(4, 3) - k)
            fl.write_chunk("a/f64x2", np.full((3, 2), 0.1 * k))
            if k != 1:
                fl.write_chunk("a/only_some", np.array([k], np.uint64))
            fl.write_chunk("a/text", "frame %d" % k)
            fl.end_frame()
    with gsd.fl.open(p, mode="r") as ref, ggsd._GSDFile(p) as mine:
        assert mine.nframes == ref.nframes == 3
        names = ref.find_matching_chunk_names("")
        assert sorted(mine.names) == sorted(names)
        for k in range(3):
            for name in names:
                got = mine.read(k, name)
                assert (got is not None) == ref.chunk_exists(frame=k, name=name)
                if got is not None:
                    want = ref.read_chunk(frame=k, name=name)
                    if isinstance(want, str):
                        assert got == want
                    else:
                        assert (got.dtype, got.shape, got.tobytes()) == (want.dtype, want.shape, want.tobytes())


# ---- timesteps -------------------------------------------------------------------------------------------

def test_timestep_is_configuration_step_with_hoomds_defaults(tmp_path):
    """HOOMD writes a step only where it differs from frame 0's: a frame without one has frame 0's, and a file
    without any has step 0. A frame without any chunk is frame 0 again (HOOMD's reader makes it so)."""
    p = tmp_path / "h.gsd"
    pos = np.random.default_rng(3).uniform(-3, 3, (10, 2))
    with gsd.hoomd.open(p, mode="w") as traj:
        for k, (step, shift) in enumerate([(500, 0.0), (500, 0.0), (500, 0.1), (700, 0.2)]):
            fr = gsd.hoomd.Frame()
            fr.particles.N = 10
            fr.particles.position = np.c_[pos + shift, np.zeros(10)].astype(np.float32)
            fr.particles.diameter = np.full(10, 0.5, np.float32)
            fr.configuration.box = [8.0, 8.0, 0.0, 0.0, 0.0, 0.0]
            fr.configuration.step = step
            traj.append(fr)
    with gsd.fl.open(p, mode="r") as fl:  # frame 1 repeats frame 0: HOOMD wrote no chunk at all for it
        assert not any(fl.chunk_exists(frame=1, name=n) for n in fl.find_matching_chunk_names(""))
    with pytest.warns(PrecisionWarning):
        frames = list(io.iter_frames(p))
    assert [fr.timestep for fr in frames] == [500, 500, 500, 700]
    with gsd.hoomd.open(p, mode="r") as traj:
        for fr in frames:
            np.testing.assert_array_equal(fr.packing.positions, traj[fr.index].particles.position[:, :2])
    with pytest.warns(PrecisionWarning):
        _same(frames[1].packing, io.read_gsd(p, frame=1))

    q = tmp_path / "nostep.gsd"
    _write_run(q, 3, steps=[None, None, None])
    assert [loc.timestep for loc in io.index_frames(q)] == [0, 0, 0]


# ---- selection -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("frames, want", [("1::2", [1, 3, 5, 7]), (slice(2, 5), [2, 3, 4]), ("6:", [6, 7]),
                                          (None, list(range(8))), ("8:", [])])
def test_selection_by_slice(tmp_path, frames, want):
    p = tmp_path / "run.gsd"
    packings = _write_run(p, 8)
    got = list(io.iter_frames(p, frames=frames))
    assert [fr.index for fr in got] == want == [loc.index for loc in io.index_frames(p, frames=frames)]
    for fr in got:
        _same(fr.packing, packings[fr.index])


def test_selection_by_timestep_range_and_slice(tmp_path):
    p = tmp_path / "run.gsd"
    _write_run(p, 10, steps=[0, 50, 100, 150, 200, 250, 300, 350, 400, 450])
    assert [fr.timestep for fr in io.iter_frames(p, timesteps=(100, 300))] == [100, 150, 200, 250, 300]
    assert [fr.timestep for fr in io.iter_frames(p, timesteps="350:")] == [350, 400, 450]
    both = list(io.iter_frames(p, frames="1::2", timesteps=(100, 400), on_damage="skip"))
    assert [(fr.index, fr.timestep) for fr in both] == [(3, 150), (5, 250), (7, 350)]


def test_potential_option_and_no_contacts(tmp_path):
    p = tmp_path / "run.gsd"
    _write_run(p, 3)
    frames = list(io.iter_frames(p, potential="soft-sphere"))
    assert all(fr.packing.metadata["potential"] == "soft-sphere" for fr in frames)
    _same(frames[2].packing, io.read_gsd(p, frame=2, potential="soft-sphere"))
    with pytest.raises(ValidationError, match="no contacts"):
        io.index_frames(p, tmp_path / "forces.txt")
    with pytest.raises(ValidationError, match="mu"):
        io.index_frames(p, mu=0.5)
    with pytest.raises(ValidationError):
        io.index_frames(p, potential="no-such-potential")


# ---- what is read ----------------------------------------------------------------------------------------

def test_indexing_reads_only_steps_and_a_frame_only_its_chunks(tmp_path, monkeypatch):
    p = tmp_path / "run.gsd"
    _write_run(p, 30, n=100)
    reads, read_bytes = [], [0]
    chunk_read, raw_read = ggsd._GSDFile.read, ggsd._GSDFile._read

    def read(self, frame, name):
        reads.append((frame, name))
        return chunk_read(self, frame, name)

    def raw(self, at, n):
        data = raw_read(self, at, n)
        read_bytes[0] += len(data)
        return data

    monkeypatch.setattr(ggsd._GSDFile, "read", read)
    monkeypatch.setattr(ggsd._GSDFile, "_read", raw)
    locators = io.index_frames(p)
    assert {name for _, name in reads} == {"configuration/step"}
    reads.clear()
    read_bytes[0] = 0
    io.read_frame(locators[23])
    assert {frame for frame, _ in reads} <= {0, 23}
    # header, name list and a binary search of the index: a few KiB, not the index or the file
    assert read_bytes[0] < 8192 and 10 * 8192 < os.path.getsize(p)


def test_memory_stays_that_of_one_frame(tmp_path):
    one, many = tmp_path / "one.gsd", tmp_path / "many.gsd"
    ggsd.write_gsd(_packing(0, 400), one)
    for k in range(40):
        ggsd.write_gsd(_packing(k % 2, 400), many, append=True, step=k)

    io.read_gsd(one)  # imports and caches outside the measurement
    list(io.iter_frames(one))
    single = traced_peak(lambda: io.read_gsd(one))
    count = [0]

    def stream():
        for _ in io.iter_frames(many):
            count[0] += 1

    streamed = traced_peak(stream)
    assert count[0] == 40
    assert streamed < 2 * single, (streamed, single)


# ---- damage ----------------------------------------------------------------------------------------------

def _entry_offset(raw, frame, name):
    """Byte offset of the index entry of chunk ``name`` of ``frame``."""
    index_at, n_index, names_at, n_names = struct.unpack_from("<4Q", raw, 8)
    names = raw[names_at:names_at + 64 * n_names].split(b"\0\0", 1)[0].decode().split("\0")
    index = np.frombuffer(raw, ENTRY, n_index, index_at)
    k = np.flatnonzero((index["frame"] == frame) & (index["id"] == names.index(name)) & (index["location"] != 0))
    return index_at + 32 * int(k[0])


def _damage_frame_2(raw, how):
    raw = bytearray(raw)
    if how == "outside":  # its positions claim more rows than the file holds: found when indexing
        at = _entry_offset(raw, 2, "log/granograph/positions")
        raw[at + 8:at + 16] = (10**9).to_bytes(8, "little")
    else:  # a NaN in its float32 positions: found when the frame is read
        at = _entry_offset(raw, 2, "particles/position")
        location = struct.unpack_from("<q", raw, at + 16)[0]
        raw[location:location + 4] = np.float32(np.nan).tobytes()
    return bytes(raw)


@pytest.mark.parametrize("how", ["outside", "nan"])
def test_damaged_middle_frame_stop_and_skip(tmp_path, how):
    p = tmp_path / "run.gsd"
    packings = [_packing(k) for k in (0, 1, 6, 3, 4)]  # frame 2 carries its own particle chunks
    for k, pk in enumerate(packings):
        ggsd.write_gsd(pk, p, append=True, step=100 * k)
    p.write_bytes(_damage_frame_2(p.read_bytes(), how))
    locators = io.index_frames(p)
    assert [bool(loc.damage) for loc in locators] == [False, False, how == "outside", False, False]
    seen = []
    with pytest.raises(FormatError, match=r"frame 2 \(timestep 200\) is damaged") as e:
        for fr in io.iter_frames(p):
            seen.append(fr.index)
    assert seen == [0, 1] and e.value.path == str(p)
    frames, damage = _collect(p)
    assert [fr.index for fr in frames] == [0, 1, 3, 4]
    assert len(damage) == 1 and "frame 2 (timestep 200)" in damage[0]
    for fr in frames:
        _same(fr.packing, packings[fr.index])
        _same(fr.packing, io.read_gsd(p, frame=fr.index))
    with pytest.raises(FormatError, match="frame 2"):
        io.read_gsd(p, frame=2)
    with pytest.raises(FormatError, match=r"frame 2 \(timestep 200\) is damaged"):
        io.read_frame(locators[2])


def test_append_refuses_a_file_cut_short(tmp_path):
    p = tmp_path / "run.gsd"
    _write_run(p, 4)
    p.write_bytes(p.read_bytes()[:-1])
    with pytest.raises(FormatError, match="cannot append to a damaged GSD file: frame 3") as e:
        ggsd.write_gsd(_packing(0), p, append=True, step=400)
    assert e.value.path == str(p)
    assert [loc.index for loc in io.index_frames(p) if loc.damage] == [3]


@pytest.mark.parametrize("edit, match", [
    (lambda raw: b"\0" * 8 + raw[8:], "not a GSD file"),
    (lambda raw: raw[:8] + (len(raw) + 1).to_bytes(8, "little") + raw[16:], "chunk index lies outside"),
    (lambda raw: raw[:24] + (len(raw)).to_bytes(8, "little") + raw[32:], "name list lies outside"),
    (lambda raw: raw[:44] + (3 << 16).to_bytes(4, "little") + raw[48:], "version 3.0"),
    (lambda raw: raw[:100], "not a GSD file"),
])
def test_a_damaged_header_is_an_error_of_the_whole_file_at_the_call(tmp_path, edit, match):
    p = tmp_path / "run.gsd"
    _write_run(p, 3)
    p.write_bytes(edit(p.read_bytes()))
    for call in (lambda p: io.index_frames(p, format="gsd"), lambda p: io.iter_frames(p, format="gsd"),
                 io.read_gsd, ggsd.check_layout):
        with pytest.raises(FormatError, match=match) as e:
            call(p)
        assert e.value.path == str(p)


def test_an_index_out_of_order_is_an_error_of_the_whole_file(tmp_path):
    p = tmp_path / "run.gsd"
    _write_run(p, 4)
    raw = bytearray(p.read_bytes())
    at = _entry_offset(raw, 2, "configuration/step")
    raw[at:at + 8] = (0).to_bytes(8, "little")  # frame 2's step now claims frame 0, after frame 1's entries
    p.write_bytes(bytes(raw))
    with pytest.raises(FormatError, match="out of order"):
        io.index_frames(p)
    with pytest.raises(FormatError, match="out of order"):
        io.read_gsd(p, frame=0)


def test_a_file_that_changed_since_it_was_indexed(tmp_path):
    p = tmp_path / "run.gsd"
    _write_run(p, 4)
    locators = io.index_frames(p)
    p.unlink()
    _write_run(p, 4, steps=[0, 10, 20, 30])
    with pytest.raises(FormatError, match="indexed at 200"):
        io.read_frame(locators[2])
    p.unlink()
    _write_run(p, 2)
    with pytest.raises(FormatError, match="not in the file any more"):
        io.read_frame(locators[3])


def test_write_gsd_step_must_be_a_whole_number(tmp_path):
    for bad, error in ((-1, ValidationError), (1.5, ValidationError), (True, ValidationError)):
        with pytest.raises(error, match="step"):
            ggsd.write_gsd(_packing(0), tmp_path / "a.gsd", append=True, step=bad)
    (tmp_path / "b.gsd").write_text("not a gsd file\n")
    with pytest.raises(FormatError, match="not a GSD file"):
        ggsd.write_gsd(_packing(0), tmp_path / "b.gsd", append=True)


# ---- fuzz: any prefix, garbled bytes ---------------------------------------------------------------------

@FUZZ
@given(cut=st.integers(0, 10**9))
@example(cut=0)
@example(cut=255)
@example(cut=10**9 - 1)  # one byte short
def test_any_prefix_loses_only_the_frames_it_cuts(run, tmp_path_factory, cut):
    p0, raw, packings, structure_end, index_span, names_span, chunks = run
    cut = len(raw) - 1 if cut == 10**9 - 1 else cut % (len(raw) + 1)
    p = tmp_path_factory.mktemp("cut") / "cut.gsd"
    p.write_bytes(raw[:cut])
    if cut < structure_end:  # the header, index or name list is cut: the whole file
        with pytest.raises(FormatError) as e:
            io.index_frames(p)
        assert e.value.path == str(p)
        with pytest.raises(FormatError):
            io.read_gsd(p, frame=0)
        return
    damaged = sorted({f for f, _, _, end in chunks if end > cut})
    locators = io.index_frames(p)
    assert [loc.index for loc in locators] == list(range(len(packings)))
    assert [loc.index for loc in locators if loc.damage] == damaged
    frames, damage = _collect(p)
    assert [fr.index for fr in frames] == [k for k in range(len(packings)) if k not in damaged]
    assert len(damage) == len(damaged)
    for fr in frames:
        _same(fr.packing, packings[fr.index])
        assert fr.timestep == 100 * fr.index
    if damaged:
        assert damaged == list(range(damaged[0], len(packings)))  # cut short: a tail of frames
        assert f"frame {damaged[0]} " in damage[0]
        with pytest.raises(FormatError, match=f"frame {damaged[0]}"):
            io.read_gsd(p, frame=damaged[0])


@FUZZ
@given(edits=st.lists(st.tuples(st.integers(0, 10**9), st.integers(1, 255)), min_size=1, max_size=2))
def test_garbled_bytes_damage_only_the_frames_that_read_them(run, tmp_path_factory, edits):
    p0, raw, packings, structure_end, index_span, names_span, chunks = run
    data = bytearray(raw)
    affected, structure = set(), False
    for at, xor in edits:
        at %= len(raw)
        data[at] ^= xor
        hits = [(f, name) for f, name, lo, hi in chunks if lo <= at < hi]
        for f, name in hits:
            affected |= _used_by(chunks, f, name)
        # the header's pointers, the index and the name list in use: anything may follow, but no traceback
        structure |= at < 48 or index_span[0] <= at < index_span[1] or names_span[0] <= at < names_span[1]
    p = tmp_path_factory.mktemp("garbled") / "g.gsd"
    p.write_bytes(bytes(data))
    try:
        locators = io.index_frames(p)
    except FormatError as exc:
        assert structure and exc.path == str(p)
        return
    frames, _ = _collect(p)
    for loc in locators:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", PrecisionWarning)
                io.read_frame(loc)
        except FormatError as exc:
            assert exc.path == str(p) and f"frame {loc.index} " in str(exc)
    if structure:
        return
    assert [loc.index for loc in locators] == list(range(len(packings)))
    got = {fr.index: fr for fr in frames}
    for k in set(range(len(packings))) - affected:
        assert k in got, k
        _same(got[k].packing, packings[k])
        assert got[k].timestep == 100 * k
