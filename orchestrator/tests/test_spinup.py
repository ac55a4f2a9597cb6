"""The spin-up state machine driven by synthetic measurement sequences."""
import dataclasses
import math
import json
import logging
from pathlib import Path

import pytest

from floejam.orchestrator import scenario as S
from floejam.orchestrator import spinup as U
from floejam.orchestrator.spinup import Measurement, State

REPO = Path(__file__).resolve().parents[2]


def _settings(**over):
    base = dict(window_s=1.0,
                hydro_steady_max_dstage_dt_m_s=1e-5, hydro_steady_confirm_windows=3,
                hydro_steady_timeout_s=50.0,
                ice_placed_max_vertical_speed_m_s=0.01, ice_placed_timeout_s=20.0,
                vertical_min_time_s=5.0, vertical_max_vertical_speed_m_s=0.005,
                vertical_timeout_s=30.0,
                porosity_ramp_s=10.0,
                settled_max_dstage_dt_m_s=1e-4, settled_max_vertical_speed_m_s=0.002,
                settled_confirm_windows=2, settled_timeout_s=40.0,
                release_distance_m=50.0, released_timeout_s=60.0,
                run_duration_s=8.0, designs=("baseline", "two_piers"))
    base.update(over)
    return U.SpinupSettings(**base)


class Quiet:
    """A scene that settles: the stage rate decays, floes stop, the ice drifts at 2 m/s once
    released, from 120 m away from the structure."""

    def __init__(self):
        self.release_t = None

    def __call__(self, machine, window):
        d = machine.directive()
        t_end = d.window_end_s
        el = t_end - machine.entered_t_s
        st = machine.state
        rate = 1e-3 * 0.5 ** el if st is State.HYDRO_STEADY else 2e-5 * 0.5 ** el
        speed = 0.02 * 0.5 ** el
        if st is State.RELEASED and self.release_t is None:
            self.release_t = machine.entered_t_s
        dist = 120.0 - 2.0 * (t_end - self.release_t) if self.release_t is not None else 120.0
        return Measurement(window=window, t_s=t_end, max_abs_stage_rate_m_s=rate,
                           max_vertical_floe_speed_m_s=speed, floe_count=300,
                           leading_edge_distance_m=dist)


def _drive(machine, scene, limit=1000):
    directives = []
    window = 0
    while machine.state not in (State.DONE, State.FAILED) and window < limit:
        d = machine.directive()
        directives.append(d)
        if d.state is State.CHECKPOINT:
            assert d.entry_actions == (U.WRITE_CHECKPOINT,) and not d.steps
            machine.checkpoint_written()
            continue
        machine.observe(scene(machine, window))
        window += 1
    return directives


def test_states_are_visited_in_order_with_criteria_met():
    m = U.SpinUp(_settings())
    directives = _drive(m, Quiet())
    assert m.state is State.DONE
    path = [t.to_state for t in m.transitions]
    assert path == ["ICE_PLACED", "VERTICAL", "POROSITY_RAMP", "SETTLED", "RELEASED",
                    "CHECKPOINT", "RUN", "RUN", "DONE"]
    by_to = {t.to_state: t for t in m.transitions}
    # every transition carries the values it was decided on
    hs = by_to["ICE_PLACED"]
    assert hs.measured["max_abs_stage_rate_m_s"] < 1e-5 and "3 windows" in hs.reason
    # the three windows before it met the bound, the one before them did not
    rates = [1e-3 * 0.5 ** k for k in range(1, 20)]
    first_ok = next(i for i, r in enumerate(rates) if r < 1e-5)
    assert hs.t_s == pytest.approx(first_ok + 3)
    v = by_to["POROSITY_RAMP"]
    assert v.measured["time_in_state_s"] >= 5.0
    assert v.measured["max_vertical_floe_speed_m_s"] < 0.005
    assert by_to["SETTLED"].measured["time_in_state_s"] == pytest.approx(10.0)
    rel = by_to["CHECKPOINT"]
    assert rel.measured["leading_edge_distance_m"] <= 50.0
    assert rel.measured["leading_edge_distance_m"] > 48.0   # the first window within reach
    runs = [t for t in m.transitions if t.to_state == "RUN"]
    assert [t.design for t in runs] == ["baseline", "two_piers"]
    # each design starts from the checkpoint's model time
    t_ckpt = rel.t_s
    assert all(t.t_s == pytest.approx(t_ckpt) for t in runs)
    run_dirs = [d for d in directives if d.state is State.RUN]
    assert run_dirs[0].window_start_s == pytest.approx(t_ckpt)
    assert sum(d.design == "baseline" for d in run_dirs) == 8
    assert sum(d.design == "two_piers" for d in run_dirs) == 8
    assert run_dirs[0].entry_actions == (U.RESTORE_CHECKPOINT, U.ADD_DESIGN)
    assert run_dirs[8].entry_actions == (U.RESTORE_CHECKPOINT, U.ADD_DESIGN)
    assert run_dirs[1].entry_actions == ()


def test_directives_say_what_each_node_does():
    m = U.SpinUp(_settings())
    seen = {}
    scene = Quiet()
    window = 0
    while m.state is not State.DONE:
        d = m.directive()
        seen.setdefault(d.state, []).append(d)
        if d.state is State.CHECKPOINT:
            m.checkpoint_written()
            continue
        m.observe(scene(m, window))
        window += 1
    hs = seen[State.HYDRO_STEADY]
    assert hs[0].entry_actions == (U.STEADY_SOLVE,) and hs[1].entry_actions == ()
    assert seen[State.ICE_PLACED][0].entry_actions == (U.PLACE_FLOES,)
    for st in U.STEPPING:
        assert all(d.participants == ("dem", "hydraulics") for d in seen[st])
    hold = {st: {d.hold_horizontal for d in ds} for st, ds in seen.items() if st in U.STEPPING}
    assert hold == {State.HYDRO_STEADY: {False}, State.ICE_PLACED: {True},
                    State.VERTICAL: {True}, State.POROSITY_RAMP: {True}, State.SETTLED: {True},
                    State.RELEASED: {False}, State.RUN: {False}}
    water = {st for st, ds in seen.items() if any(d.ice_velocity_is_water_velocity for d in ds)}
    assert water == {State.ICE_PLACED, State.VERTICAL}
    for st in (State.HYDRO_STEADY, State.ICE_PLACED, State.VERTICAL):
        assert {d.porosity_report_fraction for d in seen[st]} == {0.0}
    ramp = [d.porosity_report_fraction for d in seen[State.POROSITY_RAMP]]
    # linear over the 10 s ramp, evaluated at each window's end, where the DEM reports it
    assert ramp == pytest.approx([0.1 * k for k in range(1, 11)])
    for st in (State.SETTLED, State.RELEASED, State.RUN):
        assert {d.porosity_report_fraction for d in seen[st]} == {1.0}
    f = seen[State.POROSITY_RAMP][4].step_fields()
    assert f == {"dt_s": 1.0, "phase": "POROSITY_RAMP", "hold_horizontal": 1,
                 "ice_velocity_is_water_velocity": 0, "porosity_report_fraction": 0.5}
    with pytest.raises(ValueError, match="no window is stepped in state CHECKPOINT"):
        seen[State.CHECKPOINT][0].step_fields()
    assert seen[State.CHECKPOINT][0].participants == ()


def _until(m, state, scene):
    window = 0
    while m.state is not state:
        if m.state is State.CHECKPOINT:
            m.checkpoint_written()
            continue
        m.observe(scene(m, window))
        window += 1
        assert m.state is not State.FAILED, m.failure
    return window


@pytest.mark.parametrize("state, field, value, timeout, message", [
    (State.HYDRO_STEADY, "max_abs_stage_rate_m_s", 1e-4, 50.0,
     "HYDRO_STEADY: max |d stage/dt| = 0.0001 m/s did not stay below 1e-05 m/s for 3 windows "
     "within 50 s (spinup.hydro_steady_timeout_s)"),
    (State.ICE_PLACED, "max_vertical_floe_speed_m_s", 0.05, 20.0,
     "ICE_PLACED: the placed floes (max vertical speed 0.05 m/s) did not settle below 0.01 m/s "
     "within 20 s (spinup.ice_placed_timeout_s)"),
    (State.VERTICAL, "max_vertical_floe_speed_m_s", 0.006, 30.0,
     "VERTICAL: max vertical floe speed = 0.006 m/s did not fall below 0.005 m/s within 30 s "
     "(spinup.vertical_timeout_s)"),
    (State.SETTLED, "max_abs_stage_rate_m_s", 2e-4, 40.0,
     "SETTLED: the flow and ice did not settle (max |d stage/dt| = 0.0002 m/s against 0.0001"),
    (State.RELEASED, "leading_edge_distance_m", 80.0, 60.0,
     "RELEASED: the leading edge (80 m away) did not come within 50 m of the structure within "
     "60 s (spinup.released_timeout_s)"),
])
def test_each_state_times_out_with_the_reason(state, field, value, timeout, message):
    m = U.SpinUp(_settings())
    quiet = Quiet()
    _until(m, state, quiet)
    entered = m.entered_t_s
    window = 0
    while m.state is state:
        meas = dataclasses.replace(quiet(m, window), **{field: value})
        m.observe(meas)
        window += 1
    assert m.state is State.FAILED
    assert m.failure.startswith(message), m.failure
    last = m.transitions[-1]
    assert last.from_state == state.value and last.to_state == "FAILED"
    assert last.t_s - entered == pytest.approx(timeout)
    assert last.measured[field] == value
    with pytest.raises(RuntimeError, match="no window is stepped in state FAILED"):
        m.observe(meas)


def test_a_streak_is_broken_by_one_window_over_the_bound():
    m = U.SpinUp(_settings())
    rates = [1e-6, 1e-6, 2e-5, 1e-6, 1e-6, 1e-6]
    for k, r in enumerate(rates):
        m.observe(Measurement(window=k, t_s=k + 1.0, max_abs_stage_rate_m_s=r))
    assert m.transitions[-1].to_state == "ICE_PLACED"
    assert m.transitions[-1].t_s == 6.0


def test_vertical_waits_for_its_least_time():
    m = U.SpinUp(_settings(vertical_min_time_s=5.0))
    quiet = Quiet()
    _until(m, State.VERTICAL, quiet)
    entered = m.entered_t_s
    k = 0
    while m.state is State.VERTICAL:
        m.observe(dataclasses.replace(quiet(m, k), max_vertical_floe_speed_m_s=0.0))
        k += 1
    assert m.transitions[-1].t_s - entered == pytest.approx(5.0)


@pytest.mark.parametrize("meas, message", [
    (Measurement(window=0, t_s=2.0, max_abs_stage_rate_m_s=0.0),
     "measurement of window 0 is at model time 2.0 s, expected 1 s"),
    (Measurement(window=0, t_s=1.0),
     "the measurement lacks max_abs_stage_rate_m_s, which HYDRO_STEADY decides on"),
    (Measurement(window=0, t_s=1.0, max_abs_stage_rate_m_s=float("nan")),
     "invalid measured max_abs_stage_rate_m_s = nan"),
    (Measurement(window=0, t_s=1.0, max_abs_stage_rate_m_s=-1.0),
     "invalid measured max_abs_stage_rate_m_s = -1.0"),
])
def test_bad_measurements_fail_with_the_reason(meas, message):
    m = U.SpinUp(_settings())
    m.observe(meas)
    assert m.state is State.FAILED and message in m.failure


def test_no_floe_in_the_channel_fails_at_once():
    m = U.SpinUp(_settings())
    _until(m, State.ICE_PLACED, Quiet())
    t = m.t_s
    m.observe(Measurement(window=9, t_s=t + 1, max_vertical_floe_speed_m_s=0.0, floe_count=0))
    assert m.state is State.FAILED and "no floe is in the channel" in m.failure


def test_driver_reported_failure_and_terminal_states():
    m = U.SpinUp(_settings())
    _until(m, State.SETTLED, Quiet())
    tr = m.fail("no ack from dem for window 31 within 60 s")
    assert m.state is State.FAILED and tr.from_state == "SETTLED"
    assert m.failure == "SETTLED: no ack from dem for window 31 within 60 s"
    with pytest.raises(RuntimeError, match="already FAILED"):
        m.fail("again")
    with pytest.raises(RuntimeError, match="no checkpoint is due"):
        U.SpinUp(_settings()).checkpoint_written()


def test_a_release_already_within_reach_checkpoints_after_one_window():
    m = U.SpinUp(_settings())
    quiet = Quiet()
    _until(m, State.RELEASED, quiet)
    m.observe(dataclasses.replace(quiet(m, 0), leading_edge_distance_m=-3.0))
    assert m.state is State.CHECKPOINT


def test_state_survives_a_checkpoint_round_trip_and_resumes_designs():
    s = _settings()
    m = U.SpinUp(s)
    _until(m, State.CHECKPOINT, Quiet())
    saved = json.loads(json.dumps(m.to_dict()))
    again = U.SpinUp.from_dict(s, saved)
    assert again.to_dict() == m.to_dict()
    resumed = U.SpinUp.resume_designs(s, saved, ["two_piers"])
    assert resumed.state is State.RUN and resumed.design == "two_piers"
    assert resumed.directive().window_start_s == pytest.approx(m.t_s)
    assert [t.to_state for t in resumed.transitions][:6] == [
        "ICE_PLACED", "VERTICAL", "POROSITY_RAMP", "SETTLED", "RELEASED", "CHECKPOINT"]
    assert m.state is State.CHECKPOINT
    with pytest.raises(ValueError, match="not the end of a spin-up"):
        U.SpinUp.resume_designs(s, U.SpinUp(s).to_dict(), ["two_piers"])


def test_no_designs_ends_after_the_checkpoint():
    m = U.SpinUp(_settings(designs=()))
    _until(m, State.CHECKPOINT, Quiet())
    m.checkpoint_written()
    assert m.state is State.DONE


def test_transitions_are_logged_with_measured_values(caplog):
    m = U.SpinUp(_settings())
    with caplog.at_level(logging.INFO, logger="floejam.orchestrator.spinup"):
        for k in range(3):
            m.observe(Measurement(window=k, t_s=k + 1.0, max_abs_stage_rate_m_s=0.0))
    assert "HYDRO_STEADY -> ICE_PLACED at t = 3 s (window 2)" in caplog.text
    assert "'max_abs_stage_rate_m_s': 0.0" in caplog.text


def test_settings_come_from_the_scenario():
    scen = S.load(REPO / "scenarios" / "default.toml")
    s = U.SpinupSettings.from_scenario(scen)
    assert s.porosity_ramp_s == 120.0 and s.window_s == 1.0 and s.run_duration_s == 100.0
    assert s.designs == ("baseline", "two_piers")


def test_abrupt_procedure_releases_the_ice_at_once():
    m = U.SpinUp(_settings(procedure="abrupt"))
    _until(m, State.ICE_PLACED, Quiet())
    d = m.directive()
    assert (d.hold_horizontal, d.ice_velocity_is_water_velocity,
            d.porosity_report_fraction) == (False, False, 1.0)
    directives = _drive(m, Quiet())
    assert m.state is State.DONE
    assert [t.to_state for t in m.transitions][:3] == ["ICE_PLACED", "RELEASED", "CHECKPOINT"]
    assert "abrupt" in m.transitions[1].reason
    assert {d.state for d in directives}.isdisjoint({State.VERTICAL, State.POROSITY_RAMP,
                                                    State.SETTLED})


def test_remaining_run_time_is_known_once_the_designs_run():
    m = U.SpinUp(_settings(run_duration_s=8.0))
    assert m.remaining_run_s() is None
    quiet = Quiet()
    _until(m, State.RUN, quiet)
    assert m.remaining_run_s() == pytest.approx(16.0)
    for k in range(3):
        m.observe(quiet(m, k))
    assert m.remaining_run_s() == pytest.approx(13.0)
    _drive(m, quiet)
    assert m.state is State.DONE and m.remaining_run_s() == 0.0


def test_the_cosine_ramp_starts_and_ends_with_no_rate_and_takes_as_long():
    m = U.SpinUp(_settings(porosity_ramp_shape="cosine"))
    seen = [d for d in _drive(m, Quiet()) if d.state is State.POROSITY_RAMP]
    ramp = [d.porosity_report_fraction for d in seen]
    assert m.state is State.DONE and len(ramp) == 10
    assert ramp == pytest.approx([0.5 - 0.5 * math.cos(math.pi * 0.1 * k) for k in range(1, 11)],
                                 rel=1e-15)
    assert ramp[-1] == 1.0 and ramp[4] == pytest.approx(0.5)
    steps = [b - a for a, b in zip([0.0] + ramp, ramp)]
    assert steps[0] < 0.1 / 4 and steps[-1] < 0.1 / 4 and max(steps) > 0.1   # slow, fast, slow
    with pytest.raises(ValueError, match="porosity ramp shape 'smooth'"):
        U.ramp_fraction(0.5, "smooth")
