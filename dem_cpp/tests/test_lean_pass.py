"""The lean body pass and the orientation switch: the lean pass gives bitwise the state of the
general pass; with track_orientation off only the orientations of spheres differ (they stand
still); the lean pass is taken only where it applies."""

import numpy as np
import pytest

import floejam.dem as dem

LAW = {"kn": 1e7, "kt": 2.0 / 7.0 * 1e7, "gamma_n": 80.0, "mu": 0.5}


def three_classes(rng, n):
    """Radii of three size classes: 1.4 m, six of 3.5 m and two of 8 m."""
    r = np.full(n, 1.4)
    r[rng.choice(n, size=6, replace=False)] = 3.5
    r[rng.choice(n, size=2, replace=False)] = 8.0
    return r


def raft(integrator, planar, n_side=12, seed=3, gravity=(0.0, 0.0, 0.0), fixed_every=0, radii=None, threads=1,
         shuffle=False):
    """A jostling raft of spheres packed closer than touching, in a periodic box; with `shuffle`
    the bodies are stored in random order (ids 1..n go to random lattice sites)."""
    rng = np.random.default_rng(seed)
    spacing = 2.9
    g = np.arange(n_side) * spacing
    x, y = np.meshgrid(g, g, indexing="ij")
    n = n_side * n_side
    pos = np.column_stack([x.ravel(), y.ravel(), np.zeros(n)]) + 0.05 * rng.standard_normal((n, 3)) * [1, 1, 0]
    vel = rng.standard_normal((n, 3)) * [3.0, 3.0, 0.0 if planar else 0.5]
    omega = rng.standard_normal((n, 3)) * ([0.0, 0.0, 0.5] if planar else 0.5)
    if not planar:
        pos[:, 2] = 0.2 * rng.standard_normal(n)
    L = n_side * spacing
    eng = dem.Engine(dt_s=1e-3, law_params=LAW, integrator=integrator, planar=planar,
                     periodic=(True, True, False), box_lo=(0, 0, -10), box_hi=(L, L, 10), gravity=gravity,
                     threads=threads)
    fixed = None
    if fixed_every:
        fixed = (np.arange(n) % fixed_every == 0).astype(np.uint8)
    r = np.full(n, 1.5) if radii is None else radii(rng, n)
    if shuffle:
        perm = rng.permutation(n)
        pos, vel, omega, r = pos[perm], vel[perm], omega[perm], r[perm]
        fixed = None if fixed is None else fixed[perm]
    eng.add_floes(np.arange(1, n + 1), pos, 0.0, r, 917.0, velocities=vel, angular_velocities=omega, fixed=fixed)
    return eng


@pytest.mark.parametrize("integrator", ["splitting", "lammps_verlet"])
@pytest.mark.parametrize("planar", [True, False])
def test_lean_pass_is_bitwise_the_general_pass(integrator, planar):
    # in 3D with gravity and some fixed bodies. No two fixed bodies touch: the law's force between
    # two fixed bodies is NaN (infinite effective mass times zero velocity) in both passes, and
    # the sign bit of a NaN is not something compiled code keeps.
    kw = dict(gravity=(0.0, 0.0, -9.81) if not planar else (0.0, 0.0, 0.0), fixed_every=0 if planar else 7)
    runs = []
    # the lean path with its fused steps, with its sweep steps, with a pair loop and a body loop,
    # the general pass
    for lean, fused, sweep in ((True, True, False), (True, False, True), (True, False, False), (False, False, False)):
        eng = raft(integrator, planar, **kw)
        eng.lean_body_pass = lean
        eng.fused_sphere_steps = fused
        eng.sweep_sphere_steps = sweep
        eng.run(150)
        eng.run(1)   # a run of one step takes the other branch of the fused pass
        eng.setup_forces()
        eng.run(49)
        eng.run(2)   # an even number of steps ends in the other buffer of the fused steps
        assert eng.lean_path_applies == lean
        assert eng.contacts()["id_a"].size > 50  # the raft really is in contact
        assert eng.neighbour_stats()["builds"] >= 3  # and the runs cross neighbour rebuilds
        runs.append(eng.snapshot())
    for r in runs[:-1]:
        assert r == runs[-1]


def test_lean_pass_is_bitwise_the_general_pass_with_mixed_sizes_and_threads():
    def radii(rng, n):
        return rng.choice([0.7, 1.0, 1.4], size=n)

    snaps = []
    for lean, fused, sweep, threads in ((True, True, False, 2), (True, True, False, 1), (True, False, True, 2),
                                        (True, False, True, 1), (True, False, False, 2), (False, False, False, 1)):
        eng = raft("lammps_verlet", True, radii=radii, threads=threads)
        eng.lean_body_pass = lean
        eng.fused_sphere_steps = fused
        eng.sweep_sphere_steps = sweep
        eng.run(300)
        assert eng.neighbour_stats()["builds"] >= 3
        snaps.append(eng.snapshot())
    for s in snaps[:-1]:
        assert s == snaps[-1]


@pytest.mark.parametrize("integrator", ["splitting", "lammps_verlet"])
@pytest.mark.parametrize("planar", [True, False])
def test_sweep_steps_across_chunks_are_bitwise_the_general_pass(integrator, planar):
    # 1,600 bodies: more than one chunk of the sweep (1,024 owners), so bodies with pairs owned in
    # another chunk move after the sweep; two threads take the chunks in any order
    kw = dict(gravity=(0.0, 0.0, -9.81) if not planar else (0.0, 0.0, 0.0), fixed_every=0 if planar else 7)
    snaps = []
    for lean, sweep, threads in ((True, True, 2), (True, True, 1), (False, False, 1)):
        eng = raft(integrator, planar, n_side=40, threads=threads, **kw)
        eng.lean_body_pass = lean
        eng.sweep_sphere_steps = sweep
        eng.run(60)
        eng.run(1)
        eng.run(39)
        assert eng.contacts()["id_a"].size > 500
        assert eng.neighbour_stats()["builds"] >= 2
        snaps.append(eng.snapshot())
    for s in snaps[:-1]:
        assert s == snaps[-1]


@pytest.mark.parametrize("integrator", ["splitting", "lammps_verlet"])
def test_fused_steps_continue_bitwise_after_a_restore(integrator):
    # a snapshot taken in the middle of a run of fused steps continues as the run itself does
    eng = raft(integrator, True, threads=2)
    eng.run(120)
    blob = eng.snapshot()
    eng.run(77)
    want = eng.snapshot()
    other = raft(integrator, True, threads=1)
    other.restore(blob)
    other.run(77)
    assert other.snapshot() == want


@pytest.mark.parametrize("planar", [True, False])
def test_orientation_off_changes_nothing_but_the_orientations(planar):
    out = {}
    for track in (True, False):
        eng = raft("splitting", planar)
        q0 = eng.orientations.copy()
        eng.track_orientation = track
        eng.run(200)
        out[track] = {k: getattr(eng, k).copy() for k in
                      ("positions", "velocities", "angular_velocities", "forces", "torques", "orientations")}
        if not track:
            assert np.array_equal(eng.orientations, q0)
        else:
            assert not np.array_equal(eng.orientations, q0)
    for k in ("positions", "velocities", "angular_velocities", "forces", "torques"):
        assert np.array_equal(out[True][k], out[False][k]), k


def test_orientation_switch_survives_a_restore():
    eng = raft("lammps_verlet", True)
    eng.track_orientation = False
    eng.lean_body_pass = False
    blob = eng.snapshot()
    eng.restore(blob)
    assert eng.track_orientation is False and eng.lean_body_pass is False
    eng.fused_sphere_steps = False
    eng.restore(blob)
    assert eng.fused_sphere_steps is False
    eng.sweep_sphere_steps = True
    eng.restore(blob)
    assert eng.sweep_sphere_steps is True


def test_lean_pass_applies_only_to_spheres_without_walls():
    eng = raft("lammps_verlet", True)
    eng.run(1)
    assert eng.lean_path_applies
    eng.add_plane_wall((0.0, 0.0, -5.0), (0.0, 0.0, 1.0))
    eng.run(1)
    assert not eng.lean_path_applies

    flat = dem.Engine(dt_s=1e-3, law_params=LAW, planar=True)
    flat.add_floes(np.array([1, 2]), np.array([[0.0, 0, 0], [3.0, 0, 0]]), np.array([0.0, 1.0]), 0.5, 917.0)
    flat.run(1)
    assert not flat.lean_path_applies
    # a floe (core radius > 0) keeps its orientation tracked whatever the switch says
    flat.track_orientation = False
    flat.set_angular_velocities(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]))
    q0 = flat.orientations.copy()
    flat.run(10)
    assert not np.array_equal(flat.orientations, q0)


@pytest.mark.parametrize("planar", [True, False])
def test_grid_cell_pruning_finds_the_same_pairs(planar):
    # three size classes (radii 1.4, 3.5 and 8 m), so the small bodies look into the grids of the large
    # ones, where most cells are out of reach; the whole state after several rebuilds is the same
    snaps, pairs = [], []
    for prune in (True, False):
        eng = raft("lammps_verlet", planar, n_side=20, radii=three_classes, threads=2)
        eng.grid_cell_pruning = prune
        eng.run(300)
        st = eng.neighbour_stats()
        assert st["builds"] >= 3 and st["size_classes"] == 3
        assert eng.grid_cell_pruning == prune
        pairs.append(st["pairs"])
        snaps.append(eng.snapshot())
    assert pairs[0] == pairs[1] and pairs[0] > 400
    assert snaps[0] == snaps[1]


@pytest.mark.parametrize("integrator,planar", [("lammps_verlet", True), ("splitting", False)])
@pytest.mark.parametrize("threads", [1, 2])
def test_spatial_order_gives_bitwise_the_same_state(integrator, planar, threads):
    # bodies stored in random order, so the lean path lays them out; three size classes; in 3D
    # with gravity, fixed bodies and orientations tracked; runs of several lengths, one longer
    # than the 1000 steps after which the layout is made again in the middle of a run
    kw = dict(gravity=(0.0, 0.0, 0.0) if planar else (0.0, 0.0, -9.81), fixed_every=0 if planar else 11,
              radii=three_classes, threads=threads, shuffle=True, n_side=20)
    snaps, stats = [], []
    for order in (True, False):
        eng = raft(integrator, planar, **kw)
        eng.spatial_order = order
        assert eng.spatial_order == order
        eng.track_orientation = not planar
        for steps in (1, 40, 1300, 7):
            eng.run(steps)
        st = eng.neighbour_stats()
        assert st["builds"] >= 4 and st["size_classes"] == 3
        stats.append(st)
        snaps.append(eng.snapshot())
    assert eng.contacts()["id_a"].size > 20  # still in contact after the raft has cooled
    # laid out at the first run, kept by the next, made again after 1000 steps inside the long one;
    # never without the switch
    assert stats[0]["spatial_layouts"] == 2 and stats[1]["spatial_layouts"] == 0
    assert snaps[0] == snaps[1]


def test_spatial_order_is_skipped_where_the_bodies_are_stored_in_order():
    eng = raft("lammps_verlet", True, n_side=16)  # lattice sites in row order
    eng.run(200)
    assert eng.neighbour_stats()["spatial_layouts"] == 0
    shuffled = raft("lammps_verlet", True, n_side=16, shuffle=True)
    shuffled.run(200)
    assert shuffled.neighbour_stats()["spatial_layouts"] == 1


@pytest.mark.parametrize("shuffle", [False, True])
def test_thread_affinity_modes_give_bitwise_the_same_state(shuffle):
    snaps = []
    for mode in ("auto", "on", "off"):
        eng = raft("lammps_verlet", True, n_side=16, threads=2, shuffle=shuffle)
        eng.thread_affinity = mode
        assert eng.thread_affinity == mode
        eng.run(400)
        assert eng.neighbour_stats()["builds"] >= 3
        snaps.append(eng.snapshot())
    assert snaps[0] == snaps[1] == snaps[2]
    with pytest.raises(ValueError, match="thread_affinity must be"):
        eng.thread_affinity = "sometimes"


@pytest.mark.parametrize("planar", [True, False])
def test_cross_class_pairs_from_the_large_side_give_the_same_list(planar):
    # three size classes; the pair list (pairs, orientation, order) decides the state bitwise, so
    # equal snapshots after several rebuilds mean equal lists
    snaps, pairs = [], []
    for cross in (True, False):
        eng = raft("lammps_verlet", planar, n_side=20, radii=three_classes, threads=2, shuffle=True)
        eng.cross_class_from_large = cross
        assert eng.cross_class_from_large == cross
        eng.run(300)
        st = eng.neighbour_stats()
        assert st["builds"] >= 3 and st["size_classes"] == 3
        pairs.append(st["pairs"])
        snaps.append(eng.snapshot())
    assert pairs[0] == pairs[1] and pairs[0] > 400
    assert snaps[0] == snaps[1]


def test_laid_out_steps_are_bitwise_the_same_for_1_and_2_threads():
    snaps = []
    for threads in (1, 2):
        eng = raft("lammps_verlet", True, n_side=16, threads=threads, shuffle=True)
        eng.run(500)
        assert eng.neighbour_stats()["spatial_layouts"] == 1
        snaps.append(eng.snapshot())
    assert snaps[0] == snaps[1]
