"""granograph.plot: figures built from the pipeline's values (Agg backend, no display)."""
import subprocess
import sys

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection, PolyCollection  # noqa: E402

import granograph as gg  # noqa: E402
from granograph import plot  # noqa: E402


@pytest.fixture(scope="module")
def chain():
    pk = gg.fixed_phi(96, 0.9, rng=4)
    net = gg.contacts(pk)
    voids = gg.void_graph(net)
    return net, gg.height_field(voids), gg.grain_cells(voids)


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
    plt.close("all")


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
    plt.close("all")


def test_wrong_value_is_a_validation_error(chain):
    with pytest.raises(gg.ValidationError, match="force_tiling needs a HeightField"):
        plot.force_tiling(chain[0])


def test_importing_granograph_does_not_import_matplotlib():
    code = "import sys, granograph; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
