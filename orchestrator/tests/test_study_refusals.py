"""``floejam study`` before anything runs: the reach of a channel from files, the scenarios it
runs, and what it refuses (exit status 2, nothing written)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from floejam.orchestrator import cli, study
from floejam.orchestrator import scenario as S
from floejam.orchestrator.runner import reach_from_scenario

BUCKLAND = Path(__file__).resolve().parents[2] / "scenarios" / "buckland"


def test_the_reach_of_the_buckland_files_is_the_sections_file_stations():
    scen = S.load(BUCKLAND / "reduced" / "mixture.toml")
    reach = reach_from_scenario(scen)
    # make_reach.py: 301 sections every 10 m over 3,000 m
    assert len(reach.stations_m) == 301
    assert reach.stations_m[0] == 0.0 and reach.stations_m[-1] == 3000.0
    assert reach.structure_station_m == 1420.0
    assert reach.design_piers == {"bridge_1": 12, "bridge_2": 1, "bridge_3": 2, "bridge_4": 2}


def test_study_scenarios_get_the_seed_absolute_geometry_and_overrides(monkeypatch):
    monkeypatch.setenv(study.TEST_OVERRIDES_ENV, json.dumps(
        {"run.duration_s": 4.0, "mixture": {"ice.fill_layers": 1}}))
    files = study.scenario_files(BUCKLAND, reduced=True)
    assert sorted(files) == sorted(study.CONDITIONS)
    parts = study.plan_parts(files, 2, study.test_overrides())
    assert [(k, c) for _, k, c, _, _ in parts] == [(k, c) for k in (1, 2) for c in files]
    assert [str(f) for f, *_ in parts] == [f"seed_{k}/{c}" for k in (1, 2) for c in files]
    for _, k, c, scen, variant in parts:
        assert variant == {}
        assert scen["scenario.seed"] == k
        assert scen["run.duration_s"] == 4.0
        assert Path(scen["geometry.sections_file"]).is_absolute()
        assert Path(scen["geometry.sections_file"]).is_file()
        if c == "mixture":
            assert scen["ice.fill_layers"] == 1
        assert scen.design_names() == ["baseline", "bridge_1", "bridge_2", "bridge_3",
                                       "bridge_4"]


def test_refusals(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(study.TEST_OVERRIDES_ENV, raising=False)
    rc = cli.main(["study", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o1")])
    assert rc == 2 and "not a folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    rc = cli.main(["study", str(tmp_path / "empty"), "--out", str(tmp_path / "o2")])
    assert rc == 2 and "holds none of" in capsys.readouterr().err
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "x").write_text("")
    rc = cli.main(["study", str(BUCKLAND), "--reduced", "--out", str(busy)])
    assert rc == 2 and "holds no study.json" in capsys.readouterr().err
    other = tmp_path / "other"
    other.mkdir()
    (other / "study.json").write_text(json.dumps({"directory": "x", "reduced": False,
                                                  "seeds": 3, "overrides": {}}))
    rc = cli.main(["study", str(BUCKLAND), "--reduced", "--out", str(other)])
    assert rc == 2 and "holds another study" in capsys.readouterr().err
    monkeypatch.setenv(study.TEST_OVERRIDES_ENV, json.dumps({"nosuch.key": 1}))
    rc = cli.main(["study", str(BUCKLAND), "--reduced", "--out", str(tmp_path / "o3")])
    assert rc == 2 and "nosuch.key" in capsys.readouterr().err
    monkeypatch.delenv(study.TEST_OVERRIDES_ENV)
    rc = cli.main(["study", str(BUCKLAND), "--reduced", "--designs", "bridge_9", "--out",
                   str(tmp_path / "o4")])
    assert rc == 2 and "--designs bridge_9: the study has baseline, bridge_1" in \
        capsys.readouterr().err
    rc = cli.main(["study", str(BUCKLAND), "--reduced", "--conditions", "ice_dam", "--out",
                   str(tmp_path / "o5")])
    assert rc == 2 and "--conditions ice_dam: the study has single_layer" in \
        capsys.readouterr().err
    for name in ("o1", "o2", "o3", "o4", "o5"):
        assert not (tmp_path / name).exists()


def test_sensitivity_plans_seed_1_of_each_condition_under_each_variant():
    """The variants' keys, computed from each condition's resolved scenario; the rest of the
    scenario as the study's own."""
    files = study.scenario_files(BUCKLAND, reduced=True)
    files = {"single_layer": files["single_layer"], "mixture": files["mixture"]}
    parts = study.plan_parts(files, 2, {}, sensitivity=True)
    base = {c: s for f, k, c, s, _ in parts if k == 1 and f.parts[0] == "seed_1"}
    variants = [(f, c, s, v) for f, k, c, s, v in parts if f.parts[0] == "sensitivity"]
    assert len(parts) == 2 * 2 + len(study.SENSITIVITY) * 2
    assert {(f.parts[1], c) for f, c, _, _ in variants} == {
        (n, c) for n in study.SENSITIVITY for c in files}
    for f, c, scen, v in variants:
        assert scen["scenario.seed"] == 1 and len(v) == 1
        (key, value), = v.items()
        assert scen[key] == value != base[c][key]
    kn = {f.parts[1]: s["contact.stiffness_modulus_pa"] for f, c, s, _ in variants
          if c == "mixture" and f.parts[1].startswith("kn_")}
    assert kn == {"kn_x4": 4e7, "kn_div4": 2.5e6}
