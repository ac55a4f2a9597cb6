"""Smoke run of `floejam study scenarios/buckland --reduced --seeds 1` with the real nodes.

The whole reduced study takes hours (docs/buckland.md has the measured times), so this run is
shortened through $FLOEJAM_TEST_STUDY_OVERRIDES, the study's test-only override (documented in
floejam.orchestrator.study): an ice rectangle of 30 m (60 m and one fill layer for the mixture,
whose 15 and 30 m floes need the room) with the same leading edge, the abrupt spin-up with the
layout accepted at once (the dropped layers are not left to settle), the checkpoint written as
soon as the ice is released, and designs of 3 s. The ice is then still 220 m above the bridge,
so the loads are zero: the numbers are checked for completeness and sanity, not for physics.
The reach, the piers, the floe sizes and the contact and fluid physics are the study's. What it checks is that every
part runs and is recorded, the report is complete and its numbers are sane, and that the study
resumes: finished parts are skipped and an unfinished one is run again, to the same numbers.
"""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from floejam.orchestrator import particles

pytest.importorskip("floejam.dem._core")
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
CONDITIONS = ("single_layer", "double_layer", "mixture")
DESIGNS = {"baseline": 0, "bridge_1": 12, "bridge_2": 1, "bridge_3": 2, "bridge_4": 2}
OVERRIDES = {"run.duration_s": 3.0, "spinup.procedure": "abrupt",
             "spinup.ice_placed_max_vertical_speed_m_s": 10.0,
             "spinup.release_distance_m": 1000.0, "outputs.section_interval_s": 1.0,
             "outputs.particles_interval_s": 1.0,
             "ice.rectangle.length_m": 30.0, "ice.rectangle.center_station_m": 1185.0,
             "mixture": {"ice.rectangle.length_m": 60.0, "ice.rectangle.center_station_m": 1170.0,
                         "ice.fill_layers": 1}}
TIMEOUT_S = 1500


def _study(out: Path, *extra: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("ZENOH_CONFIG", None)
    env.pop("FLOEJAM_TEST_DEM_NODE_CMD", None)
    env["FLOEJAM_TEST_STUDY_OVERRIDES"] = json.dumps(OVERRIDES)
    return subprocess.run([sys.executable, "-m", "floejam.orchestrator", "study",
                           str(ROOT / "scenarios" / "buckland"), "--reduced", "--seeds", "1",
                           "--out", str(out), *extra], env=env, capture_output=True, text=True,
                          timeout=TIMEOUT_S)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "out"
    done = _study(out)
    assert done.returncode == 0, done.stderr[-4000:]
    return out, done


def test_every_part_finished_and_is_recorded(smoke):
    out, done = smoke
    info = json.loads((out / "study.json").read_text())
    assert info["seeds"] == 1 and info["reduced"] and info["overrides"] == OVERRIDES
    for cond in CONDITIONS:
        where = out / "seed_1" / cond
        assert (where / "spinup" / "checkpoint" / "spinup.ckpt").is_file()
        for part in ["spinup", *DESIGNS]:
            assert (where / part / "summary.json").is_file(), part
            assert not (where / part / "RUNNING").exists() and not (where / part / "FAILED").exists()
        for design in DESIGNS:
            s = json.loads((where / design / "summary.json").read_text())["designs"][design]
            assert s["simulated_s"] == 3.0 and s["windows"] == 3
            assert s["floes_unaccounted_worst"] == 0
            assert len(s["piers"]) == DESIGNS[design]
    assert "changes every scenario" in done.stderr
    # a particle frame per window of each design, every floe in the reach at that window
    for cond in CONDITIONS:
        for design in DESIGNS:
            where = out / "seed_1" / cond / design / design      # the run folder's part
            frames = particles.read_pvd(where / "particles.pvd")
            in_reach = {float(r["t_s"]): int(float(r["floes_in_reach"]))
                        for r in csv.DictReader(
                            (where / "dem_metrics.csv").read_text().splitlines())}
            assert [t for t, _ in frames] == sorted(in_reach)[-3:], (cond, design)
            for t_s, path in frames:
                f = particles.read_vtp(path)
                assert len(f["floe_id"]) == in_reach[t_s] > 0
                assert np.all(f["volume_m3"] > 0) and np.all(f["pier_contact"] == 0)
    # the floes of each checkpoint as ParaView points, as many as the spin-up left in the reach
    for cond in CONDITIONS:
        spun = json.loads((out / "seed_1" / cond / "spinup" / "summary.json").read_text())
        vtp = (out / "paraview" / f"seed_1_{cond}.vtp").read_text()
        assert f'NumberOfPoints="{spun["spinup"]["floes_in_reach_at_end"]}"' in vtp
        assert 'Name="axis"' in vtp and 'Name="radius_m"' in vtp
        assert f"seed_1_{cond}.vtp" in (out / "paraview" / f"seed_1_{cond}.pvd").read_text()


def test_the_report_is_complete_and_sane(smoke):
    out, _ = smoke
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    assert "SHORTENED STUDY" in md and "Finished design runs: 15 of 15." in md
    rows = json.loads((out / "report.json").read_text())
    assert sorted((r["condition"], r["design"]) for r in rows) == sorted(
        (c, d) for c in CONDITIONS for d in DESIGNS)
    for r in rows:
        assert r["piers"] == DESIGNS[r["design"]]
        for k in ("peak_force_raw_N", "peak_window_mean_force_N", "mean_force_N",
                  "peak_moment_Nm", "peak_window_impulse_Ns", "ice_passed_m3"):
            assert r[k] >= 0.0, (r, k)
        # a window's maximum is at least its mean, and the peak of either at least the mean
        assert r["peak_force_raw_N"] >= r["peak_window_mean_force_N"] >= 0.0
        assert r["peak_force_raw_N"] >= r["mean_force_N"]
        if r["piers"] == 0:
            assert r["peak_force_raw_N"] == 0.0
        assert r["jammed"] in (True, False)
        assert f"| 1 | {r['condition']} | {r['design']} | {r['piers']} |" in md
    # every figure named in the report exists and is embedded in the HTML
    figures = [line.split("](")[1].rstrip(")") for line in md.splitlines()
               if line.startswith("![")]
    # per condition its layout, the stage profiles and one per design, and the reach once
    assert len(figures) == 3 * (2 + len(DESIGNS)) + 1
    assert {f"report_figures/layout_{c}.png" for c in CONDITIONS} | {"report_figures/reach.png"} \
        <= set(figures)
    for f in figures:
        assert (out / f).stat().st_size > 1000
    assert html.count("data:image/png;base64,") == len(figures)
    assert "AASHTO LRFD 3.9.2.2" in md and "never crush" in md
    # the ice at the piers from the frames: the ice is 220 m above the bridge, so nothing is
    # before the piers, nothing lodged, and no floe in the far-field band either
    assert "Ice at the piers: thickening and the load sources of lodged floes" in md
    for r in rows:
        at = r["at_piers"]
        if r["piers"] == 0:
            assert at is None
            continue
        assert at["frames"] == 3 and at["pier_frames_with_ice"] == 0 and at["lodged_floes"] == 0
        assert at["near_solid_m"] is None and at["near_solid_max_m"] == 0.0
        assert f"| 1 | {r['condition']} | {r['design']} | 3 | 0 | - | 0 |" in md


def test_a_second_run_skips_finished_parts_and_reruns_an_unfinished_one(smoke):
    out, _ = smoke
    victim = out / "seed_1" / "single_layer" / "bridge_3"
    before = json.loads((victim / "summary.json").read_text())["designs"]["bridge_3"]
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("seed_1/*/*/summary.json")}
    (victim / "summary.json").unlink()          # as if the design had been killed at its end
    again = _study(out)
    assert again.returncode == 0, again.stderr[-4000:]
    assert again.stderr.count("finished before, skipped") == 3 * (1 + len(DESIGNS)) - 1
    assert (out / "seed_1" / "single_layer" / "bridge_3.unfinished-1" / "scenario.toml").is_file()
    after = json.loads((victim / "summary.json").read_text())["designs"]["bridge_3"]
    # a design from the same checkpoint gives the same loads (the restart is deterministic)
    for k in ("peak_force_N", "mean_force_N", "peak_overturning_moment_Nm", "ice_passed_floes"):
        assert after[k] == before[k], k
    for p, t in stamps.items():
        if p.parent != victim:
            assert p.stat().st_mtime_ns == t, p


# ----------------------------------------------------------------------------- sensitivity
VARIANT_KEYS = {"kn_x4": ("contact", "stiffness_modulus_pa", 4e7),
                "kn_div4": ("contact", "stiffness_modulus_pa", 2.5e6),
                "drag_convention": ("fluid", "drag_convention", "seed_eq5"),
                # 2 g n_i^2 / (h / 2)^(1/3) with n_i = 0.02 and the open-water depth over the
                # thalweg at the upstream bridge line, 8.107 m (docs/buckland.md)
                "drag_tangential_roughness": ("fluid", "drag_tangential",
                                              2 * 9.81 * 0.02**2 / (8.107 / 2) ** (1 / 3)),
                "momentum_exchange": ("flow", "momentum_exchange", "dem_drag")}


@pytest.fixture(scope="module")
def sensitivity(tmp_path_factory):
    out = tmp_path_factory.mktemp("sensitivity") / "out"
    done = _study(out, "--sensitivity", "--conditions", "single_layer", "--designs", "bridge_3")
    assert done.returncode == 0, done.stderr[-4000:]
    return out, done


def test_sensitivity_runs_each_variant_of_seed_1_and_compares_it(sensitivity):
    out, done = sensitivity
    info = json.loads((out / "study.json").read_text())
    assert info["conditions_run"] == ["single_layer"] and info["designs_run"] == ["bridge_3"]
    assert sorted(info["sensitivity"]) == sorted(VARIANT_KEYS)
    assert not (out / "seed_1" / "mixture").exists()
    assert sorted(p.name for p in (out / "seed_1" / "single_layer").iterdir() if p.is_dir()) \
        == ["bridge_3", "spinup"]
    base = tomllib.loads((out / "seed_1" / "single_layer" / "scenario.toml").read_text())
    for name, (table, key, value) in VARIANT_KEYS.items():
        where = out / "sensitivity" / name / "single_layer"
        for part in ("spinup", "bridge_3"):
            assert (where / part / "summary.json").is_file(), (name, part)
        scen = tomllib.loads((where / "scenario.toml").read_text())
        if isinstance(value, str):
            assert scen[table][key] == value, name
        else:
            assert scen[table][key] == pytest.approx(value, rel=1e-3), name
        assert scen[table][key] != base[table][key]
        # nothing else changed
        scen[table][key] = base[table][key]
        assert scen == base, name
    md = (out / "report.md").read_text()
    assert "## Sensitivity (seed 1)" in md
    for name in VARIANT_KEYS:
        assert f"| {name} | single_layer | bridge_3 |" in md
    assert "Finished design runs: 1 of 1." in md

