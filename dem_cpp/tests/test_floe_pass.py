"""The floe pass (Engine.floe_pass, engine/body_pass_floes.cpp): the body pass of every step of a
run under the splitting integrator in 3D without walls or fluid, specialised to it. It must
give bitwise the same state as the general body pass, with any thread count, with and without
structure contacts and fixed bodies, however a run is split into calls, and with floes removed
between runs; scenes it does not cover (walls, planar mode, the LAMMPS integrator) are unchanged."""

import numpy as np
import pytest

from floejam.dem import Engine

LAW = {"E_contact": 1.0e7, "damping_ratio": 0.5, "kt_ratio": 0.6, "mu": 0.5, "fast_path": 1.0}
FIELDS = ("positions", "velocities", "angular_momenta", "angular_velocities", "orientations", "forces")


def crowd(floe_pass: bool, threads: int, piers: bool = False, floor: bool = True) -> Engine:
    """Floes of two sizes on a lattice with small gaps, tilted and spinning, moving at random,
    falling under gravity onto a large fixed floe (when `floor`), so that many touch."""
    rng = np.random.default_rng(7)
    e = Engine(dt_s=1e-4, contact_law="seed/hopkins_daly", law_params=LAW, integrator="splitting",
               gravity=(0.0, 0.0, -9.81), skin_m=0.3, threads=threads)
    gx, gy = np.meshgrid(np.arange(12) * 4.2, np.arange(8) * 4.2)
    n = gx.size
    d = rng.choice([3.0, 4.0], n)
    pos = np.c_[gx.ravel(), gy.ravel(), rng.uniform(0.0, 0.3, n)]
    tilt_axis = np.c_[rng.normal(size=(n, 2)), np.zeros(n)]
    tilt_axis /= np.linalg.norm(tilt_axis, axis=1)[:, None]
    ang = rng.uniform(0, 0.1, n)
    quat = np.c_[np.cos(0.5 * ang), np.sin(0.5 * ang)[:, None] * tilt_axis]
    e.add_floes(np.arange(1, n + 1), pos, d / 3.0, d / 6.0, 917.0,
                velocities=rng.normal(0, 0.5, (n, 3)) * [1, 1, 0.2],
                angular_velocities=rng.normal(0, 0.2, (n, 3)), orientations=quat)
    if floor:
        e.add_floes(np.array([1000]), np.array([[23.0, 15.0, -1.6]]), 40.0, 1.0, 917.0, fixed=np.array([True]))
    if piers:
        e.add_piers(np.array([[10.5, 6.3], [27.3, 10.5]]), 0.8, -5.0, 10.0)
    e.set_time_step(min(2e-4, e.stable_time_step()["dt_max_s"]))
    e.floe_pass = floe_pass
    return e


def state(e: Engine) -> dict:
    return {f: np.array(getattr(e, f)) for f in FIELDS}


def assert_same(a: dict, b: dict):
    for f in FIELDS:
        assert np.array_equal(a[f], b[f]), f"{f}: largest difference {np.abs(a[f] - b[f]).max():.3e}"


@pytest.mark.parametrize("piers, floor", [(False, True), (True, True), (True, False)])
def test_bitwise_the_general_pass(piers, floor):
    ref = crowd(False, 1, piers, floor)
    ref.run(1500)
    assert len(ref.contacts()["id_a"]) >= (60 if floor else 2)  # the crowd is in contact
    for threads in (1, 2):
        e = crowd(True, threads, piers, floor)
        e.run(1500)
        assert_same(state(e), state(ref))


def test_split_runs_and_removal():
    ref = crowd(False, 2, piers=True)
    e = crowd(True, 2, piers=True)
    ref.run(900)
    for _ in range(3):
        e.run(300)
    assert_same(state(e), state(ref))
    for eng in (ref, e):
        eng.remove_floes(np.arange(1, 97, 7))
        eng.run(400)
    assert_same(state(e), state(ref))


def test_default_and_other_scenes_unchanged():
    e = crowd(True, 1)
    assert e.floe_pass is True and Engine(dt_s=1e-3, contact_law="seed/hopkins_daly", law_params=LAW).floe_pass is True
    # with a wall, in planar mode and under the LAMMPS integrator the general pass runs whatever
    # the switch says: the same results either way
    for kw in ({"wall": True}, {"planar": True}, {"integrator": "lammps_verlet"}):
        runs = []
        for on in (True, False):
            law = dict(LAW) if "integrator" not in kw else {"kn": 1e5, "gamma_n": 10.0, "mu": 0.5}
            eng = Engine(dt_s=1e-4, contact_law="seed/hopkins_daly" if "integrator" not in kw else "lammps/gran_hooke_history",
                         law_params=law, integrator=kw.get("integrator", "splitting"), planar=kw.get("planar", False),
                         gravity=(0.0, 0.0, -9.81) if not kw.get("planar") else (0.0, 0.0, 0.0), threads=1)
            rng = np.random.default_rng(3)
            pos = np.c_[rng.uniform(0, 12, 30), rng.uniform(0, 12, 30), np.zeros(30)]
            r1 = 0.0 if "integrator" in kw else 1.0
            eng.add_floes(np.arange(1, 31), pos, r1, 0.5, 917.0, velocities=rng.normal(0, 1.0, (30, 3)) * [1, 1, 0])
            if kw.get("wall"):
                eng.add_plane_wall((0.0, 0.0, -1.0), (0.0, 0.0, 1.0))
            eng.floe_pass = on
            eng.run(500)
            runs.append(state(eng))
        assert_same(runs[0], runs[1])
