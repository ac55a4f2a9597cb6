"""`floejam run` and `floejam spinup` as real processes over loopback Zenoh: the command starts
the hydraulics node and the DEM node (the test double, and `floejam node dem` when installed)
and drives them through the spin-up and every design.

One uninterrupted run per DEM node serves the lockstep and spin-up checks; the restart check
spins up separately, runs the designs `--from` that checkpoint and compares the result with the
uninterrupted run bit for bit.
"""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

RUN_TIMEOUT_S = 600.0
PARTICLES_S = 5.0


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def full_run(dem_node, run_support, tmp_path_factory):
    work = tmp_path_factory.mktemp(f"run-{dem_node}")
    (work / "scenario.toml").write_text(
        run_support.scenario_text(**{"outputs.particles_interval_s": PARTICLES_S}))
    p = run_support.Process(["run", "scenario.toml", "--out", "full"], work, dem_node)
    try:
        rc = p.wait(RUN_TIMEOUT_S)
    finally:
        p.close()
    assert rc == 0, p.stderr()
    return work, work / "full", p.stdout(), p.stderr()


def test_the_run_completes_and_says_where_the_results_are(full_run):
    work, folder, out, err = full_run
    assert out.startswith("results: full (complete)")
    assert "two_piers:" in out and "peak force" in out
    assert (folder / "summary.json").exists()
    assert not (folder / "RUNNING").exists() and not (folder / "FAILED").exists()
    for part in ("baseline", "two_piers"):
        assert (folder / part / "sections.csv").exists()
        assert (folder / part / "pier_loads.csv").exists()
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["status"] == "complete"
    assert set(manifest["nodes"]) == {"dem", "hydraulics"}
    assert (folder / "logs" / "hydraulics.log").read_text().strip()


def test_the_docker_run_folder_check_accepts_a_real_run(full_run):
    """docker/check_run_folder.py (what `make test-docker` checks the compose run with) knows
    the folder a real run writes: it finds nothing wrong here."""
    work, folder, out, err = full_run
    r = subprocess.run([sys.executable, str(Path(__file__).resolve().parents[1] / "docker"
                                            / "check_run_folder.py"), str(folder)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_summary_says_whether_each_design_jammed(full_run):
    """summary.json has the jam verdict of every design, judged window by window; where the ice
    kept crossing the bridge line it did not jam."""
    work, folder, *_ = full_run
    summary = json.loads((folder / "summary.json").read_text())["designs"]
    for name, d in summary.items():
        jam = d["jam"]
        assert jam["jammed"] in (True, False), name
        assert jam["criterion"]["stopped_s"] == 60.0
        if jam["jammed"]:
            assert jam["formed_t_s"] is not None
        else:
            assert jam["formed_t_s"] is None


def test_the_full_rate_pier_series_is_in_each_design_folder(full_run, dem_node):
    """DESIGN/pier_series.csv: per sample and pier the force vector, magnitude, direction and
    overturning moment, at outputs.pier_series_interval_s (the default, 0.01 s) with the real
    DEM (the test DEM sends one sample per window); consistent with the per-window loads."""
    import math

    work, folder, *_ = full_run
    interval_s = 0.01
    summary = json.loads((folder / "summary.json").read_text())["designs"]
    assert _rows(folder / "baseline" / "pier_series.csv") == []       # no piers, no rows
    assert summary["baseline"]["pier_series"]["rows"] == 0
    rows = _rows(folder / "two_piers" / "pier_series.csv")
    loads = _rows(folder / "two_piers" / "pier_loads.csv")
    assert summary["two_piers"]["pier_series"] == {
        "interval_s": interval_s, "rows": len(rows),
        "peak_force_N": max(float(r["force_N"]) for r in rows),
        "peak_overturning_moment_Nm": max(float(r["overturning_moment_Nm"]) for r in rows)}
    windows = sorted({int(r["window"]) for r in loads})
    assert sorted({int(r["window"]) for r in rows}) == windows
    window_end = {int(r["window"]): float(r["t_s"]) for r in loads}
    peak = {(int(r["window"]), int(r["pier"])): float(r["max_force_N"]) for r in loads}
    moment = {(int(r["window"]), int(r["pier"])): float(r["max_overturning_moment_Nm"])
              for r in loads}
    for r in rows:
        w, pier = int(r["window"]), int(r["pier"])
        fx, fy, fz = (float(r[f"force_{c}_N"]) for c in "xyz")
        mx, my = float(r["moment_x_Nm"]), float(r["moment_y_Nm"])
        assert window_end[w] - 1.0 - 1e-9 < float(r["t_s"]) <= window_end[w] + 1e-9
        assert float(r["force_N"]) == pytest.approx(math.sqrt(fx * fx + fy * fy + fz * fz),
                                                    rel=1e-15, abs=0)
        assert float(r["force_horizontal_N"]) == pytest.approx(math.hypot(fx, fy), rel=1e-15)
        assert float(r["overturning_moment_Nm"]) == pytest.approx(math.hypot(mx, my), rel=1e-15)
        if fx or fy:
            assert float(r["force_direction_deg"]) == pytest.approx(
                math.degrees(math.atan2(fy, fx)), rel=1e-15)
        # the samples are some of the window's steps: none exceeds the window's peak
        assert float(r["force_N"]) <= peak[(w, pier)] * (1 + 1e-12)
        if dem_node == "real":
            assert float(r["overturning_moment_Nm"]) <= moment[(w, pier)] * (1 + 1e-12)
    times = sorted({float(r["t_s"]) for r in rows})
    if dem_node == "real":
        # one sample per interval: the step ending nearest each multiple of 0.01 s, so
        # neighbours are one interval apart to within a DEM step (under 1 ms here)
        assert len(times) == pytest.approx(len(windows) / interval_s, abs=2)
        gaps = [b - a for a, b in zip(times, times[1:])]
        assert interval_s - 1e-3 < min(gaps) and max(gaps) < interval_s + 1e-3
        assert all(sum(1 for r in rows if float(r["t_s"]) == t) == 2 for t in times[:50])
        # no load in the per-window peaks, none in the series
        if summary["two_piers"]["peak_force_N"] == 0.0:
            assert summary["two_piers"]["pier_series"]["peak_force_N"] == 0.0
    else:
        assert times == sorted(window_end.values())


def test_particle_frames_hold_every_floe_in_the_reach_and_agree_with_the_pier_loads(
        full_run, dem_node):
    """PART/particles.pvd and its frames at every outputs.particles_interval_s of the spin-up
    (once the floes are placed) and of each design: as many floes as the DEM's metrics count in
    the reach at that window; a floe marked on a pier only in a window whose pier loads are not
    zero; the report's ice-at-the-piers figures computed from them."""
    from floejam.orchestrator import ice_at_piers, particles

    work, folder, *_ = full_run
    if dem_node == "fake":
        # the test DEM has no floes: every floe_states message is empty and no frame is written
        for part in ("spinup", "baseline", "two_piers"):
            assert (folder / part / "dem_metrics.csv").is_file()
            assert not (folder / part / "particles.pvd").exists()
            assert not (folder / part / "particles").exists()
        return
    piers = tomllib.loads((folder / "scenario.toml").read_text())["designs"]["two_piers"]["piers"]
    for part in ("spinup", "baseline", "two_piers"):
        frames = particles.read_pvd(folder / part / "particles.pvd")
        metrics = {float(r["t_s"]): r for r in _rows(folder / part / "dem_metrics.csv")}
        placed = [t for t, r in metrics.items() if float(r["floes_placed"]) > 0]
        due = [t for t in placed if abs(t / PARTICLES_S - round(t / PARTICLES_S)) < 1e-9]
        assert [t for t, _ in frames] == sorted(due) and frames, part
        loads = {(float(r["t_s"]), int(r["pier"])): float(r["max_force_N"])
                 for r in _rows(folder / part / "pier_loads.csv")} if part == "two_piers" else {}
        for t_s, path in frames:
            f = particles.read_vtp(path)
            assert len(f["floe_id"]) == int(float(metrics[t_s]["floes_in_reach"])), (part, t_s)
            assert np.all(np.diff(f["floe_id"]) > 0)
            for k in f["pier_contact"][f["pier_contact"] > 0]:
                assert part == "two_piers" and loads[(t_s, int(k) - 1)] > 0
    at = ice_at_piers.design_at_piers(folder / "two_piers", piers)
    assert at["frames"] == len(particles.read_pvd(folder / "two_piers" / "particles.pvd"))
    assert at["near_solid_max_m"] >= 0.0
    if at["pier_frames_with_ice"]:
        assert 0.0 <= at["near_solid_m"] <= at["near_solid_max_m"] and at["far_solid_m"] > 0.0
    else:
        assert np.isnan(at["near_solid_m"]) and np.isnan(at["far_solid_m"])


def test_lockstep_no_window_skipped_or_repeated_and_both_acks_at_the_same_tag(full_run):
    work, folder, out, err = full_run
    rows = _rows(folder / "coupling.csv")
    parts: dict[str, list[dict[str, str]]] = {}
    for r in rows:
        parts.setdefault(r["part"], []).append(r)
    assert list(parts) == ["spinup", "baseline", "two_piers"]
    spin = [int(r["window"]) for r in parts["spinup"]]
    assert spin == list(range(len(spin)))                 # 0, 1, 2, ... none skipped or repeated
    checkpoint_window = spin[-1]
    duration = 60
    epochs = []
    for name in ("baseline", "two_piers"):
        windows = [int(r["window"]) for r in parts[name]]
        assert windows == list(range(checkpoint_window + 1, checkpoint_window + 1 + duration))
        epochs.append({int(r["epoch"]) for r in parts[name]})
    assert {int(r["epoch"]) for r in parts["spinup"]} == {0}
    assert [len(e) for e in epochs] == [1, 1] and 0 < min(epochs[0]) < min(epochs[1])
    for r in rows:
        tag = (r["epoch"], r["window"], r["iteration"])
        assert (r["dem_ack_epoch"], r["dem_ack_window"], r["dem_ack_iteration"]) == tag
        assert (r["hydraulics_ack_epoch"], r["hydraulics_ack_window"],
                r["hydraulics_ack_iteration"]) == tag
        assert float(r["t_end_s"]) - float(r["t_start_s"]) == 1.0
        assert int(r["stale_dropped"]) == 0
    # the model times follow the windows: t_k = k window lengths, each design from the checkpoint
    assert all(float(r["t_start_s"]) == float(r["window"]) for r in rows)
    # the per-section series hold the windows due at the output interval, in order
    sec = _rows(folder / "two_piers" / "sections.csv")
    due = sorted({int(r["window"]) for r in sec})
    assert due == [w for w in range(checkpoint_window + 1, checkpoint_window + 1 + duration)
                   if (w + 1) % 5 == 0]


def test_spinup_states_in_order_with_their_criteria_met_in_the_manifest(full_run):
    work, folder, out, err = full_run
    manifest = json.loads((folder / "manifest.json").read_text())
    sp = tomllib.loads((folder / "scenario.toml").read_text())["spinup"]
    trs = manifest["spinup_transitions"]
    assert [(t["from_state"], t["to_state"], t["design"]) for t in trs] == [
        ("HYDRO_STEADY", "ICE_PLACED", None), ("ICE_PLACED", "VERTICAL", None),
        ("VERTICAL", "POROSITY_RAMP", None), ("POROSITY_RAMP", "SETTLED", None),
        ("SETTLED", "RELEASED", None), ("RELEASED", "CHECKPOINT", None),
        ("CHECKPOINT", "RUN", "baseline"), ("RUN", "RUN", "two_piers"), ("RUN", "DONE", None)]
    by = {t["from_state"]: t["measured"] for t in trs[:6]}
    assert by["HYDRO_STEADY"]["max_abs_stage_rate_m_s"] < sp["hydro_steady_max_dstage_dt_m_s"]
    assert by["ICE_PLACED"]["floe_count"] >= 1
    assert by["ICE_PLACED"]["max_vertical_floe_speed_m_s"] < sp["ice_placed_max_vertical_speed_m_s"]
    assert by["VERTICAL"]["time_in_state_s"] >= sp["vertical_min_time_s"]
    assert by["VERTICAL"]["max_vertical_floe_speed_m_s"] < sp["vertical_max_vertical_speed_m_s"]
    assert by["POROSITY_RAMP"]["time_in_state_s"] >= sp["porosity_ramp_s"]
    assert by["SETTLED"]["max_abs_stage_rate_m_s"] < sp["settled_max_dstage_dt_m_s"]
    assert by["SETTLED"]["max_vertical_floe_speed_m_s"] < sp["settled_max_vertical_speed_m_s"]
    assert by["RELEASED"]["leading_edge_distance_m"] <= sp["release_distance_m"]
    times = [t["t_s"] for t in trs[:6]]
    assert times == sorted(times)
    # the checkpoint is at the end of the last spin-up window coupling.csv logged
    spin = [r for r in _rows(folder / "coupling.csv") if r["part"] == "spinup"]
    assert trs[5]["window"] == int(spin[-1]["window"])
    assert trs[5]["t_s"] == float(spin[-1]["t_end_s"])
    # the ramp reached the measured porosity: the DEM reported less than 1 where there is ice
    assert "porosity" in (folder / "spinup" / "sections.csv").read_text().splitlines()[0]


def test_restart_from_the_spinup_checkpoint_is_bitwise_identical(full_run, dem_node,
                                                                 run_support):
    work, full, *_ = full_run
    spin = run_support.Process(["spinup", "scenario.toml", "--out", "spun"], work, dem_node,
                               name="spinup")
    try:
        assert spin.wait(RUN_TIMEOUT_S) == 0, spin.stderr()
    finally:
        spin.close()
    spun = work / "spun"
    summary = json.loads((spun / "summary.json").read_text())
    assert summary["designs"] == {}
    # the spin-up stopped after window k: no design was run
    assert not (spun / "baseline").exists() and (spun / "checkpoint" / "spinup.ckpt").exists()

    again = run_support.Process(["run", "scenario.toml", "--from", "spun/checkpoint/spinup.ckpt",
                                 "--out", "again"], work, dem_node, name="again")
    try:
        assert again.wait(RUN_TIMEOUT_S) == 0, again.stderr()
    finally:
        again.close()
    restarted = work / "again"
    assert (spun / "spinup" / "sections.csv").read_bytes() == \
        (full / "spinup" / "sections.csv").read_bytes()
    for part in ("baseline", "two_piers"):
        for name in ("sections.csv", "pier_loads.csv", "pier_series.csv", "dem_metrics.csv"):
            assert (restarted / part / name).read_bytes() == (full / part / name).read_bytes(), \
                f"{part}/{name} differs"
        frames = sorted(p.name for p in (full / part).glob("particles/*.vtp"))
        assert frames == sorted(p.name for p in (restarted / part).glob("particles/*.vtp"))
        assert (dem_node == "real") == bool(frames)      # the test DEM has no floes to show
        for name in frames:
            assert (restarted / part / "particles" / name).read_bytes() == \
                (full / part / "particles" / name).read_bytes(), f"{part}/{name} differs"
    a = json.loads((full / "summary.json").read_text())["designs"]
    b = json.loads((restarted / "summary.json").read_text())["designs"]
    for d in (a, b):
        for v in d.values():
            v.pop("wall_s")
    assert a == b
    if dem_node == "fake":
        # not a comparison of zeros: the ice reaches the piers in these 60 s
        assert a["two_piers"]["peak_force_N"] > 0 and a["two_piers"]["ice_passed_floes"] > 0
    manifest = json.loads((restarted / "manifest.json").read_text())
    assert manifest["resumed_from"]["checkpoint"] == "spun/checkpoint/spinup.ckpt"
    assert (restarted / "checkpoint" / "spinup.ckpt").read_bytes() == \
        (spun / "checkpoint" / "spinup.ckpt").read_bytes()


def test_connect_drives_nodes_started_elsewhere(dem_node, run_support, tmp_path):
    """The nodes are started by hand (the hydraulics listening on a known port, the DEM
    connecting to it); `floejam run --connect` meets them there, runs, and shuts them down."""
    from floejam.protocol.session import free_loopback_port, loopback_endpoint

    endpoint = loopback_endpoint(free_loopback_port())
    run_id = "connect-test"
    (tmp_path / "scenario.toml").write_text(run_support.scenario_text(**{"run.duration_s": 5.0}))
    env = dict(os.environ)
    env.pop("ZENOH_CONFIG", None)
    env.pop("FLOEJAM_TEST_DEM_NODE_CMD", None)
    dem_cmd = ([sys.executable, "-m", "floejam.orchestrator.testing", "dem"] if dem_node == "fake"
               else [sys.executable, "-m", "floejam.orchestrator", "node", "dem"])
    logs = [(tmp_path / f"{n}.log").open("w") for n in ("hydraulics", "dem")]
    nodes = [subprocess.Popen([sys.executable, "-m", "floejam.orchestrator", "node", "hydraulics",
                               "--run-id", run_id, "--listen", endpoint], env=env,
                              stdout=logs[0], stderr=subprocess.STDOUT),
             subprocess.Popen(dem_cmd + ["--run-id", run_id, "--connect", endpoint], env=env,
                              stdout=logs[1], stderr=subprocess.STDOUT)]
    p = run_support.Process(["run", "scenario.toml", "--out", "out", "--connect", endpoint,
                             "--run-id", run_id], tmp_path, dem_node)
    try:
        rc = p.wait(RUN_TIMEOUT_S)
        assert rc == 0, p.stderr()
        # after the shutdown queries the nodes end by themselves, with status 0
        assert [n.wait(timeout=30) for n in nodes] == [0, 0]
    finally:
        p.close()
        for n in nodes:
            if n.poll() is None:
                n.kill()
                n.wait(timeout=20)
        for f in logs:
            f.close()
    assert "driving nodes elsewhere" in p.stderr()
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["status"] == "complete" and "nodes" not in manifest
    assert not (tmp_path / "out" / "logs").exists()


def test_a_run_interrupted_in_a_design_restarts_from_its_checkpoint_bit_for_bit(
        full_run, dem_node, run_support, monkeypatch):
    """Ctrl-C during the baseline, after the checkpoint: the folder is FAILED, its checkpoint is
    whole, and `--from` it gives the designs of the uninterrupted run, byte for byte. (The test
    DEM spends 20 ms a window here so the interrupt lands inside the design; its results do not
    depend on that.)"""
    work, full, *_ = full_run
    dem = dem_node
    if dem_node == "fake":
        monkeypatch.setenv("FLOEJAM_TEST_DEM_NODE_CMD",
                           f"{sys.executable} -m floejam.orchestrator.testing dem --compute-s 0.02")
        dem = "env"
    stopped = work / "stopped"
    p = run_support.Process(["run", "scenario.toml", "--out", "stopped"], work, dem,
                            name="stopped")
    try:
        def in_baseline():
            try:
                text = (stopped / ".coupling.csv.partial").read_text()
            except OSError:
                return False
            return text.count("\nbaseline,") >= 5 or p.proc.poll() is not None
        run_support.wait_until(in_baseline, RUN_TIMEOUT_S, "the run did not reach the baseline")
        assert p.proc.poll() is None, p.stderr()
        p.proc.send_signal(signal.SIGINT)
        assert p.wait(60) == 130, p.stderr()
    finally:
        p.close()
    assert (stopped / "FAILED").read_text().strip() == "interrupted (Ctrl-C)"
    assert not (stopped / "baseline" / "sections.csv").exists()
    again = run_support.Process(["run", "scenario.toml", "--from",
                                 "stopped/checkpoint/spinup.ckpt", "--out", "resumed"], work,
                                dem_node, name="resumed")
    try:
        assert again.wait(RUN_TIMEOUT_S) == 0, again.stderr()
    finally:
        again.close()
    for part in ("baseline", "two_piers"):
        for name in ("sections.csv", "pier_loads.csv", "pier_series.csv", "dem_metrics.csv"):
            assert (work / "resumed" / part / name).read_bytes() == \
                (full / part / name).read_bytes(), f"{part}/{name} differs"
