"""pytest runs the same coupled cases as `floejam verify coupled` (issue 9), with the real nodes
over loopback Zenoh; each takes one to a few minutes, so they are marked slow.

The quick tests check the suite's registry and that every shipped scenario file is valid."""
from __future__ import annotations

import json
import math

import pytest

from floejam.orchestrator.cli import installed_nodes
from floejam.orchestrator.coupled import SUITE, harness
from floejam.orchestrator.coupled.cases import (CASES, _bessel_j1,
                                                level_floe_equilibrium_draft_m,
                                                level_floe_volume_below_m3)
from floejam.orchestrator.scenario import loads as load_scenario
from floejam.orchestrator.scenario import tomlwrite
from floejam.orchestrator.verify import REQUIRED_KEYS, discover_suites

HAVE_NODES = {"dem", "hydraulics"} <= set(installed_nodes())


def test_the_suite_lists_the_cases_of_issue_9_first():
    assert list(SUITE)[:len(CASES)] == list(CASES)
    assert set(CASES) == {"coupled.spinup_quiet", "coupled.heave_tracks_stage",
                          "coupled.terminal_drift", "coupled.conservation",
                          "coupled.window_convergence"}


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


# The equilibrium draft of coupled.heave_tracks_stage is its own closed form and bisection; checked
# here against references of other make: the spherical cap (R1 = 0), the slice integral by
# quadrature, Pappus's volume of the whole solid, and the layout's draft solve.
@pytest.mark.parametrize("r1, r2", [(0.0, 0.5), (1.0, 0.5), (29.5, 0.5), (4.0, 1.5)])
def test_level_floe_volume_against_independent_forms(r1, r2):
    integrate = pytest.importorskip("scipy.integrate")
    whole = 2 * math.pi * r1 ** 2 * r2 + math.pi ** 2 * r1 * r2 ** 2 + 4 / 3 * math.pi * r2 ** 3
    assert level_floe_volume_below_m3(2 * r2, r1, r2) == pytest.approx(whole, rel=1e-14)
    assert level_floe_volume_below_m3(0.0, r1, r2) == 0.0
    for frac in (0.05, 0.3, 0.5, 0.9, 0.999):
        d = 2 * r2 * frac
        slices, err = integrate.quad(
            lambda y: math.pi * (r1 + math.sqrt(max(r2 ** 2 - y ** 2, 0.0))) ** 2, -r2, d - r2,
            epsabs=0.0, epsrel=1e-13)
        # quadrature to 1e-13 of the volume, the closed form to round-off
        assert level_floe_volume_below_m3(d, r1, r2) == pytest.approx(slices, rel=1e-11)
        if r1 == 0.0:
            cap = math.pi * d ** 2 * (3 * r2 - d) / 3
            assert level_floe_volume_below_m3(d, r1, r2) == pytest.approx(cap, rel=1e-13)


@pytest.mark.parametrize("diameter_m", [1.5, 3.0, 15.0, 60.0])
def test_level_floe_equilibrium_draft(diameter_m):
    layout = pytest.importorskip("floejam.dem.layout")
    r2 = 0.5
    r1 = diameter_m / 2 - r2
    whole = 2 * math.pi * r1 ** 2 * r2 + math.pi ** 2 * r1 * r2 ** 2 + 4 / 3 * math.pi * r2 ** 3
    mass = 917.0 * whole
    d = level_floe_equilibrium_draft_m(mass, r1, r2, 1000.0)
    assert 1000.0 * level_floe_volume_below_m3(d, r1, r2) == pytest.approx(mass, rel=1e-13)
    assert d == pytest.approx(float(layout.equilibrium_draft_m(r1, r2, 917.0, 1000.0)),
                              abs=1e-12)


@pytest.mark.parametrize("x", [0.1, 0.7, 2.15, 5.0])
def test_the_bessel_series_of_the_lag_estimate(x):
    special = pytest.importorskip("scipy.special")
    assert _bessel_j1(x) == pytest.approx(float(special.j1(x)), rel=1e-13, abs=1e-15)


def test_a_floe_that_cannot_float_is_refused():
    with pytest.raises(ValueError, match="does not float"):
        level_floe_equilibrium_draft_m(2e6, 1.0, 0.5, 1000.0)


# Cases whose physics does not meet its bar yet (docs/notes/coupled.md gives the figures); strict,
# so a change that makes one pass shows here and the mark must go.
KNOWN_FAILING = {
    "coupled.spinup_quiet": "within 2 cm of the direct steady solution through the 300 s ramp "
                            "(1.0 cm) and SETTLED (0.65 cm), 3.2 cm in the minute after the "
                            "release against the steady state for the moving ice (3.6 cm "
                            "against ice at rest): the flow's unsteady response to the floes' "
                            "acceleration, which no steady reference holds",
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
