"""pytest runs the same coupled cases as `floejam verify coupled` (issue 9), with the real nodes
over loopback Zenoh; each takes one to a few minutes, so they are marked slow.

The quick tests check the suite's registry and that every shipped scenario file is valid."""
from __future__ import annotations

import json

import pytest

from floejam.orchestrator.cli import installed_nodes
from floejam.orchestrator.coupled import SUITE, harness
from floejam.orchestrator.coupled.cases import CASES
from floejam.orchestrator.scenario import loads as load_scenario
from floejam.orchestrator.scenario import tomlwrite
from floejam.orchestrator.verify import REQUIRED_KEYS, discover_suites

HAVE_NODES = {"dem", "hydraulics"} <= set(installed_nodes())


def test_the_suite_lists_the_cases_of_issue_9_first():
    assert list(SUITE)[:len(CASES)] == list(CASES)
    assert set(CASES) == {"coupled.spinup_quiet", "coupled.terminal_drift",
                          "coupled.conservation", "coupled.window_convergence"}


def test_the_suite_is_registered_as_coupled():
    suites = discover_suites()
    assert "coupled" in suites
    assert list(suites["coupled"].cases) == list(SUITE)


@pytest.mark.parametrize("name", harness.scenario_names())
def test_every_shipped_scenario_is_valid(name):
    load_scenario(tomlwrite.dumps(harness.scenario_data(name)), f"{name}.toml")


def test_an_unknown_scenario_names_the_shipped_ones():
    with pytest.raises(harness.HarnessError, match="shipped: .*open_water_drift"):
        harness.scenario_data("no_such_scene")


# Cases whose physics does not meet its bar yet (docs/notes/coupled.md gives the figures); strict,
# so a change that makes one pass shows here and the mark must go.
KNOWN_FAILING = {
    "coupled.spinup_quiet": "within 2 cm of the direct steady solution through the 300 s ramp "
                            "(1.0 cm) and SETTLED (0.65 cm), 3.6 cm in the minute after the "
                            "release, where the ice moves and the steady reference treats it "
                            "as still",
}


def _params():
    return [pytest.param(c, marks=pytest.mark.xfail(reason=KNOWN_FAILING[c], strict=True))
            if c in KNOWN_FAILING else c for c in CASES]


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_NODES, reason="the DEM and hydraulics nodes are not installed")
@pytest.mark.parametrize("case_id", _params())
def test_case(case_id, tmp_path, monkeypatch):
    monkeypatch.setenv("FLOEJAM_COUPLED_WORKDIR", str(tmp_path))
    r = SUITE[case_id](figure_dir=tmp_path / "figures")
    assert set(REQUIRED_KEYS) <= set(r), r
    json.dumps(r, default=str)
    assert r["passed"], json.dumps(r, indent=1, default=str)
