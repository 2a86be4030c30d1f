"""Why a and b near jamming come out below 2: the study's numbers examined, variation by variation (issue 26).

Makes (resumably) or reuses near-jamming ensembles under OUT (default
``bench-out/near_jamming``, git-ignored), samples Gamma_m of m-grain clusters
under each variation, fits a (and b) and prints the variation table in
markdown. Every error is from resampling *packings*: a by a bootstrap over the
packings of the set (the pooled fit redone on each replicate), b by a
delete-one-packing jackknife of the pair route (alpha_p from delta-alpha of
pairs, then alpha = C + b N'/Gamma_N); the library's own cluster-robust b
error is kept beside it in OUT/variations.json (``b_err_lib``).

The ensembles (``--quick``: N = 512 and 256, 6-8 packings each, m = 8 and 24,
under ``bench-out/near_jamming-quick``):

=================  =====  =====  ===================================================
folder             N      count  protocol
=================  =====  =====  ===================================================
jam-N4096          4096   16     ``gg.make_ensemble("jam", ...)``, today's defaults
linear-N4096       4096   16     jam, ``potential="linear-spring"``
jam-N1024          1024   64     the same: the seeds and targets of ``reproduce --scale paper``'s
linear-N1024       1024   64     jam, ``potential="linear-spring"``
slowfire-N1024     1024   22     jam, FIRE with 4x smaller time steps
compress-N1024     1024   8      plain compression from phi = 0.80 (below phi_J; slow: 40-100 s a packing)
compress22-N1024   1024   22     the same at the 22 targets of decompress-N1024 and slowfire-N1024
decompress-N1024   1024   22     decompression from a jammed state at phi = 0.86
=================  =====  =====  ===================================================

and, with ``--quick`` only, ``dampedmd-N256`` (6 packings, the seeds and targets of ``linear-N256``): damped MD, ``frictional_jam`` at mu = 0 (the
linear spring of LAMMPS's granular law), the Gamma_N targets as pressures (too slow near jamming for N = 1024:
one packing at Gamma_N = 1e-5 took over 16 min).

All at seed 2015 with log-spaced targets Gamma_N = 1e-5 .. 1e-3 (member k of
K: ``member_target(1e-5, 1e-3, k, K)``, seed ``member_seed(2015, k)``), as
``granograph reproduce --scale paper``. ``--reuse DIR`` takes the jam folders
of a reproduce output (``DIR/ensembles/jam-N1024``, ``jam-N4096``) instead.

Usage::

    nice -n 10 python benchmarks/near_jamming_variations.py            # make what is missing, then the table
    nice -n 10 python benchmarks/near_jamming_variations.py --quick    # minutes: N = 256 and 512
    python benchmarks/near_jamming_variations.py --generate-only       # just the ensembles
    python benchmarks/near_jamming_variations.py --figure docs/near_jamming_a_vs_m.png
    python benchmarks/near_jamming_variations.py --figure-only docs/near_jamming_a_vs_m.png   # redraw

The results and the write-up: docs/physics.md, "Near jamming: why a and b come
out below 2". One core: every ensemble is made with ``workers=1``.

Cluster samples are cached under OUT/cache (one ``.npz`` per set, membership,
boundary rule and m; emptied when a set's packing files change), so a second
run only fits.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

import granograph as gg
from granograph.ensemble import block_side
from granograph.generate import FireParams, member_seed, member_target
from granograph.generate.initial import bidisperse

LO, HI = 1e-5, 1e-3
SEED = 2015
WINDOW = 0.1
#: the "slower quench": FIRE with every time step four times smaller than the default
SLOW_FIRE = FireParams(dt_start=0.025, dt_max=0.1, dt_min=0.0005)
#: packing fraction of the box that turns a Gamma_N target into a pressure for the damped-MD set (the jam sets'
#: mean phi_J)
PHI_J_BOX = 0.843

FULL = dict(
    sets={"jam-N1024": (1024, 64, "jam", {}),
          "linear-N1024": (1024, 64, "jam", {"potential": "linear-spring"}),
          # 22 packings: the targets of every third member of the 64; 8: of every ninth (the control rows)
          "compress-N1024": (1024, 8, "compress", {}),
          "compress22-N1024": (1024, 22, "compress", {}),
          "decompress-N1024": (1024, 22, "decompress", {}),
          "slowfire-N1024": (1024, 22, "jam", {"fire": SLOW_FIRE}),
          "jam-N4096": (4096, 16, "jam", {}),
          "linear-N4096": (4096, 16, "jam", {"potential": "linear-spring"})},
    big="jam-N4096", small="jam-N1024", m=(8, 24, 128), m_curve=(2, 4, 8, 16, 24, 48, 128, 256))
QUICK = dict(
    sets={"jam-N512": (512, 8, "jam", {}),
          "jam-N256": (256, 8, "jam", {}),
          "linear-N256": (256, 6, "jam", {"potential": "linear-spring"}),
          "slowfire-N256": (256, 6, "jam", {"fire": SLOW_FIRE}),
          "compress-N256": (256, 6, "compress", {}),
          "decompress-N256": (256, 6, "decompress", {}),
          # damped MD near jamming is slow (N = 1024, Gamma_N = 1e-5: one packing took over 16 min against
          # seconds for the jam search), so it runs at the quick scale's N = 256 only
          "dampedmd-N256": (256, 6, "dampedmd", {})},
    big="jam-N512", small="jam-N256", m=(8, 24), m_curve=(4, 8, 24))


# --------------------------------------------------------------------------------------------------
# protocols that the library does not have: compression from below, decompression from above
# --------------------------------------------------------------------------------------------------

def _scaled(pk: gg.Packing, phi: float) -> gg.Packing:
    k = math.sqrt(pk.phi / phi)
    return gg.Packing(pk.positions * k, pk.radii, gg.Box(pk.box.lx * k, pk.box.ly * k), pk.species)


def _state(pk: gg.Packing):
    net = gg.contacts(pk)
    return bool(net.jammed), float(net.gamma)


def _minimize(pk, potential, tol, polish, fire):
    return gg.relax(pk, potential, tol=tol, polish=polish, strict=False, fire=fire)


def bracket_protocol(n: int, target: float, seed: int, direction: str, *, potential="soft-sphere",
                     fire: FireParams = FireParams(), max_trials: int = 120) -> tuple[gg.Packing, dict]:
    """A packing jammed with Gamma_N within ``WINDOW`` of ``target``, reached by steps in one direction only.

    ``direction="compress"``: start unjammed at phi = 0.80 (a random state,
    minimized) and compress, every trial from the last state *below* the
    window: first by steps of 0.01 in phi until a trial lands above it, then
    by bisection of the bracket [last below, first above] in phi, so the
    accepted packing is always a compression of a below-window minimum.
    ``direction="decompress"``: the mirror image, from a jammed state at
    phi = 0.86, every trial a decompression of the last state *above* the
    window. Trials are FIRE minimizations to the relative residual 1e-6
    without polish, at most 200 000 steps (a trial cut short below the window
    is below it: the energy only falls, and Gamma_N <= c sqrt(2 N_c E)); an
    unjammed trial with Gamma_N at or above the window's low end has
    stalled on a floppy mode and counts as above. The packing in the window
    is then minimized to 1e-12 with the polish, as ``gg.jam`` does.
    """
    lo, hi = target * (1 - WINDOW), target * (1 + WINDOW)
    t0 = time.monotonic()
    compress = direction == "compress"
    phi0 = 0.80 if compress else 0.86

    def trial_at(pk, phi):
        return gg.relax(_scaled(pk, phi), potential, tol=1e-6, polish=False, strict=False, fire=fire,
                        max_steps=200000)

    base = gg.fixed_phi(n, phi0, rng=seed, potential=potential, strict=False, fire=fire, max_steps=30000)
    far = None  # the other end of the bracket in phi (above for a compression, below for a decompression)
    trials = 0
    while trials < max_trials:
        trials += 1
        if far is None:
            phi = base.phi + (0.01 if compress else -0.01)
        else:
            phi = 0.5 * (base.phi + far)
        trial = trial_at(base, phi)
        jammed, g = _state(trial)
        if jammed and lo <= g <= hi:
            final = gg.relax(trial, potential, tol=1e-12, polish=True, strict=False, fire=fire)
            jf, gf = _state(final)
            if jf and lo <= gf <= hi:
                return final, {"trials": trials, "phi": final.phi, "gamma": gf, "seconds": time.monotonic() - t0}
            trial, jammed, g = final, jf, gf
        above = (jammed and g > hi) or (not jammed and g >= lo)
        if above == compress:        # a trial on the far side: it narrows the bracket and is thrown away
            far = phi
        else:                        # a trial on the near side: the next trials start from it
            base = trial
        if far is not None and abs(far - base.phi) < 1e-13:
            far = None               # the bracket of an earlier base collapsed: step again from this one
    raise gg.ConvergenceError(f"{direction}: no packing in the window around {target:g} after {trials} trials")


def make_set(out: str, name: str, spec, progress=print) -> str:
    """Make (or resume) one ensemble folder; returns its path."""
    n, count, protocol, params = spec
    d = os.path.join(out, name)
    os.makedirs(d, exist_ok=True)
    if protocol == "jam":
        gg.make_ensemble("jam", count, d, seed=SEED, n=n, target_gamma=(LO, HI), workers=1, **params)
        return d
    if protocol == "dampedmd":
        # damped MD: granograph's frictional generator at mu = 0 (the linear spring of LAMMPS's granular
        # law, velocity Verlet with drag, compressed and relaxed), Gamma_N targets turned into pressures
        # with the box at phi = PHI_J_BOX
        radii = bidisperse(n, 1.4, 0.5)[0]
        area = float(np.pi * np.sum(radii ** 2)) / PHI_J_BOX
        gg.make_ensemble("frictional-jam", count, d, seed=SEED, n=n, mu=0.0,
                         target_pressure=(LO / (2 * area), HI / (2 * area)), compress_steps=20000, tail_stages=20,
                         frictionless_steps=2000, strict=False, workers=1, **params)
        return d
    manifest = os.path.join(d, "protocol.json")
    done = json.load(open(manifest)) if os.path.exists(manifest) else {}

    def record():
        tmp = manifest + ".tmp"
        with open(tmp, "w") as f:
            json.dump(done, f, indent=1)
        os.replace(tmp, manifest)
    for k in range(count):
        path = os.path.join(d, f"packing-{k:05d}.npz")
        if os.path.exists(path) and str(k) in done:
            continue
        target = member_target(LO, HI, k, count)
        if str(k) in done and "failed" in done[str(k)]:
            continue
        try:
            pk, info = bracket_protocol(n, target, member_seed(SEED, k), protocol, **params)
        except gg.ConvergenceError as err:  # counted in the manifest and left out, never retried silently
            done[str(k)] = {"failed": str(err), "target": target, "seed": member_seed(SEED, k)}
            progress(f"{name}: member {k} failed: {err}")
            record()
            continue
        pk.save(path)
        done[str(k)] = dict(info, target=target, seed=member_seed(SEED, k), protocol=protocol)
        record()
        progress(f"{name}: {k + 1}/{count} (phi {info['phi']:.5f}, Gamma_N {info['gamma']:.3g}, "
                 f"{info['trials']} trials, {info['seconds']:.0f} s)")
    return d


# --------------------------------------------------------------------------------------------------
# cluster samples: the library's memberships and the script's own
# --------------------------------------------------------------------------------------------------

class PackingData:
    """What every membership needs of one packing: positions, box, grain virials, contact graph."""

    def __init__(self, net: gg.ContactNetwork):
        from scipy import sparse

        pk = net.packing
        self.pos = np.asarray(pk.positions, np.float64)
        self.L = np.array([pk.box.lx, pk.box.ly])
        self.area = pk.box.lx * pk.box.ly
        s = gg.grain_stresses(net)
        self.gi = s[:, 0, 0] + s[:, 1, 1]               # grain virials; the half rule's Gamma_m is their sum
        self.nonrattler = ~np.asarray(net.rattlers, bool)
        self.n = pk.n
        self.n_nr = int(self.nonrattler.sum())
        self.gamma_n = float(self.gi.sum())
        e = np.asarray(net.edges)
        self.adj = sparse.csr_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(pk.n, pk.n))
        self.adj = self.adj + self.adj.T

    def blocks(self, seeds, m):
        side = block_side(m, self.n_nr, self.area)
        nb = np.maximum(2, np.floor(self.L / side)).astype(int)
        c = np.floor((self.pos[seeds] % self.L) / self.L * nb).astype(int)
        c = np.minimum(c, nb - 1)
        return c[:, 0] * nb[1] + c[:, 1]


def _members(data: PackingData, m: int, kind: str, chunk: int = 256):
    """(seeds, Gamma_m by the half rule) of the script's own memberships, one cluster per seed.

    ``disk``: the m non-rattlers whose centres lie nearest the seed's (the
    smallest disk about the seed holding m of them); ``disk-rattlers``: the
    same over all grains, rattlers included (they add m but no Gamma);
    ``graph``: growth in graph distance, whole shells of contact-graph hops
    from the seed first, nearest centres first within the last shell.
    """
    from scipy.sparse import csgraph

    seeds = np.flatnonzero(data.nonrattler)
    pool = np.arange(data.n) if kind == "disk-rattlers" else seeds
    out = np.empty(seeds.size)
    for s0 in range(0, seeds.size, chunk):
        sd = seeds[s0:s0 + chunk]
        d = data.pos[pool][None, :, :] - data.pos[sd][:, None, :]
        d -= data.L * np.round(d / data.L)
        r = np.hypot(d[..., 0], d[..., 1])
        if kind == "graph":
            hops = csgraph.shortest_path(data.adj, unweighted=True, indices=sd)[:, pool]
            key = hops + r / (2.0 * r.max() + 1.0)        # hops first, distance breaks ties within a shell
            key[~np.isfinite(hops)] = np.inf
        else:
            key = r
        take = np.argpartition(key, m - 1, axis=1)[:, :m]
        out[s0:s0 + sd.size] = data.gi[pool][take].sum(axis=1)
    return seeds, out


def _check_cache(cache: str, folder: str) -> None:
    """Empty ``cache`` when the set's packing files are not those it was made from (names, sizes, times)."""
    files = sorted(f for f in os.listdir(folder) if f.endswith(".npz"))
    sig = [[f, os.path.getsize(os.path.join(folder, f)), int(os.path.getmtime(os.path.join(folder, f)))]
           for f in files]
    mark = os.path.join(cache, "packings.json")
    if os.path.exists(mark) and json.load(open(mark)) == sig:
        return
    for f in os.listdir(cache):
        if f.endswith(".npz"):
            os.remove(os.path.join(cache, f))
    with open(mark + ".tmp", "w") as fh:
        json.dump(sig, fh)
    os.replace(mark + ".tmp", mark)


def samples(out: str, name: str, folder: str, membership: str, boundary: str, ms, log=print) -> dict:
    """{m: per-packing lists (gamma, x (N' scaling), blocks), n_nr, n, gamma_n} for one set and rule, cached."""
    cache = os.path.join(out, "cache", name)
    os.makedirs(cache, exist_ok=True)
    _check_cache(cache, folder)
    paths = {m: os.path.join(cache, f"{membership}-{boundary}-m{m}.npz") for m in ms}
    todo = [m for m in ms if not os.path.exists(paths[m])]
    if todo:
        t0 = time.monotonic()
        ens = gg.open_ensemble(folder)
        rows = np.flatnonzero(ens.usable)
        res = {m: dict(gamma=[], blocks=[], n_nr=[], n=[], gamma_n=[], phi=[], z=[]) for m in todo}
        if membership in ("grow", "disjoint"):
            sets = ens.samples(todo, method=membership, boundary=boundary)
            sets = sets if isinstance(sets, (list, tuple)) else [sets]
            for m, s in zip(todo, sets):
                for k in range(len(s)):
                    row = int(s.packings[k])
                    res[m]["gamma"].append(s.gamma_of(k))
                    res[m]["blocks"].append(s.blocks_of(k))
                    res[m]["n_nr"].append(int(s.n_nonrattlers[k]))
                    res[m]["n"].append(int(ens.table["n"][row]))
                    res[m]["gamma_n"].append(float(s.gamma_n[k]))
                    res[m]["phi"].append(float(ens.table["phi"][row]))
                    res[m]["z"].append(float(ens.table["z"][row]))
        else:
            if boundary != "half":
                raise ValueError("the script's own memberships sum grain virials: the half rule only")
            for row in rows:
                data = PackingData(ens.network(int(row)))
                for m in todo:
                    seeds, g = _members(data, m, membership)
                    r = res[m]
                    r["gamma"].append(g)
                    r["blocks"].append(data.blocks(seeds, m))
                    r["n_nr"].append(data.n_nr)
                    r["n"].append(data.n)
                    r["gamma_n"].append(data.gamma_n)
                    r["phi"].append(float(ens.table["phi"][row]))
                    r["z"].append(float(ens.table["z"][row]))
        for m in todo:
            r = res[m]
            sizes = np.array([g.size for g in r["gamma"]])
            np.savez(paths[m] + ".tmp.npz", gamma=np.concatenate(r["gamma"]), blocks=np.concatenate(r["blocks"]),
                     sizes=sizes, n_nr=np.array(r["n_nr"]), n=np.array(r["n"]), gamma_n=np.array(r["gamma_n"]),
                     phi=np.array(r["phi"]), z=np.array(r["z"]))
            os.replace(paths[m] + ".tmp.npz", paths[m])
        log(f"  sampled {name} {membership}/{boundary} m = {todo} in {time.monotonic() - t0:.0f} s")
    got = {}
    for m in ms:
        f = np.load(paths[m])
        cut = np.cumsum(f["sizes"])[:-1]
        got[m] = dict(gamma=np.split(f["gamma"], cut), blocks=np.split(f["blocks"], cut), n_nr=f["n_nr"],
                      n=f["n"], gamma_n=f["gamma_n"], phi=f["phi"], z=f["z"])
    return got


# --------------------------------------------------------------------------------------------------
# fits of a (four estimators) and of b (the pair route), errors from resampling packings
# --------------------------------------------------------------------------------------------------

def _a_ml(xs, m):
    return gg.stats.fit_gamma_law(np.concatenate(xs), m).a


def _a_moment(xs, m):
    x = np.concatenate(xs)
    return float(x.mean() / x.var())


def _a_lsq(xs, m, bins=40, min_count=5, weighted=False):
    """Least squares of log P(x) = c + a (m log x - x) on a histogram (bins from the 0.1 % to 99.9 % points).

    Unweighted (the usual method of the time), or with ``weighted`` each bin by its count (var log P = 1 /
    count): close to binned ML.
    """
    x = np.concatenate(xs)
    edges = np.linspace(*np.quantile(x, [0.001, 0.999]), bins + 1)
    cnt, _ = np.histogram(x, edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    ok = cnt >= min_count
    p = cnt[ok] / (cnt.sum() * np.diff(edges)[ok])
    u = m * np.log(mid[ok]) - mid[ok]
    w = np.sqrt(cnt[ok]) if weighted else np.ones(u.size)
    A = np.column_stack([np.ones(u.size), u]) * w[:, None]
    return float(np.linalg.lstsq(A, np.log(p) * w, rcond=None)[0][1])


def _a_lsq_weighted(xs, m, bins=40, min_count=5):
    return _a_lsq(xs, m, bins, min_count, weighted=True)


def _a_iqr(xs, m):
    """The a whose gamma law (shape m a + 1, rate a) has the data's interquartile range: the central width
    that a collapse drawn on linear axes shows, blind to the tails."""
    from scipy import optimize, stats as sps

    x = np.concatenate(xs)
    q1, q3 = np.quantile(x, [0.25, 0.75])

    def gap(a):
        law = sps.gamma(m * a + 1, scale=1 / a)
        return (law.ppf(0.75) - law.ppf(0.25)) - (q3 - q1)

    return float(optimize.brentq(gap, 0.02, 200.0, xtol=1e-10))


def _a_beta(xs, m, nns):
    """ML a of the finite-N' law: x / N' ~ Beta(m a + 1, (N' - m) a + 1) (Omega_m Omega_{N'-m} without the m << N' step)."""
    from scipy import optimize, special

    t = [(np.log(x / nn), np.log1p(-x / nn), nn) for x, nn in zip(xs, nns)]

    def nll(a):
        s = 0.0
        for lx, l1, nn in t:
            p, q = m * a + 1.0, (nn - m) * a + 1.0
            s -= (p - 1) * lx.sum() + (q - 1) * l1.sum() - lx.size * special.betaln(p, q)
        return s

    return float(optimize.minimize_scalar(nll, bounds=(0.05, 50.0), method="bounded",
                                          options={"xatol": 1e-7}).x)


FITS = {"ml": _a_ml, "lsq": _a_lsq, "lsq-w": _a_lsq_weighted, "moment": _a_moment, "iqr": _a_iqr, "beta": None}


def a_fit(xs, m, fit, nns, n_boot, rng):
    """(a, bootstrap error over packings) of the pooled samples ``xs`` (one array per packing)."""
    def one(idx):
        sub = [xs[i] for i in idx]
        return _a_beta(sub, m, [nns[i] for i in idx]) if fit == "beta" else FITS[fit](sub, m)

    P = len(xs)
    a = one(np.arange(P))
    boot = [one(rng.integers(0, P, P)) for _ in range(n_boot)]
    return a, float(np.std(boot, ddof=1))


def b_fit(gammas, blocks, nn, gn, neighbours=3, trim=0.0):
    """(b, jackknife error over packings, library error) of alpha = C + b N'/Gamma_N from the pair route.

    ``trim > 0``: each pair's tilt is fitted on the Gamma_m of both packings that lie between the
    ``trim`` and ``1 - trim`` quantiles of the pair's pooled samples (one window in Gamma_m for both,
    so log P_p / P_q = -delta-alpha Gamma + const still holds there): the central part only.
    """
    P = len(gammas)
    order = np.argsort(gn / nn, kind="stable")
    pairs, d, e = [], [], []
    for i in range(P):
        for j in range(i + 1, min(P, i + 1 + neighbours)):
            p, q = int(order[i]), int(order[j])
            gp, gq, bp, bq = gammas[p], gammas[q], blocks[p], blocks[q]
            if trim > 0:
                lo, hi = np.quantile(np.concatenate([gp, gq]), [trim, 1 - trim])
                kp, kq = (gp >= lo) & (gp <= hi), (gq >= lo) & (gq <= hi)
                gp, gq, bp, bq = gp[kp], gq[kq], bp[kp], bq[kq]
            try:
                r = gg.stats.delta_alpha_tilt(gp, gq, blocks_p=bp, blocks_q=bq)
            except gg.GranographError:
                continue
            pairs.append((p, q)), d.append(r.delta_alpha), e.append(r.delta_alpha_err)
    pairs, d, e = np.array(pairs, np.int64).reshape(-1, 2), np.array(d), np.array(e)

    def fit(keep):
        where = np.full(P, -1, np.int64)
        where[keep] = np.arange(keep.size)
        use = (where[pairs[:, 0]] >= 0) & (where[pairs[:, 1]] >= 0)
        al = gg.stats.alphas_from_pairs(keep.size, where[pairs[use]], d[use], e[use])
        ok = np.flatnonzero(np.asarray(al.connected, bool) & np.isfinite(al.alpha))
        f = gg.stats.fit_alpha_gamma(al.alpha[ok], al.cov[np.ix_(ok, ok)], nn[keep][ok], gn[keep][ok])
        return f.b, f.b_err

    if len(pairs) < 2:
        return math.nan, math.nan, math.nan
    b, b_err = fit(np.arange(P))
    jack = []
    for j in range(P):
        try:
            jack.append(fit(np.delete(np.arange(P), j))[0])
        except gg.GranographError:
            pass
    jack = np.array(jack)
    k = jack.size
    return b, float(math.sqrt((k - 1) / k * np.sum((jack - jack.mean()) ** 2))), b_err


def evaluate(S: dict, m: int, *, scale="nprime", fit="ml", grange=None, want_b=True, n_boot=200, seed=0,
             b_trim=0.0) -> dict:
    """a (and b) of one set's samples ``S[m]`` under a scaling, estimator and Gamma_N range."""
    r = S[m]
    keep = np.arange(r["gamma_n"].size)
    if grange is not None and grange[0] == "every":
        keep = keep[::grange[1]]         # a subset at evenly spaced targets (member k, k + step, ...)
    elif grange is not None:
        keep = keep[(r["gamma_n"] >= grange[0]) & (r["gamma_n"] < grange[1])]
    gam = [r["gamma"][k] for k in keep]
    nn = r["n_nr"][keep].astype(float) if scale == "nprime" else r["n"][keep].astype(float)
    gn = r["gamma_n"][keep]
    xs = [g * n_ / G for g, n_, G in zip(gam, nn, gn)]
    a, a_err = a_fit(xs, m, fit, list(nn), n_boot if fit != "beta" else max(20, n_boot // 5),
                     np.random.default_rng(seed))
    out = dict(a=a, a_err=a_err, P=keep.size, x_mean_over_m=float(np.mean(np.concatenate(xs))) / m)
    if want_b:
        out["b"], out["b_err"], out["b_err_lib"] = b_fit(gam, [r["blocks"][k] for k in keep], nn, gn, trim=b_trim)
    return out


# --------------------------------------------------------------------------------------------------
# the table
# --------------------------------------------------------------------------------------------------

def grain_statistics(folder: str) -> dict:
    """One-grain facts behind a(m): the variance of x_1 = N' Gamma_i / Gamma_N over non-rattlers, and the
    correlation of x_1 across a contact (both pooled over packings; errors by a bootstrap over packings)."""
    ens = gg.open_ensemble(folder)
    per = []
    for row in np.flatnonzero(ens.usable):
        net = ens.network(int(row))
        d = PackingData(net)
        x = d.gi * d.n_nr / d.gamma_n
        e = np.asarray(net.edges)
        e = e[d.nonrattler[e[:, 0]] & d.nonrattler[e[:, 1]]]
        per.append((x[d.nonrattler], x[e[:, 0]], x[e[:, 1]]))

    def stats(idx):
        x1 = np.concatenate([per[i][0] for i in idx])
        u = np.concatenate([np.concatenate([per[i][1], per[i][2]]) for i in idx])
        v = np.concatenate([np.concatenate([per[i][2], per[i][1]]) for i in idx])
        return np.array([x1.var(), np.corrcoef(u, v)[0, 1]])

    P = len(per)
    rng = np.random.default_rng(1)
    val = stats(np.arange(P))
    boot = np.array([stats(rng.integers(0, P, P)) for _ in range(100)])
    err = boot.std(axis=0, ddof=1)
    return {"var_x1": float(val[0]), "var_x1_err": float(err[0]), "corr_contact": float(val[1]),
            "corr_contact_err": float(err[1]), "P": P}


def ks_table(S: dict, ms) -> list:
    """For the pooled x of each m: the ML a, and the Kolmogorov-Smirnov distance of the data from the gamma
    law at the fitted a and at a = 2 (the study's), with the relative width sqrt(var x / m) of data and laws."""
    from scipy import stats as sps

    out = []
    for m in ms:
        r = S[m]
        x = np.concatenate([g * n_ / G for g, n_, G in zip(r["gamma"], r["n_nr"], r["gamma_n"])])
        a = gg.stats.fit_gamma_law(x, m).a
        ks = [float(sps.kstest(x, sps.gamma(m * aa + 1, scale=1 / aa).cdf).statistic) for aa in (a, 2.0)]
        out.append({"m": m, "a": a, "ks_fit": ks[0], "ks_2": ks[1], "sd_data": float(x.std()),
                    "sd_fit": math.sqrt(m * a + 1) / a, "sd_2": math.sqrt(2 * m + 1) / 2, "n": x.size})
    return out


def paired_difference(S1: dict, S2: dict, ms, n_boot=200, fit="ml") -> list:
    """a of set 2 minus a of set 1, members paired (the same seed and target, file by file), with a bootstrap
    over members that resamples both sets alike; None where the sets do not pair (different packings used)."""
    out = []
    for m in ms:
        r1, r2 = S1[m], S2[m]
        if r1["gamma_n"].size != r2["gamma_n"].size:
            out.append(None)
            continue
        x1 = [g * n_ / G for g, n_, G in zip(r1["gamma"], r1["n_nr"], r1["gamma_n"])]
        x2 = [g * n_ / G for g, n_, G in zip(r2["gamma"], r2["n_nr"], r2["gamma_n"])]
        P = len(x1)
        rng = np.random.default_rng(3)
        d = FITS[fit](x2, m) - FITS[fit](x1, m)
        boot = []
        for _ in range(n_boot):
            i = rng.integers(0, P, P)
            boot.append(FITS[fit]([x2[k] for k in i], m) - FITS[fit]([x1[k] for k in i], m))
        out.append((m, d, float(np.std(boot, ddof=1))))
    return out


def variations(cfg):
    """(label, set, membership, boundary, scale, fit, Gamma_N range, b) of every row, defaults first.

    ``b``: False (a only), True (b by the pair route), or a number: the pair route on the central part
    of each pair's samples, that fraction cut from each end (:func:`b_fit`'s ``trim``).
    """
    big, small = cfg["big"], cfg["small"]
    sets = cfg["sets"]
    rows = []
    for s in (big, small):
        n = sets[s][0]
        rows += [
            (f"N={n} defaults (jam, soft-sphere, grow, half, x=N'G/G_N, ML)", s, "grow", "half", "nprime", "ml", None, True),
            (f"N={n} membership: disjoint partition", s, "disjoint", "half", "nprime", "ml", None, True),
            (f"N={n} membership: disk (m nearest centres)", s, "disk", "half", "nprime", "ml", None, True),
            (f"N={n} membership: graph-distance growth", s, "graph", "half", "nprime", "ml", None, True),
            (f"N={n} membership: disk, rattlers counted (x = N G/G_N)", s, "disk-rattlers", "half", "n", "ml", None, True),
            (f"N={n} boundary: full", s, "grow", "full", "nprime", "ml", None, True),
            (f"N={n} boundary: drop", s, "grow", "drop", "nprime", "ml", None, True),
            (f"N={n} x = N G_m/G_N (rattlers in N)", s, "grow", "half", "n", "ml", None, True),
            (f"N={n} fit: least squares on log P (histogram)", s, "grow", "half", "nprime", "lsq", None, False),
            (f"N={n} fit: least squares on log P, count-weighted", s, "grow", "half", "nprime", "lsq-w", None, False),
            (f"N={n} fit: moment relation a = <x>/var x", s, "grow", "half", "nprime", "moment", None, False),
            (f"N={n} fit: central width (interquartile range)", s, "grow", "half", "nprime", "iqr", None, False),
            (f"N={n} fit: finite-N' law (beta, ML)", s, "grow", "half", "nprime", "beta", None, False),
            (f"N={n} Gamma_N 1e-5..1e-4", s, "grow", "half", "nprime", "ml", (0, 1e-4), True),
            (f"N={n} Gamma_N 1e-4..1e-3", s, "grow", "half", "nprime", "ml", (1e-4, np.inf), True),
        ]
        rows += [
            (f"N={n} b: tilt on the central 80 % of each pair", s, "grow", "half", "nprime", "ml", None, 0.1),
            (f"N={n} b: tilt on the central 50 % of each pair", s, "grow", "half", "nprime", "ml", None, 0.25),
            (f"N={n} combo: central a (IQR) + central b (50 %)", s, "grow", "half", "nprime", "iqr", None, 0.25),
            (f"N={n} combo: disk-rattlers, x = N G/G_N, IQR a, central b", s, "disk-rattlers", "half", "n", "iqr",
             None, 0.25),
        ]
        # combinations: the boundary rule with the N scaling and the histogram fit
        rows += [
            (f"N={n} combo: full + x = N G/G_N", s, "grow", "full", "n", "ml", None, True),
            (f"N={n} combo: full + lsq fit", s, "grow", "full", "nprime", "lsq", None, False),
            (f"N={n} combo: disjoint + lsq fit", s, "disjoint", "half", "nprime", "lsq", None, False),
            (f"N={n} combo: disk-rattlers + lsq fit", s, "disk-rattlers", "half", "n", "lsq", None, False),
        ]
    n_s = sets[small][0]
    lin = [k for k, v in sets.items() if v[3].get("potential") == "linear-spring"]
    for s in lin:
        n_l = sets[s][0]
        rows += [(f"N={n_l} combo: linear-spring + central width (IQR) a + central b", s, "grow", "half", "nprime",
                  "iqr", None, 0.25),
                 (f"N={n_l} combo: linear-spring + finite-N' law", s, "grow", "half", "nprime", "beta", None, False),
                 (f"N={n_l} combo: linear-spring, Gamma_N 1e-5..1e-4", s, "grow", "half", "nprime", "ml", (0, 1e-4),
                  True),
                 (f"N={n_l} combo: linear-spring, Gamma_N 1e-4..1e-3", s, "grow", "half", "nprime", "ml",
                  (1e-4, np.inf), True)]
    few = sorted({v[1] for k, v in sets.items() if v[0] == n_s and k != small and v[1] < sets[small][1]})
    for count in few:  # the default set cut to the targets of each smaller set: its like-for-like comparison
        if count > 1 and (sets[small][1] - 1) % (count - 1) == 0:
            step = (sets[small][1] - 1) // (count - 1)
            rows.append((f"N={n_s} control: defaults, the {count} packings at the targets of the small sets",
                         small, "grow", "half", "nprime", "ml", ("every", step), True))
    for s, (n, _, protocol, params) in sets.items():
        if s in (big, small):
            continue
        names = {"dampedmd": "damped MD, linear spring (the granular law at mu = 0)"}
        what = {"linear-spring": "potential: linear-spring"}.get(params.get("potential"), None) or \
            ("protocol: slower quench (FIRE dt / 4)" if "fire" in params else
             f"protocol: {names.get(protocol, protocol)} ({sets[s][1]} packings)")
        rows.append((f"N={n} {what}", s, "grow", "half", "nprime", "ml", None, True))
    rows.append((f"N={n_s} combo: linear-spring + full + x = N G/G_N", [k for k, v in sets.items()
                 if v[3].get("potential") == "linear-spring"][0], "grow", "full", "n", "ml", None, True))
    return rows


def pairings(cfg) -> list:
    """``(set, base)`` of the sets compared member by member (the same seeds and targets, one change): each
    linear-spring set against the default set of its N, each damped-MD set against the linear-spring FIRE set
    of its N and count."""
    sets = cfg["sets"]
    out = []
    for s, v in sets.items():
        if v[3].get("potential") == "linear-spring":
            out.append((s, cfg["big"] if v[0] == sets[cfg["big"]][0] else cfg["small"]))
        elif v[2] == "dampedmd":
            twin = [k for k, w in sets.items() if w[2] == "jam" and w[:2] == v[:2]
                    and w[3].get("potential") == "linear-spring"]
            if twin:
                out.append((s, twin[0]))
    return out


def fmt(v, e):
    if not np.isfinite(v):
        return "-"
    return f"{v:.3f} ± {e:.3f}" if np.isfinite(e) else f"{v:.3f}"


def run(args):
    cfg = QUICK if args.quick else FULL
    out = args.out if args.out else ("bench-out/near_jamming-quick" if args.quick else "bench-out/near_jamming")
    if args.figure_only:
        with open(os.path.join(out, "variations.json")) as f:
            curve = json.load(f)["curve"]
        figure({k: v for k, v in curve.items() if not k.startswith("compress")}, args.figure_only)
        return
    os.makedirs(out, exist_ok=True)
    log = lambda s: print(s, file=sys.stderr, flush=True)
    folders = {}
    for name, spec in cfg["sets"].items():
        if args.sets and name not in args.sets:
            continue
        reuse = os.path.join(args.reuse, "ensembles", name) if args.reuse else None
        if reuse and os.path.isdir(reuse):
            folders[name] = reuse
            continue
        if args.skip_missing and not os.path.isdir(os.path.join(out, name)):
            continue
        if args.no_generate:
            folders[name] = os.path.join(out, name)
            continue
        log(f"ensemble {name} ...")
        folders[name] = make_set(out, name, spec, progress=log)
    if args.generate_only:
        return
    ms = cfg["m"]
    results = []
    t0 = time.monotonic()
    for label, s, memb, bnd, scale, fit, grange, want_b in variations(cfg):
        if s not in folders:
            log(f"skip {label}: no ensemble {s}")
            continue
        S = samples(out, s, folders[s], memb, bnd, ms, log)
        row = {"label": label, "set": s, "P": None, "phi": float(np.mean(S[ms[0]]["phi"])),
               "phi_sd": float(np.std(S[ms[0]]["phi"], ddof=1)), "z": float(np.mean(S[ms[0]]["z"]))}
        for m in ms:
            trim = want_b if not isinstance(want_b, bool) else 0.0
            r = evaluate(S, m, scale=scale, fit=fit, grange=grange, want_b=bool(want_b), n_boot=args.boot,
                         b_trim=trim)
            row[m] = r
            row["P"] = r["P"]
        results.append(row)
        log(f"  {label}: " + ", ".join(f"a{m} {row[m]['a']:.3f}" for m in ms) + f"  [{time.monotonic() - t0:.0f} s]")
    curve = {}
    small_sets = [k for k, v in cfg["sets"].items() if v[0] == cfg["sets"][cfg["small"]][0] and k != cfg["small"]]
    specs = [(cfg["big"], "grow", "ml"), (cfg["big"], "grow", "beta"), (cfg["big"], "grow", "iqr"),
             (cfg["big"], "disjoint", "ml"), (cfg["big"], "disk", "ml"), (cfg["small"], "grow", "ml"),
             (cfg["small"], "grow", "iqr")] + [(k, "grow", "ml") for k in small_sets
                                               if cfg["sets"][k][3].get("potential")] \
        + [(k, "grow", "ml") for k, v in cfg["sets"].items()
           if v[0] == cfg["sets"][cfg["big"]][0] and k != cfg["big"] and v[3].get("potential")]
    names = {"ml": "ML", "beta": "finite-N' law, ML", "iqr": "central width (IQR)"}
    for s, memb, fit in specs:
        if s not in folders:
            continue
        S = samples(out, s, folders[s], memb, "half", cfg["m_curve"], log)
        curve[f"{s}: {memb}, {names[fit]}"] = {int(m): evaluate(S, m, fit=fit, want_b=False, n_boot=args.boot)
                                               for m in cfg["m_curve"]}
    extra = {}
    for s in (cfg["big"], cfg["small"], *[k for k, v in cfg["sets"].items() if v[3].get("potential")]):
        if s in folders:
            S = samples(out, s, folders[s], "grow", "half", ms, log)
            extra[s] = {"grain": grain_statistics(folders[s]), "ks": ks_table(S, ms)}
    paired = {}
    for s, base in pairings(cfg):
        if s in folders and base in folders:
            A = samples(out, base, folders[base], "grow", "half", ms, log)
            B = samples(out, s, folders[s], "grow", "half", ms, log)
            paired[s] = {"base": base, **{fit: paired_difference(A, B, ms, n_boot=args.boot, fit=fit)
                                          for fit in ("ml", "iqr")}}
    with open(os.path.join(out, "variations.json"), "w") as f:
        json.dump({"rows": [{k if isinstance(k, str) else f"m{k}": v for k, v in r.items()} for r in results],
                   "curve": curve, "extra": extra, "paired": paired}, f, indent=1, default=float)
    print_table(results, ms, curve)
    for s, byfit in paired.items():
        print()
        print(f"{s} minus {byfit['base']}, members paired (same seed, same target Gamma_N): a difference")
        print("| estimator | " + " | ".join(f"m = {m}" for m in ms) + " |")
        print("|---|" + "---|" * len(ms))
        for fit, rows_ in byfit.items():
            if fit == "base":
                continue
            print(f"| {fit} | " + " | ".join("-" if r is None else f"{r[1]:+.3f} ± {r[2]:.3f}" for r in rows_) + " |")
    print()
    print("one grain: var x_1 and the correlation of x_1 across a contact; the gamma law at the fitted a and at a = 2")
    print("| set | var x_1 | corr across a contact | m | a (ML) | KS, fitted a | KS, a = 2 | sd x: data / law at a / law at 2 |")
    print("|---|---|---|---|---|---|---|---|")
    for s, e in extra.items():
        g = e["grain"]
        for k in e["ks"]:
            print(f"| {s} | {fmt(g['var_x1'], g['var_x1_err'])} | {fmt(g['corr_contact'], g['corr_contact_err'])} | "
                  f"{k['m']} | {k['a']:.3f} | {k['ks_fit']:.4f} | {k['ks_2']:.4f} | "
                  f"{k['sd_data']:.3f} / {k['sd_fit']:.3f} / {k['sd_2']:.3f} |")
    if args.figure:
        figure(curve, args.figure)


def print_table(results, ms, curve):
    head = "| variation | P | " + " | ".join(f"a, m = {m}" for m in ms) + " | " + \
        " | ".join(f"b, m = {m}" for m in ms) + " |"
    print(head)
    print("|" + "---|" * (2 + 2 * len(ms)))
    for r in results:
        a = [fmt(r[m]["a"], r[m]["a_err"]) for m in ms]
        b = [fmt(r[m].get("b", math.nan), r[m].get("b_err", math.nan)) for m in ms]
        print(f"| {r['label']} | {r['P']} | " + " | ".join(a) + " | " + " | ".join(b) + " |")
    print()
    print("| set | phi (mean ± sd over packings) | <z> |")
    print("|---|---|---|")
    seen = set()
    for r in results:
        if r["set"] in seen:
            continue
        seen.add(r["set"])
        print(f"| {r['set']} | {r['phi']:.4f} ± {r['phi_sd']:.4f} | {r['z']:.3f} |")
    print()
    print("a against m (half rule, x = N' G/G_N; bootstrap over packings); a_inf: a(m) = a_inf + c m^-1/2 fitted over m >= 8")
    mc = sorted(next(iter(curve.values())).keys()) if curve else []
    print("| curve | " + " | ".join(f"m = {m}" for m in mc) + " | a_inf |")
    print("|" + "---|" * (len(mc) + 2))
    for key, c in curve.items():
        ext = extrapolate(c)
        print(f"| {key} | " + " | ".join(fmt(c[m]["a"], c[m]["a_err"]) for m in mc) + f" | {fmt(*ext)} |")


def extrapolate(c):
    """a_inf and its error from a weighted fit a(m) = a_inf + c m^(-1/2) over m >= 8."""
    m = np.array([k for k in sorted(c) if k >= 8], float)
    if m.size < 3:
        return math.nan, math.nan
    a = np.array([c[int(k)]["a"] for k in m])
    e = np.array([c[int(k)]["a_err"] for k in m])
    A = np.column_stack([np.ones(m.size), m ** -0.5]) / e[:, None]
    coef, *_ = np.linalg.lstsq(A, a / e, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    return float(coef[0]), float(math.sqrt(cov[0, 0]))


def figure(curve, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9.0, 4.8))
    for key, c in curve.items():
        c = {int(k): v for k, v in c.items()}
        m = np.array(sorted(c))
        a = np.array([c[k]["a"] for k in m])
        e = np.array([c[k]["a_err"] for k in m])
        ls = "--" if "finite" in key else (":" if "IQR" in key else "-")
        ax.errorbar(m, a, e, marker="o", ms=4, capsize=2, label=key, ls=ls)
    ax.axhline(2.0, color="k", lw=0.8, ls=":", label="the study: a = 2")
    ax.set_xscale("log")
    ms = sorted({int(m) for c in curve.values() for m in c})
    ax.set_xticks(ms)
    ax.set_xticklabels([str(m) for m in ms])
    ax.minorticks_off()
    ax.set_xlabel("cluster size m")
    ax.set_ylabel("a of P_m(x) = C x^(m a) exp(-a x)")
    ax.set_title("near jamming, Gamma_N = 1e-5 .. 1e-3 (errors: bootstrap over packings)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=120)
    print(f"figure: {path}", file=sys.stderr)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="N = 256 and 512, a few packings, m = 8 and 24")
    p.add_argument("--out", help="folder of the ensembles and caches (git-ignored bench-out/...)")
    p.add_argument("--reuse", help="a `granograph reproduce` output folder whose jam ensembles to use")
    p.add_argument("--generate-only", action="store_true", help="make the ensembles, no table")
    p.add_argument("--no-generate", action="store_true", help="use the folders as they are (no new packings)")
    p.add_argument("--skip-missing", action="store_true", help="leave out sets whose folder does not exist")
    p.add_argument("--sets", nargs="+", help="only these ensembles (folder names), e.g. jam-N1024 linear-N1024")
    p.add_argument("--boot", type=int, default=200, help="bootstrap replicates over packings (200)")
    p.add_argument("--figure", help="write the figure of a against m to this PNG")
    p.add_argument("--figure-only", metavar="PNG", help="only redraw the figure from OUT/variations.json")
    run(p.parse_args(argv))


if __name__ == "__main__":
    main()
