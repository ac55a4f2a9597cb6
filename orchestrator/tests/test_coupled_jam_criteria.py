"""The measured criteria and closed forms the jam and boom cases of `floejam verify coupled` use
(the cases themselves run the coupled model: tests/test_coupled_jams.py)."""
import math

import pytest

from floejam.orchestrator.coupled import jams


def metrics(passed, front=None, placed=100, removed=0, line=119.0, dt=1.0):
    """dem_metrics rows: cumulative floes past the line per window, the ice front."""
    front = front or [line + 1.0] * len(passed)
    return [{"t_s": dt * (k + 1), "bridge_passed_floes": float(p), "floes_placed": float(placed),
             "floes_removed_bank": float(removed), "floes_removed_upstream": 0.0,
             "bridge_line_station_m": line, "leading_edge_station_m": f}
            for k, (p, f) in enumerate(zip(passed, front))]


def test_passage_stopping_with_ice_upstream_is_an_arch():
    rows = metrics([0, 5, 10, 20] + [20] * 25)
    ev = jams.arch_events(rows, hold_s=20.0, upstream_fraction=0.1)
    assert ev["arch"] and ev["arch_from_s"] == 4.0 and ev["longest_stop_s"] == 25.0
    assert ev["upstream_at_end"] == 80.0


def test_ice_that_all_passes_is_no_arch_even_when_passage_then_stops():
    rows = metrics(list(range(0, 100, 10)) + [95, 100] + [100] * 40)
    ev = jams.arch_events(rows, hold_s=20.0, upstream_fraction=0.1)
    assert not ev["arch"] and ev["passed_at_end"] == 100.0


def test_a_stop_shorter_than_the_hold_is_no_arch():
    rows = metrics([0, 5] + [5] * 19 + [6] * 19 + list(range(7, 100, 10)))
    ev = jams.arch_events(rows, hold_s=20.0, upstream_fraction=0.1)
    assert not ev["arch"] and ev["longest_stop_s"] == 19.0


def test_the_clock_starts_when_the_ice_front_reaches_the_line():
    # 30 windows with the front still upstream and nothing passed: not an arch
    front = [100.0 + k * 0.5 for k in range(30)] + [120.0] * 10
    rows = metrics([0] * 30 + list(range(0, 100, 10)), front=front)
    ev = jams.arch_events(rows, hold_s=20.0, upstream_fraction=0.1)
    assert not ev["arch"] and ev["arrival_s"] == 31.0


def test_floes_removed_at_a_bank_do_not_count_as_upstream_ice():
    rows = metrics([0, 50, 80] + [80] * 30, removed=15)
    ev = jams.arch_events(rows, hold_s=20.0, upstream_fraction=0.1)
    assert ev["upstream_at_end"] == 5.0 and not ev["arch"]


def test_janssen_force_grows_as_drag_times_area_and_levels_off_at_the_plateau():
    tau, B, lam, k0 = 30.0, 12.0, 0.5, 0.4
    plateau = tau * B ** 2 / (2 * lam * k0)
    assert jams.janssen_boom_force_N(tau, B, lam, k0) == pytest.approx(plateau, rel=1e-15)
    # a short accumulation puts all its drag on the boom: tau B L
    assert jams.janssen_boom_force_N(tau, B, lam, k0, 0.01) == pytest.approx(tau * B * 0.01,
                                                                            rel=1e-3)
    # at three e-folding lengths B / (2 lambda k0) it is within 5% of the plateau
    L = 3 * B / (2 * lam * k0)
    assert jams.janssen_boom_force_N(tau, B, lam, k0, L) == pytest.approx(
        plateau * (1 - math.exp(-3)), rel=1e-12)


def test_rankine_active_coefficient():
    assert jams.rankine_active_coefficient(0.0) == 1.0
    assert jams.rankine_active_coefficient(math.radians(30.0)) == pytest.approx(1 / 3, rel=1e-12)


def test_hexagonal_spacing_gives_the_concentration():
    a = jams.hexagonal_spacing_m(3.0, 0.62)
    assert (math.pi * 1.5 ** 2) / (a * a * math.sqrt(3) / 2) == pytest.approx(0.62, rel=1e-12)


def test_a_layout_seed_shifts_the_lattice_within_one_spacing_and_repeats():
    base = jams.load_scenario("jam_gap_6m.toml")
    a = jams.hexagonal_spacing_m(3.0, 0.6)
    one, again, two = (jams.seeded_scenario(base, s, friction_floe=0.0) for s in (1, 1, 2))
    assert one == again and one != two
    for d in (one, two):
        r = d["ice"]["rectangle"]
        assert abs(r["center_station_m"] - base["ice"]["rectangle"]["center_station_m"]) <= a / 2
        assert abs(r["center_offset_m"]) <= a * math.sqrt(3) / 4
        assert d["contact"]["friction_floe"] == 0.0
    assert base["contact"]["friction_floe"] == 0.5          # the base is left as it was


@pytest.mark.parametrize("name", ["jam_gap_30m.toml", "jam_gap_6m.toml", "jam_wide.toml", "jam_boom.toml"])
def test_the_shipped_scenarios_are_valid(name):
    from floejam.orchestrator import scenario

    scenario.load(jams.SCENARIO_DIR / name)     # raises, naming every problem, if not


def test_under_cover_froude_uses_the_depth_the_discharge_implies():
    # Q = U B h: 30 m3/s at 0.5 m/s over 12 m is 5 m of water under the cover
    assert jams.under_cover_froude(30.0, 0.5, 12.0) == pytest.approx(0.5 / math.sqrt(9.81 * 5.0),
                                                                     rel=1e-15)
    with pytest.raises(ValueError, match="must be positive"):
        jams.under_cover_froude(30.0, 0.0, 12.0)


def test_water_width_of_the_generated_channel():
    scen = {"geometry": {"channel": {"bed_elevation_m": 20.0, "bed_slope": 1e-4, "length_m": 300.0,
                                     "bed_width_m": 12.0, "bank_slope": 0.05}}}
    # 100 m upstream of the downstream end the bed is 1 cm higher: 3.99 m of water at stage 24 m
    assert jams._water_width_m(scen, 200.0, 24.0) == pytest.approx(12.0 + 2 * 0.05 * 3.99,
                                                                   rel=1e-12)
