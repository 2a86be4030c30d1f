"""Check a run of compress_through_jamming.in frame by frame against LAMMPS's own numbers.

Run:  python examples/lammps/check_run.py [DIR] [--out run] [--log log.lammps] [--ftol 1e-12]

DIR (default: the current folder) holds OUT.dump, OUT.local and the LAMMPS log, whose
``FRAME k step k phi .. pvir .. pe .. fmax .. iters .. L ..`` lines print LAMMPS's numbers of
frame k at 17 digits. Every frame is streamed with ``gg.io.iter_lammps_frames`` (dump and dump
local together, one frame in memory at a time) and checked:

- the frames are those of the log, in order, at the same timesteps, with the same box side and phi;
- force balance: the largest force component on a grain, summed from the dump local's pair
  forces, is LAMMPS's ``fmax`` of the minimized frame (so below ``--ftol``);
- Gamma_N / (2 A) from the dump local's forces is LAMMPS's virial pressure ``pvir``, and the
  pair energy of the overlaps is LAMMPS's ``pe``;
- the forces granograph computes from the positions alone (``linear-spring``, the harmonic/cut
  potential with K = 1/2) are LAMMPS's, contact for contact;
- ``gg.io.index_frames`` + ``gg.io.read_frame`` give back the same frames.

Prints one line per tenth frame (phi, z, pressure) and exits non-zero on the first failed check.
"""
import argparse
import re
import sys
from pathlib import Path

import numpy as np

import granograph as gg

FRAME_LINE = re.compile(r"^FRAME (\d+) step (\d+) phi (\S+) pvir (\S+) pe (\S+) fmax (\S+) iters (\d+) L (\S+)",
                        re.M)


def log_frames(log: Path) -> list[dict]:
    """The FRAME lines of the LAMMPS log, as dicts."""
    out = []
    for m in FRAME_LINE.finditer(log.read_text()):
        k, step, phi, pvir, pe, fmax, iters, side = m.groups()
        out.append({"k": int(k), "step": int(step), "phi": float(phi), "pvir": float(pvir), "pe": float(pe),
                    "fmax": float(fmax), "iters": int(iters), "L": float(side)})
    return out


def close(a: float, b: float, rtol: float, atol: float = 0.0) -> bool:
    return abs(a - b) <= rtol * max(abs(a), abs(b)) + atol


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", type=Path, default=Path("."), help="the run's folder (default: here)")
    ap.add_argument("--out", default="run", help="the prefix of the dump files (-var out of the input)")
    ap.add_argument("--log", default="log.lammps", help="the LAMMPS log, in DIR (default log.lammps)")
    ap.add_argument("--ftol", type=float, default=1e-12, help="the run's FIRE force tolerance (-var ftol)")
    args = ap.parse_args(argv)
    dump, local, log = args.dir / f"{args.out}.dump", args.dir / f"{args.out}.local", args.dir / args.log
    expected = log_frames(log)
    if not expected:
        sys.exit(f"{log}: no FRAME line (is it the log of compress_through_jamming.in?)")

    worst = {"fmax": 0.0, "pvir": 0.0, "pe": 0.0, "recomputed": 0.0, "edges": 0}
    seen = 0
    last = None
    print(f"{'frame':>5} {'phi':>8} {'contacts':>8} {'z':>6} {'jammed':>6} {'P = Gamma_N/2A':>15} "
          f"{'FIRE iters':>10}")
    for fr, want in zip(gg.io.iter_lammps_frames(dump, local, potential="linear-spring"), expected):
        net, pk = fr.network, fr.packing
        assert (fr.index, fr.timestep) == (want["k"], want["step"]), (fr.index, fr.timestep, want)
        assert close(pk.box.lx, want["L"], 1e-15) and close(pk.phi, want["phi"], 1e-13), (pk.box, pk.phi, want)
        # force balance: LAMMPS's fmax is the largest force component on an atom after the minimization
        fmax = float(np.max(np.abs(net.net_forces()))) if len(net.edges) else 0.0
        fscale = float(np.max(np.abs(net.forces))) if len(net.forces) else 0.0
        assert want["fmax"] <= args.ftol, want
        assert close(fmax, want["fmax"], 1e-6, 1e-15 * fscale), (fr.index, fmax, want["fmax"])
        worst["fmax"] = max(worst["fmax"], fmax)
        # the virial pressure and the energy
        p = net.gamma / (2.0 * pk.box.area)
        assert close(p, want["pvir"], 1e-12), (fr.index, p, want["pvir"])
        # (the overlaps are recomputed from the positions: delta = d_ij - r loses eps * d_ij to rounding)
        slack = 4.0 * np.finfo(float).eps * float(np.sum(np.abs(net.overlaps) * net.distances))
        assert close(net.energy, want["pe"], 1e-11, slack), (fr.index, net.energy, want["pe"])
        worst["pvir"] = max(worst["pvir"], abs(p - want["pvir"]) / max(abs(want["pvir"]), 1e-300))
        if net.jammed:
            worst["pe"] = max(worst["pe"], abs(net.energy - want["pe"]) / want["pe"])
        # granograph's own forces from the positions: the same contacts (but those at an overlap of a few
        # ulps, where rounding decides), the same forces (|f| = delta = d_ij - r, r from coordinates up to L)
        mine = gg.contacts(pk)
        tiny = 8.0 * np.finfo(float).eps * pk.box.lx
        theirs = {tuple(e): c for c, e in enumerate(net.edges.tolist())}
        ours = {tuple(e): c for c, e in enumerate(mine.edges.tolist())}
        for e in theirs.keys() - ours.keys():
            assert abs(net.overlaps[theirs[e]]) <= tiny, (fr.index, e, net.overlaps[theirs[e]])
        for e in ours.keys() - theirs.keys():
            assert abs(mine.overlaps[ours[e]]) <= tiny, (fr.index, e, mine.overlaps[ours[e]])
        worst["edges"] += len(theirs.keys() ^ ours.keys())
        both = sorted(theirs.keys() & ours.keys())
        if both:
            a = mine.forces[[ours[e] for e in both]]
            b = net.forces[[theirs[e] for e in both]]
            diff = float(np.max(np.abs(a - b)))
            assert diff <= tiny, (fr.index, diff)
            worst["recomputed"] = max(worst["recomputed"], diff)
        if fr.index % 10 == 0 or fr.index == len(expected) - 1:
            print(f"{fr.index:>5} {pk.phi:>8.4f} {len(net.edges):>8} {net.z:>6.3f} {str(net.jammed):>6} {p:>15.6e} "
                  f"{want['iters']:>10}")
        seen += 1
        last = fr
    assert seen == len(expected), f"{seen} frames in {dump}, {len(expected)} FRAME lines in {log}"

    locators = gg.io.index_frames(dump, local, potential="linear-spring")
    assert [(loc.index, loc.timestep) for loc in locators] == [(w["k"], w["step"]) for w in expected]
    again = gg.io.read_frame(locators[-1])
    assert np.array_equal(again.packing.positions, last.packing.positions)
    assert np.array_equal(again.network.forces, last.network.forces)

    print(f"{seen} frames read, every one checked: largest net force component {worst['fmax']:.2e} "
          f"(FIRE ftol {args.ftol:g}); worst relative difference of Gamma_N/2A from pvir {worst['pvir']:.1e}, "
          f"of the pair energy from pe {worst['pe']:.1e} (jammed frames); forces recomputed from the positions "
          f"differ from LAMMPS's by at most {worst['recomputed']:.1e} ({worst['edges']} contacts at an overlap of "
          f"a few ulps found by one side only); read_frame of the last frame agrees")
    return 0


if __name__ == "__main__":
    sys.exit(main())
