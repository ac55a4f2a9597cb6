"""Implicit coupling with the real DEM node: `floejam run` with `coupling.implicit = true` repeats
every window from both nodes' snapshots until the interface data converge, under-relaxed in
between, each repeat in a new epoch, at most `coupling.max_iterations` times, and writes every
iteration's residuals to PART/coupling_iterations.csv.

The scene is the integration tests' cut of the default scenario (a 200 m reach, about 36 floes,
run_support.scenario_text) with one design and a short run. The DEM's outputs depend on the
flow it is given and the flow's on the ice (unlike the test DEM's, which ignore their inputs),
so the iterations here are the real fixed-point iteration of the two models.

A second run gives the same scene a tolerance no window can meet in two iterations and shows
the run stopping on the maximum, with the residuals in the message and no complete-looking
output.
"""
from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

from floejam.orchestrator.cli import installed_nodes

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif("dem" not in installed_nodes(),
                                 reason="the DEM node is not installed")]

RUN_TIMEOUT_S = 900.0
TOLERANCE = 1e-4
# Where the DEM's output does not depend on the flow it is given (the window the floes are
# placed in: the ice statistics jump from none to the layout's), the relaxed input approaches the
# output by the factor 1 - omega per iteration, from a residual of 1: at omega = 0.5 that takes
# 14 iterations to 1e-4 (measured: 0.5, 0.25, ... 4.9e-4 at the 12th), at 0.7 nine.
MAX_ITERATIONS = 15
RELAXATION = 0.7


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def implicit_run(run_support, tmp_path_factory):
    work = tmp_path_factory.mktemp("implicit")
    # SETTLED's bounds wide, so that it ends on its window count: the implicitly coupled scene
    # heaves and its stage moves more than the explicit one after the ramp (1e-3 to 1e-2 m/s for
    # 110 s, measured), which is not what this test is about.
    (work / "scenario.toml").write_text(run_support.scenario_text(**{
        "coupling.implicit": True, "coupling.max_iterations": MAX_ITERATIONS,
        "coupling.relaxation": RELAXATION, "coupling.residual_tolerance": TOLERANCE,
        "spinup.settled_max_dstage_dt_m_s": 1.0, "spinup.settled_max_vertical_speed_m_s": 1.0,
        "run.duration_s": 8.0}))
    p = run_support.Process(["run", "scenario.toml", "--design", "two_piers", "--out", "out"],
                            work, "real")
    try:
        rc = p.wait(RUN_TIMEOUT_S)
    finally:
        p.close()
    assert rc == 0, p.stderr()
    return work / "out"


def test_every_window_iterates_to_the_tolerance_within_the_maximum(implicit_run):
    folder = implicit_run
    summary = json.loads((folder / "summary.json").read_text())
    coupling = _rows(folder / "coupling.csv")
    for part, imp in (("spinup", summary["spinup"]["implicit"]),
                      ("two_piers", summary["designs"]["two_piers"]["implicit"])):
        rows = _rows(folder / part / "coupling_iterations.csv")
        by_window: dict[int, list[dict[str, str]]] = {}
        for r in rows:
            by_window.setdefault(int(r["window"]), []).append(r)
        accepted = [r for r in coupling if r["part"] == part]
        assert sorted(by_window) == [int(r["window"]) for r in accepted]
        assert imp["windows"] == len(by_window) and imp["iterations"] == len(rows)
        assert imp["most_iterations_in_a_window"] == max(len(v) for v in by_window.values())
        assert imp["most_iterations_in_a_window"] <= MAX_ITERATIONS
        worst = 0.0
        for (window, its), done in zip(sorted(by_window.items()), accepted):
            assert [int(r["iteration"]) for r in its] == list(range(len(its)))
            # every rollback restores both nodes into a new epoch
            epochs = [int(r["epoch"]) for r in its]
            assert epochs == list(range(epochs[0], epochs[0] + len(its)))
            assert [r["converged"] for r in its] == ["0"] * (len(its) - 1) + ["1"]
            # coupling.csv holds the accepted iteration, with both acks of its tag
            assert (int(done["iteration"]), int(done["epoch"])) == (len(its) - 1, epochs[-1])
            assert int(done["dem_ack_epoch"]) == int(done["hydraulics_ack_epoch"]) == epochs[-1]
            measured = [r for r in its if r["max_residual"] != ""]
            if not measured:
                continue
            final = float(measured[-1]["max_residual"])
            assert final < TOLERANCE
            worst = max(worst, final)
            # the ones before it did not meet the tolerance (or the window would have ended)
            assert all(float(r["max_residual"]) >= TOLERANCE for r in measured[:-1])
        assert imp["largest_accepted_residual"] == pytest.approx(worst, rel=1e-12, abs=0)
    # The coupling is not trivial: most windows need more than one measured iteration. The
    # largest residual over the fields is not monotone within a window (measured: median ratio
    # per iteration 0.44, largest 3.6, where the field that decides switches, e.g. from the
    # reported porosity to the water drag once the DEM has felt the relaxed flow), so only its
    # ratios are printed; the bound that holds is the tolerance at acceptance, above.
    rows = _rows(folder / "spinup" / "coupling_iterations.csv")
    windows = {}
    for r in rows:
        if r["max_residual"] != "":
            windows.setdefault(int(r["window"]), []).append(float(r["max_residual"]))
    repeated = {w: v for w, v in windows.items() if len(v) >= 2}
    assert repeated, "no window of the spin-up needed a second measured iteration"
    ratios = [b / a for v in repeated.values() for a, b in zip(v, v[1:])]
    print(f"\nspin-up: {len(windows)} windows with residuals, {len(repeated)} with two or more; "
          f"most iterations {summary['spinup']['implicit']['most_iterations_in_a_window']}; "
          f"residual ratio per iteration: median {sorted(ratios)[len(ratios) // 2]:.3g}, "
          f"largest {max(ratios):.3g}; largest accepted residual "
          f"{summary['spinup']['implicit']['largest_accepted_residual']:.3g}")
    assert len(repeated) >= len(windows) // 2


def test_a_window_that_cannot_converge_stops_the_run_at_the_maximum(run_support, tmp_path):
    (tmp_path / "scenario.toml").write_text(run_support.scenario_text(**{
        "coupling.implicit": True, "coupling.max_iterations": 2,
        "coupling.relaxation": 0.1, "coupling.residual_tolerance": 1e-12,
        "run.duration_s": 4.0}))
    p = run_support.Process(["run", "scenario.toml", "--design", "two_piers", "--out", "out"],
                            tmp_path, "real")
    try:
        rc = p.wait(RUN_TIMEOUT_S)
    finally:
        p.close()
    err = p.stderr()
    assert rc != 0, err
    reason = (tmp_path / "out" / "FAILED").read_text()
    assert "did not converge in 2 implicit iterations (tolerance 1e-12)" in reason
    # both iterations measured (the window has a predictor), each with the field that decided
    # (field names may hold digits: ice_statistics.submerged_envelope_area_m2)
    assert re.search(r"largest residual by iteration: 0: \S+ \([a-z_]+\.[a-z0-9_]+\), "
                     r"1: \S+ \([a-z_]+\.[a-z0-9_]+\)\n?$", reason), reason
    assert "did not converge in 2 implicit iterations" in err
    assert run_support.complete_looking(tmp_path / "out") == []
