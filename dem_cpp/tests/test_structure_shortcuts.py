"""Two shortcuts of the structure pass, each a seed law parameter (default 1) against the full
computation (0), each giving bitwise the same state.

plane_cull: a
bed, bank or plate triangle whose plane lies farther from a floe's centre than the floe reaches
along the plane's normal (R1 sin(angle between the floe's axis and the normal) + R2, plus 1e-5 m)
cannot touch the floe, so its contact geometry is skipped.

structure_cache: a floe keeps the structures whose boxes meet its box widened by 0.5 m and takes
its candidates from them while its own box stays inside the widened one, instead of querying the
grid at every step; structures added during the run make every kept list stale.

The scene: a trapezoidal channel of 2.5:1 banks and a flat bed, lofted in 4 m strips so that
each triangle's bounding box is tall and many floes lie inside the boxes of bank triangles they
are far from (what the cull skips), with tilted 3 m and 8 m floes dropped onto the banks and the
bed and sliding down the banks with friction."""

import numpy as np
import pytest

from floejam.dem import Engine

FIELDS = ("positions", "velocities", "angular_momenta", "orientations", "forces", "torques")
# the section: offset (m) and height (m) of the bank tops, the bank toes and the bed
SECTION = np.array([[-20.0, 8.0], [-10.0, 4.0], [10.0, 4.0], [20.0, 8.0]])
SECTION[:, 1] -= 4.0   # bed at z = 0, bank tops at z = 4 m (2.5:1 banks)


def channel_triangles(length_m: float = 40.0, strip_m: float = 4.0) -> np.ndarray:
    tris = []
    for x0 in np.arange(0.0, length_m, strip_m):
        x1 = x0 + strip_m
        for (y0, z0), (y1, z1) in zip(SECTION[:-1], SECTION[1:]):
            a, b = np.array([x0, y0, z0]), np.array([x0, y1, z1])
            c, d = np.array([x1, y1, z1]), np.array([x1, y0, z0])
            tris += [[a, b, c], [a, c, d]]
    return np.array(tris)


def scene(cull: bool, threads: int, cache: bool = True) -> Engine:
    rng = np.random.default_rng(5)
    law = {"E_contact": 1.0e7, "damping_ratio": 0.5, "kt_ratio": 0.6, "mu": 0.5, "fast_path": 1.0,
           "bed_friction": 0.3, "plane_cull": 1.0 if cull else 0.0,
           "structure_cache": 1.0 if cache else 0.0}
    e = Engine(dt_s=1e-4, contact_law="seed/hopkins_daly", law_params=law,
               gravity=(0.0, 0.0, -9.81), skin_m=0.4, threads=threads)
    e.add_triangles(channel_triangles())
    gx, gy = np.meshgrid(np.arange(4.0, 38.0, 4.5), np.arange(-17.0, 17.5, 4.2))
    x, y = gx.ravel(), gy.ravel()
    n = x.size
    ground = np.interp(np.abs(y), [0.0, 10.0, 20.0], [0.0, 0.0, 4.0])
    d = rng.choice([3.0, 3.0, 8.0], n)
    z = ground + 0.5 + 0.4 * d + rng.uniform(0.05, 0.4, n)   # clear of the bank at the start
    axis = np.c_[rng.normal(size=(n, 2)), np.zeros(n)]
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    ang = rng.uniform(0.0, 0.3, n)
    quat = np.c_[np.cos(0.5 * ang), np.sin(0.5 * ang)[:, None] * axis]
    e.add_floes(np.arange(1, n + 1), np.c_[x, y, z], d / 2.0 - 0.5, 0.5, 917.0,
                orientations=quat, velocities=rng.normal(0.0, 0.2, (n, 3)))
    e.set_time_step(min(2e-4, e.stable_time_step()["dt_max_s"]))
    return e


def culled_candidates(e: Engine, tris: np.ndarray) -> int:
    """(floe, triangle) pairs whose bounding boxes meet and where the floe cannot reach the
    triangle's plane: what the cull skips."""
    x, q = np.asarray(e.positions), np.asarray(e.orientations)
    r1, r2, rad = np.asarray(e.core_radii), np.asarray(e.dilations), np.asarray(e.radii)
    w, qx, qy, qz = q.T
    axis = np.c_[2 * (qx * qz + w * qy), 2 * (qy * qz - w * qx), 1 - 2 * (qx * qx + qy * qy)]
    nrm = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    lo, hi = tris.min(axis=1), tris.max(axis=1)
    meet = np.all((x[:, None] + rad[:, None, None] >= lo) & (x[:, None] - rad[:, None, None] <= hi),
                  axis=2)
    an = axis @ nrm.T
    reach = r1[:, None] * np.sqrt(np.clip(1.0 - an**2, 0.0, None)) + r2[:, None] + 1e-5
    dist = np.abs(np.einsum("ntk,tk->nt", x[:, None] - tris[None, :, 0], nrm))
    return int(np.sum(meet & (dist > reach)))


@pytest.mark.parametrize("threads", [1, 2])
def test_plane_cull_gives_the_full_structure_pass(threads):
    a, b = scene(True, threads), scene(False, threads)
    assert a.contact_law()["parameters"]["plane_cull"] == 1.0
    assert b.contact_law()["parameters"]["plane_cull"] == 0.0
    tris = channel_triangles()
    skipped = culled_candidates(a, tris)
    touched = set()
    for _ in range(30):
        a.run(100)
        b.run(100)
        touched |= {int(i) for i in a.structure_contacts()["id"]}
    for f in FIELDS:
        assert np.array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f))), f
    sa, sb = a.structure_contacts(), b.structure_contacts()
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k
    # the cull was exercised and the floes did reach the bed and banks
    assert skipped > 100
    assert len(touched) > 0.5 * a.n_bodies


@pytest.mark.parametrize("threads", [1, 2])
def test_structure_cache_gives_the_full_structure_pass(threads):
    a, b = scene(True, threads), scene(True, threads, cache=False)
    assert a.contact_law()["parameters"]["structure_cache"] == 1.0
    assert b.contact_law()["parameters"]["structure_cache"] == 0.0
    for e in (a, b):  # two piers on the bed among the floes
        e.add_piers(np.array([[12.0, -6.0], [26.0, 5.0]]), 0.9, -1.0, 9.0)
    start = np.asarray(a.positions).copy()
    touched, on_piers = set(), set()
    for step in range(30):
        if step == 15:
            # a plate across the channel added during the run: every kept list is stale then
            plate = np.array([[[30.0, -20.0, 0.0], [30.0, 20.0, 0.0], [30.0, 20.0, 8.0]],
                              [[30.0, -20.0, 0.0], [30.0, 20.0, 8.0], [30.0, -20.0, 8.0]]])
            for e in (a, b):
                e.add_plate(plate, np.array([30.0, 0.0, 0.0]))
        a.run(100)
        b.run(100)
        for f in FIELDS:
            assert np.array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f))), (step, f)
        sc = a.structure_contacts()
        touched |= {int(i) for i in sc["id"]}
        on_piers |= {int(i) for i, k in zip(sc["id"], sc["kind"]) if k == 1}  # 1: a pier
    sa, sb = a.structure_contacts(), b.structure_contacts()
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k
    # the floes left their kept boxes (fell and slid more than the margin) and reached the bed
    # and banks
    moved = np.max(np.abs(np.asarray(a.positions) - start), axis=1)
    assert np.sum(moved > 0.5) > 0.5 * a.n_bodies, np.sum(moved > 0.5)
    assert len(touched) > 0.5 * a.n_bodies
    assert len(on_piers) > 0, "no floe touched a pier"
