"""Scenario files: the key table, validation messages, defaults, the resolved form and the docs."""
import math
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from floejam.orchestrator import cli
from floejam.orchestrator import scenario as S
from floejam.orchestrator.scenario import docs, keys, tomlwrite

REPO = Path(__file__).resolve().parents[2]
DEFAULT = REPO / "scenarios" / "default.toml"


def _raw():
    return tomllib.loads(DEFAULT.read_text())


def _set(data, dotted, value):
    node = data
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", dotted)
    for part in parts[:-1]:
        node = node[int(part[1:-1])] if part.startswith("[") else node.setdefault(part, {})
    last = parts[-1]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value
    return data


_DELETE = object()


def _problems(data, tmp_path=None):
    with pytest.raises(S.ScenarioError) as e:
        S.loads(tomlwrite.dumps(data), "t.toml", tmp_path)
    return [str(p) for p in e.value.problems]


def test_default_scenario_validates_and_names_its_runs():
    scen = S.load(DEFAULT)
    assert scen.design_names() == ["baseline", "two_piers"]
    assert scen["flow.upstream.discharge_m3s"] == 100.0
    assert scen["coupling.scheme"] == "jacobi"
    assert len(scen["designs.two_piers.piers"]) == 2


def test_resolved_scenario_round_trips_and_is_a_fixed_point():
    scen = S.load(DEFAULT)
    text = scen.to_toml()
    assert tomllib.loads(text) == scen.data
    again = S.loads(text, "resolved", DEFAULT.parent)
    assert again.data == scen.data


def test_defaults_are_filled_and_optional_keys_stay_absent():
    scen = S.load(DEFAULT)
    assert scen["flow.theta"] == 0.6
    assert scen["contact.stiffness_modulus_pa"] == 1e7
    assert "max_time_step_s" not in scen["contact"]
    assert "structure_station_m" not in scen["spinup"]
    # keys of the implicit scheme are not carried when it is off
    assert "relaxation" not in scen["coupling"]


def test_integers_widen_to_floats_where_numbers_are_asked():
    data = _set(_raw(), "run.duration_s", 300)
    scen = S.loads(tomlwrite.dumps(data))
    assert isinstance(scen["run.duration_s"], float)


BAD = [
    ("flow.upstream.discharge_m3s", -5.0,
     "flow.upstream.discharge_m3s = -5.0: expected a number > 0 (m3/s)"),
    ("flow.upstream.discharge_m3s", _DELETE,
     "flow.upstream.discharge_m3s: missing; expected a number > 0 (m3/s)"),
    ("flow.upstream.discharge_m3s", "100",
     'flow.upstream.discharge_m3s = "100": expected a number > 0 (m3/s)'),
    ("flow.upstream.discharge_m3s", True,
     "flow.upstream.discharge_m3s = true: expected a number > 0 (m3/s)"),
    ("flow.upstream.discharge_m3s", math.inf,
     "flow.upstream.discharge_m3s = inf: expected a number > 0 (m3/s)"),
    ("coupling.scheme", "gauss-seidel",
     'coupling.scheme = "gauss-seidel": expected one of "jacobi", "gauss_seidel" '
     '(did you mean "gauss_seidel"?)'),
    ("coupling.windw_s", 2.0,
     'coupling.windw_s = 2.0: unknown key in [coupling]; did you mean "window_s"?'),
    ("flow.discharge_m3s", 5.0,
     'flow.discharge_m3s = 5.0: unknown key in [flow]; "discharge_m3s" belongs in '
     "[flow.upstream]"),
    ("coupling.relaxation", 0.3,
     "coupling.relaxation = 0.3: the key applies only when coupling.implicit = true"),
    ("flow.downstream.rating_curve", [[22.0, 10.0], [23.0, 50.0]],
     'flow.downstream.rating_curve = [[22.0, 10.0], [23.0, 50.0]]: the key applies only when '
     'flow.downstream.kind = "rating_curve"'),
    ("ice.concentration", 0.95, "ice.concentration = 0.95: expected a number > 0 and <= 0.9069"),
    ("ice.layers", 1.5, "ice.layers = 1.5: expected an integer >= 1 and <= 5"),
    ("ice.populations", [], "ice.populations: missing; expected at least 1 [[ice.populations]]"),
    ("ice.populations[0].diameter_m", 0.5,
     "ice.populations[0].diameter_m = 0.5: expected at least the thickness (1 m)"),
    ("scenario.name", "two words", "scenario.name = \"two words\": expected a string"),
    ("scenario.name", "trailing\n", "scenario.name = \"trailing\\n\": expected a string"),
    ("zenoh.listen", ["127.0.0.1:7447"],
     "zenoh.listen[0] = \"127.0.0.1:7447\": expected a string (a Zenoh endpoint"),
    ("zenoh.mode", "client", "zenoh.connect = []: expected at least one endpoint"),
    ("run.designs", ["three_piers"],
     'run.designs[0] = "three_piers": expected a design of this file (designs: "two_piers")'),
    ("designs.baseline", {"piers": [{"x_m": 1.0, "y_m": 0.0, "diameter_m": 1.0}]},
     'designs.baseline = {'),
    ("designs.two_piers.piers[1].y_m", -7.5,
     "designs.two_piers.piers[1] = {x_m = 170.0, y_m = -7.5, diameter_m = 1.83}: expected a "
     "pier that does not overlap piers[0]"),
    ("designs.two_piers.piers[0].height_m", 9.0,
     "designs.two_piers.piers[0].height_m = 9.0: unknown key in [designs.two_piers.piers[0]]"),
    ("designs.two_piers.pier", [],
     'designs.two_piers.pier = []: unknown key in [designs.two_piers]; did you mean "piers"?'),
    ("ice.rectangle.center_station_m", 770.0,
     "ice.rectangle.center_station_m = 770.0: expected a rectangle inside the reach [0, 300] m"),
    ("coupling.window_s", 0.3,
     "flow.time_step_s = 1.0: expected a step that divides coupling.window_s = 0.3 s"),
    ("outputs.section_interval_s", 2.5,
     "outputs.section_interval_s = 2.5: expected a whole number of coupling windows"),
    ("spinup.porosity_ramp_s", 0.5,
     "spinup.porosity_ramp_s = 0.5: expected at least one coupling window (1 s)"),
    ("geometry.channel.bend_angle_deg", 90.0,
     "geometry.channel.bend_radius_m = 300.0: expected at least three half-widths of the whole "
     "section, 384 m (section width 256 m)"),
    ("flow.downstream.kind", "normal", 'expected one of "stage", "stage_series", '),
    ("flow.downstream.stage_m", 19.0,
     "flow.downstream.stage_m = 19.0: expected a stage above the downstream bed (20 m) and below "
     "the top of the sections (30 m)"),
    ("designs.two_piers.piers[0].y_m", 60.0,
     "designs.two_piers.piers[0] = {x_m = 170.0, y_m = 60.0}: expected a point inside the "
     "channel: 0 <= x_m <= 300 and |y_m| <= 58 (half the section width)"),
    ("geometry.centerline_file", "c.csv",
     'geometry.centerline_file = "c.csv": the key applies only when geometry.kind = "files"'),
]


@pytest.mark.parametrize("path, value, message", BAD, ids=[b[0] for b in BAD])
def test_bad_scenarios_name_key_value_and_expectation(path, value, message):
    data = _set(_raw(), path, value)
    if path == "geometry.channel.bend_angle_deg":
        data["geometry"]["channel"]["floodplain_width_m"] = 100.0   # 40 + 2*2*4 + 2*100 = 256 m wide
        data["geometry"]["channel"]["bend_station_m"] = 0.0
    problems = _problems(data)
    assert any(message in p for p in problems), problems


def test_bend_radius_rule_uses_the_section_width():
    data = _raw()
    # an 800 m reach, so the bend's arc ends inside it
    data["geometry"]["channel"].update(length_m=800.0, bend_angle_deg=60.0, bend_radius_m=200.0,
                                       bend_station_m=100.0)
    # section width 40 + 2*2*4 + 2*30 = 116 m: three half-widths are 174 m, so 200 m is allowed
    S.loads(tomlwrite.dumps(data))
    data["geometry"]["channel"]["bend_radius_m"] = 170.0
    assert any("at least three half-widths of the whole section, 174 m" in p
               for p in _problems(data))


def test_every_problem_is_reported_at_once():
    data = _raw()
    data["coupling"]["scheme"] = "nope"
    data["run"]["duration_s"] = -1.0
    del data["ice"]["layout"]
    problems = _problems(data)
    assert len(problems) == 3, problems


def test_mixture_needs_one_fill_and_shares_summing_to_one():
    data = _raw()
    data["ice"] = {"layout": "mixture", "concentration": 0.5, "fill_layers": 3,
                   "rectangle": data["ice"]["rectangle"],
                   "populations": [
                       {"name": "d15", "role": "large", "diameter_m": 15.0, "thickness_m": 1.0,
                        "area_share": 0.26},
                       {"name": "d30", "role": "large", "diameter_m": 30.0, "thickness_m": 1.0,
                        "area_share": 0.45},
                       {"name": "d60", "role": "large", "diameter_m": 60.0, "thickness_m": 1.0,
                        "area_share": 0.29},
                       {"name": "fill", "role": "fill", "diameter_m": 3.0, "thickness_m": 1.0}]}
    scen = S.loads(tomlwrite.dumps(data))
    assert scen["ice.fill_packing"] == 0.88
    data["ice"]["populations"][2]["area_share"] = 0.3
    assert any("summing to 1 (they sum to 1.01)" in p for p in _problems(data))
    data["ice"]["populations"][2]["area_share"] = 0.29
    data["ice"]["populations"][3]["area_share"] = 0.1
    assert any("the key applies only when ice.populations[3].role = \"large\"" in p
               for p in _problems(data))
    del data["ice"]["populations"][3]
    assert any('exactly one with role "fill"' in p for p in _problems(data))


def test_series_must_start_at_zero_and_increase():
    data = _raw()
    data["flow"]["upstream"] = {"kind": "discharge_series",
                                "discharge_series": [[0.0, 100.0], [60.0, 150.0], [60.0, 90.0]]}
    assert any("flow.upstream.discharge_series[2] = [60.0, 90.0]: expected times strictly "
               "increasing" in p for p in _problems(data))
    data["flow"]["upstream"]["discharge_series"] = [[0.0, 100.0], [60.0, "x"]]
    assert any("flow.upstream.discharge_series[1] = [60.0, \"x\"]: expected a pair" in p
               for p in _problems(data))


def test_geometry_files_are_looked_up_beside_the_scenario(tmp_path):
    data = _raw()
    data["geometry"] = {"kind": "files", "centerline_file": "centerline.csv",
                        "sections_file": "sections.csv"}
    problems = _problems(data, tmp_path)
    assert any("geometry.sections_file = \"sections.csv\": expected an existing file "
               f"(looked for {tmp_path / 'sections.csv'})" in p for p in problems)
    (tmp_path / "centerline.csv").write_text("x_m,y_m\n0,0\n100,0\n")
    (tmp_path / "sections.csv").write_text("station_m,offset_m,elevation_m,manning_n\n")
    (tmp_path / "s.toml").write_text(tomlwrite.dumps(data))
    loaded = S.load(tmp_path / "s.toml")
    assert loaded["geometry.kind"] == "files"
    # the resolved scenario (what the nodes are configured with and the run folder keeps) names
    # the files that were checked, whatever folder a node runs in
    for name in ("centerline_file", "sections_file"):
        assert loaded[f"geometry.{name}"] == str((tmp_path / f"{name[:-5]}.csv").resolve())
    again = S.loads(loaded.to_toml(), "again", Path("/nonexistent-folder"))
    assert again["geometry.sections_file"] == loaded["geometry.sections_file"]


def test_unreadable_and_malformed_files_are_one_clear_problem(tmp_path):
    with pytest.raises(S.ScenarioError, match="cannot read the file"):
        S.load(tmp_path / "missing.toml")
    (tmp_path / "bad.toml").write_text("[scenario\n")
    with pytest.raises(S.ScenarioError, match="not valid TOML"):
        S.load(tmp_path / "bad.toml")


_UNIT_SUFFIX = {"_m": "m", "_s": "s", "_m3s": "m3/s", "_pa": "Pa", "_kg_m3": "kg/m3",
                "_deg": "deg", "_m_s": "m/s"}


@pytest.mark.parametrize("key", list(keys.KEYS.values()), ids=list(keys.KEYS))
def test_key_table_entries_are_consistent(key):
    assert key.doc.strip().endswith(".")
    name = key.path.rpartition(".")[2]
    suffix = max((s for s in _UNIT_SUFFIX if name.endswith(s)), key=len, default=None)
    if key.kind in (keys.FLOAT, keys.INT) and suffix is not None:
        assert key.unit == _UNIT_SUFFIX[suffix], (name, key.unit)
    if key.kind == keys.CHOICE:
        assert key.choices and (key.default in key.choices or key.default is keys.REQUIRED)
    if key.kind == keys.PAIRS:
        assert len(key.columns) == 2
    if key.default not in (keys.REQUIRED, keys.OPTIONAL):
        value, problems = S.validate.check_value(key, key.path, key.default)
        assert not problems, problems
    if key.when is not None:
        parent = key.path.rpartition(".")[0]
        assert f"{parent}.{key.when[0]}" in keys.KEYS


def test_committed_docs_match_the_key_table():
    committed = (REPO / "docs" / "scenarios.md").read_text()
    assert committed == docs.render(), (
        "docs/scenarios.md is stale: python -m floejam.orchestrator.scenario.docs "
        "--write docs/scenarios.md")
    for path in keys.KEYS:
        assert f"| `{path.rpartition('.')[2]}` |" in committed


def test_docs_check_mode_detects_a_stale_page(tmp_path):
    page = tmp_path / "scenarios.md"
    page.write_text(docs.render().replace("Length of a coupling window.", "Old text."))
    assert docs.main(["--check", str(page)]) == 1
    docs.main(["--write", str(page)])
    assert docs.main(["--check", str(page)]) == 0


def test_validate_command_prints_the_resolved_scenario(capsys):
    assert cli.main(["validate", str(DEFAULT)]) == 0
    out = capsys.readouterr().out
    body = out.split("\n", 1)[1]
    assert tomllib.loads(body) == S.load(DEFAULT).data


def test_validate_command_lists_problems_and_fails(tmp_path, capsys):
    data = _set(_raw(), "coupling.scheme", "explicit")
    bad = tmp_path / "bad.toml"
    bad.write_text(tomlwrite.dumps(data))
    assert cli.main(["validate", str(bad)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}: 1 problem" in err
    assert 'coupling.scheme = "explicit": expected one of "jacobi", "gauss_seidel"' in err


def test_validate_as_installed_command():
    r = subprocess.run([sys.executable, "-m", "floejam.orchestrator", "validate", "-q",
                        str(DEFAULT)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "valid; runs: baseline, two_piers" in r.stderr


_scalars = (st.booleans() | st.integers(-2**63, 2**63 - 1)
            | st.floats(allow_nan=False) | st.text(max_size=12))
_keys = st.text(min_size=1, max_size=8)
_values = st.recursive(
    _scalars | st.lists(_scalars, max_size=3),
    lambda inner: st.dictionaries(_keys, inner, max_size=3)
    | st.lists(st.dictionaries(_keys, inner, min_size=1, max_size=3), min_size=1, max_size=2),
    max_leaves=10)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(_keys, _values, max_size=4))
def test_toml_writer_round_trips(doc):
    assert tomllib.loads(tomlwrite.dumps(doc)) == doc


def test_toml_writer_refuses_what_it_cannot_write():
    import datetime
    with pytest.raises(TypeError, match="cannot write a date"):
        tomlwrite.dumps({"a": datetime.date(2020, 1, 1)})


@pytest.mark.parametrize("path", sorted((REPO / "scenarios").rglob("*.toml")),
                         ids=lambda p: str(p.relative_to(REPO)))
def test_every_shipped_scenario_validates(path):
    S.load(path)


def test_plates_between_points_or_across_the_channel():
    data = _raw()
    data["geometry"]["channel"]["length_m"] = 800.0     # room for the plates at 500 and 600 m
    data["designs"]["boom"] = {"plates": [{"kind": "across", "station_m": 500.0},
                                          {"x1_m": 600.0, "y1_m": -10.0, "x2_m": 600.0,
                                           "y2_m": 10.0}]}
    scen = S.loads(tomlwrite.dumps(data))
    assert scen["designs.boom.plates"][0] == {"kind": "across", "station_m": 500.0}
    assert scen["designs.boom.plates"][1]["kind"] == "points"
    data["designs"]["boom"]["plates"][0].update(offset_left_m=5.0, offset_right_m=-5.0, x1_m=1.0)
    problems = _problems(data)
    assert any('designs.boom.plates[0].x1_m = 1.0: the key applies only when '
               'designs.boom.plates[0].kind = "points"' in p for p in problems), problems
    del data["designs"]["boom"]["plates"][0]["x1_m"]
    assert any("designs.boom.plates[0].offset_right_m = -5.0: expected an offset greater than "
               "offset_left_m = 5 m" in p for p in _problems(data))
