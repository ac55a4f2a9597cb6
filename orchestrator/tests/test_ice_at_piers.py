"""The ice at the piers from particle frames, against hand calculations: solid ice per area of
single floes (level and tilted), the far field of a known arrangement, and the load sources of
a lodged floe."""

import math

import numpy as np
import pytest

from floejam.orchestrator import ice_at_piers as I
from floejam.orchestrator import particles


def frame(xyz, radius, volume, axis=None, velocity=None, station=None, pier=None, forces=None):
    n = len(xyz)
    xyz = np.asarray(xyz, dtype=float)
    f = {"position": xyz, "radius_m": np.full(n, radius, dtype=float) if np.isscalar(radius)
         else np.asarray(radius, dtype=float),
         "volume_m3": np.full(n, volume, dtype=float) if np.isscalar(volume)
         else np.asarray(volume, dtype=float),
         "axis": np.tile([0.0, 0.0, 1.0], (n, 1)) if axis is None else np.asarray(axis, float),
         "velocity_ms": np.zeros((n, 3)) if velocity is None else np.asarray(velocity, float),
         "station_m": xyz[:, 0] if station is None else np.asarray(station, float),
         "flow_direction": np.tile([1.0, 0.0, 0.0], (n, 1)),
         "pier_contact": np.zeros(n) if pier is None else np.asarray(pier, float),
         "floe_id": np.arange(n, dtype=float)}
    for k in ("upstream_contact", "drag", "structure_contact", "floe_contact", "fluid"):
        f[f"{k}_force_N"] = np.zeros((n, 3))
    for k, v in (forces or {}).items():
        f[f"{k}_force_N"] = np.asarray(v, dtype=float)
    return f


def test_a_level_floe_covers_its_disk_with_its_mean_thickness():
    f = frame([[0.0, 0.0, 0.0]], 5.0, 40.0)
    pts = np.array([[0.0, 0.0], [4.99, 0.0], [0.0, -3.0], [5.01, 0.0], [3.6, 3.6]])
    got = I.solid_per_area(f, pts)
    h = 40.0 / (math.pi * 25.0)
    assert got.tolist() == [h, h, h, 0.0, 0.0]


@pytest.mark.parametrize("tilt_deg", [0.0, 30.0, 60.0])
def test_a_tilted_floe_puts_its_whole_volume_on_its_plan_ellipse(tilt_deg):
    """The plan integral of solid ice per area is the floe's volume (grid sum, 0.02 m cells:
    the ellipse's rim cells limit it to about 0.5 %), and the plan is an ellipse of semi-axes R
    and R cos(tilt)."""
    t = math.radians(tilt_deg)
    axis = [[math.sin(t), 0.0, math.cos(t)]]
    f = frame([[1.0, 2.0, 0.0]], 3.0, 10.0, axis=axis)
    h = 0.02
    g = np.arange(-3.1, 3.1, h) + h / 2
    gx, gy = np.meshgrid(g + 1.0, g + 2.0)
    pts = np.c_[gx.ravel(), gy.ravel()]
    got = I.solid_per_area(f, pts)
    assert got.sum() * h * h == pytest.approx(10.0, rel=5e-3)
    edge = np.array([[1.0 + 2.99 * math.cos(t), 2.0], [1.0 + 3.01 * math.cos(t), 2.0],
                     [1.0, 4.99], [1.0, 5.01]])
    assert I.solid_per_area(f, edge).tolist() == [
        pytest.approx(10.0 / (math.pi * 9.0 * math.cos(t))), 0.0,
        pytest.approx(10.0 / (math.pi * 9.0 * math.cos(t))), 0.0]


def test_the_near_field_of_a_pier_inside_one_large_floe_is_its_thickness():
    f = frame([[-5.0, 0.0, 0.0]], 30.0, 2.0 * math.pi * 900.0)         # 2 m of solid ice
    pier = {"x_m": 0.0, "y_m": 0.0, "diameter_m": 1.83}
    got = I.frame_at_piers(f, [pier])
    assert got["near_m"] == [pytest.approx(2.0, rel=1e-12)]


def test_the_far_field_is_solid_ice_per_covered_area_with_overlaps_counted_once():
    """Floes 20 m to 100 m upstream of the pier's station count; two floes on one spot cover it
    once. A 3 m floe of 1 m solid thickness: V = 7.07 m3 on 7.07 m2; the 0.25 m grid measures
    the disk's area to about 2 %."""
    r, v = 1.5, math.pi * 2.25 * 1.0
    xyz = [[-50.0, 0.0, 0], [-50.0, 0.0, 0], [-60.0, 10.0, 0], [-10.0, 0.0, 0], [-200.0, 0, 0],
           [0.5, 0.0, 0]]
    f = frame(xyz, r, v)
    got = I.frame_at_piers(f, [{"x_m": 0.0, "y_m": 0.0, "diameter_m": 1.0}])
    # three floes in the band (two stacked), covering two disks: 3 V / (2 pi r^2) = 1.5 m
    assert got["far_m"][0] == pytest.approx(1.5, rel=0.02)
    assert I.frame_at_piers(frame([[0.5, 0.0, 0.0]], r, v),
                            [{"x_m": 0.0, "y_m": 0.0, "diameter_m": 1.0}])["far_m"] == [
        pytest.approx(float("nan"), nan_ok=True)]


def test_a_lodged_large_floe_reports_the_push_from_upstream_against_its_drag(tmp_path):
    """A 30 m floe on pier 1, at rest, pushed downstream by 8 kN of ice behind it and 2 kN of
    drag, held by 10 kN from the pier; a 3 m floe on a pier and a moving 30 m floe are not
    lodged large floes."""
    xyz = [[-16.0, 0.0, 0.0], [-1.5, 5.0, 0.0], [-16.0, 30.0, 0.0]]
    f = frame(xyz, [15.0, 1.5, 15.0], [700.0, 7.0, 700.0], pier=[2, 1, 2],
              velocity=[[0.01, 0, 0], [0, 0, 0], [0.3, 0, 0]],
              forces={"upstream_contact": [[8e3, 1e3, 0], [5e2, 0, 0], [9e3, 0, 0]],
                      "drag": [[2e3, 0, 0], [1e2, 0, 0], [1e3, 0, 0]],
                      "structure_contact": [[-1e4, -1e3, 0], [-6e2, 0, 0], [0, 0, 0]]})
    piers = [{"x_m": 0.0, "y_m": 5.0, "diameter_m": 1.83}, {"x_m": 0.0, "y_m": 0.0,
                                                             "diameter_m": 1.83}]
    got = I.frame_at_piers(f, piers)
    assert got["lodged"] == [{"floe_id": 0, "diameter_m": 30.0, "pier": 1,
                              "upstream_push_N": 8e3, "drag_N": 2e3, "structure_N": -1e4}]
    # through the files, as the report reads them
    series = particles.ParticleSeries(tmp_path)
    states = {}
    for name, col in (("x_m", 0), ("y_m", 1), ("z_m", 2)):
        states[name] = f["position"][:, col]
    states.update(floe_id=f["floe_id"], radius_m=f["radius_m"], thickness_m=np.ones(3),
                  volume_m3=f["volume_m3"], station_m=f["station_m"], offset_m=np.zeros(3),
                  pier_contact=f["pier_contact"], flow_direction_x=np.ones(3),
                  flow_direction_y=np.zeros(3), orientation_w=np.ones(3),
                  orientation_x=np.zeros(3), orientation_y=np.zeros(3), orientation_z=np.zeros(3))
    for d, c in enumerate("xyz"):
        states[f"velocity_{c}_ms"] = f["velocity_ms"][:, d]
        for k in ("upstream_contact", "drag", "structure_contact", "floe_contact", "fluid"):
            states[f"{k}_force_{c}_N"] = f[f"{k}_force_N"][:, d]
    series.write(3, 30.0, states)
    series.write(4, 40.0, states)
    summary = I.design_at_piers(tmp_path, piers)
    assert summary["frames"] == 2 and summary["lodged_samples"] == 2
    assert summary["lodged_floes"] == 1 and summary["lodged_largest_m"] == 30.0
    assert summary["push_to_drag"] == pytest.approx(4.0)
    assert summary["structure_N"] == pytest.approx(-1e4)
    assert I.design_at_piers(tmp_path / "none", piers) is None
