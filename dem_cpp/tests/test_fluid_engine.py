"""The fluid in the engine's step: flow field, switches, wiring of the kernel, shielding, the
stable step, the fluid-off path, and the verification cases of ``fluid_engine_cases``."""

import json
import math

import numpy as np
import pytest

from floejam.dem import _core
from floejam.dem import fluid_engine_cases as fe
from floejam.dem import fluid_reference as ref

R1, R2 = ref.floe_shape_for_aspect(3.0, 1.0)


@pytest.mark.parametrize("case_id", list(fe.CASES))
def test_case(case_id):
    r = fe.CASES[case_id]()
    json.dumps(r)
    for key in ("measured", "reference", "error", "tolerance", "passed", "reference_source"):
        assert key in r
    assert r["passed"], r


def engine(n=1, positions=None, **kw):
    e = _core.Engine(dt_s=1e-4, law_params=fe.LAW, gravity=(0.0, 0.0, -9.81), threads=1)
    pos = np.zeros((n, 3)) if positions is None else np.asarray(positions, float)
    e.add_floes(np.arange(n), pos, R1, R2, 917.0, **kw)
    return e


# ----------------------------------------------------------------------------- flow field
def test_stations_on_a_straight_centerline():
    e = engine(2, [[5.0, 2.0, 0.0], [9.0, -4.0, 0.0]])
    e.set_centerline(np.array([[0.0, 0.0], [4.0, 0.0], [10.0, 0.0]]))
    s, off = e.floe_stations()
    # offsets positive to the right looking downstream, as floejam.dem.channel
    np.testing.assert_allclose(s, [5.0, 9.0], rtol=0, atol=1e-14)
    np.testing.assert_allclose(off, [-2.0, 4.0], rtol=0, atol=1e-14)


def test_stations_agree_with_the_channel_centerline():
    from floejam.dem.channel import Centerline

    rng = np.random.default_rng(11)
    xy = np.c_[np.linspace(0.0, 400.0, 9), 20.0 * np.sin(np.linspace(0.0, 3.0, 9))]
    pts = np.c_[rng.uniform(10.0, 390.0, 50), rng.uniform(-15.0, 15.0, 50), np.zeros(50)]
    e = _core.Engine(dt_s=1e-4, law_params={"kn": 1e-9, "gamma_n": 0.0, "mu": 0.0}, threads=1)  # no contact forces
    e.add_floes(np.arange(50), pts, R1, R2, 917.0)
    e.set_centerline(xy)
    s, off = e.floe_stations()
    s_ref, off_ref = Centerline(xy).project(pts[:, :2])
    inside = np.isfinite(s_ref)
    assert inside.all()
    np.testing.assert_allclose(s, s_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(off, off_ref, rtol=0, atol=1e-9)
    # a floe moved along the reach keeps its station by the walk from the last segment
    e2 = engine(50, pts + np.array([30.0, 0.0, 0.0]))
    e2.set_centerline(xy)
    s2, _ = e2.floe_stations()
    e.set_velocities(np.tile([30.0, 0.0, 0.0], (50, 1)))
    _core._testing.set_time_step_unchecked(e, 1.0)
    e.run(1)  # no forces: every floe moves 30 m along x
    s1, _ = e.floe_stations()
    np.testing.assert_allclose(s1, s2, rtol=0, atol=1e-9)


def test_station_continues_beyond_the_ends():
    e = engine(2, [[-3.0, 1.0, 0.0], [14.0, 0.0, 0.0]])
    e.set_centerline(np.array([[0.0, 0.0], [10.0, 0.0]]))
    s, off = e.floe_stations()
    np.testing.assert_allclose(s, [-3.0, 14.0], atol=1e-14)
    np.testing.assert_allclose(off, [-1.0, 0.0], atol=1e-14)


def _draft_z(stage):
    return fe.equilibrium_height(R1, R2, stage)


def test_stage_is_linear_in_station_and_time_and_held_outside_the_window():
    e = engine(2, [[25.0, 0.0, 0.0], [-50.0, 0.0, 0.0]])
    e.set_centerline(np.array([[0.0, 0.0], [100.0, 0.0]]))
    st = np.array([0.0, 50.0, 100.0])
    # at the engine's time 0, a quarter into [-2.5, 7.5]
    e.set_flow_window(-2.5, 7.5, st, np.array([1.0, 2.0, 4.0]), np.array([3.0, 6.0, 8.0]), 0.0, 0.0)
    e.set_fluid()
    e.place_at_draft()
    h0, h1 = 1.5, 4.5  # station 25 at t0 and t1
    expected = 0.75 * h0 + 0.25 * h1
    assert e.positions[0, 2] == pytest.approx(_draft_z(expected), abs=1e-12)
    assert e.positions[1, 2] == pytest.approx(_draft_z(0.75 * 1.0 + 0.25 * 3.0), abs=1e-12)  # held at section 0
    # a window that starts later: the values at its start
    e.set_flow_window(5.0, 10.0, st, np.array([1.0, 2.0, 4.0]), np.array([3.0, 6.0, 8.0]), 0.0, 0.0)
    e.place_at_draft(np.array([0]))
    assert e.positions[0, 2] == pytest.approx(_draft_z(h0), abs=1e-12)


def test_fluid_forces_are_the_kernels_at_the_floe():
    """The engine hands the kernel the flow at the floe: stage interpolated in station, slope,
    section velocity along the tangent of a slanted centerline, d(stage)/dt."""
    q = np.array([math.cos(0.05), math.sin(0.05) * 0.6, math.sin(0.05) * 0.8, 0.0])
    e = engine(1, [[30.0, 30.0, 0.2]], velocities=[[0.3, -0.1, 0.05]], angular_velocities=[[0.02, 0.01, 0.1]],
               orientations=q[None, :])
    e.set_centerline(np.array([[0.0, 0.0], [100.0, 100.0]]))
    st = np.array([0.0, 100.0 * math.sqrt(2.0)])
    e.set_flow_window(-1.0, 1.0, st, np.array([0.5, 0.3]), np.array([0.7, 0.5]), 1.2, 1.6)
    e.set_fluid()
    e.setup_forces()
    s = 30.0 * math.sqrt(2.0)
    w = s / st[1]
    stage = 0.5 * ((1 - w) * 0.5 + w * 0.3) + 0.5 * ((1 - w) * 0.7 + w * 0.5)
    slope = 0.2 / st[1]
    u = 1.4
    t = np.array([1.0, 1.0]) / math.sqrt(2.0)
    k = _core.fluid.fluid_loads(
        [30.0, 30.0, 0.2], q, [0.3, -0.1, 0.05], np.asarray(e.angular_velocities[0]), R1, R2, stage,
        surface_slope=slope, tangent=[t[0], t[1], 0.0], water_velocity=[u * t[0], u * t[1], 0.1],
        water_acceleration=[0.2 * t[0], 0.2 * t[1], 0.0])
    np.testing.assert_allclose(e.fluid_forces[0], k["force"][0], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(e.fluid_torques[0], k["moment"][0], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(e.fluid_drag_forces[0], k["drag_force"][0], rtol=1e-12, atol=1e-12)
    m = e.masses[0]
    np.testing.assert_allclose(e.forces[0], k["force"][0] + m * np.array([0, 0, -9.81]), rtol=1e-12, atol=1e-9)


def test_shielded_fraction_is_the_plan_overlap_with_the_floe_beneath():
    a = R1 + R2
    dz = 1.0
    dx = math.sqrt((2 * a) ** 2 - dz**2) - 0.001  # spheres of the plan radius just touching
    e = engine(2, [[0.0, 0.0, 0.0], [dx, 0.0, dz]])
    e.set_centerline(np.array([[-100.0, 0.0], [100.0, 0.0]]))
    e.set_flow_window(0.0, 1.0, np.array([0.0, 200.0]), 5.0, 5.0, 1.0, 1.0)  # both under water
    e.set_fluid()
    e.setup_forces()
    assert len(e.contacts()["id_a"]) == 1
    d = dx
    lens = 2 * a * a * math.acos(d / (2 * a)) - 0.5 * d * math.sqrt(4 * a * a - d * d)
    frac = lens / (math.pi * a * a)
    base = dict(velocity=[0, 0, 0], omega=[0, 0, 0], core_radius_m=R1, dilation_m=R2, stage_m=5.0,
                water_velocity=[1.0, 0.0, 0.0])
    lower = _core.fluid.fluid_loads(centre=[0.0, 0.0, 0.0], quat=[1, 0, 0, 0], **base)
    upper = _core.fluid.fluid_loads(centre=[dx, 0.0, dz], quat=[1, 0, 0, 0], shielded_fraction=frac, **base)
    np.testing.assert_allclose(e.fluid_drag_forces[0], lower["drag_force"][0], rtol=1e-13)
    np.testing.assert_allclose(e.fluid_drag_forces[1], upper["drag_force"][0], rtol=1e-10)
    assert frac > 0.0
    e.set_fluid(shielding=False)
    e.setup_forces()
    np.testing.assert_allclose(e.fluid_drag_forces[1], lower["drag_force"][0], rtol=1e-13)


def stacked_in_a_current(threads: int):
    """80 pairs of 3 m floes under the seed's law, the upper one resting on the lower 0.8 m
    beside it, drifting in a 0.3 m/s current: each upper floe is shielded by the floe beneath,
    whose position another thread may be moving in the same body pass."""
    n = 80
    z0 = fe.equilibrium_height(R1, R2)
    pos = np.r_[np.c_[np.arange(n) * 4.0, np.zeros(n), np.full(n, z0)],
                np.c_[np.arange(n) * 4.0 + 0.8, np.zeros(n), np.full(n, z0 + 2 * R2)]]
    e = _core.Engine(dt_s=1e-4, contact_law="seed/hopkins_daly", law_params={"mu": 0.5, "fast_path": 1.0},
                     gravity=(0.0, 0.0, -9.81), threads=threads)
    e.add_floes(np.arange(2 * n), pos, R1, R2, 917.0)
    e.set_centerline(np.array([[-100.0, 0.0], [500.0, 0.0]]))
    e.set_flow_window(0.0, 1e12, np.array([0.0, 600.0]), 0.0, 0.0, 0.3, 0.3)
    e.set_fluid()
    e.set_time_step(e.stable_time_step()["dt_max_s"])
    return e


def test_shielding_reads_the_floes_beneath_at_the_force_level():
    """The shielded fractions come from the positions at the force evaluation, before the pass
    moves any floe: the same state at 1 and 2 threads, and from run to run."""
    runs = []
    for threads in (1, 2, 2):
        e = stacked_in_a_current(threads)
        shielded = 0
        for _ in range(4):
            e.run(250)
            c = e.contacts()
            shielded = max(shielded, len(c["id_a"]))
        runs.append((np.array(e.positions), np.array(e.velocities), shielded))
    assert runs[0][2] >= 40  # pairs do touch (and so shield) during the run
    for pos, vel, _ in runs[1:]:
        np.testing.assert_array_equal(pos, runs[0][0])
        np.testing.assert_array_equal(vel, runs[0][1])


# ----------------------------------------------------------------------------- switches and errors
def test_settings_round_trip_and_errors():
    e = engine()
    assert e.fluid_settings()["enabled"] is False
    e.set_centerline(np.array([[0.0, 0.0], [1.0, 0.0]]))
    e.set_flow_window(0.0, 1.0, np.array([0.0]), 0.0, 0.0, 0.0, 0.0)
    e.set_fluid(drag_convention="seed_eq5", cd_tangential=0.05, froude_krylov=True, vertical_water_velocity=False)
    s = e.fluid_settings()
    assert s["enabled"] and s["drag_convention"] == "seed_eq5" and s["cd_tangential"] == 0.05
    assert s["froude_krylov"] and not s["vertical_water_velocity"] and s["buoyancy"]
    with pytest.raises(ValueError, match="unknown setting 'dragg'"):
        e.set_fluid(dragg=True)
    with pytest.raises(ValueError, match="drag_convention"):
        e.set_fluid(drag_convention="half")
    e.set_fluid(enabled=False)
    assert e.fluid_settings()["enabled"] is False and e.fluid_settings()["cd_tangential"] == 0.05


def test_refusals():
    e = engine()
    e.set_fluid()
    with pytest.raises(ValueError, match="no centerline"):
        e.run(1)
    e.set_centerline(np.array([[0.0, 0.0], [1.0, 0.0]]))
    with pytest.raises(ValueError, match="no flow window"):
        e.run(1)
    with pytest.raises(ValueError, match="strictly increasing"):
        e.set_flow_window(0.0, 1.0, np.array([0.0, 0.0]), 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="coincide"):
        e.set_centerline(np.array([[0.0, 0.0], [0.0, 0.0]]))
    g0 = _core.Engine(dt_s=1e-4, law_params=fe.LAW)
    with pytest.raises(ValueError, match="gravity"):
        g0.set_fluid()


def test_fluid_off_changes_nothing():
    """Setting up a flow and the switches with the fluid off leaves a run bit for bit as without."""
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 12, size=(40, 3))
    vel = rng.normal(size=(40, 3))
    runs = []
    for touch in (False, True):
        e = _core.Engine(dt_s=1e-3, law_params={"kn": 1e5, "gamma_n": 5.0, "mu": 0.5}, gravity=(0, 0, -9.81),
                         threads=1)
        e.add_floes(np.arange(40), pos, 0.0, 0.5, 917.0, velocities=vel)
        e.add_plane_wall((0, 0, 0), (0, 0, 1))
        if touch:
            e.set_centerline(np.array([[0.0, 0.0], [20.0, 0.0]]))
            e.set_flow_window(0.0, 1.0, np.array([0.0, 20.0]), 3.0, 3.0, 1.0, 1.0)
            e.set_fluid(drag=False)
            e.set_fluid(enabled=False)
        e.run(300)
        runs.append(np.concatenate([e.positions.ravel(), e.velocities.ravel(), e.angular_momenta.ravel()]))
    assert np.array_equal(runs[0], runs[1])


# ----------------------------------------------------------------------------- stable step
def test_stable_step_bounds_the_waterplane_modes():
    """With soft contacts the fluid's heave mode limits the step, and a run even at the critical
    step (5 times the accepted one) stays bounded: the bound is on the structural mass and twice
    the level waterplane, so the real mode is slower."""
    e = _core.Engine(dt_s=1e-4, law_params={"kn": 1.0, "gamma_n": 0.0, "mu": 0.5}, gravity=(0, 0, -9.81),
                     threads=1)
    r1, r2 = ref.floe_shape_for_aspect(60.0, 1.0)
    z = fe.equilibrium_height(r1, r2) + 0.05
    e.add_floes([0], [[0.0, 0.0, z]], r1, r2, 917.0)
    e.set_centerline(np.array([[-100.0, 0.0], [100.0, 0.0]]))
    e.set_flow_window(0.0, 1e12, np.array([0.0, 200.0]), 0.0, 0.0, 0.0, 0.0)
    e.set_fluid(radiation_damping=False)
    st = e.stable_time_step()
    assert st["limiting_mode"].startswith("fluid")
    _core._testing.set_time_step_unchecked(e, st["dt_critical_s"])
    e.run(2000)
    assert abs(e.positions[0, 2] - (z - 0.05)) <= 0.0501
    # a step above the accepted one is refused when the fluid is switched on
    e2 = _core.Engine(dt_s=st["dt_max_s"] * 1.5, law_params={"kn": 1.0, "gamma_n": 0.0, "mu": 0.5},
                      gravity=(0, 0, -9.81), threads=1)
    e2.add_floes([0], [[0.0, 0.0, z]], r1, r2, 917.0)
    with pytest.raises(ValueError, match="fluid"):
        e2.set_fluid(radiation_damping=False)


# ----------------------------------------------------------------------------- section statistics
def test_section_statistics_from_the_engine():
    from floejam.dem import section_stats as ss
    from floejam.dem.channel import Centerline

    xy = np.array([[0.0, 0.0], [60.0, 0.0]])
    rng = np.random.default_rng(5)
    n = 12
    pos = np.c_[4.0 + 4.0 * np.arange(n) + rng.uniform(-0.3, 0.3, n), rng.uniform(-6, 6, n), np.zeros(n)]
    e = engine(n, pos)
    e.set_centerline(xy)
    st = np.array([0.0, 20.0, 40.0, 60.0])
    e.set_flow_window(0.0, 1e9, st, 0.0, 0.0, 1.0, 1.0)
    e.set_fluid()
    e.place_at_draft()
    e.set_time_step(2e-3)
    e.run(200)
    ext = np.tile([-10.0, 10.0], (4, 1))
    cl = Centerline(xy)
    out = ss.engine_section_statistics(e, cl, st, np.zeros(4), ext, reported_porosity_override=[np.nan, 1.0, np.nan, 0.7])
    copies = ss.section_statistics(cl, st, np.zeros(4), ext, centre_m=np.array(e.positions),
                                   quat=np.array(e.orientations), core_radius_m=np.array(e.core_radii),
                                   dilation_m=np.array(e.dilations), mass_kg=np.array(e.masses),
                                   velocity_ms=np.array(e.velocities), water_drag_N=np.array(e.fluid_drag_forces),
                                   reported_porosity_override=[np.nan, 1.0, np.nan, 0.7])
    assert set(out) == set(ss.FIELDS)
    for k in ss.FIELDS:
        np.testing.assert_array_equal(out[k], copies[k])
    # floes still slower than the 1 m/s current: the water drags them downstream
    assert np.all(out["water_drag_per_length_Npm"][out["covered_width_m"] > 0] > 0.0)
    # the override is the spin-up's: reported max(p, override) (docs/section_statistics.md)
    assert out["reported_porosity"][1] == 1.0
    assert out["reported_porosity"][3] == max(out["porosity"][3], 0.7)
    np.testing.assert_array_equal(out["reported_porosity"][[0, 2]], out["porosity"][[0, 2]])
