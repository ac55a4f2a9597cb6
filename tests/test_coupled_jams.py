"""pytest runs the jam and boom cases of `floejam verify coupled` (coupled/jams.py) as the suite
does, with the real nodes over loopback Zenoh; each runs several coupled scenarios for minutes, so
they are marked slow. docs/verification_coupled_jams.md gives the scenes, the criteria and the
measured results."""
from __future__ import annotations

import json

import pytest

from floejam.orchestrator.cli import installed_nodes
from floejam.orchestrator.coupled import SUITE
from floejam.orchestrator.coupled.jams import JAM_CASES
from floejam.orchestrator.verify import REQUIRED_KEYS

HAVE_NODES = {"dem", "hydraulics"} <= set(installed_nodes())
# Cases whose physics does not meet its bar today (docs/verification_coupled_jams.md, "Results"):
# they run and must keep failing until the model changes, when this list is updated.
KNOWN_FAILING: dict[str, str] = {
    "coupled.arching_threshold": "measured 15 Dec 2026 (again with the figures off): floe size "
                                 "/ gap 0.5 with friction 0.5 arched in 2 of 5 seeds, not most "
                                 "(the other two bars hold)",
    "coupled.boom_force": "measured 15 Dec 2026 at 14 m3/s: 7.8 kN on the boom against 7.0 kN "
                          "from tau B^2 / (2 lambda k0), but the stopped accumulation is 1.7 "
                          "e-folding lengths long (3 needed), the force changed 21% over the "
                          "last 30 s and the Froude number under the ice is 0.11 (0.08 allowed)",
}


def test_the_suite_holds_the_jam_cases_after_the_others():
    assert list(SUITE)[-len(JAM_CASES):] == list(JAM_CASES)
    assert set(JAM_CASES) == {"coupled.pass_wide_piers", "coupled.arching_threshold",
                              "coupled.boom_force"}


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_NODES, reason="the DEM and hydraulics nodes are not installed")
@pytest.mark.parametrize("case_id", [
    pytest.param(c, marks=pytest.mark.xfail(reason=KNOWN_FAILING[c], strict=True))
    if c in KNOWN_FAILING else c for c in JAM_CASES])
def test_case(case_id, tmp_path, monkeypatch):
    monkeypatch.setenv("FLOEJAM_COUPLED_WORKDIR", str(tmp_path))
    r = JAM_CASES[case_id](figure_dir=tmp_path / "figures")
    assert set(REQUIRED_KEYS) <= set(r), r
    json.dumps(r, default=str)
    assert r["passed"], json.dumps(r, indent=1, default=str)
