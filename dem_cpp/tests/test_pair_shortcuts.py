"""Two shortcuts of the seed law's pair loop, each a law parameter (default 1) measured against
the full computation (0):

- slab_test: a listed pair that is not touching and whose floes lie in separate horizontal slabs
  (each floe spans R2 + R1 sin(tilt) about its centre in z) skips the contact geometry. It must
  give bitwise the same state: layers of floes dropped on layers, tilted, landing on each other
  during the run, with pairs that start and stop touching.
- warm_rims: a touching pair's rim-to-rim closest-point search starts from the last step's
  pair instead of the centre-line angles. Newton then converges to the same pair from another
  start, so the state agrees to rounding, not bitwise; in a packed, jostling raft the difference
  stays at the rounding level over the steps measured."""

import numpy as np
import pytest

from floejam.dem import Engine

FIELDS = ("positions", "velocities", "angular_momenta", "orientations", "forces", "torques")


def layers(slab: bool, threads: int, warm: bool = True) -> Engine:
    """Three layers of 3 m and 4 m floes on offset lattices, 0.05-0.3 m apart vertically, tilted
    up to 0.08 rad, over a fixed floor floe, under gravity: the upper layers fall onto the lower
    ones, so pairs in separate slabs become touching ones and some bounce apart again."""
    rng = np.random.default_rng(11)
    law = {"E_contact": 1.0e7, "damping_ratio": 0.3, "kt_ratio": 0.6, "mu": 0.5, "fast_path": 1.0,
           "slab_test": 1.0 if slab else 0.0, "warm_rims": 1.0 if warm else 0.0}
    e = Engine(dt_s=1e-4, contact_law="seed/hopkins_daly", law_params=law, gravity=(0.0, 0.0, -9.81),
               skin_m=0.4, threads=threads)
    pos, dia = [], []
    for layer in range(3):
        gx, gy = np.meshgrid(np.arange(8) * 3.3 + 1.1 * layer, np.arange(6) * 3.3 + 0.7 * layer)
        n = gx.size
        d = rng.choice([3.0, 4.0], n)
        z = layer * 1.0 + rng.uniform(0.05, 0.3, n) * layer
        pos.append(np.c_[gx.ravel(), gy.ravel(), z])
        dia.append(d)
    pos, d = np.vstack(pos), np.concatenate(dia)
    n = len(d)
    axis = np.c_[rng.normal(size=(n, 2)), np.zeros(n)]
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    ang = rng.uniform(0.0, 0.08, n)
    quat = np.c_[np.cos(0.5 * ang), np.sin(0.5 * ang)[:, None] * axis]
    e.add_floes(np.arange(1, n + 1), pos, d / 3.0, 0.5, 917.0, orientations=quat,
                velocities=rng.normal(0.0, 0.1, (n, 3)), angular_velocities=rng.normal(0.0, 0.05, (n, 3)))
    e.add_floes(np.array([1000]), np.array([[12.0, 9.0, -1.05]]), 30.0, 0.5, 917.0, fixed=np.array([True]))
    e.set_time_step(min(2e-4, e.stable_time_step()["dt_max_s"]))
    return e


def slab_separated_pairs(e: Engine) -> int:
    """Pairs whose bounding spheres overlap and whose floes lie in separate horizontal slabs
    by more than the law's margin (what the slab test skips, if they are not touching)."""
    x, q = np.asarray(e.positions), np.asarray(e.orientations)
    r1, r2, rad = np.asarray(e.core_radii), np.asarray(e.dilations), np.asarray(e.radii)
    az = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    ext = r2 + r1 * np.sqrt(np.clip(1.0 - az**2, 0.0, None))
    i, j = np.triu_indices(len(x), 1)
    d = x[i] - x[j]
    near = np.einsum("ij,ij->i", d, d) < (rad[i] + rad[j]) ** 2
    apart = np.abs(d[:, 2]) > ext[i] + ext[j] + 1e-5
    return int(np.sum(near & apart))


def touching_pairs(e: Engine) -> set:
    c = e.contacts()
    return {(int(a), int(b)) for a, b in zip(c["id_a"], c["id_b"])}


@pytest.mark.parametrize("threads", [1, 2])
def test_slab_test_gives_the_full_pair_loop(threads):
    a, b = layers(True, threads), layers(False, threads)
    assert a.contact_law()["parameters"]["slab_test"] == 1.0
    assert b.contact_law()["parameters"]["slab_test"] == 0.0
    separated = [slab_separated_pairs(a)]
    first = touching_pairs(a)
    formed = set()
    for _ in range(8):
        a.run(250)
        b.run(250)
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
        separated.append(slab_separated_pairs(a))
        formed |= touching_pairs(a) - first
    # the scene does what it is for: many pairs in separate slabs, and the layers landing on
    # each other make new contacts during the run
    assert separated[0] > 50, separated
    assert len(formed) > 50, len(formed)


def raft(warm: bool) -> Engine:
    """A packed single layer of 3 m floes, tilted up to 0.05 rad and pushed together, so that
    most contacts are rim to rim between tilted disks (the general geometry, not the fast path)."""
    rng = np.random.default_rng(5)
    law = {"E_contact": 1.0e7, "damping_ratio": 0.5, "kt_ratio": 0.6, "mu": 0.5, "fast_path": 1.0,
           "warm_rims": 1.0 if warm else 0.0}
    e = Engine(dt_s=1e-4, contact_law="seed/hopkins_daly", law_params=law, gravity=(0.0, 0.0, 0.0),
               skin_m=0.3, threads=2)
    gx, gy = np.meshgrid(np.arange(10) * 2.97, np.arange(10) * 2.6)
    gx = gx + 1.485 * (np.arange(10)[:, None] % 2)
    n = gx.size
    pos = np.c_[gx.ravel(), gy.ravel(), rng.uniform(-0.05, 0.05, n)]
    axis = np.c_[rng.normal(size=(n, 2)), np.zeros(n)]
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    ang = rng.uniform(0.0, 0.05, n)
    quat = np.c_[np.cos(0.5 * ang), np.sin(0.5 * ang)[:, None] * axis]
    vel = -0.05 * (pos - pos.mean(axis=0)) * [1.0, 1.0, 0.0]
    e.add_floes(np.arange(1, n + 1), pos, 1.0, 0.5, 917.0, orientations=quat, velocities=vel)
    e.set_time_step(min(2e-4, e.stable_time_step()["dt_max_s"]))
    return e


def test_warm_rims_agree_to_rounding():
    a, b = raft(True), raft(False)
    assert a.contact_law()["parameters"]["warm_rims"] == 1.0
    assert b.contact_law()["parameters"]["warm_rims"] == 0.0
    worst, contacts = 0.0, []
    for _ in range(10):
        a.run(50)
        b.run(50)
        contacts.append(len(a.contacts()["id_a"]))
        worst = max(worst, float(np.abs(np.asarray(a.positions) - np.asarray(b.positions)).max()))
        f_scale = float(np.abs(np.asarray(b.forces)).max())
        assert np.abs(np.asarray(a.forces) - np.asarray(b.forces)).max() <= 1e-6 * f_scale
    assert min(contacts) > 150, contacts  # the raft is packed: many touching tilted pairs
    # Newton stops after a full step of at most 1e-9 rad (leaving about its square) or a step
    # below 1e-14 rad, so the two starts give contact points some 1e-14 m apart at every
    # evaluation; the raft amplifies such differences (a one-ulp change of
    # every velocity grows to 5e-12 m over these 500 steps, measured). A search converging to
    # another pair would differ by millimetres.
    assert worst < 1e-10, worst
