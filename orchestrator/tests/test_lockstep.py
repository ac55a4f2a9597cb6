"""The lockstep driver against fake nodes on an in-process bus (no Zenoh, no sleeps).

The bus is a discrete-event stand-in for Zenoh on a fake clock: a publication is delivered to the
fake nodes and to the driver when its time comes, a node's reply comes after its compute time,
and waiting for nothing advances the clock to the timeout at once.
"""

import pytest

from floejam.orchestrator import checkpoint as C
from floejam.orchestrator import lockstep as L
from floejam.orchestrator import spinup as U
from floejam.orchestrator.testing import SECTIONS, Bus, FakeNode
from floejam.protocol import SCHEMA, Message, encode

RUN = "test-run"


FIELDS = {"dt_s": 1.0, "phase": "RUN", "hold_horizontal": 0,
          "ice_velocity_is_water_velocity": 0, "porosity_report_fraction": 1.0}


def _setup(scheme="jacobi", dem_s=2.0, hyd_s=1.0, ack_timeout_s=10.0, dem_faults=None,
           hyd_faults=None, **hyd):
    bus = Bus()
    dem = FakeNode("dem", bus, dem_s, dem_faults)
    hydro = FakeNode("hydraulics", bus, hyd_s, hyd_faults, **hyd)
    driver = L.Lockstep(bus, RUN, section_count=SECTIONS, ack_timeout_s=ack_timeout_s,
                        control_timeout_s=30.0, scheme=scheme, clock=bus.clock)
    return bus, dem, hydro, driver


def test_window_outputs_come_from_the_schema():
    assert L.window_outputs("dem") == ("ice_statistics", "pier_loads", "dem_metrics",
                                       "pier_series", "floe_states")
    assert L.window_outputs("hydraulics") == ("flow_state",)


def test_interface_check_accepts_what_the_partner_writes():
    L.check_interfaces({
        "dem": ["flow_state.stage_m", "flow_state.under_ice_velocity_ms", "step.phase"],
        "hydraulics": ["ice_statistics.reported_porosity", "ice_statistics.ice_velocity_ms"]})


def test_interface_check_lists_every_problem():
    with pytest.raises(L.LockstepError) as e:
        L.check_interfaces({"dem": ["ice_statistics.porosity", "flow_state.depth_m"],
                            "hydraulics": ["pier_loads.impulse_Ns"], "router": []})
    text = str(e.value)
    assert text.startswith("interface check before window 0 failed:")
    assert "dem reads 'ice_statistics.porosity', but ice_statistics goes to hydraulics, " \
           "orchestrator only" in text
    assert "kind 'flow_state' has no field 'depth_m'" in text
    assert "hydraulics reads 'pier_loads.impulse_Ns', but pier_loads goes to orchestrator only" \
        in text
    assert "inputs declared for unknown node(s) router" in text
    with pytest.raises(L.LockstepError, match="hydraulics has not declared the fields it reads"):
        L.check_interfaces({"dem": ["flow_state.stage_m"]})


def test_jacobi_windows_run_both_nodes_at_once_and_in_order():
    bus, dem, hydro, driver = _setup("jacobi", dem_s=2.0, hyd_s=1.0)
    results = [driver.run_window(k, float(k), FIELDS) for k in range(5)]
    assert [r.window for r in results] == [0, 1, 2, 3, 4]
    for node in (dem, hydro):
        assert [s[1] for s in node.steps] == [0, 1, 2, 3, 4]     # none skipped or repeated
        assert {s[3] for s in node.steps} == {"JACOBI"}
        assert node.steps[2][4] == {"dt_s": 1.0, "phase": SCHEMA.code("phase", "RUN"),
                                    "coupling_scheme": SCHEMA.code("coupling_scheme", "JACOBI"),
                                    "hold_horizontal": 0.0, "ice_velocity_is_water_velocity": 0.0,
                                    "porosity_report_fraction": 1.0,
                                    "dem_reads_relaxed_flow_state": 0.0,
                                    "hydraulics_reads_relaxed_ice_statistics": 0.0}
    # both started each window together, at its release
    assert [dem.started[k] for k in range(5)] == [hydro.started[k] for k in range(5)]
    r = results[3]
    assert r.wall_s == pytest.approx(2.0)
    assert r.compute_wall_s == {"dem": 2.0, "hydraulics": 1.0}
    assert r.overhead() == pytest.approx(0.0)
    assert set(r.outputs) == {"ice_statistics", "pier_loads", "dem_metrics", "pier_series",
                              "floe_states", "flow_state"}
    assert r.outputs["flow_state"].tag == (0, 3, 0)
    assert r.max_abs_stage_rate_m_s() == pytest.approx(2e-3)
    # a window is released only after both acks of the previous one are in
    step_times = [t for t, key in bus.published if key.endswith("orchestrator/step")]
    ack_times = [t for t, key in bus.published if key.endswith("/ack")]
    for k in range(1, 5):
        assert step_times[k] >= max(ack_times[2 * k - 2: 2 * k])


def test_gauss_seidel_runs_the_dem_first_and_times_the_flow_model_from_then():
    bus, dem, hydro, driver = _setup("gauss_seidel", dem_s=2.0, hyd_s=1.0, ack_timeout_s=2.5)
    results = [driver.run_window(k, float(k), FIELDS) for k in range(3)]
    for k, r in enumerate(results):
        assert hydro.started[k] == pytest.approx(dem.started[k] + 2.0)
        assert r.wall_s == pytest.approx(3.0)
        assert r.overhead() == pytest.approx(0.0)
    assert {s[3] for s in dem.steps} == {"GAUSS_SEIDEL"}
    # the same ack timeout under Jacobi counts from the release, so 2 s of DEM work is too long
    bus, dem, hydro, driver = _setup("jacobi", dem_s=3.0, hyd_s=1.0, ack_timeout_s=2.5)
    with pytest.raises(L.LockstepError, match="no ack, dem_metrics, floe_states, ice_statistics, pier_loads, pier_series "
                                              "from dem for "
                                              "window 0 .epoch 0, iteration 0. within 2.5 s"):
        driver.run_window(0, 0.0, FIELDS)


@pytest.mark.parametrize("who, fault, message", [
    ("dem", "no_ack", "no ack from dem for window 2 (epoch 0, iteration 0) within 10 s"),
    ("hydraulics", "skip_flow_state",
     "no flow_state from hydraulics for window 2 (epoch 0, iteration 0) within 10 s"),
    ("hydraulics", "late", "no ack, flow_state from hydraulics for window 2"),
    ("dem", "die", "dem died (its liveliness token is gone) during window 2 (epoch 0, "
                   "iteration 0)"),
    ("dem", "nan_ice_statistics", "invalid ice_statistics from dem in window 2 (epoch 0, "
                                  "iteration 0): field ice_statistics.porosity (section) row 2 "),
    ("hydraulics", "bitflip_flow_state", "invalid flow_state from hydraulics in window 2"),
    ("dem", "wrong_window", "dem sent ice_statistics for (epoch, window, iteration) = (0, 3, 0) "
                            "while window 2 (epoch 0, iteration 0) is open"),
    ("hydraulics", "wrong_time", "hydraulics's flow_state for window 2 (epoch 0, iteration 0) "
                                 "is at model time 2.0 s, expected 3.0 s"),
    ("hydraulics", "error_status", "hydraulics failed in window 2 (epoch 0, iteration 0): "
                                   "Newton did not converge in 25 iterations at section 17"),
])
def test_a_faulty_node_stops_the_run_naming_node_window_and_reason(who, fault, message):
    faults = {2: fault}
    bus, dem, hydro, driver = _setup(dem_faults=faults if who == "dem" else None,
                                     hyd_faults=faults if who == "hydraulics" else None)
    driver.run_window(0, 0.0, FIELDS)
    driver.run_window(1, 1.0, FIELDS)
    with pytest.raises(L.LockstepError) as e:
        driver.run_window(2, 2.0, FIELDS)
    assert message in str(e.value), str(e.value)
    assert e.value.node == who and e.value.window == 2


def test_death_is_noticed_when_it_happens_not_at_the_timeout():
    bus, dem, hydro, driver = _setup(dem_s=2.0, ack_timeout_s=60.0, dem_faults={0: "die"})
    with pytest.raises(L.LockstepError, match="dem died"):
        driver.run_window(0, 0.0, FIELDS)
    assert bus.now == pytest.approx(1.0)


def test_a_duplicate_ack_is_caught_in_the_next_window():
    # the hydraulics is the slower node, so its second ack comes after the window is complete
    bus, dem, hydro, driver = _setup(dem_s=1.0, hyd_s=2.0, hyd_faults={0: "duplicate_ack"})
    driver.run_window(0, 0.0, FIELDS)
    with pytest.raises(L.LockstepError, match="invalid ack from hydraulics in window 1 .*"
                                              "already received"):
        driver.run_window(1, 1.0, FIELDS)


def test_messages_of_an_older_epoch_are_dropped_after_a_restore():
    bus, dem, hydro, driver = _setup(dem_faults={5: "old_epoch_echo"})
    driver.run_window(0, 0.0, FIELDS)
    snaps = {n: driver.snapshot(n, 0, 1.0) for n in L.NODES}
    for n in L.NODES:
        driver.restore(n, snaps[n], epoch=1, window=0)
    driver.start_epoch(1)
    assert dem.epoch == hydro.epoch == 1
    dem.faults = {1: "old_epoch_echo"}
    r = driver.run_window(1, 1.0, FIELDS)
    assert r.stale_dropped == 1 and r.epoch == 1


def test_snapshots_go_through_a_checkpoint_and_back(tmp_path):
    bus, dem, hydro, driver = _setup()
    for k in range(3):
        driver.run_window(k, float(k), FIELDS)
    snaps = {n: driver.snapshot(n, 2, 3.0) for n in L.NODES}
    path = tmp_path / "spinup.ckpt"
    C.write(path, C.Checkpoint(RUN, driver.epoch, 2, 3.0, "f" * 64, snaps, {"state": "X"}))
    back = C.read(path, expect_models=L.NODES)
    epoch = C.restore_epoch(back, driver.epoch)
    for n in L.NODES:
        driver.restore(n, back.snapshots[n], epoch=epoch, window=2)
    driver.start_epoch(epoch)
    assert dem.state_counter == 3 and hydro.epoch == 1
    # the new epoch starts again at the checkpoint's window, which is not a repeat
    r = driver.run_window(3, 3.0, FIELDS)
    assert r.epoch == 1 and dem.steps[-1][0] == 1
    with pytest.raises(ValueError, match="not newer than the current epoch 1"):
        driver.start_epoch(1)
    with pytest.raises(ValueError, match="is not after the last completed one"):
        driver.run_window(3, 3.0, FIELDS)


def test_control_requests_and_their_failures():
    bus, dem, hydro, driver = _setup(dem_faults={"refuse_configure": True},
                                     hyd_faults={"silent": "snapshot_request"})
    driver.configure("hydraulics", "[scenario]\nname = \"x\"\n", "two_piers", 0.0)
    assert hydro.configured == ("[scenario]\nname = \"x\"\n", "two_piers")
    with pytest.raises(L.LockstepError, match="dem refused configure: ERROR: unknown design 'x'"):
        driver.configure("dem", "", None, 0.0)
    with pytest.raises(L.LockstepError, match="hydraulics did not answer snapshot within 30 s"):
        driver.snapshot("hydraulics", 0, 0.0)
    with pytest.raises(L.LockstepError, match="the saved state of dem is a status message"):
        driver.restore("dem", encode(Message("status", RUN, epoch=0, window=0, model_time_s=0.0,
                                             values={"node": 2.0, "status": 2.0,
                                                     "message_text": ""})), 1, 0)
    driver.shutdown("dem", 0.0)


def test_pier_rows_follow_the_design():
    bus, dem, hydro, driver = _setup()
    dem.pier_count = 2
    with pytest.raises(L.LockstepError, match="invalid pier_loads from dem in window 0"):
        driver.run_window(0, 0.0, FIELDS)      # the driver still expects no piers
    bus, dem, hydro, driver = _setup()
    dem.pier_count = 2
    driver.set_pier_count(2)
    r = driver.run_window(0, 0.0, FIELDS)
    assert r.outputs["pier_loads"].rows("pier") == 2


def test_the_spinup_machine_drives_the_windows():
    """HYDRO_STEADY on the fake flow model: its stage rate halves each window, and the machine
    moves on once three windows in a row are below the bound, with what it measured."""
    bus, dem, hydro, driver = _setup(stage_rates=lambda w: 1e-3 * 0.5 ** w)
    settings = U.SpinupSettings(
        window_s=1.0, hydro_steady_max_dstage_dt_m_s=1e-5, hydro_steady_confirm_windows=3,
        hydro_steady_timeout_s=100.0, ice_placed_max_vertical_speed_m_s=0.01,
        ice_placed_timeout_s=10.0, vertical_min_time_s=1.0, vertical_max_vertical_speed_m_s=0.01,
        vertical_timeout_s=10.0, porosity_ramp_s=5.0, settled_max_dstage_dt_m_s=1e-4,
        settled_max_vertical_speed_m_s=1e-3, settled_confirm_windows=1, settled_timeout_s=10.0,
        release_distance_m=10.0, released_timeout_s=10.0, run_duration_s=5.0,
        designs=("baseline",))
    machine = U.SpinUp(settings)
    window = 0
    while machine.state is U.State.HYDRO_STEADY:
        d = machine.directive()
        r = driver.run_window(window, d.window_start_s, d.step_fields())
        machine.observe(U.Measurement(window=window, t_s=r.t_end_s,
                                      max_abs_stage_rate_m_s=r.max_abs_stage_rate_m_s()))
        window += 1
    tr = machine.transitions[-1]
    # 2e-3 * 0.5**w < 1e-5 from w = 8 on; three such windows end with window 10
    assert tr.to_state == "ICE_PLACED" and tr.window == 10
    assert tr.measured["max_abs_stage_rate_m_s"] == pytest.approx(2e-3 * 0.5 ** 10)
    assert {s[4]["phase"] for s in hydro.steps} == {SCHEMA.code("phase", "HYDRO_STEADY")}


def test_unknown_scheme_is_refused():
    with pytest.raises(ValueError, match="coupling scheme 'implicit'"):
        L.Lockstep(Bus(), RUN, section_count=1, ack_timeout_s=1, control_timeout_s=1,
                   scheme="implicit")
