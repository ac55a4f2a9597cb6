"""A whole coupled run (spin-up, checkpoint, designs) against fake nodes on the in-process bus."""
import json
import tomllib
from pathlib import Path

import pytest

from floejam.orchestrator import checkpoint as C
from floejam.orchestrator import lockstep as L
from floejam.orchestrator import runfolder as R
from floejam.orchestrator import scenario as S
from floejam.orchestrator.runner import CoupledRun, Reach
from floejam.orchestrator.scenario import tomlwrite
from floejam.orchestrator.testing import Bus, FakeNode

REPO = Path(__file__).resolve().parents[2]
RUN = "runner-test"
STATIONS = tuple(100.0 * j for j in range(9))          # bins [0,50], [50,150], ..., [750,800]
READS = {"dem": ["flow_state.stage_m", "flow_state.under_ice_velocity_ms",
                 "flow_state.stage_rate_ms", "step.hold_horizontal"],
         "hydraulics": ["ice_statistics.reported_porosity", "ice_statistics.ice_velocity_ms"]}


def _scenario(implicit=False, duration_s=4.0):
    data = tomllib.loads((REPO / "scenarios" / "default.toml").read_text())
    if implicit:
        data.setdefault("coupling", {}).update(implicit=True, max_iterations=4, relaxation=0.5,
                                               residual_tolerance=1e-6)
    data["spinup"].update(porosity_ramp_s=3.0, vertical_min_time_s=1.0,
                          hydro_steady_confirm_windows=2, settled_confirm_windows=2,
                          release_distance_m=50.0)
    data["run"]["duration_s"] = duration_s
    data["outputs"].update(section_interval_s=2.0, particles_interval_s=0.0)
    return S.loads(tomlwrite.dumps(data), "runner-test.toml", REPO / "scenarios")


FLOE_VOLUME_M3 = 7.0
PASSED_PER_WINDOW = 5


class Drift:
    """Ice over sections 0-2 until released, then its front moves one section per window, its
    exact leading edge 20 m ahead of the front section's station; from the release on five
    floes a window cross the bridge line and two of them the downstream end. 300 floes are laid
    out and 4 of them leave through a bank (before the release, so the bookkeeping balances)."""

    def __init__(self):
        self.released_at = None

    def _front(self, step):
        phase = step.enum_member("phase")
        if phase == "RELEASED" and self.released_at is None:
            self.released_at = step.window
        return 2 if self.released_at is None else min(8, 3 + step.window - self.released_at)

    def __call__(self, step):
        front = self._front(step)
        return {"covered_width_m": [30.0 if j <= front else 0.0 for j in range(len(STATIONS))]}

    def metrics(self, step, node):
        if step.enum_member("phase") == "HYDRO_STEADY":
            return {}
        front = self._front(step)
        # counted from the window index, which a restore of the checkpoint continues
        crossings = 0 if self.released_at is None else step.window - self.released_at + 1
        passed = PASSED_PER_WINDOW * crossings
        down = 2 * crossings
        return {"floes_placed": 300, "floes_removed_bank": 4,
                "floes_passed_downstream": down, "floes_in_reach": 300 - 4 - down,
                "leading_edge_station_m": STATIONS[front] + 20.0,
                "bridge_passed_floes": passed,
                "bridge_passed_solid_ice_volume_m3": FLOE_VOLUME_M3 * passed,
                "max_vertical_floe_speed_ms": 0.0}


class Stuck(Drift):
    """Drift until the release, then the ice stops at the bridge: no floe crosses the line, the
    ice does not move, and the solid ice above the bridge grows by 0.1 m3/m a window (ice
    arriving from upstream)."""

    def __call__(self, step):
        out = super().__call__(step)
        if self.released_at is not None:
            grown = 1.0 + 0.1 * (step.window - self.released_at)
            out["ice_velocity_ms"] = [0.0] * len(STATIONS)
            out["solid_ice_volume_per_length_m3pm"] = [grown] * len(STATIONS)
        return out

    def metrics(self, step, node):
        out = super().metrics(step, node)
        if out:
            out["floes_passed_downstream"] = 0
            out["floes_in_reach"] = 296
            out["bridge_passed_floes"] = 0
            out["bridge_passed_solid_ice_volume_m3"] = 0.0
        return out


def _world(tmp_path, dem_faults=None, metrics=None, implicit=False, designs=None, drift=None,
           duration_s=4.0, structure_m=450.0):
    bus = Bus()
    drift = drift or Drift()
    dem = FakeNode("dem", bus, 2.0, dem_faults, run_id=RUN, sections=len(STATIONS), ice=drift,
                   design_piers={"two_piers": 2}, metrics=metrics or drift.metrics)
    hydro = FakeNode("hydraulics", bus, 1.0, run_id=RUN, sections=len(STATIONS),
                     stage_rates=lambda w: 1e-6)
    scen = _scenario(implicit, duration_s)
    driver = L.Lockstep(bus, RUN, section_count=len(STATIONS), ack_timeout_s=60.0,
                        control_timeout_s=60.0, clock=bus.clock)
    folder = R.RunFolder.create(tmp_path / "run", scen, RUN)
    run = CoupledRun(scen, driver, folder, Reach(STATIONS, structure_m, {"two_piers": 2}), READS,
                     wall_clock=bus.clock, designs=designs)
    return bus, dem, hydro, folder, run


def test_spinup_checkpoint_and_every_design(tmp_path):
    bus, dem, hydro, folder, run = _world(tmp_path)
    machine = run.run()
    assert machine.state.value == "DONE", machine.failure
    assert R.status(folder.path) == "complete"
    path = [(t.to_state, t.design) for t in machine.transitions]
    assert path == [("ICE_PLACED", None), ("VERTICAL", None), ("POROSITY_RAMP", None),
                    ("SETTLED", None), ("RELEASED", None), ("CHECKPOINT", None),
                    ("RUN", "baseline"), ("RUN", "two_piers"), ("DONE", None)]
    release = next(t for t in machine.transitions if t.to_state == "CHECKPOINT")
    # the exact edge: front section 4 (400 m) plus 20 m, 30 m from the structure at 450 m; the
    # bin estimate would have said 0 m (bin 4 ends at 450 m)
    assert release.measured["leading_edge_distance_m"] == 30.0
    placed = next(t for t in machine.transitions if t.to_state == "VERTICAL")
    assert placed.measured["floe_count"] == 296

    saved = C.read(folder.path / "checkpoint" / "spinup.ckpt", expect_models=L.NODES)
    assert saved.orchestrator_state["spinup"]["state"] == "CHECKPOINT"
    assert saved.model_time_s == pytest.approx(release.t_s)

    # the spin-up in epoch 0, then each design in a new epoch from the checkpoint's window on
    epochs = {}
    for epoch, window, *_ in dem.steps:
        epochs.setdefault(epoch, []).append(window)
    assert sorted(epochs) == [0, 1, 2]
    assert epochs[1] == epochs[2] == [saved.window + 1 + k for k in range(4)]
    assert dem.configured[1] == "two_piers"

    summary = json.loads((folder.path / "summary.json").read_text())
    assert set(summary["designs"]) == {"baseline", "two_piers"}
    assert summary["designs"]["baseline"]["piers"] == []
    two = summary["designs"]["two_piers"]
    assert len(two["piers"]) == 2 and two["windows"] == 4
    last = saved.window + 4
    assert two["peak_force_N"] == pytest.approx(10.0 * last * 3 ** 0.5)
    assert two["simulated_s"] == 4.0
    # ice passage since the checkpoint: four windows of five floes each, in both designs
    for design in ("baseline", "two_piers"):
        got = summary["designs"][design]
        assert got["ice_passed_floes"] == 4 * PASSED_PER_WINDOW
        assert got["ice_passed_solid_volume_m3"] == 4 * PASSED_PER_WINDOW * FLOE_VOLUME_M3
        assert got["floes_unaccounted_worst"] == 0.0
        assert got["bridge_line_station_m"] == 450.0
    spin = summary["spinup"]
    crossings_at_checkpoint = saved.orchestrator_state["dem_metrics"]["bridge_passed_floes"]
    assert spin["ice_passed_floes"] == crossings_at_checkpoint > 0
    assert summary["designs"]["baseline"]["floes_passed_downstream"] == \
        2 * (crossings_at_checkpoint / PASSED_PER_WINDOW + 4)
    # floes cross the line every window and the ice moves at 0.5 m/s: no jam in either design
    for design in ("baseline", "two_piers"):
        assert summary["designs"][design]["jam"]["jammed"] is False

    rows = (folder.path / "two_piers" / "dem_metrics.csv").read_text().splitlines()
    head = rows[0].split(",")
    assert head[:3] == ["window", "t_s", "floes_in_reach"] and head[-1] == "floes_unaccounted"
    assert len(rows) == 1 + 4
    last_row = dict(zip(head, rows[-1].split(",")))
    assert int(last_row["window"]) == saved.window + 4
    assert float(last_row["bridge_passed_floes"]) == crossings_at_checkpoint + 20

    manifest = json.loads((folder.path / "manifest.json").read_text())
    assert [t["to_state"] for t in manifest["spinup_transitions"]][-1] == "DONE"
    assert {"spinup", "baseline", "two_piers", "total"} <= set(manifest["timings_s"])
    files = sorted(str(p.relative_to(folder.path)) for p in folder.path.rglob("*") if p.is_file())
    for f in ("spinup/sections.csv", "baseline/sections.csv", "two_piers/sections.csv",
              "baseline/pier_loads.csv", "two_piers/pier_loads.csv", "summary.json"):
        assert f in files
    assert not [f for f in files if f.endswith((".partial", ".tmp"))]


def test_the_summary_says_whether_the_ice_jammed(tmp_path):
    # the bridge 10 m below the section at 400 m, so that section is in the bridge reach
    bus, dem, hydro, folder, run = _world(tmp_path, drift=Stuck(), designs=["two_piers"],
                                          duration_s=70.0, structure_m=410.0)
    machine = run.run()
    assert machine.state.value == "DONE", machine.failure
    summary = json.loads((folder.path / "summary.json").read_text())
    jam = summary["designs"]["two_piers"]["jam"]
    assert jam["jammed"] is True
    # the first window of the design is the first observation of the stop, 60 s before the verdict
    start = next(t.t_s for t in machine.transitions if t.to_state == "RUN")
    assert start < jam["formed_t_s"] <= start + 1.0 + 1e-9
    assert jam["criterion"]["stopped_s"] == 60.0
    assert summary["designs"]["two_piers"]["ice_passed_floes"] == 0


def test_a_node_failure_fails_the_folder_with_the_reason(tmp_path):
    bus, dem, hydro, folder, run = _world(tmp_path, dem_faults={5: "no_ack"})
    machine = run.run()
    assert machine.state.value == "FAILED"
    assert R.status(folder.path) == "failed"
    reason = (folder.path / "FAILED").read_text()
    assert "no ack from dem for window 5 (epoch 0, iteration 0) within 60 s" in reason
    assert not (folder.path / "summary.json").exists()
    manifest = json.loads((folder.path / "manifest.json").read_text())
    assert manifest["spinup_transitions"][-1]["to_state"] == "FAILED"


def test_a_layout_without_floes_stops_the_spinup_at_ice_placed(tmp_path):
    bus, dem, hydro, folder, run = _world(tmp_path, metrics=lambda step, node: {})
    dem.metrics = lambda step, node: {"floes_in_reach": 0, "floes_placed": 0}
    machine = run.run()
    assert machine.state.value == "FAILED"
    assert machine.transitions[-1].from_state == "ICE_PLACED"
    assert "no floe is in the channel after the layout" in machine.failure


def test_floes_that_go_missing_show_in_the_series_and_summary(tmp_path):
    drift = Drift()

    def leaky(step, node):
        values = drift.metrics(step, node)
        if values:
            values["floes_in_reach"] -= 1        # a floe the DEM lost track of
        return values
    bus, dem, hydro, folder, run = _world(tmp_path, metrics=leaky)
    dem.ice = drift
    machine = run.run()
    assert machine.state.value == "DONE", machine.failure
    summary = json.loads((folder.path / "summary.json").read_text())
    assert summary["designs"]["baseline"]["floes_unaccounted_worst"] == 1.0
    rows = (folder.path / "spinup" / "dem_metrics.csv").read_text().splitlines()
    assert rows[1].endswith(",0.0") and rows[-1].endswith(",1.0")   # HYDRO_STEADY, then placed


def test_an_implicit_run_records_every_iteration(tmp_path):
    bus, dem, hydro, folder, run = _world(tmp_path, implicit=True)
    machine = run.run()
    assert machine.state.value == "DONE", machine.failure
    summary = json.loads((folder.path / "summary.json").read_text())
    # the fake outputs do not depend on their inputs: a window with a predictor is accepted at
    # iteration 0, the first of each part (nodes extrapolating) at iteration 1
    for design in ("baseline", "two_piers"):
        imp = summary["designs"][design]["implicit"]
        assert imp == {"windows": 4, "iterations": 5, "most_iterations_in_a_window": 2,
                       "largest_accepted_residual": 0.0}
    rows = (folder.path / "two_piers" / "coupling_iterations.csv").read_text().splitlines()
    head = rows[0].split(",")
    assert head[:7] == ["window", "t_s", "iteration", "epoch", "converged", "max_residual",
                        "max_residual_field"]
    # convergence is judged on what the partner reads
    assert set(head[7:]) == {f"ice_statistics.{n}" for n in ("reported_porosity",
                                                             "ice_velocity_ms")} | \
        {f"flow_state.{n}" for n in ("stage_m", "under_ice_velocity_ms", "stage_rate_ms")}
    first, second = (dict(zip(head, r.split(","))) for r in rows[1:3])
    assert (first["iteration"], first["converged"], first["max_residual"]) == ("0", "0", "")
    assert (second["iteration"], second["converged"]) == ("1", "1")
    assert int(second["epoch"]) == int(first["epoch"]) + 1
    # restores: the rollback of the spin-up's first window, then per design the checkpoint and
    # the rollback of its first window
    assert dem.restores == hydro.restores == 1 + 2 * 2


def test_a_bad_interface_stops_before_window_0(tmp_path):
    bus, dem, hydro, folder, run = _world(tmp_path)
    run.reads = {"dem": ["flow_state.stage_m"], "hydraulics": ["flow_state.stage_m"]}
    machine = run.run()
    assert "hydraulics reads 'flow_state.stage_m', but flow_state goes to dem, orchestrator only" \
        in machine.failure
    assert dem.steps == []


def test_the_checkpoint_resumes_designs_on_its_own(tmp_path):
    bus, dem, hydro, folder, run = _world(tmp_path)
    run.run()
    saved = C.read(folder.path / "checkpoint" / "spinup.ckpt")
    from floejam.orchestrator.spinup import SpinUp, SpinupSettings
    m = SpinUp.resume_designs(SpinupSettings.from_scenario(run.scenario),
                              saved.orchestrator_state["spinup"], ["two_piers"])
    assert m.state.value == "RUN" and m.design == "two_piers"
    assert m.directive().window_start_s == pytest.approx(saved.model_time_s)


def test_bins_and_the_leading_edge():
    from floejam.orchestrator import measure as M
    assert M.bin_edges_m([0.0, 100.0, 300.0]) == [(0.0, 50.0), (50.0, 200.0), (200.0, 300.0)]
    assert M.leading_edge_station_m([1.0, 0.0, 0.0], [0.0, 100.0, 300.0]) == 50.0
    assert M.leading_edge_station_m([1.0, 0.5, 2.0], [0.0, 100.0, 300.0]) == 300.0
    assert M.leading_edge_station_m([0.0, 0.0, 0.0], [0.0, 100.0, 300.0]) is None
    with pytest.raises(ValueError, match="strictly increasing"):
        M.bin_edges_m([0.0, 0.0])
    with pytest.raises(ValueError, match="2 covered widths for 3 sections"):
        M.leading_edge_station_m([1.0, 0.0], [0.0, 100.0, 300.0])


def test_reach_of_the_default_scenario():
    from floejam.orchestrator.runner import reach_from_scenario
    reach = reach_from_scenario(S.load(REPO / "scenarios" / "default.toml"))
    assert len(reach.stations_m) == 31 and reach.stations_m[-1] == 300.0
    assert reach.structure_station_m == pytest.approx(170.0 - 1.83 / 2)
    assert reach.design_piers == {"two_piers": 2}
    data = tomllib.loads((REPO / "scenarios" / "default.toml").read_text())
    data["geometry"]["channel"].update(bend_angle_deg=30.0, bend_radius_m=200.0,
                                       bend_station_m=100.0)
    with pytest.raises(ValueError, match="comes from its geometry"):
        reach_from_scenario(S.loads(tomlwrite.dumps(data)))


def test_progress_follows_the_run(tmp_path):
    import io
    from floejam.orchestrator.progress import Progress
    bus, dem, hydro, folder, run = _world(tmp_path)
    out = io.StringIO()
    run.progress = Progress(out, clock=bus.clock, tty=False, log_interval_s=0.0)
    run.run()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("HYDRO_STEADY  window 0  t = 1.0 s")
    assert any(line.startswith("POROSITY_RAMP  window") for line in lines)
    last_run = [line for line in lines if line.startswith("RUN two_piers")][-1]
    assert "0.50x real time" in last_run and "ETA 0s" in last_run   # 1 s per 2 s of DEM work


def test_spinup_only_stops_after_its_checkpoint(tmp_path):
    bus, dem, hydro, folder, run = _world(tmp_path, designs=())
    machine = run.run()
    assert machine.state.value == "DONE", machine.failure
    assert [t.to_state for t in machine.transitions][-2:] == ["CHECKPOINT", "DONE"]
    summary = json.loads((folder.path / "summary.json").read_text())
    assert summary["designs"] == {} and summary["spinup"]["checkpoint"] == \
        "checkpoint/spinup.ckpt"
    assert not (folder.path / "baseline").exists()
    assert {e for e, *_ in dem.steps} == {0}


def _resumed(tmp_path, bus, scen, checkpoint, name="resumed"):
    driver = L.Lockstep(bus, RUN, section_count=len(STATIONS), ack_timeout_s=60.0,
                        control_timeout_s=60.0, clock=bus.clock)
    folder = R.RunFolder.create(tmp_path / name, scen, RUN)
    return folder, CoupledRun(scen, driver, folder, Reach(STATIONS, 450.0, {"two_piers": 2}),
                              READS, wall_clock=bus.clock, resume_from=checkpoint)


def test_designs_resumed_from_a_checkpoint_repeat_the_uninterrupted_run(tmp_path):
    bus, dem, hydro, folder, run = _world(tmp_path)
    assert run.run().state.value == "DONE"
    ckpt = folder.path / "checkpoint" / "spinup.ckpt"
    resumed, again = _resumed(tmp_path, bus, run.scenario, ckpt)
    machine = again.run()
    assert machine.state.value == "DONE", machine.failure
    for part in ("baseline", "two_piers"):
        for name in ("pier_loads.csv", "sections.csv", "dem_metrics.csv"):
            assert (resumed.path / part / name).read_bytes() == \
                (folder.path / part / name).read_bytes(), (part, name)
    assert (resumed.path / "checkpoint" / "spinup.ckpt").read_bytes() == ckpt.read_bytes()
    manifest = json.loads((resumed.path / "manifest.json").read_text())
    assert manifest["resumed_from"]["window"] == C.read(ckpt).window
    # the spin-up's transitions come with the checkpoint, then the designs run again
    assert [t["to_state"] for t in manifest["spinup_transitions"]][:6] == [
        "ICE_PLACED", "VERTICAL", "POROSITY_RAMP", "SETTLED", "RELEASED", "CHECKPOINT"]
    assert not (resumed.path / "spinup").exists()
    rows = (resumed.path / "coupling.csv").read_text().splitlines()[1:]
    assert {r.split(",")[0] for r in rows} == {"baseline", "two_piers"}


def test_a_checkpoint_of_another_scenario_is_refused(tmp_path):
    bus, dem, hydro, folder, run = _world(tmp_path)
    assert run.run().state.value == "DONE"
    data = dict(run.scenario.data)
    data["flow"] = dict(data["flow"], theta=0.7)
    other = S.loads(tomlwrite.dumps(data), "other.toml", REPO / "scenarios")
    resumed, again = _resumed(tmp_path, bus, other, folder.path / "checkpoint" / "spinup.ckpt")
    machine = again.run()
    assert machine.state.value == "FAILED"
    assert "another scenario" in machine.failure
    assert R.status(resumed.path) == "failed"
