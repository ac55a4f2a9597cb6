"""The run folder (atomic files, markers, series, manifest, summary) and the progress line."""
import csv
import io
import json
import math
from pathlib import Path

import pytest

from floejam.orchestrator import runfolder as R
from floejam.orchestrator import scenario as S
from floejam.orchestrator import spinup as U
from floejam.orchestrator.progress import Progress, format_duration

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def scen():
    return S.load(REPO / "scenarios" / "default.toml")


def _loads(fx, fy, mx, my, moment, impulse):
    return {"mean_force_x_N": fx, "mean_force_y_N": fy, "mean_force_z_N": [0.0] * len(fx),
            "max_force_x_N": mx, "max_force_y_N": my, "max_force_z_N": [0.0] * len(fx),
            "impulse_Ns": impulse, "max_overturning_moment_Nm": moment}


def _files(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_a_complete_run(tmp_path, scen):
    out = tmp_path / "run"
    rf = R.RunFolder.create(out, scen, "run-7", ["floejam", "run", "x.toml"],
                            versions={"floejam-orchestrator": "0.1.0"})
    assert R.status(out) == "running"
    assert S.loads((out / "scenario.toml").read_text()).data == scen.data
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "running" and m["seed"] == 1 and m["run_id"] == "run-7"
    assert m["threads"]["dem_openmp"] == 0 and m["designs"] == ["baseline", "two_piers"]
    assert len(m["scenario"]["fingerprint"]) == 64

    machine = U.SpinUp(U.SpinupSettings.from_scenario(scen))
    machine.observe(U.Measurement(window=0, t_s=1.0, max_abs_stage_rate_m_s=0.0))
    rf.record_transitions(machine.transitions)   # no transition yet
    for k in (1, 2):
        machine.observe(U.Measurement(window=k, t_s=k + 1.0, max_abs_stage_rate_m_s=0.0))
    rf.record_transitions(machine.transitions)
    rf.record_timing("spinup", 12.5)

    loads = rf.pier_loads("two_piers", 2)
    loads.write(0, 1.0, _loads([3.0, 0.0], [4.0, -2.0], [6.0, 0.0], [8.0, -3.0], [10.0, 5.0],
                               [5.0, 2.0]))
    loads.write(1, 2.0, _loads([0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [20.0, 0.0],
                               [0.0, 0.0]))
    sec = rf.series("two_piers/sections.csv", ["window", "t_s", "section", "stage_m"])
    sec.write([0, 1.0, 0, 22.5])
    assert "two_piers/pier_loads.csv" not in _files(out)       # still partial
    summary = {"designs": {"two_piers": loads.summary()}}
    rf.finish(summary)

    assert R.status(out) == "complete"
    assert _files(out) == ["manifest.json", "scenario.toml", "summary.json",
                           "two_piers/pier_loads.csv", "two_piers/sections.csv"]
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "complete" and m["timings_s"]["spinup"] == 12.5
    assert [t["to_state"] for t in m["spinup_transitions"]] == ["ICE_PLACED"]
    assert m["spinup_transitions"][0]["measured"]["max_abs_stage_rate_m_s"] == 0.0
    rows = list(csv.DictReader((out / "two_piers/pier_loads.csv").read_text().splitlines()))
    assert len(rows) == 4
    assert float(rows[0]["mean_force_horizontal_N"]) == 5.0
    assert float(rows[0]["mean_force_direction_deg"]) == pytest.approx(
        math.degrees(math.atan2(4, 3)))
    assert float(rows[0]["max_force_N"]) == 10.0
    s = json.loads((out / "summary.json").read_text())["designs"]["two_piers"]
    assert s["peak_force_N"] == 10.0 and s["peak_overturning_moment_Nm"] == 20.0
    assert s["piers"][0]["peak_force_t_s"] == 1.0
    assert s["piers"][0]["mean_force_N"] == 2.5       # (5 + 0) / 2 windows
    assert s["piers"][1]["impulse_Ns"] == 2.0
    assert s["mean_force_N"] == 2.5


def test_a_failed_run_looks_failed(tmp_path, scen):
    out = tmp_path / "run"
    rf = R.RunFolder.create(out, scen, "run-8")
    loads = rf.pier_loads("two_piers", 1)
    loads.write(0, 1.0, _loads([1.0], [0.0], [1.0], [0.0], [1.0], [1.0]))
    rf.fail("dem: no ack for window 3 within 60 s")
    assert R.status(out) == "failed"
    files = _files(out)
    assert "summary.json" not in files and "RUNNING" not in files
    assert "two_piers/.pier_loads.csv.partial" in files and "two_piers/pier_loads.csv" not in files
    assert (out / "FAILED").read_text() == "dem: no ack for window 3 within 60 s\n"
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "failed" and m["failure"].startswith("dem: no ack")
    with pytest.raises(RuntimeError, match="already closed"):
        rf.finish({})


@pytest.mark.parametrize("exc, reason", [(KeyboardInterrupt, "interrupted (Ctrl-C)"),
                                         (ValueError("bad window"), "ValueError: bad window")])
def test_an_interrupted_run_is_marked_failed(tmp_path, scen, exc, reason):
    out = tmp_path / "run"
    with pytest.raises(type(exc) if isinstance(exc, Exception) else exc):
        with R.RunFolder.create(out, scen, "run-9") as rf:
            rf.series("spinup/sections.csv", ["t_s"]).write([1.0])
            raise exc
    assert R.status(out) == "failed"
    assert (out / "FAILED").read_text().strip() == reason
    assert not (out / "summary.json").exists()


def test_a_with_block_that_forgets_to_finish_is_not_complete(tmp_path, scen):
    with R.RunFolder.create(tmp_path / "run", scen, "r"):
        pass
    assert R.status(tmp_path / "run") == "failed"


def test_never_writes_over_another_run(tmp_path, scen):
    out = tmp_path / "run"
    R.RunFolder.create(out, scen, "a").finish({})
    with pytest.raises(R.RunFolderError, match="exists and is not an empty folder"):
        R.RunFolder.create(out, scen, "b")
    assert R.status(out) == "complete"
    (tmp_path / "empty").mkdir()
    R.RunFolder.create(tmp_path / "empty", scen, "c")


def test_status_of_a_folder_without_markers_or_summary(tmp_path):
    assert R.status(tmp_path) == "incomplete"


def test_pier_loads_refuse_wrong_shapes(tmp_path, scen):
    rf = R.RunFolder.create(tmp_path / "r", scen, "r")
    loads = rf.pier_loads("two_piers", 2)
    with pytest.raises(ValueError, match="impulse_Ns has 1 values for 2 piers"):
        loads.write(0, 1.0, _loads([1.0, 1.0], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [1.0, 1.0],
                                   [1.0]))
    with pytest.raises(ValueError, match="lack max_overturning_moment_Nm"):
        bad = _loads([1.0, 1.0], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [1.0, 1.0], [1.0, 1.0])
        del bad["max_overturning_moment_Nm"]
        loads.write(0, 1.0, bad)
    rf.fail("test over")


def test_series_keep_every_float_bit(tmp_path):
    w = R.SeriesWriter(tmp_path / "s.csv", ["a"])
    values = [0.1 + 0.2, 1e-300, -2.5e17, 1 / 3]
    for v in values:
        w.write([v])
    w.close()
    back = [float(r["a"]) for r in csv.DictReader((tmp_path / "s.csv").read_text().splitlines())]
    assert back == values
    with pytest.raises(RuntimeError, match="closed"):
        w.write([1.0])


def test_write_atomic_leaves_no_temporary(tmp_path):
    R.write_atomic(tmp_path / "a" / "x.json", "{}")
    assert _files(tmp_path) == ["a/x.json"]


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def test_progress_line_has_state_window_time_rate_and_eta():
    clock, out = Clock(), io.StringIO()
    p = Progress(out, clock=clock, tty=False, log_interval_s=10.0)
    drawn = []
    for k in range(1, 31):
        clock.t += 0.5                      # 1 s of model time per 0.5 s of wall time
        drawn.append(p.update("RUN", k, float(k), design="two_piers",
                              remaining_sim_s=300.0 - k))
    lines = out.getvalue().splitlines()
    assert drawn.count(True) == len(lines) == 2      # at 0.5 s, then after 10 s of wall time
    last = lines[-1]
    assert last.startswith("RUN two_piers  window 21  t = 21.0 s  2.00x real time  ETA 2m20s")
    assert "elapsed 10s" in last


def test_progress_redraws_in_place_on_a_terminal_and_restarts_the_rate():
    clock, out = Clock(), io.StringIO()
    p = Progress(out, clock=clock, tty=True, redraw_interval_s=0.0)
    for k in range(1, 4):
        clock.t += 1.0
        p.update("SETTLED", k, 100.0 + 4 * k)
    assert "4.00x real time" in out.getvalue().split("\r")[-1]
    assert "ETA -" in out.getvalue()                  # no known end during the spin-up
    clock.t += 1.0
    p.update("RUN", 4, 100.0, design="baseline", remaining_sim_s=10.0)   # back to the checkpoint
    assert "-x real time" in out.getvalue().split("\r")[-1]
    p.close("done: results in runs/x")
    assert out.getvalue().endswith("\ndone: results in runs/x\n")
    assert "\n" not in out.getvalue().split("\r")[-2]


@pytest.mark.parametrize("s, text", [(0, "0s"), (59.4, "59s"), (61, "1m01s"), (3725, "1h02m")])
def test_format_duration(s, text):
    assert format_duration(s) == text


def test_section_stats_every_n_windows(tmp_path, scen):
    rf = R.RunFolder.create(tmp_path / "r", scen, "r")
    stats = rf.section_stats("spinup", [0.0, 10.0, 20.0], every_windows=5)
    wrote = [stats.write(k, k + 1.0, {"stage_m": [22.6, 22.55, 22.5],
                                      "porosity": [1.0, 0.45, 1.0]}) for k in range(12)]
    assert [k for k, w in enumerate(wrote) if w] == [4, 9]
    with pytest.raises(ValueError, match="has fields \\['stage_m'\\], the series has"):
        stats.write(14, 15.0, {"stage_m": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match="porosity has 2 values for 3 sections"):
        stats.write(14, 15.0, {"stage_m": [1.0, 2.0, 3.0], "porosity": [1.0, 1.0]})
    rf.finish({})
    rows = list(csv.DictReader((tmp_path / "r/spinup/sections.csv").read_text().splitlines()))
    assert len(rows) == 6
    assert rows[4] == {"window": "9", "t_s": "10.0", "section": "1", "station_m": "10.0",
                       "stage_m": "22.55", "porosity": "0.45"}


def test_section_stats_of_a_failed_run_stay_partial(tmp_path, scen):
    rf = R.RunFolder.create(tmp_path / "r", scen, "r")
    stats = rf.section_stats("two_piers", [0.0], every_windows=1)
    stats.write(0, 1.0, {"stage_m": [22.5]})
    rf.fail("stopped")
    assert "two_piers/.sections.csv.partial" in _files(tmp_path / "r")


def test_a_log_message_goes_above_the_progress_line_which_is_drawn_again():
    out = io.StringIO()
    p = Progress(out, clock=lambda: 0.0, tty=True, redraw_interval_s=0.0)
    p.update("SETTLED", 7, 8.0)
    drawn = out.getvalue()
    p.message("info: SETTLED -> RELEASED")
    text = out.getvalue()[len(drawn):]
    line = drawn.lstrip("\r")
    assert text == "\r" + " " * len(line) + "\r" + "info: SETTLED -> RELEASED\n" + line
    p.close()
    p.message("after the end")
    assert out.getvalue().endswith("\nafter the end\n")
