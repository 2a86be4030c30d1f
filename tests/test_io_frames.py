"""iter_lammps_frames: every frame of a LAMMPS dump (with its dump local) streamed, equal to the one-frame readers.

The runs are written by granograph's own dump writer (one frame at a time, appended) and, for the dump local
and for damaged files, by hand.
"""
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

N_GRAINS = 24
FUZZ_EXAMPLES = int(os.environ.get("GRANOGRAPH_FUZZ_EXAMPLES", "2000")) // 10


def _packing(k, n=N_GRAINS):
    """Frame k of a small soft-disk 'run': a jiggled square lattice with overlaps in a periodic box."""
    rng = np.random.default_rng(k)
    side = int(np.ceil(np.sqrt(n)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n] + 0.5
    pos = grid * 1.0 + rng.uniform(-0.05, 0.05, (n, 2))
    radii = np.where(np.arange(n) % 2 == 0, 0.52, 0.55)
    return gg.Packing(pos, radii, gg.Box(float(side), float(side)), np.arange(n) % 2, {"potential": "linear-spring"})


def _dump_text(tmp_path, k, ts):
    p = tmp_path / f"one_{k}.dump"
    io.write_lammps_dump(_packing(k), p, timestep=ts)
    text = p.read_text()
    p.unlink()
    return text


def _local_text(k, ts):
    net = gg.contacts(_packing(k))
    rows = []
    for c, ((i, j), f) in enumerate(zip(net.edges, net.forces)):
        r, d = net.distances[c], net.overlaps[c]
        rows.append(" ".join([str(c + 1), str(i + 1), str(j + 1)] +
                             [repr(float(v)) for v in (r, 0.5 * d * d, d, -f[0], -f[1])]))
    lx = net.packing.box.lx
    return (f"ITEM: TIMESTEP\n{ts}\nITEM: NUMBER OF ENTRIES\n{len(rows)}\nITEM: BOX BOUNDS pp pp pp\n"
            f"0 {lx!r}\n0 {lx!r}\n-0.5 0.5\nITEM: ENTRIES index patom1 patom2 dist eng force fx fy\n"
            + "\n".join(rows) + "\n")


def _run(tmp_path, n_frames=6, timesteps=None, name="run"):
    """A dump and its dump local with ``n_frames`` frames at timesteps 0, 100, 200, ..."""
    timesteps = [100 * k for k in range(n_frames)] if timesteps is None else timesteps
    dump, local = tmp_path / f"{name}.dump", tmp_path / f"{name}.local"
    dump.write_text("".join(_dump_text(tmp_path, k, ts) for k, ts in enumerate(timesteps)))
    local.write_text("".join(_local_text(k, ts) for k, ts in enumerate(timesteps)))
    return dump, local


def _same_packing(a, b):
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.radii.tobytes() == b.radii.tobytes()
    assert a.species.tobytes() == b.species.tobytes()
    assert (a.box.lx, a.box.ly, a.box.periodic, tuple(a.box.origin)) == \
        (b.box.lx, b.box.ly, b.box.periodic, tuple(b.box.origin))
    ma, mb = dict(a.metadata), dict(b.metadata)
    sa, sb = dict(ma.pop("source")), dict(mb.pop("source"))
    assert sa.pop("n_frames") is None and sb.pop("n_frames") > 0
    assert sa == sb and ma == mb


def _same_network(a, b):
    _same_packing(a.packing, b.packing)
    for name in ("edges", "forces", "shifts"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert a.mu == b.mu and dict(a.metadata) == dict(b.metadata)


# ---- equal to the one-frame readers ----------------------------------------------------------------------

def test_frames_equal_the_one_frame_reader_bit_for_bit(tmp_path):
    dump, local = _run(tmp_path)
    got = list(io.iter_lammps_frames(dump, potential="linear-spring"))
    assert [(fr.index, fr.timestep) for fr in got] == [(k, 100 * k) for k in range(6)]
    for fr in got:
        assert fr.network is None
        _same_packing(fr.packing, io.read_lammps_dump(dump, frame=fr.index, potential="linear-spring"))
        assert fr.packing.metadata["source"]["frame"] == fr.index


def test_paired_frames_equal_read_with_contacts(tmp_path):
    dump, local = _run(tmp_path)
    got = list(io.iter_lammps_frames(dump, local, potential="linear-spring", mu=0.0))
    assert len(got) == 6
    for fr in got:
        want = io.read(dump, contacts=local, frame=fr.index, potential="linear-spring", mu=0.0)
        _same_network(fr.network, want)
        assert fr.network.n_contacts > 0


def test_frame_is_a_frozen_value(tmp_path):
    dump, _ = _run(tmp_path, 1)
    fr = next(io.iter_lammps_frames(dump))
    assert isinstance(fr, io.Frame)
    with pytest.raises(AttributeError):
        fr.index = 3


def test_units_and_time_items_and_blank_lines_between_frames(tmp_path):
    dump, _ = _run(tmp_path, 3)
    parts = dump.read_text().split("ITEM: TIMESTEP")
    dump.write_text("\n".join(f"ITEM: UNITS\nlj\nITEM: TIME\n{0.5 * k}\n" + "ITEM: TIMESTEP" + p
                              for k, p in enumerate(parts[1:])))
    got = list(io.iter_lammps_frames(dump))
    assert len(got) == 3
    for fr in got:
        _same_packing(fr.packing, io.read_lammps_dump(dump, frame=fr.index))
        assert fr.packing.metadata["source"]["time"] == 0.5 * fr.index


def test_empty_file_yields_nothing(tmp_path):
    p = tmp_path / "empty.dump"
    p.write_text("")
    assert list(io.iter_lammps_frames(p)) == []


def test_missing_file_is_a_format_error(tmp_path):
    with pytest.raises(FormatError, match="no such file"):
        io.iter_lammps_frames(tmp_path / "nope.dump")


# ---- selection ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("frames, want", [
    ("2::2", [2, 4, 6, 8]), (slice(1, 4), [1, 2, 3]), (":3", [0, 1, 2]), ("3:4", [3]), ("::3", [0, 3, 6, 9]),
    (slice(None), list(range(10))), ("8:100", [8, 9]), ("20:", []),
])
def test_selection_by_slice(tmp_path, frames, want):
    dump, local = _run(tmp_path, 10)
    assert [fr.index for fr in io.iter_lammps_frames(dump, frames=frames)] == want
    assert [fr.index for fr in io.iter_lammps_frames(dump, local, frames=frames)] == want


def test_selection_by_timestep_range(tmp_path):
    dump, _ = _run(tmp_path, 10)
    assert [fr.timestep for fr in io.iter_lammps_frames(dump, timesteps=(250, 600))] == [300, 400, 500, 600]
    assert [fr.timestep for fr in io.iter_lammps_frames(dump, timesteps=(None, 100))] == [0, 100]
    assert [fr.timestep for fr in io.iter_lammps_frames(dump, timesteps=(800, None))] == [800, 900]
    assert [fr.index for fr in io.iter_lammps_frames(dump, frames="::2", timesteps=(200, 700))] == [2, 4, 6]


def test_iteration_stops_once_past_stop(tmp_path):
    # frames after the stop are never read: damage there is not seen
    dump, _ = _run(tmp_path, 4)
    dump.write_text(dump.read_text() + "ITEM: TIMESTEP\n400\nITEM: NUMBER OF ATOMS\n9\nITEM: BOX")
    assert [fr.index for fr in io.iter_lammps_frames(dump, frames=":4")] == [0, 1, 2, 3]
    with pytest.raises(FormatError, match="frame 4"):
        list(io.iter_lammps_frames(dump))


@pytest.mark.parametrize("frames", ["-3:", ":-1", "::-1", "::0", "1:2:3:4", "a:b", "5", 5, [1, 2]])
def test_bad_selections_are_refused_at_the_call(tmp_path, frames):
    dump, _ = _run(tmp_path, 2)
    with pytest.raises(ValidationError):
        io.iter_lammps_frames(dump, frames=frames)


@pytest.mark.parametrize("options", [{"timesteps": 5}, {"timesteps": (1.5, 2)}, {"on_damage": "ignore"},
                                     {"potential": "no-such"}, {"type_radius": "1:-1"}, {"mu": 0.5}])
def test_bad_options_are_refused_at_the_call(tmp_path, options):
    dump, _ = _run(tmp_path, 2)
    with pytest.raises(ValidationError):
        io.iter_lammps_frames(dump, **options)


def test_parse_frames():
    assert io.parse_frames("100::10") == slice(100, None, 10)
    assert io.parse_frames(":5") == slice(0, 5, 1)
    assert io.parse_frames(None) is None


# ---- pairing with the dump local ------------------------------------------------------------------------

def _mismatch(tmp_path, dump_steps, local_steps):
    dump, _ = _run(tmp_path, len(dump_steps), dump_steps, name="d")
    _, local = _run(tmp_path, len(local_steps), local_steps, name="l")
    with pytest.raises(FormatError) as info, warnings.catch_warnings():
        warnings.simplefilter("ignore", DamagedFrameWarning)  # a local one frame short warns before it fails
        list(io.iter_lammps_frames(dump, local, on_damage="skip"))
    return str(info.value)


@pytest.mark.parametrize("dump_steps, local_steps, words", [
    ([0, 100, 200], [0, 150, 200], ["frame 1 is at timestep 150", "timestep 100"]),   # another timestep
    ([0, 100, 200], [0, 200], ["timestep 200", "timestep 100"]),                       # one missing
    ([0, 100, 200], [0, 200, 100], ["timestep 200", "timestep 100"]),                  # another order
    ([0, 100, 200], [0], ["ends before timestep 200"]),                                # the local ends first
    ([0], [0, 100, 200], ["frame 1 at timestep 100 has no frame"]),                    # the local goes on
])
def test_pairing_mismatch_names_both_files_and_the_timestep(tmp_path, dump_steps, local_steps, words):
    msg = _mismatch(tmp_path, dump_steps, local_steps)
    assert "d.dump" in msg and "l.local" in msg
    for w in words:
        assert w in msg, (w, msg)


@pytest.mark.parametrize("dump_steps, local_steps, words", [
    ([0, 100, 200], [0, 100], ["frame 2 (timestep 200)", "l.local", "ends before timestep 200", "d.dump"]),
    ([0, 100], [0, 100, 200], ["frame 2 (timestep 200)", "l.local", "d.dump ends before"]),
])
def test_one_file_a_frame_ahead_at_the_end_is_damage(tmp_path, dump_steps, local_steps, words):
    # a run killed between the dump custom and the dump local writes of its last timestep
    dump, _ = _run(tmp_path, len(dump_steps), dump_steps, name="d")
    _, local = _run(tmp_path, len(local_steps), local_steps, name="l")
    with pytest.warns(DamagedFrameWarning) as record:
        got = [fr.index for fr in io.iter_lammps_frames(dump, local, on_damage="skip")]
    assert got == [0, 1] and len(record) == 1
    for w in words:
        assert w in str(record[0].message), (w, str(record[0].message))
    got = []
    with pytest.raises(FormatError, match=r"frame 2 \(timestep 200\)"):
        for fr in io.iter_lammps_frames(dump, local):
            got.append(fr.index)
    assert got == [0, 1]


def test_good_frames_before_a_mismatch_are_yielded(tmp_path):
    dump, _ = _run(tmp_path, 3, [0, 100, 200], name="d")
    _, local = _run(tmp_path, 3, [0, 100, 250], name="l")
    it = io.iter_lammps_frames(dump, local)
    assert [next(it).timestep, next(it).timestep] == [0, 100]
    with pytest.raises(FormatError, match="timestep 250"):
        next(it)


# ---- damaged files --------------------------------------------------------------------------------------

def _cut_lines(path, drop):
    """The file without its last ``drop`` lines (a run killed mid-frame, at a line end)."""
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:len(lines) - drop]))


def _garble_frame(dump, k, token="0.3x5"):
    """Replace a coordinate of the third atom row of frame k with ``token``."""
    frames = dump.read_text().split("ITEM: TIMESTEP")
    lines = frames[k + 1].split("\n")
    row = lines[11].split()
    row[2] = token
    lines[11] = " ".join(row)
    frames[k + 1] = "\n".join(lines)
    dump.write_text("ITEM: TIMESTEP".join(frames))


def test_truncated_last_frame_stop(tmp_path):
    dump, _ = _run(tmp_path, 5)
    _cut_lines(dump, N_GRAINS - 5)
    got = []
    with pytest.raises(FormatError) as info:
        for fr in io.iter_lammps_frames(dump):
            got.append(fr.index)
    assert got == [0, 1, 2, 3]
    msg = str(info.value)
    assert "frame 4 (timestep 400)" in msg and "run.dump:" in msg and "5 of the 24 rows" in msg


def test_truncated_last_frame_skip_warns(tmp_path):
    dump, _ = _run(tmp_path, 5)
    _cut_lines(dump, N_GRAINS - 5)
    with pytest.warns(DamagedFrameWarning, match=r"frame 4 \(timestep 400\)"):
        got = [fr.index for fr in io.iter_lammps_frames(dump, on_damage="skip")]
    assert got == [0, 1, 2, 3]


def test_last_line_without_its_line_end_is_damage(tmp_path):
    dump, _ = _run(tmp_path, 3)
    text = dump.read_text()
    dump.write_text(text[:-4])  # the last row's radius loses digits and its line end
    with pytest.raises(FormatError, match=r"frame 2 \(timestep 200\).*ends inside a line"):
        list(io.iter_lammps_frames(dump))


def test_garbled_middle_frame_stop_and_skip(tmp_path):
    dump, local = _run(tmp_path, 5)
    _garble_frame(dump, 2)
    with pytest.raises(FormatError) as info:
        list(io.iter_lammps_frames(dump))
    assert "frame 2 (timestep 200)" in str(info.value) and "'0.3x5'" in str(info.value)
    assert info.value.line == 2 * (9 + N_GRAINS) + 12
    with pytest.warns(DamagedFrameWarning, match=r"frame 2 \(timestep 200\)") as record:
        got = list(io.iter_lammps_frames(dump, local, on_damage="skip"))
    assert [fr.index for fr in got] == [0, 1, 3, 4] and len(record) == 1
    for fr in got:
        _same_network(fr.network, io.read(dump, contacts=local, frame=fr.index))
    # a frame that is not selected is not converted, so its garbled number is not seen
    assert [fr.index for fr in io.iter_lammps_frames(dump, frames="::3")] == [0, 3]


def test_frame_cut_short_by_the_next_frame(tmp_path):
    # a run killed mid-write and restarted with append: frame 2 has 5 of its rows, then frame 3 begins
    dump, _ = _run(tmp_path, 5)
    lines = dump.read_text().splitlines(keepends=True)
    per = 9 + N_GRAINS
    dump.write_text("".join(lines[:2 * per + 9 + 5] + lines[3 * per:]))
    with pytest.warns(DamagedFrameWarning, match=r"frame 2 \(timestep 200\).*5 of its 24 rows") as record:
        got = list(io.iter_lammps_frames(dump, on_damage="skip"))
    assert [(fr.index, fr.timestep) for fr in got] == [(0, 0), (1, 100), (3, 300), (4, 400)] and len(record) == 1
    assert got[-1].packing.positions.tobytes() == _packing(4).positions.tobytes()


def test_garbled_header_resyncs_at_the_next_frame(tmp_path):
    dump, _ = _run(tmp_path, 4)
    dump.write_text(dump.read_text().replace("ITEM: NUMBER OF ATOMS\n24\nITEM: BOX BOUNDS pp pp pp\n0.0 5.0",
                                             "ITEM: NUMBER OF ATOMS\n2#4\nITEM: BOX BOUNDS pp pp pp\n0.0 5.0", 1)
                    .replace("ITEM: TIMESTEP\n300", "ITEM: TIMESTEP\n3x0"))
    with pytest.warns(DamagedFrameWarning) as record:
        got = [(fr.index, fr.timestep) for fr in io.iter_lammps_frames(dump, on_damage="skip")]
    assert got == [(1, 100), (2, 200)]
    assert len(record) == 2
    assert "frame 0 (timestep 0)" in str(record[0].message)
    assert "frame 3 (timestep unreadable)" in str(record[1].message)


def test_damaged_local_frame(tmp_path):
    dump, local = _run(tmp_path, 4)
    _cut_lines(local, 3)
    got = []
    with pytest.raises(FormatError) as info:
        for fr in io.iter_lammps_frames(dump, local):
            got.append(fr.index)
    assert got == [0, 1, 2] and "frame 3 (timestep 300)" in str(info.value) and "run.local" in str(info.value)


def test_binary_tail_is_damage(tmp_path):
    # a crash can leave a block of NUL bytes where the last frame should be
    dump, _ = _run(tmp_path, 3)
    with open(dump, "ab") as fh:
        fh.write(b"ITEM: TIMESTEP\n300\nITEM: NUMBER OF ATOMS\n24\n" + b"\0" * 300)
    with pytest.warns(DamagedFrameWarning, match="frame 3 .*NUL"):
        assert [fr.index for fr in io.iter_lammps_frames(dump, on_damage="skip")] == [0, 1, 2]


# ---- bounded memory -------------------------------------------------------------------------------------

def test_memory_does_not_grow_with_the_number_of_frames(tmp_path):
    one = tmp_path / "one.dump"
    io.write_lammps_dump(_packing(0, 400), one, timestep=0)
    many = tmp_path / "many.dump"
    text = one.read_text()
    many.write_text("".join(text.replace("ITEM: TIMESTEP\n0\n", f"ITEM: TIMESTEP\n{k}\n", 1) for k in range(50)))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        io.read_lammps_dump(one)  # imports and caches outside the measurement
        list(io.iter_lammps_frames(one))
        single = traced_peak(lambda: io.read_lammps_dump(one))
        n = [0]

        def stream():
            for fr in io.iter_lammps_frames(many):
                n[0] += 1
        streamed = traced_peak(stream)
        whole = traced_peak(lambda: io.read_lammps_dump(many))
    assert n[0] == 50
    assert streamed < 3 * single, (streamed, single)
    assert whole > 5 * single  # the measurement sees a whole-file read


# ---- fuzz: any prefix of a valid file -------------------------------------------------------------------

@pytest.fixture(scope="module")
def valid_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    dump, local = _run(tmp, 4)
    return dump.read_bytes(), [io.read_lammps_dump(dump, frame=k) for k in range(4)], dump, local.read_bytes()


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
@given(cut=st.integers(0, 10**9))
# found by this test in CI: the local ends inside its last timestep line ("3" of "300"), which was read as
# timestep 3 and reported as a mismatch instead of the damage of frame 3
@example(cut=len(b"ITEM: TIMESTEP\n3"))
def test_a_local_killed_in_its_last_frame_loses_only_that_frame(valid_run, tmp_path_factory, cut):
    _, _, dump, data = valid_run
    last = data.rindex(b"ITEM: TIMESTEP")
    cut = last + cut % (len(data) - last + 1)
    p = tmp_path_factory.mktemp("prefix") / "cut.local"
    p.write_bytes(data[:cut])
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        got = list(io.iter_lammps_frames(dump, p, on_damage="skip"))
    damage = [str(w.message) for w in record if issubclass(w.category, DamagedFrameWarning)]
    whole = cut == len(data)
    assert [fr.index for fr in got] == list(range(4 if whole else 3))
    assert len(damage) == (0 if whole else 1) and all("frame 3 (timestep 300)" in m for m in damage)


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
@given(cut=st.integers(0, 10**9))
def test_any_prefix_yields_complete_frames_and_at_most_one_damage(valid_run, tmp_path_factory, cut):
    data, frames = valid_run[:2]
    cut %= len(data) + 1
    p = tmp_path_factory.mktemp("prefix") / "cut.dump"
    p.write_bytes(data[:cut])
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        got = list(io.iter_lammps_frames(p, on_damage="skip"))
    damage = [w for w in record if issubclass(w.category, DamagedFrameWarning)]
    starts = [k for k in range(len(data)) if data.startswith(b"ITEM: TIMESTEP", k)] + [len(data)]
    complete = sum(1 for end in starts[1:] if end <= cut)
    assert [fr.index for fr in got] == list(range(complete))
    for fr in got:
        want = frames[fr.index]
        assert fr.timestep == want.metadata["source"]["timestep"]
        assert fr.packing.positions.tobytes() == want.positions.tobytes()
        assert fr.packing.radii.tobytes() == want.radii.tobytes()
    assert len(damage) == (0 if cut in starts else 1)
    if damage:
        assert f"frame {complete} " in str(damage[0].message)
        with pytest.raises(FormatError, match=f"frame {complete} "):
            list(io.iter_lammps_frames(p))
    else:
        assert len(list(io.iter_lammps_frames(p))) == complete


def test_line_numbers_after_a_frame_cut_short(tmp_path):
    # the resync re-reads lines: a damage report after it still names the file's own line
    dump, _ = _run(tmp_path, 4)
    lines = dump.read_text().splitlines(keepends=True)
    per = 9 + N_GRAINS
    lines[3 * per + 9 + 2] = "1 1 0.3x5 1.0 0.5\n"   # a garbled row of frame 3, after the cut below
    text = "".join(lines[:per + 9 + 5] + lines[2 * per:])  # frame 1 keeps 5 of its rows
    dump.write_text(text)
    with pytest.warns(DamagedFrameWarning) as record:
        got = [fr.index for fr in io.iter_lammps_frames(dump, on_damage="skip")]
    assert got == [0, 2]
    where = [str(w.message).split(": frame")[0] for w in record]
    assert where[0].endswith(f":{per + 9 + 5 + 1}") and "5 of its 24 rows" in str(record[0].message)
    garbled = text.splitlines().index("1 1 0.3x5 1.0 0.5") + 1
    assert where[1].endswith(f":{garbled}") and "frame 3 (timestep 300)" in str(record[1].message)


def test_index_frames_and_read_frame_give_the_stream_s_frames(tmp_path):
    import pickle

    dump, local = _run(tmp_path, 6)
    stream = list(io.iter_frames(dump, local, frames="1::2"))
    locators = io.index_frames(dump, local, frames="1::2")
    assert [(loc.index, loc.timestep, loc.damage) for loc in locators] == [(1, 100, ""), (3, 300, ""), (5, 500, "")]
    for fr, loc in zip(stream, locators):
        assert fr.locator == loc and len(loc.where) == 4  # byte offsets and line numbers of both files
        again = io.read_frame(pickle.loads(pickle.dumps(loc)))  # a locator travels to another process
        assert (again.index, again.timestep) == (fr.index, fr.timestep)
        _same_network(again.network, io.read(dump, contacts=local, frame=fr.index))
    # without offsets (a locator made by hand), read_frame streams to the frame: the same frame
    bare = locators[1].__class__(**{**locators[1].__dict__, "where": ()})
    assert io.read_frame(bare).network.forces.tobytes() == stream[1].network.forces.tobytes()
    assert io.read_frame(bare).packing.positions.tobytes() == stream[1].packing.positions.tobytes()


def test_index_frames_lists_a_damaged_frame_with_its_reason(tmp_path):
    dump, local = _run(tmp_path, 4)
    text = dump.read_text()
    dump.write_text(text[: len(text) - 200])  # killed while writing frame 3
    locs = io.index_frames(dump, local)
    assert [bool(loc.damage) for loc in locs] == [False, False, False, True]
    assert "rows" in locs[3].damage and locs[3].timestep == 300
    with pytest.raises(FormatError, match=r"frame 3 \(timestep 300\) is damaged"):
        io.read_frame(locs[3])
    # the file changed since it was indexed: said, not read from the wrong place
    dump.write_text(text.replace("ITEM: TIMESTEP\n100\n", "ITEM: TIMESTEP\n100\n\n\n", 1))
    with pytest.raises(FormatError, match="changed since it was indexed"):
        io.read_frame(locs[2])
    with pytest.raises(ValidationError, match="holds one packing, not a trajectory"):
        io.index_frames(_npz(tmp_path))


def _npz(tmp_path):
    p = tmp_path / "one.npz"
    _packing(0).save(p)
    return p


def test_write_lammps_local_round_trips_the_forces(tmp_path):
    net = gg.contacts(_packing(3))
    dump, local = tmp_path / "a.dump", tmp_path / "a.local"
    for t in (0, 50):
        io.write_lammps_dump(net.packing, dump, timestep=t, append=t > 0)
        io.write_lammps_local(net, local, timestep=t, append=t > 0)
    for k in (0, 1):
        back = io.read(dump, contacts=local, frame=k)
        assert back.forces.tobytes() == net.forces.tobytes() and back.edges.tobytes() == net.edges.tobytes()
    assert [fr.timestep for fr in io.iter_frames(dump, local)] == [0, 50]
    with pytest.raises(ValidationError, match="needs a ContactNetwork"):
        io.write_lammps_local(net.packing, local)


def test_a_nan_force_of_a_pair_at_its_cutoff_reads_as_no_contact(tmp_path):
    # LAMMPS's harmonic/cut writes -nan for a pair exactly at its cutoff (0 / 0): no overlap, no force
    pk = gg.Packing([[1.0, 1.0], [1.875, 1.0], [2.875, 1.0]], [0.5] * 3, gg.Box(8.0, 8.0), None,
                    {"potential": "linear-spring"})
    dump, local = tmp_path / "c.dump", tmp_path / "c.local"
    io.write_lammps_dump(pk, dump)
    head = ("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n2\nITEM: BOX BOUNDS pp pp pp\n0.0 8.0\n0.0 8.0\n-0.5 0.5\n"
            "ITEM: ENTRIES index patom1 patom2 dist eng fx fy\n")
    local.write_text(head + "1 1 2 0.875 0.0078125 -0.125 -0.0\n2 2 3 1.0 0.0 -nan -nan\n")
    with pytest.warns(gg.PrecisionWarning, match="1 pair.*NaN force"):
        net = io.read(dump, contacts=local)
    assert net.edges.tolist() == [[0, 1]] and net.metadata["source"]["dropped_nan_rows"] == 1
    with pytest.warns(gg.PrecisionWarning):
        assert [len(fr.network.edges) for fr in io.iter_frames(dump, local)] == [1]
    # a NaN anywhere else is not LAMMPS's cutoff case: refused at its line
    local.write_text(head + "1 1 2 0.875 0.0078125 -nan -0.0\n2 2 3 1.0 0.0 0.0 0.0\n")
    with pytest.raises(FormatError, match="got NaN") as info:
        io.read(dump, contacts=local)
    assert info.value.line == 10
