"""PeGS (photoelastic) tables: force convention, pixel scale, walls, duplicate rows, frames; and a frictional,
open-boundary packing read end to end through voids, heights, stresses and clusters."""
import math
import warnings

import numpy as np
import pytest

import granograph as gg
from granograph import io


def _rot(e):
    return np.stack([-e[..., 1], e[..., 0]], axis=-1)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def balanced_patch(rng=0, tangential=0.15):
    """A hexagonal patch of 7 touching disks (pixels) held by 6 wall loads, frictional, exactly balanced.

    Target forces: unit compressive normal forces on the 12 contacts and on the 6 walls, plus random
    tangential parts; projected onto the null space of the force and torque balance equations.

    Returns positions (7, 2) px, radii (7,) px, edges (12, 2), f_ij (12, 2), wall grains (6,), wall points (6, 2)
    px, wall forces ON the grains (6, 2).
    """
    rng = np.random.default_rng(rng)
    r = 40.0
    ang = np.arange(6) * np.pi / 3
    pos = np.vstack([[500.0, 400.0], [500.0, 400.0] + 2 * r * np.c_[np.cos(ang), np.sin(ang)]])
    radii = np.full(7, r)
    edges = np.array([[0, k] for k in range(1, 7)] + [[k, k % 6 + 1] if k < 6 else [1, 6] for k in range(1, 7)])
    edges = np.sort(edges, axis=1)
    edges = edges[np.lexsort((edges[:, 1], edges[:, 0]))]  # the reader's order: by (i, j)
    b = pos[edges[:, 1]] - pos[edges[:, 0]]
    n = b / np.hypot(b[:, 0], b[:, 1])[:, None]
    cp = pos[edges[:, 0]] + r * n
    wg = np.arange(1, 7)
    out = (pos[wg] - pos[0]) / np.hypot(*(pos[wg] - pos[0]).T)[:, None]
    wp = pos[wg] + r * out
    m, k = edges.shape[0], wg.size
    target = np.concatenate([(n + tangential * rng.normal(size=(m, 1)) * _rot(n)).ravel(),
                             (-out + tangential * rng.normal(size=(k, 1)) * _rot(out)).ravel()])
    a = np.zeros((3 * 7, 2 * (m + k)))
    for c, (i, j) in enumerate(edges):
        for axis in range(2):
            a[2 * j + axis, 2 * c + axis] += 1.0
            a[2 * i + axis, 2 * c + axis] -= 1.0
        for g, sign in ((j, 1.0), (i, -1.0)):  # torque of +-f at the contact point
            arm = cp[c] - pos[g]
            a[14 + g, 2 * c] += -sign * arm[1]
            a[14 + g, 2 * c + 1] += sign * arm[0]
    for q, g in enumerate(wg):
        col = 2 * (m + q)
        a[2 * g, col] += 1.0
        a[2 * g + 1, col + 1] += 1.0
        arm = wp[q] - pos[g]
        a[14 + g, col] += -arm[1]
        a[14 + g, col + 1] += arm[0]
    x = target - np.linalg.pinv(a) @ (a @ target)
    assert np.abs(a @ x).max() < 1e-12
    f = x[: 2 * m].reshape(m, 2)
    fw = x[2 * m:].reshape(k, 2)
    assert np.all(np.einsum("ij,ij->i", f, n) > 0.3) and np.all(np.einsum("ij,ij->i", fw, -out) > 0.3)
    assert np.abs(np.einsum("ij,ij->i", f, _rot(n))).max() > 0.02  # really frictional
    return pos, radii, edges, f, wg, wp, fw


def pegs_tables(pos, radii, edges, f, wg, wp, fw, ids=None, beta=True, noise=0.0, rng=0):
    """PeGS particle table and adjacency list (both sides of every contact, one row per wall) as text."""
    rng = np.random.default_rng(rng)
    ids = np.arange(1, len(pos) + 1) if ids is None else np.asarray(ids)
    parts = "".join(f"{float(x)!r},{float(y)!r},{float(r)!r},0\n" for (x, y), r in zip(pos, radii))
    rows = []
    for c, (i, j) in enumerate(edges):
        b = pos[j] - pos[i]
        n = b / math.hypot(*b)
        for a_, e, on_a in ((i, n, -f[c]), (j, -n, f[c])):
            on_a = on_a * (1 + noise * rng.normal())
            fn, ft = -on_a @ e, on_a @ _rot(e)
            rows.append((ids[a_], ids[j if a_ == i else i], float(ft), float(fn), math.atan2(e[1], e[0])))
    for g, p, fv in zip(wg, wp, fw):
        e = (p - pos[g]) / math.hypot(*(p - pos[g]))
        rows.append((ids[g], -1, float(fv @ _rot(e)), float(-fv @ e), math.atan2(e[1], e[0])))
    if beta:
        adj = "".join(f"1,{a},{b},{ft!r},{fn!r},{be!r}\n" for a, b, ft, fn, be in rows)
    else:
        adj = "".join(f"1,{a},{b},{ft!r},{fn!r}\n" for a, b, ft, fn, _ in rows)
    return parts, adj


@pytest.fixture
def patch_files(tmp_path):
    patch = balanced_patch()
    parts, adj = pegs_tables(*patch)
    (tmp_path / "centers.txt").write_text(parts)
    (tmp_path / "adjacency.txt").write_text(adj)
    return patch, tmp_path / "centers.txt", tmp_path / "adjacency.txt"


SCALE = 2.5e-4  # metres per pixel


def test_read_converts_forces_walls_and_scale(patch_files):
    (pos, radii, edges, f, wg, wp, fw), centers, adj = patch_files
    net = io.read(centers, contacts=adj, format="pegs", scale=SCALE)
    assert isinstance(net, gg.ContactNetwork)
    assert not net.packing.box.periodic
    np.testing.assert_allclose(net.packing.positions, pos * SCALE, rtol=1e-15)
    np.testing.assert_allclose(net.packing.radii, radii * SCALE, rtol=1e-15)
    np.testing.assert_array_equal(net.edges, edges)
    np.testing.assert_allclose(net.forces, f, rtol=1e-12, atol=1e-14)  # f_ij, force i exerts on j
    np.testing.assert_array_equal(net.external_grains, wg)
    np.testing.assert_allclose(net.external_forces, fw, atol=1e-14)
    np.testing.assert_allclose(net.external_points, wp * SCALE, rtol=1e-14)
    np.testing.assert_allclose(net.contact_points, (pos[edges[:, 0]] + 40.0 * net.normals) * SCALE, rtol=1e-14)
    assert net.frictional and net.rattler_threshold == 2 and net.n_rattlers == 0
    assert net.residual < 1e-12
    assert np.abs(net.net_torques()).max() < 1e-12 * SCALE * 40
    src = net.metadata["source"]
    assert (src["merged_pairs"], src["one_sided_pairs"], src["wall_contacts"]) == (12, 0, 6)


def test_detected_without_format(patch_files):
    _, centers, adj = patch_files
    assert io.detect_format(centers) == "pegs"
    assert io.read(centers, contacts=adj).n_contacts == 12


def test_frictional_end_to_end(patch_files):
    """PeGS -> ContactNetwork -> voids -> heights -> grain stresses -> clusters, all with tangential forces."""
    (pos, radii, edges, f, wg, wp, fw), centers, adj = patch_files
    net = io.read_pegs(centers, contacts=adj, scale=SCALE)
    v = gg.void_graph(net)
    assert v.n_voids == 6 + 6  # six triangles, and the outer face cut by the six wall loads
    with warnings.catch_warnings():
        warnings.simplefilter("error", gg.ClosureWarning)
        h = gg.height_field(v)
    assert h.closure_error < 1e-10 and h.torque_residual < 1e-10
    from_forces = gg.grain_stresses(net)
    np.testing.assert_allclose(gg.grain_stresses(h), from_forces, atol=1e-12 * np.abs(from_forces).max())
    # the total virial of a balanced open packing is its boundary virial: -sum_k q_k (x) F_k
    boundary = -np.einsum("ka,kb->ab", net.external_points, net.external_forces)
    np.testing.assert_allclose(from_forces.sum(axis=0), boundary, atol=1e-12 * np.abs(boundary).max())
    clusters = gg.sample_clusters(net, m=3, rng=1)
    assert len(clusters) == net.n_nonrattlers
    bulk = gg.cluster_stresses(h, clusters, method="bulk")
    by_boundary = gg.cluster_stresses(h, clusters, method="boundary")
    np.testing.assert_allclose(by_boundary, bulk, atol=1e-10 * np.abs(bulk).max())
    # Gamma_m = trace(Sigma_A), tangential parts included
    np.testing.assert_allclose(gg.cluster_gamma(h, clusters), np.trace(bulk, axis1=1, axis2=2), rtol=0,
                               atol=1e-10 * np.abs(bulk).max())


def test_duplicate_rows_must_agree(tmp_path):
    patch = balanced_patch()
    parts, adj = pegs_tables(*patch, noise=0.01, rng=3)
    (tmp_path / "c.txt").write_text(parts)
    (tmp_path / "a.txt").write_text(adj)
    with pytest.raises(gg.FormatError, match="disagree") as e:
        io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt")
    assert e.value.path == str(tmp_path / "a.txt") and e.value.line is not None
    assert "lines" in str(e.value)
    net = io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt", rtol=0.1)
    np.testing.assert_allclose(net.forces, patch[3], rtol=0.05, atol=0.05)  # the mean of the two rows


def test_duplicate_same_side_and_triple_rows(tmp_path):
    parts, adj = pegs_tables(*balanced_patch())
    (tmp_path / "c.txt").write_text(parts)
    lines = adj.splitlines()
    (tmp_path / "a.txt").write_text("\n".join(lines[:1] + lines[:1] + lines[2:]) + "\n")
    with pytest.raises(gg.FormatError, match="same side") as e:
        io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt")
    assert e.value.line == 2
    (tmp_path / "a.txt").write_text("\n".join(lines[:2] + lines[:1] + lines[2:]) + "\n")
    with pytest.raises(gg.FormatError, match="3 times"):
        io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt")


def test_one_sided_rows_and_unknown_ids(tmp_path):
    patch = balanced_patch()
    parts, adj = pegs_tables(*patch)
    (tmp_path / "c.txt").write_text(parts)
    lines = adj.splitlines()
    (tmp_path / "a.txt").write_text("\n".join(lines[::2][:12] + lines[24:]) + "\n")  # each contact from i only
    net = io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt")
    np.testing.assert_allclose(net.forces, patch[3], atol=1e-13)
    assert net.metadata["source"]["one_sided_pairs"] == 12
    (tmp_path / "a.txt").write_text(adj.replace("1,1,2,", "1,1,99,", 1))
    with pytest.raises(gg.FormatError, match="99") as e:
        io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt")
    assert e.value.line == 1


def test_edge_flags_give_wall_directions(tmp_path):
    """No contact angles: a wall row acts at the side its edge flag names (1: +x, -1: -x, 2: +y, -2: -y)."""
    (tmp_path / "c.txt").write_text("100,200,50,-1\n199,200,50,0\n298,200,50,1\n")
    (tmp_path / "a.txt").write_text("1,1,2,0,0.5\n1,2,1,0,0.5\n1,2,3,0,0.5\n1,3,2,0,0.5\n1,1,-1,0,0.5\n1,3,-1,0,0.5\n")
    net = io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt", scale=0.01)
    np.testing.assert_allclose(net.external_points, [[0.5, 2.0], [3.48, 2.0]])
    np.testing.assert_allclose(net.external_forces, [[0.5, 0.0], [-0.5, 0.0]], atol=1e-15)  # walls push inwards
    np.testing.assert_allclose(net.forces, [[0.5, 0.0], [0.5, 0.0]], atol=1e-15)  # repulsive: along b_ij
    assert net.residual < 1e-15
    (tmp_path / "c.txt").write_text("100,200,50,0\n199,200,50,0\n298,200,50,1\n")
    with pytest.raises(gg.FormatError, match="edge flag is 0") as e:
        io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt")
    assert e.value.line == 5


def test_frames_and_headers(tmp_path):
    (tmp_path / "c.txt").write_text("frame,id,x,y,r,edge\n1,7,100,200,50,-1\n1,8,199,200,50,1\n"
                                    "2,7,101,200,50,-1\n2,8,200,200,50,1\n")
    with pytest.raises(gg.FormatError, match="choose one"):
        io.read_pegs(tmp_path / "c.txt")
    pk = io.read_pegs(tmp_path / "c.txt", frame=2)
    np.testing.assert_array_equal(pk.positions[:, 0], [101, 200])
    assert list(pk.metadata["ids"]) == [7, 8] and pk.metadata["source"]["frame"] == 2
    (tmp_path / "a.txt").write_text("frame,id1,id2,tangential,normal\n1,7,8,0,1\n2,7,8,0,2\n2,8,7,0,2\n")
    net = io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt", frame=2)
    np.testing.assert_allclose(net.forces, [[2.0, 0.0]])
    with pytest.raises(gg.ValidationError, match="scale"):
        io.read_pegs(tmp_path / "c.txt", scale=-1.0)


def test_chain_between_walls_summarizes_without_a_cell_region(tmp_path):
    # Three disks in a row pressed by two walls: the loads enclose no area, so the
    # cell-area check has no region; the summary says null instead of failing.
    (tmp_path / "c.txt").write_text("100,200,50,-1\n199,200,50,0\n298,200,50,1\n")
    (tmp_path / "a.txt").write_text("1,1,2,0,0.5\n1,2,1,0,0.5\n1,2,3,0,0.5\n1,3,2,0,0.5\n"
                                    "1,1,-1,0,0.5\n1,3,-1,0,0.5\n")
    net = io.read(tmp_path / "c.txt", contacts=tmp_path / "a.txt")
    info = gg.summarize(net)
    assert info["euler"] == 2 and info["graph_error"] is None
    assert info["cell_area_error"] is None
    assert info["gamma"] == pytest.approx(99.0)
