"""granograph.plot: figures built from the pipeline's values (Agg backend, no display).

Each test checks what is drawn (artists, their data, labels, scales), not pixels.
"""
import os
import subprocess
import sys
from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import stats as sps

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection, PolyCollection  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402

import granograph as gg  # noqa: E402
from granograph import plot  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def chain():
    pk = gg.fixed_phi(64, 0.9, rng=1)
    net = gg.contacts(pk)
    voids = gg.void_graph(net)
    return net, gg.height_field(voids), gg.grain_cells(voids)


@pytest.fixture(scope="module")
def cluster(chain):
    net = chain[0]
    return gg.sample_clusters(net, 10, seeds=[int(np.flatnonzero(~net.rattlers)[3])])[0]


def _gid(ax, gid):
    found = [a for a in ax.get_children() if a.get_gid() == gid]
    assert len(found) == 1, f"one artist {gid!r} expected, found {len(found)}"
    return found[0]


def _legend_texts(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


# ---- graphs of one packing ----------------------------------------------------

def test_force_chains_draw_every_contact_with_width_by_force(chain):
    net = chain[0]
    ax = plot.force_chains(net)
    lines = [c for c in ax.collections if isinstance(c, LineCollection)]
    disks = [c for c in ax.collections if isinstance(c, PatchCollection)]
    assert len(lines) == 1 and len(disks) == 1
    assert len(lines[0].get_segments()) == net.n_contacts
    widths = np.asarray(lines[0].get_linewidths())
    assert widths.max() == pytest.approx(4.0)
    assert np.argmax(widths) == np.argmax(net.normal_forces)
    assert ax.get_xlabel() == r"$x\ /\ d$" and ax.get_ylabel() == r"$y\ /\ d$"


def test_cells_and_tiles_are_the_polygons_of_the_values(chain):
    net, heights, cells = chain
    fig, (a, b) = plt.subplots(1, 2)
    assert plot.grain_cells(cells, a) is a and plot.force_tiling(heights, b) is b
    cell_polys = [c for c in a.collections if isinstance(c, PolyCollection)][0].get_paths()
    tile_polys = [c for c in b.collections if isinstance(c, PolyCollection)][0]
    assert len(cell_polys) == net.n_nonrattlers == len(tile_polys.get_paths())
    # tiles coloured by their areas, which add up to det(Sigma) / (Lx Ly)
    areas = np.asarray(tile_polys.get_array())
    box = net.packing.box
    assert areas.sum() == pytest.approx(np.linalg.det(net.stress) / box.area, rel=1e-9)
    assert b.get_xlabel().startswith("$h_x$") and len(fig.axes) == 3  # the colour bar


def test_wrong_value_is_a_validation_error(chain, cluster):
    with pytest.raises(gg.ValidationError, match="force_tiling needs a HeightField"):
        plot.force_tiling(chain[0])
    with pytest.raises(gg.ValidationError, match="needs a Cluster"):
        plot.height_map(chain[1], chain[0])
    with pytest.raises(gg.ValidationError, match="gauge"):
        plot.height_map(chain[1], cluster, gauge="zero")
    with pytest.raises(gg.ValidationError, match="height_scale"):
        plot.height_map(chain[1], cluster, height_scale=-1.0)


def test_height_map_draws_the_boundary_sum(chain, cluster):
    net, h, _ = chain
    ax = plot.height_map(h, cluster)
    voids, images = cluster.boundary_voids(h)
    L = net.packing.box.lengths
    heights, dp = _gid(ax, "heights"), _gid(ax, "boundary vectors")
    assert heights.N == dp.N == voids.size > 0
    # arrows start at the boundary void centres, in the cluster's frame
    centres = h.voids.centers[voids] + images * L
    np.testing.assert_allclose(heights.get_offsets(), centres, atol=1e-12)
    np.testing.assert_allclose(dp.get_offsets(), centres, atol=1e-12)
    np.testing.assert_allclose(np.column_stack(_gid(ax, "boundary voids").get_data()), centres, atol=1e-12)
    # heights relative to their mean over the boundary (the default gauge)
    hv = np.array([h.height_at(v, t) for v, t in zip(voids, images)])
    np.testing.assert_allclose(np.column_stack([heights.U, heights.V]), hv - hv.mean(axis=0), atol=1e-12)
    # the drawn vectors are the boundary sum: Sigma_A = sum dp (x) h
    drawn = np.einsum("ki,kj->ij", np.column_stack([dp.U, dp.V]), np.column_stack([heights.U, heights.V]))
    np.testing.assert_allclose(drawn, cluster.stress(h), atol=1e-10 * np.abs(cluster.stress(h)).max())
    # boundary vectors at true length, heights scaled so the longest arrow is 1.5 d
    assert dp.scale == 1.0
    assert np.hypot(heights.U, heights.V).max() / heights.scale == pytest.approx(1.5)
    # members filled, zoomed on the cluster; context grains and contacts around it
    members = _gid(ax, "cluster")
    assert len(members.get_paths()) == cluster.m
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    p = cluster.positions
    assert x0 < p[:, 0].min() and p[:, 0].max() < x1 and y0 < p[:, 1].min() and p[:, 1].max() < y1
    assert len(_gid(ax, "grains").get_paths()) > cluster.m
    assert len(_gid(ax, "contacts").get_segments()) > 0
    assert len(_legend_texts(ax)) == 5 and ax.get_xlabel() == r"$x\ /\ d$"


def test_height_map_options(chain, cluster):
    _, h, _ = chain
    ax = plot.height_map(h, cluster, gauge="origin", height_scale=3.0, legend=False)
    voids, images = cluster.boundary_voids(h)
    q = _gid(ax, "heights")
    hv = np.array([h.height_at(v, t) for v, t in zip(voids, images)])
    np.testing.assert_allclose(np.column_stack([q.U, q.V]), hv, atol=1e-12)
    assert q.scale == pytest.approx(1 / 3.0) and ax.get_legend() is None


def test_height_space_tiles_the_members(chain, cluster):
    net, h, _ = chain
    ax = plot.height_space(h, cluster)
    tiles = _gid(ax, "tiles").get_paths()
    assert len(tiles) == cluster.m
    # tile areas do not change with the gauge or the images
    area = sum(0.5 * np.sum(v[:-1, 0] * v[1:, 1] - v[1:, 0] * v[:-1, 1])
               for v in (np.vstack([t.vertices[:-1], t.vertices[:1]]) for t in tiles))
    assert area == pytest.approx(h.tile_areas[cluster.grains].sum(), rel=1e-9)
    # the boundary heights are those of the height map, same gauge
    pts = np.column_stack(_gid(ax, "boundary heights").get_data())
    q = _gid(plot.height_map(h, cluster), "heights")
    np.testing.assert_allclose(pts, np.column_stack([q.U, q.V]), atol=1e-12)


# ---- ensemble statistics ------------------------------------------------------

def test_gamma_distributions_from_samples_share_bins_and_are_densities():
    rng = np.random.default_rng(0)
    g = [rng.gamma(6.0, 1 / a, 3000) for a in (1.0, 1.4, 2.0)]
    ax = plot.gamma_distributions(g, labels=["a", "b", "c"], bins=25)
    lines = ax.get_lines()
    assert len(lines) == 3 and ax.get_yscale() == "log"
    x = lines[0].get_xdata()
    edges = gg.stats.shared_bins(g, 25)  # the bins the figure uses
    np.testing.assert_allclose(x, 0.5 * (edges[1:] + edges[:-1]))
    for line, s in zip(lines, g):
        np.testing.assert_array_equal(line.get_xdata(), x)  # shared bins
        y = np.nan_to_num(np.asarray(line.get_ydata(), float))
        assert np.sum(y * np.diff(edges)) == pytest.approx(1.0)
        assert y.argmax() == np.histogram(s, edges)[0].argmax()
    colours = {to_hex(line.get_color()) for line in lines}
    assert colours == {c.lower() for c in plot.OKABE_ITO[:3]}
    assert ax.get_xlabel() == r"$\Gamma_m$" and _legend_texts(ax) == ["a", "b", "c"]


def test_gamma_distributions_from_histograms_leave_empty_bins_out():
    density = np.array([[0.1, 0.4, 0.0, 0.2], [0.3, 0.0, 0.2, 0.1]])
    hist = SimpleNamespace(edges=np.arange(5.0), counts=density * 10, centers=np.arange(4) + 0.5,
                           widths=np.ones(4), density=density, n=np.array([10, 10]))
    ax = plot.gamma_distributions(hist)
    y = [np.asarray(line.get_ydata(), float) for line in ax.get_lines()]
    np.testing.assert_array_equal(np.isnan(y[0]), [False, False, True, False])
    np.testing.assert_allclose(y[1][[0, 2, 3]], [0.3, 0.2, 0.1])
    with pytest.raises(gg.ValidationError, match="labels"):
        plot.gamma_distributions(hist, labels=["only one"])
    with pytest.raises(gg.ValidationError, match="empty"):
        plot.gamma_distributions([])


def _ratio(delta, rng, k=12, top=6.0):
    d = np.linspace(0.5, top, k)
    return SimpleNamespace(dgamma=d, r=-delta * d + rng.normal(0, 0.05, k), r_err=np.full(k, 0.05),
                           slope=-delta, slope_err=0.01, delta_alpha=delta, delta_alpha_err=0.01, n_points=k)


def test_ratio_test_draws_points_with_errors_and_the_line_through_the_origin():
    rng = np.random.default_rng(1)
    results = [_ratio(0.2, rng), _ratio(0.7, rng, 8, 4.0)]
    ax = plot.ratio_test(results, labels=["1-2", "1-3"])
    assert len(ax.containers) == 2
    for cont, res in zip(ax.containers, results):
        pts, _, (bars,) = cont.lines
        np.testing.assert_allclose(pts.get_xdata(), res.dgamma)
        np.testing.assert_allclose(pts.get_ydata(), res.r)
        assert len(bars.get_segments()) == res.dgamma.size
    for res in results:
        line, = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2 and ln.get_xdata()[1] == res.dgamma.max()]
        (_, x1), (y0, y1) = line.get_xdata(), line.get_ydata()
        assert y0 == 0.0 and x1 == res.dgamma.max() and y1 / x1 == pytest.approx(res.slope)
    texts = _legend_texts(ax)
    assert "1-2" in texts[0] and "0.2" in texts[0] and "0.7" in texts[1]
    assert ax.get_xlabel() == r"$\Gamma_m - \Gamma'_m$" and ax.get_ylabel() == r"$r_{pq}$"
    # one result works too (an r_err the bootstrap could not give is NaN: no bar); a missing field is named
    one = _ratio(0.3, rng)
    one.r_err[2] = np.nan
    assert len(plot.ratio_test(one).containers) == 1
    with pytest.raises(gg.ValidationError, match="'r_err'"):
        plot.ratio_test(SimpleNamespace(dgamma=[1.0], r=[0.0]))


def test_rescaled_draws_reference_and_rescaled_on_log_axes():
    e = np.linspace(0.0, 12.0, 25)
    c = 0.5 * (e[1:] + e[:-1])
    ref = sps.gamma(5).pdf(c)
    ref[-1] = 0.0
    res = SimpleNamespace(delta_alpha=0.4, distance=0.02, reference=ref, rescaled=1.1 * ref, edges=e)
    ax = plot.rescaled([res, res], labels=["p", "q"])
    lines = ax.get_lines()
    assert len(lines) == 4 and ax.get_yscale() == "log"
    np.testing.assert_allclose(lines[0].get_xdata(), c)
    np.testing.assert_allclose(np.asarray(lines[1].get_ydata(), float)[:-1], 1.1 * ref[:-1])
    assert np.isnan(lines[0].get_ydata()[-1])
    assert lines[0].get_color() == lines[1].get_color() != lines[2].get_color()
    assert "0.4" in _legend_texts(ax)[1]
    with pytest.raises(gg.ValidationError, match="reference"):
        plot.rescaled(SimpleNamespace(delta_alpha=0.0, distance=0.0, reference=ref[:3], rescaled=ref, edges=e))


def test_scaling_collapse_draws_every_packing_and_the_fitted_law():
    m, a = 6, 2.5
    rng = np.random.default_rng(2)
    xs = [rng.gamma(m * a + 1, 1 / a, 2000) for _ in range(5)]
    law = sps.gamma(m * a + 1, scale=1 / a)
    fit = SimpleNamespace(a=a, a_err=0.05, m=m, n=10000, gof=0.01, loglik=0.0, pdf=law.pdf)
    ax = plot.scaling_collapse(xs, fit, bins=30)
    lines = ax.get_lines()
    assert len(lines) == 6 and ax.get_yscale() == "log"
    curve = lines[-1]
    np.testing.assert_allclose(curve.get_ydata(), law.pdf(curve.get_xdata()))
    lo, hi = min(x.min() for x in xs), max(x.max() for x in xs)
    assert curve.get_xdata()[0] == pytest.approx(lo) and curve.get_xdata()[-1] == pytest.approx(hi)
    assert "N'" in ax.get_xlabel() and "non-rattlers" in ax.get_xlabel()
    assert any("2.5" in t for t in _legend_texts(ax))
    # coloured by a value spanning decades: a log colour bar
    ax2 = plot.scaling_collapse(xs, fit, values=np.geomspace(1e-5, 1e-2, 5), value_label=r"$\Gamma_N$")
    bar = ax2.figure.axes[-1]
    assert bar is not ax2 and bar.get_yscale() == "log" and bar.get_ylabel() == r"$\Gamma_N$"


def test_alpha_vs_gamma_drops_what_a_log_axis_cannot_show_and_draws_the_fit_over_the_data():
    g = np.geomspace(1e-4, 1e-1, 10)
    n, b, C = 500.0, 2.0, 10.0
    alpha = C + b * n / g
    alpha[3], alpha[9] = -5.0, np.nan
    fit = SimpleNamespace(b=b, b_err=0.1, C=C, C_err=1.0, u=n / g, alpha=alpha)
    ax = plot.alpha_vs_gamma(g, alpha, 0.1 * np.abs(np.nan_to_num(alpha)), fit)
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert len(ax.containers) == 1
    pts = ax.containers[0].lines[0]
    shown = np.ones(10, bool)
    shown[[3, 9]] = False
    np.testing.assert_allclose(pts.get_xdata(), g[shown])
    line = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 200][0]
    x = line.get_xdata()
    assert x[0] == pytest.approx(g[0]) and x[-1] == pytest.approx(g[8])  # over the packings shown
    np.testing.assert_allclose(line.get_ydata(), C + b * n / x)
    assert any("2 with" in t for t in _legend_texts(ax))
    assert ax.get_xlabel() == r"$\Gamma_N$" and ax.get_ylabel() == r"$\alpha$"
    # an explicit N' gives the line; a fit with no anchor cannot be drawn on absolute axes
    line = plot.alpha_vs_gamma(g, alpha, fit=fit, n=1000).get_lines()[-1]
    np.testing.assert_allclose(line.get_ydata(), C + b * 1000 / line.get_xdata())
    with pytest.raises(gg.ValidationError, match="anchor"):
        plot.alpha_vs_gamma(g, alpha, fit=SimpleNamespace(b=b, b_err=0.1, C=np.nan, C_err=np.nan, u=n / g))


def test_a_vs_z_one_series_per_m_in_either_layout():
    z = np.linspace(4.1, 5.5, 5)
    A = np.array([1.0 + z - 4, 1.2 + z - 4, 1.5 + z - 4])
    ax = plot.a_vs_z(z, A, 0.05 + 0 * A, [4, 16, 8])
    assert len(ax.containers) == 3
    assert _legend_texts(ax) == ["$m$ = 4", "$m$ = 8", "$m$ = 16"]
    np.testing.assert_allclose(ax.containers[1].lines[0].get_ydata(), A[2])  # m = 8 is row 2
    # the same points, flat and shuffled, give the same series (joined in increasing <z>)
    order = np.random.default_rng(3).permutation(15)
    flat = plot.a_vs_z(np.tile(z, 3)[order], A.ravel()[order], None, np.repeat([4, 16, 8], 5)[order])
    for c1, c2 in zip(ax.containers, flat.containers):
        np.testing.assert_allclose(c1.lines[0].get_xydata(), c2.lines[0].get_xydata())
    assert flat.get_xlabel() == r"$\langle z \rangle$" and flat.get_ylabel() == "$a$"
    with pytest.raises(gg.ValidationError, match="m must"):
        plot.a_vs_z(z, A, None, [4, 8])
    with pytest.raises(gg.ValidationError, match="m is needed"):
        plot.a_vs_z(z, A[0])


def _every_figure(chain, cluster):
    """Each function of granograph.plot with small inputs: name -> call(ax)."""
    net, h, cells = chain
    rng = np.random.default_rng(5)
    d = np.linspace(0.5, 5.0, 10)
    ratio = SimpleNamespace(dgamma=d, r=-0.3 * d, r_err=0.1 + 0 * d, slope=-0.3, slope_err=0.02, delta_alpha=0.3,
                            delta_alpha_err=0.02, n_points=10)
    e = np.linspace(0.0, 10.0, 21)
    c = 0.5 * (e[1:] + e[:-1])
    ref = c ** 2 * np.exp(-c) / 2
    law = SimpleNamespace(a=2.0, a_err=0.02, m=8, pdf=sps.gamma(17, scale=0.5).pdf)
    g = np.geomspace(1e-4, 1e-1, 12)
    fit = SimpleNamespace(b=3.0, b_err=0.1, C=2.0, C_err=0.5, u=100 / g, alpha=2.0 + 300 / g)
    z = np.linspace(4.1, 5.5, 6)
    run = {"phi": [0.83, 0.835, 0.84, 0.85, 0.86], "z": [0.0, 0.0, 4.1, 4.3, 4.5], "gamma": [0, 0, 1e-3, 1e-2, 2e-2],
           "pressure": [0, 0, 1e-5, 1e-4, 2e-4], "jammed": [False, False, True, True, True],
           "n_nonrattlers": [0, 0, 500, 500, 500]}
    return {
        "force_chains": lambda ax: plot.force_chains(net, ax=ax),
        "grain_cells": lambda ax: plot.grain_cells(cells, ax=ax),
        "force_tiling": lambda ax: plot.force_tiling(h, ax=ax),
        "height_map": lambda ax: plot.height_map(h, cluster, ax=ax),
        "height_space": lambda ax: plot.height_space(h, cluster, ax=ax),
        "gamma_distributions": lambda ax: plot.gamma_distributions([rng.gamma(6.0, 1.0, 500)], ax=ax),
        "ratio_test": lambda ax: plot.ratio_test(ratio, ax=ax),
        "rescaled": lambda ax: plot.rescaled(SimpleNamespace(delta_alpha=0.4, distance=0.01, reference=ref,
                                                             rescaled=ref, edges=e), ax=ax),
        "scaling_collapse": lambda ax: plot.scaling_collapse([rng.gamma(17, 0.5, 800) for _ in range(3)], law,
                                                             ax=ax, values=[1e-4, 1e-3, 1e-2]),
        "alpha_vs_gamma": lambda ax: plot.alpha_vs_gamma(g, fit.alpha, 0.05 * fit.alpha, fit, ax=ax),
        "a_vs_z": lambda ax: plot.a_vs_z(z, 1.5 * z, 0.05 + 0 * z, 8, ax=ax),
        "run_series": lambda ax: plot.run_series(run, "gamma", ax=ax),
        "jamming_scaling": lambda ax: plot.jamming_scaling(run, ax=ax),
    }


def test_every_function_draws_into_the_axes_it_is_given(chain, cluster):
    # an Axes of a Figure that pyplot never sees: the functions need neither pyplot nor a backend
    from matplotlib.figure import Figure

    calls = _every_figure(chain, cluster)
    # trajectory_overview draws four panels from the two above (tests/test_trajectory.py)
    assert set(calls) == set(plot.__all__) - {"OKABE_ITO", "MARKERS", "CMAP", "trajectory_overview"}
    open_before = plt.get_fignums()
    for name, call in calls.items():
        fig = Figure()
        ax = fig.add_subplot()
        assert call(ax) is ax, name
        drawn = ax.collections + ax.lines + ax.patches
        assert drawn and all(a.axes is ax for a in drawn), name
        assert fig.axes[0] is ax, name  # colour bars may add axes beside it, never a figure elsewhere
    assert plt.get_fignums() == open_before


def test_drawing_leaves_the_backend_alone():
    # a user's backend (here svg, set as a user would) stays: no granograph.plot function calls matplotlib.use
    code = "\n".join([
        "import sys, types, numpy as np, matplotlib, granograph as gg",
        "assert matplotlib.get_backend() == 'svg'",
        "matplotlib.use = lambda *a, **k: sys.exit('matplotlib.use called')",
        "x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(6) for i in range(6)])",
        "net = gg.contacts(gg.Packing(x, [0.505] * 36, gg.Box(6.0, 3 * 3 ** 0.5)))",
        "h = gg.height_field(gg.void_graph(net))",
        "for ax in (gg.plot.force_chains(net), gg.plot.height_map(h, gg.sample_clusters(net, 7, seeds=[14])[0]),",
        "           gg.plot.a_vs_z([4.5, 5.0], [2.0, 3.0], None, 8)):",
        "    ax.figure.savefig(__import__('io').BytesIO(), format='png')",
        "import matplotlib.pyplot as plt",
        "print(matplotlib.get_backend(), len(plt.get_fignums()))",
    ])
    env = {**os.environ, "MPLBACKEND": "svg"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["svg", "3"]


def test_importing_granograph_does_not_import_matplotlib():
    code = "import sys, granograph; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@settings(max_examples=12, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(m=st.integers(1, 20), k=st.integers(0, 40), gauge=st.sampled_from(["mean", "origin"]))
def test_height_map_arrows_sum_to_the_cluster_stress_for_any_cluster(chain, m, k, gauge):
    net, h, _ = chain
    seeds = np.flatnonzero(~net.rattlers)
    c = gg.sample_clusters(net, m, seeds=[int(seeds[k % seeds.size])])[0]
    ax = plot.height_map(h, c, gauge=gauge, legend=False)
    hq, dq = _gid(ax, "heights"), _gid(ax, "boundary vectors")
    drawn = np.einsum("ki,kj->ij", np.column_stack([dq.U, dq.V]), np.column_stack([hq.U, hq.V]))
    sigma = c.stress(h, "bulk")
    np.testing.assert_allclose(drawn, sigma, atol=1e-9 * max(np.abs(sigma).max(), net.mean_force))
    plt.close(ax.figure)
