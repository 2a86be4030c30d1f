"""granograph's granular kernel against LAMMPS 22 Jul 2025 ``pair_style granular`` (issue 25, part 4), without
LAMMPS: ``tests/data/lammps_granular_steps.json`` holds one state of 24 overlapping disks (positions, velocities,
angular velocities) and where LAMMPS took it (hooke + damping mass_velocity + tangential linear_history,
``fix nve/sphere disc``, ``fix viscous``, ``fix viscous/sphere``, ``fix deform ... remap x``): after one step,
after 200 steps with the drags, after 200 steps of compression. Made by
``tests/data/make_lammps_granular_steps.py``. A different relative tangential velocity (the arms to the
contact point instead of LAMMPS's radii), a drag missing from the forces at the start of a run, or the box
changed before the drift instead of at the end of the step (LAMMPS ``end_of_step``) each moves the result by
1e-6 to 1e-3, far above the round-off at which the two codes agree."""
import json
import os

import numpy as np
import pytest

from granograph._kernels.granular import granular_run, pair_forces

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "lammps_granular_steps.json")


@pytest.fixture(scope="module")
def record():
    with open(DATA) as fh:
        return json.load(fh)


def _run(record, case):
    s = record["start"]
    law = record["law"]
    pos, vel, omega = (np.array(s[k], float) for k in ("x", "v", "omega"))
    radii = np.array(s["radii"])
    mass = s["density"] * np.pi * radii ** 2
    side = s["side"]
    final = side if case["final_side"] is None else case["final_side"] * side
    n_ramp = 0 if case["final_side"] is None else case["steps"]
    out = granular_run((pos, vel, omega), (radii, mass, 0.5 * mass * radii ** 2),
                       (np.zeros(0, np.int64), np.zeros(0)),
                       (law["kn"], law["kt"], law["eta_n"], law["x_gamma_t"], law["mu"]),
                       (s["dt"], case["drag"], case["drag_rot"], 0.2), (side, side, final, final, n_ramp),
                       (case["steps"], 0.0, 1000, 0.0, 0.0, 0.0))
    return pos, vel, omega, out


@pytest.mark.parametrize("index", [0, 1, 2])
def test_the_kernel_follows_lammps_step_for_step(record, index):
    case = record["cases"][index]
    lmp = case["lammps"]
    pos, vel, omega, out = _run(record, case)
    side = out[3]
    assert side == pytest.approx(lmp["side"], rel=1e-15)
    d = pos - np.array(lmp["x"])
    d -= side * np.round(d / side)  # LAMMPS wraps at its own rebuilds
    v = np.array(lmp["v"])
    w = np.array(lmp["omega"])
    assert np.abs(d).max() <= 1e-12, case["name"]
    assert np.abs(vel - v).max() <= 1e-12 * np.abs(v).max(), case["name"]
    assert np.abs(omega - w).max() <= 1e-12 * np.abs(w).max(), case["name"]
    # the state moved, with contacts to the end; from the start both branches of the law (sticking and
    # sliding) are taken
    assert np.abs(v - np.array(record["start"]["v"])).max() > 1e-4
    n_contacts, n_sliding = out[7][4], out[7][5]
    assert n_contacts >= 20 and (n_contacts > n_sliding > 0 or index > 0)


def test_one_pair_by_hand_from_lammps_formulas():
    """One sticking step of two disks, from the formulas of the LAMMPS docs (pair_style granular): with
    ``dx = x_i - x_j``, ``n = dx / r``, ``v_r = v_i - v_j``, ``v_t = v_r - (v_r . n) n - (R_i w_i + R_j w_j) x n``,
    ``xi += v_t dt``, ``F_t = -k_t xi - x_gamma_t eta_n m_eff v_t`` on i, torque on i ``-(R_i - delta/2) n x F_t``."""
    ri, rj = 0.5, 0.35714285714285715
    xi_, xj = np.array([2.0, 2.0]), np.array([2.8, 2.1])
    vi, vj = np.array([0.01, -0.02]), np.array([-0.03, 0.05])
    wi, wj = 0.1, -0.2
    kn, kt, eta, xgt, mu, dt = 1.0, 0.5, 0.5, 1.0, 0.5, 0.05
    mi, mj = np.pi * ri ** 2, np.pi * rj ** 2
    meff = mi * mj / (mi + mj)
    dx = np.r_[xi_ - xj, 0.0]
    r = np.linalg.norm(dx)
    n = dx / r
    delta = ri + rj - r
    vr = np.r_[vi - vj, 0.0]
    vn = vr @ n
    wr = np.array([0.0, 0.0, ri * wi + rj * wj])
    vt = vr - vn * n - np.cross(wr, n)
    fn = kn * delta - eta * meff * vn
    hist = dt * vt  # from zero
    fs = -kt * hist - xgt * eta * meff * vt
    assert np.linalg.norm(fs) < mu * fn  # sticking
    f_on_i = fn * n + fs
    tq_i = -(ri - delta / 2) * np.cross(n, fs)[2]
    tq_j = -(rj - delta / 2) * np.cross(n, fs)[2]
    # granograph: pair (first = i, second = j), scalar history along t = (-n_y, n_x) of n from i to j
    pos = np.array([xi_, xj])
    force, torque = np.zeros((2, 2)), np.zeros(2)
    h = np.zeros(1)
    pairs = (np.array([0]), np.array([1]), np.array([0]), np.array([0]), np.array([ri + rj]), 10.0, 10.0)
    pair_forces(pos, (np.array([vi, vj]), np.array([wi, wj])), (np.array([ri, rj]), np.array([mi, mj])), pairs, h,
                (kn, kt, eta, xgt, mu), dt, (force, torque))
    np.testing.assert_allclose(force[0], f_on_i[:2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(force[1], -f_on_i[:2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(torque, [tq_i, tq_j], rtol=0, atol=1e-16)
    # the history vector of LAMMPS is -xi t (t of the normal from i to j): the same spring
    t = np.array([n[1], -n[0]])  # n here points from j to i, so t_ij = (-n_ij,y, n_ij,x) = (n_y, -n_x)
    np.testing.assert_allclose(-h[0] * t, hist[:2], rtol=0, atol=1e-17)


def test_the_whole_protocol_gives_lammps_packings():
    """The protocol of ``shared/peers/frictional_packing.in`` (frictionless damped dynamics from the random
    start, compression with the decelerating tail, relaxation) run by granograph from the same seeded starts as
    LAMMPS (``tests/data/lammps_frictional_n64.json``): the same static packings up to the chaos of the
    dynamics, P within 2 % and z within 0.05 seed by seed. With FIRE as the frictionless stage (a zero-energy
    state whose grains touch, z ~ 3.2 near-contacts a grain) P came out 35-45 % higher and z 0.15 higher."""
    import granograph as gg

    path = os.path.join(os.path.dirname(DATA), "lammps_frictional_n64.json")
    with open(path) as fh:
        ref = json.load(fh)
    p = dict(ref["protocol"])
    n, phi = p.pop("n"), p.pop("phi")
    for run in ref["runs"]:
        pk = gg.frictional_fixed_phi(n, phi, run["mu"], rng=run["seed"], **p)
        net = gg.frictional_contacts(pk)
        assert pk.metadata["status"] == "converged"
        assert net.pressure == pytest.approx(run["pressure"], rel=0.02), run
        assert abs(net.z - run["z"]) <= 0.05, run
