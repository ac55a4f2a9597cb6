"""Plates (booms and gates, DESIGN section 2) in the engine and in the DEM model: fixed triangles
the floes contact, whose loads are summed per plate like a pier's (force vector, window mean,
largest force and the vector at it, impulse, overturning moment about the plate's base)."""
import math
import struct
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import floejam.dem as dem
from floejam.dem import scenario_model as sm

sys.path.insert(0, str(Path(__file__).resolve().parent))
import channel_scene as scene  # noqa: E402

SEED = "seed/hopkins_daly"


def plate_x0(half_width=5.0, bottom=-4.0, top=6.0):
    """A vertical plate in the plane x = 0, |y| <= half_width, as two triangles."""
    v = np.array([[0.0, -half_width, bottom], [0.0, half_width, bottom], [0.0, half_width, top],
                  [0.0, -half_width, top]])
    return np.ascontiguousarray(v[np.array([[0, 1, 2], [0, 2, 3]])])


def engine(mu=0.5, pier_friction=None):
    params = {"mu": mu, "damping_ratio": 0.5}
    if pier_friction is not None:
        params["pier_friction"] = pier_friction
    return dem.Engine(dt_s=2e-4, contact_law=SEED, law_params=params)


def test_plates_need_the_seed_law_and_well_formed_input():
    eng = dem.Engine(dt_s=1e-3, law_params={"kn": 1e7, "gamma_n": 0.0, "mu": 0.5})
    with pytest.raises(ValueError, match="plates need the contact law 'seed/hopkins_daly'"):
        eng.add_plate(plate_x0(), np.zeros(3))
    eng = engine()
    with pytest.raises(ValueError, match=r"vertices: expected an array of shape \(T, 3, 3\)"):
        eng.add_plate(np.zeros((2, 3)), np.zeros(3))
    with pytest.raises(ValueError, match=r"base: expected 3 numbers"):
        eng.add_plate(plate_x0(), np.zeros(2))
    with pytest.raises(ValueError, match="plate 0: needs at least one triangle"):
        eng.add_plate(np.zeros((0, 3, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="vertices are collinear"):
        eng.add_plate(np.zeros((1, 3, 3)), np.zeros(3))
    assert eng.n_plates == 0 and eng.n_triangles == 0      # nothing half-added
    assert eng.add_plate(plate_x0(), np.array([0.0, 0.0, -4.0])) == 0
    assert eng.add_plate(plate_x0() + [10.0, 0.0, 0.0], np.array([10.0, 0.0, -4.0])) == 1
    assert eng.n_plates == 2 and eng.n_triangles == 4


def run_impact(eng, steps=4000, vx=1.0, vy=0.0):
    """A 3 m, 1 m floe (mid-plane at z = 0.5, the base at z = -4) moving at (vx, vy) onto the
    plate x = 0 from upstream; no gravity, no water: only the plate acts on it."""
    eng.add_plate(plate_x0(), np.array([0.0, 0.0, -4.0]))
    eng.add_floes(np.array([1]), np.array([[-1.51, 0.0, 0.5]]), 1.0, 0.5, 917.0,
                  velocities=np.array([[vx, vy, 0.0]]))
    p0 = eng.masses[0] * eng.velocities[0].copy()
    peak_moment, peak_force = 0.0, 0.0
    for _ in range(steps // 10):
        eng.run(10)
        f, mo = eng.plate_loads()["force_N"][0], eng.plate_loads()["moment_Nm"][0]
        if f[0] > 0:
            # the contact is on the floe's mid-plane, 4.5 m above the base: M_y = 4.5 F_x
            assert mo[1] == pytest.approx(4.5 * f[0], rel=1e-9)
        peak_moment = max(peak_moment, math.hypot(mo[0], mo[1]))
        peak_force = max(peak_force, float(np.linalg.norm(f)))
    return p0, peak_force, peak_moment


@pytest.mark.parametrize("vy", [0.0, 0.6])
def test_a_floe_bouncing_off_a_plate_gives_it_its_momentum_change(vy):
    """The plate's impulse over the window equals the floe's momentum change (the impulse is
    integrated as the integrator's kicks, so to round-off); head-on and oblique (with friction
    the oblique impact also loads the plate along it)."""
    eng = engine(mu=0.5)
    p0, peak_force, peak_moment = run_impact(eng, vy=vy)
    p1 = eng.masses[0] * eng.velocities[0]
    assert eng.velocities[0, 0] < 0, "the floe did not bounce back"
    w = eng.plate_load_window(reset=False)
    assert w["duration_s"] == pytest.approx(4000 * 2e-4, rel=1e-12)
    impulse = w["impulse_Ns"][0]
    # impulse on the plate = -(impulse on the floe) = -(p1 - p0)
    assert np.allclose(impulse, p0 - p1, rtol=1e-9, atol=1e-9 * np.linalg.norm(p0))
    assert impulse[0] > 0
    if vy:
        assert impulse[1] > 0.05 * impulse[0]       # friction drags the plate along the floe
    assert np.allclose(w["mean_force_N"], impulse / w["duration_s"], rtol=1e-15, atol=0)
    assert w["max_force_N"][0] >= peak_force > 0
    assert np.linalg.norm(w["peak_force_N"][0]) == pytest.approx(w["max_force_N"][0], rel=1e-12)
    assert w["max_moment_Nm"][0] >= peak_moment > 0
    # the integral of |F| is at least |integral of F|, at most the peak times the window
    assert np.linalg.norm(impulse) * (1 - 1e-12) <= w["magnitude_impulse_Ns"][0]
    assert w["magnitude_impulse_Ns"][0] <= w["max_force_N"][0] * w["duration_s"]
    eng.plate_load_window(reset=True)
    w = eng.plate_load_window()
    assert w["duration_s"] == 0.0 and not np.any(w["impulse_Ns"])


def test_plates_use_the_pier_friction_and_the_bed_keeps_its_own():
    """An oblique impact with pier_friction = 0 leaves no force along the plate, while the
    same impact with the default (floe) friction does: the plate's triangles take the pier
    friction, not the bed's."""
    eng = engine(mu=0.5, pier_friction=0.0)
    run_impact(eng, vy=0.6)
    imp = eng.plate_load_window()["impulse_Ns"][0]
    assert imp[0] > 0 and abs(imp[1]) <= 1e-9 * imp[0]


def test_bed_triangles_do_not_count_as_a_plate():
    eng = engine()
    eng.add_triangles(plate_x0())          # the same triangles as bed: no plate loads
    eng.add_floes(np.array([1]), np.array([[-1.51, 0.0, 0.5]]), 1.0, 0.5, 917.0,
                  velocities=np.array([[1.0, 0.0, 0.0]]))
    eng.run(4000)
    assert eng.velocities[0, 0] < 0         # it bounced off the triangles all the same
    assert eng.n_plates == 0 and eng.plate_load_window()["impulse_Ns"].shape == (0, 3)


def test_snapshot_restores_plates_and_their_window_bit_for_bit():
    ref = engine()
    run_impact(ref, steps=1500)             # mid-contact
    snap = ref.snapshot()
    fresh = engine()
    fresh.restore(snap)
    assert fresh.n_plates == 1 and fresh.n_triangles == 2
    ref.run(1500)
    fresh.run(1500)
    assert np.array_equal(ref.positions, fresh.positions)
    wr, wf = ref.plate_load_window(), fresh.plate_load_window()
    for k in wr:
        assert np.array_equal(wr[k], wf[k]), k


def shortened_section(blob, tag):
    """The snapshot with the float64 array of section `tag` one element short, its CRC-32 (the
    last 4 bytes, zlib's polynomial) made good again so that only the length is wrong."""
    raw = bytes(blob)
    key = tag.encode().ljust(8, b"\0")
    assert raw.count(key) == 1, tag
    at = raw.index(key) + 8
    count = struct.unpack_from("<Q", raw, at)[0]
    assert count >= 1, tag
    body = raw[:at] + struct.pack("<Q", count - 1) + raw[at + 8:at + 8 + 8 * (count - 1)] \
        + raw[at + 8 + 8 * count:-4]
    return body + struct.pack("<I", zlib.crc32(body))


@pytest.mark.parametrize("tag, message", [
    ("pmoment", "pier loads"), ("pimpulse", "pier loads"), ("pmaxf", "pier loads"),
    ("pmaxm", "pier loads"), ("qimpulse", "plates"), ("qpeakf", "plates"), ("qmaxm", "plates"),
    ("qmagimp", "plates"),
])
def test_a_snapshot_with_a_load_window_of_the_wrong_length_is_refused(tag, message):
    """Every array of the pier and plate load windows is checked against the structure count on
    restore, and a refused snapshot leaves the engine as it was."""
    ref = engine()
    ref.add_piers(np.array([[-1.51, 4.0]]), 1.0, -4.0, 6.0)
    run_impact(ref, steps=200)
    blob = ref.snapshot()
    fresh = engine()
    fresh.restore(blob)                    # the snapshot as written restores
    assert fresh.n_piers == 1 and fresh.n_plates == 1
    target = engine()
    run_impact(target, steps=100)
    before = (target.time_s, target.positions.copy(), target.plate_load_window(reset=False))
    with pytest.raises(ValueError, match=f"snapshot is malformed: {message}"):
        target.restore(shortened_section(blob, tag))
    assert (target.n_piers, target.n_plates, target.time_s) == (0, 1, before[0])
    assert np.array_equal(target.positions, before[1])
    after = target.plate_load_window(reset=False)
    for k in after:
        assert np.array_equal(after[k], before[2][k]), k


# ------------------------------------------------------------------ the DEM model
SCENARIO = scene.scenario_text("boom", 15.0, 16.0, """
[designs.boom]
description = "a boom across the channel at station 75 m and a pier"
[[designs.boom.plates]]
kind = "across"
station_m = 75.0
[[designs.boom.piers]]
x_m = 150.0
y_m = 0.0
diameter_m = 1.0
[designs.short_boom]
[[designs.short_boom.plates]]
kind = "points"
x1_m = 75.0
y1_m = -5.0
x2_m = 75.0
y2_m = 5.0
""")
DT = 1.0


def flow(velocity=1.5):
    return scene.flow_state(velocity_ms=velocity)


def test_design_plates_are_built_from_the_scenario():
    data = sm.parse_scenario(SCENARIO)
    reach = sm.reach_from_scenario(data)
    plates = sm.plates_of_design(data, "boom", reach)
    assert plates.count == 1
    tris = plates.triangles_m[0]
    assert tris.shape == (2, 3, 3)
    assert np.allclose(tris[..., 0], 75.0)                     # along the section line
    ext = reach.lateral_extent_m[0]
    assert tris[..., 1].min() == pytest.approx(ext[0]) and tris[..., 1].max() == pytest.approx(ext[1])
    assert tris[..., 2].max() > reach.top_m                    # above any water
    assert np.allclose(plates.base_m[0], [75.0, 0.0, sm.bed_elevation(
        reach.centerline, reach.sections, np.array([75.0]), np.array([0.0]))[0]])
    short = sm.plates_of_design(data, "short_boom", reach).triangles_m[0]
    assert short[..., 1].min() == -5.0 and short[..., 1].max() == 5.0
    assert sm.plates_of_design(data, None, reach).count == 0
    assert sm.bridge_line_station_m(data, reach) == pytest.approx(75.0)


@pytest.mark.parametrize("plate, message", [
    ({"kind": "points", "x1_m": 75.0, "y1_m": 1.0, "x2_m": 75.0, "y2_m": 1.0},
     r"designs.d.plates\[0\]: the two ends are the same point"),
    ({"kind": "across", "station_m": 500.0}, r"designs.d.plates\[0\]: gate at station 500"),
    ({"kind": "across", "station_m": 75.0, "offset_left_m": 5.0, "offset_right_m": -5.0},
     r"designs.d.plates\[0\]: boom at station 75.* must exceed offset_left_m"),
    ({"kind": "hinged"}, r"designs.d.plates\[0\].kind = 'hinged', expected 'points' or 'across'"),
])
def test_bad_plates_name_the_key(plate, message):
    data = sm.parse_scenario(SCENARIO)
    data["designs"]["d"] = {"plates": [plate]}
    with pytest.raises(sm.ScenarioInputError, match=message):
        sm.plates_of_design(data, "d", sm.reach_from_scenario(data))


def test_floes_driven_onto_a_boom_are_held_and_load_it_as_a_structure_row():
    """Floes carried at 1.5 m/s onto a boom across the channel stop at it; the pier_loads rows
    are the design's pier, then its plate; the plate's mean force points downstream."""
    data = sm.parse_scenario(SCENARIO)
    m = scene.driven_model(data, "boom", flow()["stage_m"], speed_ms=1.5)
    assert (m.n_piers, m.n_plates, m.n_structures) == (1, 1, 2)
    assert m.engine.n_plates == 1
    means = []
    for _ in range(12):
        m.advance(flow(), flow(), DT, hold_horizontal=False)
        loads = m.pier_loads()
        assert all(a.shape == (2,) for a in loads.values())
        means.append(loads["mean_force_x_N"][1])
        assert loads["impulse_Ns"][0] == 0.0                    # nothing reaches the pier
    s, _ = m.reach.centerline.project(np.asarray(m.engine.positions)[:, :2])
    front = s + np.asarray(m.engine.radii)
    assert front.max() <= 75.0 + 0.05, "a floe got through the boom"
    assert max(means) > 0 and means[-1] > 0                     # pushed downstream
    assert m.metrics()["bridge_passed_floes"] == 0


def test_a_design_restored_from_the_spin_up_state_gets_its_plates():
    data = sm.parse_scenario(SCENARIO)
    _, boom = scene.design_from_spin_up(data, "boom", flow(), flow(), DT)
    assert boom.engine.n_plates == 1 and boom.engine.n_piers == 1
    boom.advance(flow(), flow(), DT, hold_horizontal=False)
    assert [v.shape for v in boom.pier_loads().values()] == [(2,)] * 8
    again = sm.model_from_scenario(data, "boom")
    again.restore(boom.snapshot())
    assert again.engine.n_plates == 1
    other = sm.model_from_scenario(data, "short_boom")
    with pytest.raises(ValueError, match="restores only into its own design"):
        other.restore(boom.snapshot())
