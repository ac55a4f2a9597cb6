from dataclasses import replace

import numpy as np
import pytest

from floejam.hydraulics import (BoundaryError, ConfigError, ConvergenceError, HydraulicModel,
                                IceInputError, generated_channel, make_boundary)
from floejam.hydraulics.verify import TRAPEZOID, trapezoid_ice

FLOOD = {"upstream": {"kind": "discharge", "hydrograph": [[0, 50.0], [1800, 150.0],
                                                          [5400, 50.0]]},
         "downstream": {"kind": "stage", "stage_m": 3.0}, "max_step_s": 20.0}


def _model(cfg=FLOOD, n=41):
    return HydraulicModel(generated_channel(dict(TRAPEZOID, length_m=2000.0, sections=n)), cfg)


def test_snapshot_restore_continues_bit_for_bit():
    m = _model()
    m.initialize()
    rng = np.random.default_rng(3)
    for k in range(1, 6):
        m.advance(60.0, trapezoid_ice(m, k, rng, 5, 30))
    snap = m.snapshot()
    rng_state = rng.bit_generator.state
    for k in range(6, 12):
        m.advance(60.0, trapezoid_ice(m, k, rng, 5, 30))
    first = m.outputs()
    m2 = _model()
    m2.initialize(snapshot=snap)
    rng.bit_generator.state = rng_state
    for k in range(6, 12):
        m2.advance(60.0, trapezoid_ice(m2, k, rng, 5, 30))
    second = m2.outputs()
    for key in first:
        assert np.array_equal(first[key], second[key]), key


def test_ice_raises_the_stage():
    m = _model()
    m.initialize()
    z_open = m.z.copy()
    rng = np.random.default_rng(0)
    for k in range(1, 80):
        m.advance(60.0, trapezoid_ice(m, k, rng, 5, 30, ramp_windows=20))
    m0 = _model()
    m0.initialize()
    for _ in range(1, 80):
        m0.advance(60.0)
    assert np.all(m.z[:20] > m0.z[:20] + 0.01)
    assert z_open.shape == m.z.shape
    out = m.outputs()
    parts = (out["discharge_open_m3s"] + out["discharge_under_ice_m3s"]
             + out["discharge_seepage_m3s"] + out["discharge_carried_m3s"])
    np.testing.assert_allclose(parts, out["discharge_m3s"], rtol=1e-12, atol=1e-9)
    assert np.all(out["discharge_under_ice_m3s"][10:25] > 0)


BAD_BOUNDARIES = [
    ({"kind": "weir"}, "kind = 'weir', expected one of"),
    ({"kind": "discharge"}, "give exactly one of 'discharge_m3s'"),
    ({"kind": "discharge", "hydrograph": [[0, 1], [0, 2]]}, "does not increase"),
    ({"kind": "stage", "stage_m": float("nan")}, "stage_m = nan"),
    ({"kind": "normal_depth", "friction_slope": -1}, "friction_slope = -1"),
    ({"kind": "rating_curve", "stage_m": [1, 0.5], "discharge_m3s": [0, 1]}, "increase strictly"),
    ({"kind": "closed", "stage_m": 3}, "unknown key(s) ['stage_m']"),
]


@pytest.mark.parametrize("spec, message", BAD_BOUNDARIES)
def test_bad_boundary(spec, message):
    with pytest.raises(BoundaryError) as exc:
        make_boundary(spec, "downstream")
    assert message in str(exc.value)


BAD_CONFIG = [
    ({"theta": 0.4}, "theta = 0.4, expected a value >= 0.5"),
    ({"theta": 1.2}, "theta = 1.2, expected a value <= 1.0"),
    ({"composite_roughness": "manning"}, "composite_roughness = 'manning'"),
    ({"ice_momentum": "both"}, "ice_momentum = 'both'"),
    ({"max_step": 3}, "unknown key(s) ['max_step']"),
]


@pytest.mark.parametrize("cfg, message", BAD_CONFIG)
def test_bad_config(cfg, message):
    with pytest.raises(ConfigError) as exc:
        _model(dict(FLOOD, **cfg))
    assert message in str(exc.value)


def _ice(n, **over):
    z = np.zeros(n)
    d = {"covered_width_m": z + 10, "ice_concentration": z + 0.6,
         "submerged_envelope_area_m2": z + 5,
         "submerged_solid_ice_area_m2": z + 2.5, "porosity": z + 0.5, "ice_velocity_ms": z,
         "mean_floe_size_m": z + 3, "water_drag_per_length_Npm": z, "reported_porosity": z + 0.5}
    d.update(over)
    return d


BAD_ICE = [
    (lambda n: {k: v for k, v in _ice(n).items() if k != "porosity"},
     "missing field(s) ['porosity']"),
    (lambda n: _ice(n, porosity=np.full(n, 1.5), submerged_solid_ice_area_m2=np.full(n, -2.5)),
     "submerged_solid_ice_area_m2 at section 'XS0' is -2.5"),
    (lambda n: _ice(n, mean_floe_size_m=np.zeros(n - 1)), "mean_floe_size_m has shape (40,)"),
    (lambda n: _ice(n, ice_velocity_ms=np.r_[np.zeros(n - 1), np.nan]),
     "ice_velocity_ms at section 'XS40' is nan"),
    (lambda n: _ice(n, submerged_solid_ice_area_m2=np.full(n, 1.0)),
     "porosity must be 1 - solid / envelope"),
    (lambda n: _ice(n, reported_porosity=np.full(n, 2.0)), "reported_porosity at section 'XS0'"),
    (lambda n: dict(_ice(n), thickness_m=np.zeros(n)), "unknown field(s) ['thickness_m']"),
]


@pytest.mark.parametrize("make, message", BAD_ICE)
def test_bad_ice(make, message):
    m = _model()
    m.initialize()
    with pytest.raises(IceInputError) as exc:
        m.advance(60.0, make(m.n))
    assert message in str(exc.value)


def test_non_convergence_names_section_and_window():
    steady = _model()
    steady.initialize()
    m = _model(dict(FLOOD, newton_max_iterations=1))
    m.initialize(snapshot=steady.snapshot())
    with pytest.raises(ConvergenceError) as exc:
        m.advance(60.0)
    msg = str(exc.value)
    assert "in window 0" in msg and "at section 'XS" in msg and "station" in msg


def test_all_boundary_kinds_reach_the_same_steady_state():
    # a normal-depth, a rating-curve and a stage boundary built from one steady state agree
    m = _model({"upstream": {"kind": "discharge", "discharge_m3s": 80.0},
                "downstream": {"kind": "normal_depth", "friction_slope": 2e-4}})
    m.initialize()
    z_end = float(m.z[-1])
    for dn in ({"kind": "stage", "stage_m": z_end},
               {"kind": "rating_curve", "stage_m": [z_end - 1, z_end, z_end + 1],
                "discharge_m3s": [40.0, 80.0, 120.0]}):
        m2 = _model({"upstream": {"kind": "discharge", "discharge_m3s": 80.0}, "downstream": dn})
        m2.initialize()
        np.testing.assert_allclose(m2.z, m.z, atol=1e-9)
    # a closed reach stays a level pool
    m3 = _model({"upstream": {"kind": "closed"}, "downstream": {"kind": "closed"}})
    m3.initialize(stage_m=3.0)
    for _ in range(5):
        m3.advance(120.0)
    np.testing.assert_allclose(m3.z, 3.0, atol=1e-12)
    np.testing.assert_allclose(m3.q, 0.0, atol=1e-12)


def _covered_channel():
    from floejam.hydraulics.verify import rectangular_channel
    st = np.linspace(0.0, 2000.0, 41)
    return rectangular_channel(st, 1.0 + 1e-4 * (2000.0 - st), 0.03, width_m=100.0)


def _solid_cover(n, drag=0.0, t_sub=0.9):
    from floejam.hydraulics.verify import _cover
    ice = _cover(n, 100.0, 100.0 * t_sub, 0.0)
    ice["water_drag_per_length_Npm"] = np.full(n, drag)
    return ice


CFG_UNIFORM = {"upstream": {"kind": "discharge", "discharge_m3s": 150.0},
               "downstream": {"kind": "normal_depth", "friction_slope": 1e-4}}


def test_dem_drag_option_balances_the_drag_by_hand():
    # momentum-consistent option: g A S_bed + D / rho = g A S0, with S_bed from the bed's own
    # conveyance (the ice's roughness no longer counts); uniform flow under a solid cover
    from scipy.optimize import brentq
    ch = _covered_channel()
    drag = 40.0   # N/m
    m = HydraulicModel(ch, dict(CFG_UNIFORM, ice_momentum="dem_drag"))
    m.initialize(ice=_solid_cover(ch.stations_m.size, drag))
    h = float(np.mean(m.z - ch.bed_m - 0.9))

    def resid(hh):
        a = 100.0 * hh
        k_bed = a ** (5 / 3) / (100.0 * 0.03 ** 1.5) ** (2 / 3)
        return 150.0 - k_bed * np.sqrt(1e-4 - drag / (1000.0 * 9.81 * a))
    # 1e-7: the steady Newton stops on a 1e-6 m update, far below any physical use
    np.testing.assert_allclose(m.z - ch.bed_m - 0.9, brentq(resid, 0.5, 10.0, xtol=1e-14),
                               rtol=1e-7)
    assert h > 2.5   # deeper than with no ice resistance at all (2.466 m)


def test_dem_drag_without_drag_is_a_frictionless_ice_underside():
    ch = _covered_channel()
    a = HydraulicModel(ch, dict(CFG_UNIFORM, ice_momentum="dem_drag"))
    a.initialize(ice=_solid_cover(ch.stations_m.size))
    b = HydraulicModel(ch, dict(CFG_UNIFORM, ice_manning_n=0.0))
    b.initialize(ice=_solid_cover(ch.stations_m.size))
    np.testing.assert_array_equal(a.z, b.z)


def test_pavlovskii_equals_sabaneev_for_equal_roughness():
    ch = _covered_channel()
    z = {}
    for law in ("sabaneev", "pavlovskii"):
        m = HydraulicModel(ch, dict(CFG_UNIFORM, composite_roughness=law, ice_manning_n=0.03))
        m.initialize(ice=_solid_cover(ch.stations_m.size))
        z[law] = m.z
    np.testing.assert_allclose(z["sabaneev"], z["pavlovskii"], atol=1e-9)
    m = HydraulicModel(ch, dict(CFG_UNIFORM, composite_roughness="pavlovskii",
                                ice_manning_n=0.06))
    m.initialize(ice=_solid_cover(ch.stations_m.size))
    assert np.all(m.z > z["sabaneev"] + 0.1)    # a rougher underside raises the stage


def test_compound_channel_backwater_matches_the_ode_on_its_own_tables():
    # floodplains with their own n: the steady solve against dy/dx = (S0 - Sf)/(1 - Fr^2)
    # integrated with the section's exact tables (K summed over subsections), second order
    from scipy.integrate import solve_ivp
    from floejam.hydraulics import PropertyTables
    desc = dict(kind="prismatic", length_m=4000.0, bed_slope=3e-4, bottom_width_m=20.0,
                side_slope=1.5, manning_n=0.03, bank_height_m=12.0, floodplain_width_m=60.0,
                floodplain_height_m=3.0, floodplain_manning_n=0.07)
    q, z_down = 400.0, 4.5      # out of bank (the banks are 3 m high)
    errs = []
    for n in (41, 81):
        ch = generated_channel(dict(desc, sections=n))
        m = HydraulicModel(ch, {"upstream": {"kind": "discharge", "discharge_m3s": q},
                                "downstream": {"kind": "stage", "stage_m": z_down}})
        m.initialize()
        tables = PropertyTables(ch)

        def rhs(x, y, bed0=float(ch.bed_m[0]), n=n, tables=tables):
            # every section has the same shape: evaluate the first one at this depth
            z = np.full(n, bed0 + y[0])
            a, top, _, k, _, _ = tables.evaluate(z)
            return [(3e-4 - q * q / k[0] ** 2) / (1 - q * q * top[0] / (9.81 * a[0] ** 3))]
        sol = solve_ivp(rhs, (4000.0, 0.0), [z_down], method="DOP853", rtol=1e-11, atol=1e-11,
                        dense_output=True)
        depth_ref = sol.sol(ch.stations_m)[0]
        errs.append(float(np.max(np.abs(m.z - ch.bed_m - depth_ref))))
        assert np.max(m.z - ch.bed_m) > 3.0     # the floodplains carry flow
    assert errs[1] < 5e-3
    assert 1.8 < np.log2(errs[0] / errs[1]) < 2.2, errs


def test_ice_effect_blends_continuously_from_reported_porosity_one():
    from floejam.hydraulics.verify import _cover
    ch = _covered_channel()
    base = HydraulicModel(ch, CFG_UNIFORM)
    base.initialize()
    diffs = []
    for eps in (1e-2, 1e-4, 1e-6):
        m = HydraulicModel(ch, CFG_UNIFORM)
        m.initialize(ice=_cover(ch.stations_m.size, 100.0, 60.0, 0.45, conc=0.62, floe=3.0,
                                u=0.3, rep=1.0 - eps))
        diffs.append(float(np.max(np.abs(m.z - base.z))))
    # the stage change vanishes with 1 - reported porosity, in proportion to it
    assert diffs[0] > 1e-3
    assert diffs[1] / diffs[0] == pytest.approx(1e-2, rel=0.1)
    assert diffs[2] / diffs[1] == pytest.approx(1e-2, rel=0.1)


def test_stage_above_a_section_top_stops_the_run_naming_it():
    from floejam.hydraulics import GeometryError
    ch = generated_channel(dict(TRAPEZOID, length_m=2000.0, sections=41, bank_height_m=4.0))
    m = HydraulicModel(ch, {"upstream": {"kind": "discharge", "discharge_m3s": 50.0},
                            "downstream": {"kind": "stage",
                                           "hydrograph": [[0, 3.0], [600, 4.5]]},
                            "max_step_s": 30.0})
    m.initialize()
    with pytest.raises(GeometryError) as exc:
        for _ in range(20):
            m.advance(60.0)
    msg = str(exc.value)
    assert "section 'XS" in msg and "does not hold stage" in msg and "in window" in msg


def test_highest_stage_is_checked_at_configure():
    from floejam.hydraulics import GeometryError
    ch = generated_channel(dict(TRAPEZOID, length_m=2000.0, sections=41, bank_height_m=4.0))
    with pytest.raises(GeometryError,
                       match=r"section 'XS0' \(station 0.0 m\) does not hold stage 6.0 m"):
        HydraulicModel(ch, dict(FLOOD, highest_stage_m=6.0))


def _floating_layer(n, sink_m=0.0, conc=0.62, width=100.0, thickness=1.0, rho_ice=917.0,
                    first=15, last=25):
    """A single layer of floes floating on sections first..last of the rectangular channel,
    sunk ``sink_m`` below their equilibrium draft (as a heave half-cycle leaves them): the
    envelope and the submerged solid area follow the draft, the mass per length does not."""
    from floejam.hydraulics.verify import _cover
    draft = rho_ice / 1000.0 * thickness + sink_m
    ice = _cover(n, width, width * draft, 1.0 - conc, conc=conc, floe=3.0)
    on = np.zeros(n, bool)
    on[first:last + 1] = True
    for k in ice:
        if k in ("porosity", "reported_porosity", "mean_floe_size_m"):
            ice[k] = np.where(on, ice[k], 1.0)
        else:
            ice[k] = np.where(on, ice[k], 0.0)
    ice["ice_mass_per_length_kgpm"] = np.where(on, conc * width * thickness * rho_ice, 0.0)
    return ice


@pytest.mark.parametrize("displacement", ["weight", "submerged"])
def test_stage_follows_the_floes_heave_only_with_the_submerged_displacement(displacement):
    # The loop the coupled spin-up closes: floes sink by delta in a window, the flow model
    # sees the displaced water, the stage rises by G delta, the DEM lifts the floes with it a
    # window later. With the submerged solid area as the displaced water, G is about the
    # concentration (0.62 here, a local volume balance: c W delta over the top width W), enough
    # with the one-window lag and the linear extrapolation to make the heave grow (docs/
    # hydraulics.md); floating ice displaces its weight (Archimedes), which heave does not
    # change, so G is only the envelope's effect on the conveyance.
    ch = _covered_channel()
    n = ch.stations_m.size
    cfg = dict(CFG_UNIFORM, max_step_s=1.0, ice_displacement=displacement)
    gains = []
    for sink in (0.0, 0.05):
        m = HydraulicModel(ch, cfg)
        m.initialize(ice=_floating_layer(n))
        m.advance(1.0, _floating_layer(n))
        z0 = m.z.copy()
        m.advance(1.0, _floating_layer(n, sink))
        gains.append(np.max(np.abs(m.z - z0)[15:26]) / 0.05)
    still, heaved = gains
    g = heaved - still
    if displacement == "weight":
        assert g < 0.01, g
    else:
        # measured 0.65 (1e-4 with the weight): about the concentration, the window being short
        # against the time a long wave takes to cross the 500 m of ice
        assert g > 0.3, g


def test_weight_displacement_equals_submerged_at_the_equilibrium_draft():
    # floes at their equilibrium draft: the two displacements are the same water, so the
    # steady states agree (to the steady solve's tolerance)
    ch = _covered_channel()
    n = ch.stations_m.size
    z = {}
    for d in ("weight", "submerged"):
        m = HydraulicModel(ch, dict(CFG_UNIFORM, ice_displacement=d))
        m.initialize(ice=_floating_layer(n))
        z[d] = m.z.copy()
    np.testing.assert_allclose(z["weight"], z["submerged"], atol=1e-5)
    m = HydraulicModel(ch, CFG_UNIFORM)
    m.initialize()
    assert np.max(z["weight"] - m.z) > 0.01     # the ice does raise the stage


def test_bad_ice_displacement():
    with pytest.raises(ConfigError, match="ice_displacement = 'volume', expected one of"):
        _model(dict(FLOOD, ice_displacement="volume"))


def test_steady_solve_with_moving_ice_carries_its_displaced_water():
    # The steady state for moving ice (the reference of coupled.spinup_quiet): with the stage
    # steady, the water the floes displace travels with them, so Q + A_d U_i is the same at every
    # section (continuity), Q dips under the ice by A_d U_i, and held ice gives the ordinary steady
    # state exactly.
    ch = _covered_channel()
    n = ch.stations_m.size
    m = HydraulicModel(ch, dict(CFG_UNIFORM, max_step_s=1.0))
    m.initialize(ice=_floating_layer(n))
    sch, ice = m.scheme, m.ice
    z0, q0 = m.z.copy(), m.q.copy()
    z_still, q_still, _, _ = sch.newton(z0.copy(), q0.copy(), ice, m.t, 1.0, 1.0, None, None, True, "test")
    held = sch.displaced_transport(ice)
    assert not held.any()  # the floes are held: no transport
    z_held, q_held, _, _ = sch.newton(z0.copy(), q0.copy(), ice, m.t, 1.0, 1.0, None, None, True, "test",
                                      transport=held)
    assert np.array_equal(z_held, z_still) and np.array_equal(q_held, q_still)
    u_ice = 0.8
    moving = replace(ice, ice_velocity_ms=np.where(ice.covered_width_m > 0, u_ice, 0.0))
    f = sch.displaced_transport(moving)
    # the displaced area of floating ice is its mass over the water's density (the default)
    expect = np.where(ice.covered_width_m > 0, ice.ice_mass_per_length_kgpm / 1000.0 * u_ice, 0.0)
    assert np.allclose(f, expect, rtol=1e-12)
    z_mov, q_mov, _, _ = sch.newton(z0.copy(), q0.copy(), moving, m.t, 1.0, 1.0, None, None, True, "test",
                                    transport=f)
    assert np.allclose(q_mov + f, 150.0, rtol=0, atol=1e-6)
    assert np.allclose(q_still, 150.0, rtol=0, atol=1e-6)
    # less water under the ice means less friction there: the stage upstream of the ice is lower
    assert z_mov[0] < z_still[0] - 1e-4
    assert np.allclose(z_mov[26:], z_still[26:], atol=1e-6)  # downstream of it: the same flow
