"""The jam criterion (floejam.orchestrator.jam) on synthetic observations, and the study report's
use of it on a folder's sections.csv."""
import pytest

from floejam.orchestrator import jam as J
from floejam.orchestrator import report

STATIONS = [0.0, 100.0, 180.0, 190.0, 200.0, 250.0]   # the bridge at 200 m: 180-200 are at it


def _feed(watch, t, speed, volume, passed, width=20.0):
    n = len(STATIONS)
    watch.observe(t, STATIONS, [width] * n, [speed] * n, [volume] * n, passed)


def test_a_stop_with_ice_accumulating_is_a_jam_after_the_stopped_time():
    w = J.JamWatch(200.0)
    for k in range(60):
        _feed(w, 10.0 + k, 0.01, 1.0 + 0.01 * k, 7)
        assert w.verdict()["jammed"] is False
    _feed(w, 70.0, 0.01, 2.0, 7)
    v = w.verdict()
    assert v["jammed"] is True and v["formed_t_s"] == 10.0


@pytest.mark.parametrize("what", ["moving", "no accumulation", "passing", "no ice at the bridge"])
def test_each_condition_is_needed(what):
    w = J.JamWatch(200.0)
    for k in range(100):
        speed = 0.2 if what == "moving" else 0.01
        volume = 1.0 if what == "no accumulation" else 1.0 + 0.01 * k
        passed = k if what == "passing" else 3
        width = 0.0 if what == "no ice at the bridge" else 20.0
        _feed(w, float(k), speed, volume, passed, width)
    assert w.verdict()["jammed"] is False


def test_a_floe_crossing_restarts_the_clock():
    w = J.JamWatch(200.0)
    for k in range(50):
        _feed(w, float(k), 0.0, 1.0 + 0.01 * k, 0)
    for k in range(50, 109):                 # one floe passes at t = 50 s, then 59 s of stop
        _feed(w, float(k), 0.0, 1.0 + 0.01 * k, 1)
    assert w.verdict()["jammed"] is False
    _feed(w, 110.0, 0.0, 3.0, 1)
    v = w.verdict()
    assert v["jammed"] is True and v["formed_t_s"] == 50.0


def test_no_bridge_station_gives_no_verdict():
    w = J.JamWatch(None)
    _feed(w, 0.0, 0.0, 1.0, 0)
    v = w.verdict()
    assert v["jammed"] is None and "structure station" in v["why"]


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="stopped_s"):
        J.JamWatch(200.0, stopped_s=0.0)


def _part(summary, stop_from=None):
    sections, metrics = [], []
    for k in range(120):
        t = float(k)
        stopped = stop_from is not None and t >= stop_from
        for x in STATIONS:
            sections.append({"t_s": t, "station_m": x, "covered_width_m": 20.0,
                             "ice_velocity_ms": 0.0 if stopped else 0.8,
                             "solid_ice_volume_per_length_m3pm": 1.0 + 0.01 * k})
        metrics.append({"t_s": t, "bridge_passed_floes": 5.0 if stopped else float(k)})
    return report.Part(1, "single", "d1", None, summary, [], sections=sections, metrics=metrics,
                       structure_station_m=200.0)


def test_the_report_applies_the_criterion_to_the_sections_csv():
    assert report.detect_jam(_part({}, stop_from=30.0)) == \
        {"jammed": True, "formed_t_s": 30.0, "why": ""}
    assert report.detect_jam(_part({}))["jammed"] is False


def test_the_report_takes_the_verdict_the_run_wrote():
    written = {"jam": {"jammed": True, "formed_t_s": 12.5, "why": ""}}
    assert report.detect_jam(_part(written))["formed_t_s"] == 12.5
    # asked with other parameters than the run used, it computes its own
    assert report.detect_jam(_part(written), stopped_s=30.0)["jammed"] is False
