"""A run at a glance: z, Gamma_N and pressure along a trajectory, and z - z_iso against phi - phi_J.

The functions take a :class:`~granograph.Trajectory` (or any ensemble, or
its table: a mapping of the columns ``phi``, ``z``, ``gamma``, ``pressure``,
``jammed``, ``timestep``, ``n_nonrattlers``, as ``granograph info --frames
--csv`` writes them). Frames that could not be read (NaN) are left out.
"""
from __future__ import annotations

import numpy as np

from ..errors import InsufficientDataError, ValidationError
from ._common import OKABE_ITO
from ._common import axes as _axes

__all__ = ["run_series", "jamming_scaling", "trajectory_overview", "RUN_QUANTITIES", "phi_j_estimate"]

#: What :func:`run_series` draws: column -> axis label (log scale for the positive stress measures).
RUN_QUANTITIES = {"z": r"$z$", "gamma": r"$\Gamma_N$", "pressure": r"pressure $\Gamma_N / (2 L_x L_y)$"}
_X = {"phi": r"$\phi$", "timestep": "timestep"}


def _columns(source) -> dict:
    table = getattr(source, "table", source)
    if not hasattr(table, "keys"):
        raise ValidationError(f"a trajectory, an ensemble or a table of columns is needed, got {type(source).__name__}")
    need = ("phi", "z", "gamma", "pressure", "jammed")
    missing = [c for c in need if c not in table]
    if missing:
        raise ValidationError(f"the table lacks the column(s) {', '.join(missing)}")
    out = {c: np.asarray(table[c], np.float64) for c in need}
    out["jammed"] = out["jammed"] > 0
    n = out["phi"].size
    out["timestep"] = (np.asarray(table["timestep"], np.float64) if "timestep" in table
                       else np.arange(n, dtype=np.float64))
    out["n_nonrattlers"] = (np.asarray(table["n_nonrattlers"], np.float64) if "n_nonrattlers" in table
                            else np.full(n, np.inf))
    out["frictional"] = (np.asarray(table["frictional"], bool) if "frictional" in table else np.zeros(n, bool))
    return out


def run_series(source, quantity: str = "z", ax=None, *, x: str = "phi"):
    """One quantity of every frame against phi or the timestep, jammed frames filled, unjammed open.

    Parameters
    ----------
    source : Trajectory, Ensemble or mapping of columns
    quantity : {"z", "gamma", "pressure"}
    ax : matplotlib Axes, optional
    x : {"phi", "timestep"}

    Returns
    -------
    ax : matplotlib.axes.Axes
        Two Line2D: the jammed frames (filled markers, joined in order) and the unjammed ones (open).
    """
    if quantity not in RUN_QUANTITIES:
        raise ValidationError(f"quantity must be one of {tuple(RUN_QUANTITIES)}, got {quantity!r}")
    if x not in _X:
        raise ValidationError(f"x must be one of {tuple(_X)}, got {x!r}")
    t = _columns(source)
    ok = np.isfinite(t[quantity]) & np.isfinite(t[x])
    order = np.argsort(t[x][ok] if x == "phi" else np.flatnonzero(ok), kind="stable")
    xs, ys, jam = t[x][ok][order], t[quantity][ok][order], t["jammed"][ok][order]
    ax = _axes(ax)
    ax.plot(xs[jam], ys[jam], "o-", color=OKABE_ITO[0], ms=3, lw=0.8, label="jammed")
    ax.plot(xs[~jam], ys[~jam], "o", mfc="none", color=OKABE_ITO[1], ms=3, label="not jammed")
    if quantity != "z" and np.all(ys[jam] > 0) and jam.any():
        ax.set_yscale("log", nonpositive="clip")
    ax.set_xlabel(_X[x])
    ax.set_ylabel(RUN_QUANTITIES[quantity])
    return ax


def phi_j_estimate(source) -> float:
    """phi_J of a run through jamming: midway between the densest unjammed frame below the first jammed one and it.

    Without an unjammed frame below it, the lowest jammed phi (an upper bound).

    Raises
    ------
    InsufficientDataError
        No jammed frame.
    """
    t = _columns(source)
    ok = np.isfinite(t["phi"])
    jam = ok & t["jammed"]
    if not jam.any():
        raise InsufficientDataError("no jammed frame: phi_J is not bracketed")
    first = float(t["phi"][jam].min())
    below = ok & ~t["jammed"] & (t["phi"] < first)
    return 0.5 * (first + float(t["phi"][below].max())) if below.any() else first


def jamming_scaling(source, ax=None):
    """z - z_iso against phi - phi_J of the jammed frames above phi_J, on log axes (the figure of a jamming paper).

    z_iso is the isostatic value at each frame's N' (DESIGN §2): ``4 - 2 / N'``
    frictionless, ``3 - 1 / N'`` frictional (without mobilised contacts);
    phi_J from :func:`phi_j_estimate`. The guide line is the slope 1/2 of
    frictionless soft disks (O'Hern et al. 2003), through the median point.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The frames (Line2D) and the slope-1/2 guide.

    Raises
    ------
    InsufficientDataError
        Fewer than two jammed frames above phi_J with z > z_iso.
    """
    t = _columns(source)
    phi_j = phi_j_estimate(t)
    nn = t["n_nonrattlers"]
    with np.errstate(divide="ignore"):  # a frame without non-rattlers has no z (left out below)
        z_iso = np.where(t["frictional"], 3.0 - 1.0 / nn, 4.0 - 2.0 / nn)
    dz, dphi = t["z"] - z_iso, t["phi"] - phi_j
    use = t["jammed"] & np.isfinite(dz) & np.isfinite(dphi) & (dz > 0) & (dphi > 0)
    if np.count_nonzero(use) < 2:
        raise InsufficientDataError("fewer than two jammed frames above phi_J with z above isostatic")
    ax = _axes(ax)
    ax.loglog(dphi[use], dz[use], "o", color=OKABE_ITO[0], ms=3, label="frames")
    xm, ym = np.median(dphi[use]), np.median(dz[use])
    xs = np.array([dphi[use].min(), dphi[use].max()])
    ax.loglog(xs, ym * np.sqrt(xs / xm), "--", color=OKABE_ITO[6], lw=0.8, label=r"slope 1/2")
    from matplotlib.ticker import NullFormatter

    for axis in (ax.xaxis, ax.yaxis):  # minor labels of a short decade overlap
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(rf"$\phi - \phi_J$ ($\phi_J \approx$ {phi_j:.4f})")
    ax.set_ylabel(r"$z - z_{iso}$")
    ax.legend(frameon=False, fontsize="small")
    return ax


def trajectory_overview(source, axes=None, *, x: str = "phi"):
    """z, Gamma_N and pressure along the run, and (where it applies) z - z_iso against phi - phi_J.

    Parameters
    ----------
    source : Trajectory, Ensemble or mapping of columns
    axes : sequence of 4 matplotlib Axes, optional
        Default: a new pyplot figure with 2 x 2 panels.
    x : {"phi", "timestep"}

    Returns
    -------
    list of matplotlib.axes.Axes
        The four panels; the last says why it is empty when the run does
        not reach above jamming (:func:`jamming_scaling`).

    Examples
    --------
    >>> import granograph as gg, matplotlib.pyplot as plt
    >>> table = {"phi": [0.83, 0.84, 0.85, 0.86], "z": [0.0, 4.1, 4.3, 4.5], "gamma": [0, 1e-3, 1e-2, 2e-2],
    ...          "pressure": [0, 1e-5, 1e-4, 2e-4], "jammed": [False, True, True, True]}
    >>> panels = gg.plot.trajectory_overview(table)
    >>> len(panels), panels[0].get_ylabel()
    (4, '$z$')
    >>> plt.close(panels[0].figure)
    """
    if axes is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(8.0, 6.4), layout="constrained")
        axes = fig.subplots(2, 2).ravel().tolist()
    panels = list(axes)
    if len(panels) != 4:
        raise ValidationError(f"axes must hold 4 Axes, got {len(panels)}")
    for ax, q in zip(panels, RUN_QUANTITIES):
        run_series(source, q, ax, x=x)
    panels[0].legend(frameon=False, fontsize="small")
    try:
        jamming_scaling(source, panels[3])
    except InsufficientDataError as exc:
        panels[3].set_axis_off()
        panels[3].text(0.5, 0.5, f"z - z_iso against phi - phi_J:\n{exc}", ha="center", va="center",
                       transform=panels[3].transAxes, fontsize="small", wrap=True)
    return panels
