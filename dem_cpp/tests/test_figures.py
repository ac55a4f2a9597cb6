"""Plan-view pictures of a scenario (floejam.dem.figures): the layout and the reach with the
designs' piers, drawn from the scenario alone."""
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")   # the `figures` extra
from floejam.dem import figures  # noqa: E402
from floejam.dem import scenario_model as sm  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PNG = b"\x89PNG\r\n\x1a\n"


def _default():
    return tomllib.loads((REPO / "scenarios" / "default.toml").read_text())


def test_the_layout_and_the_reach_of_the_default_scenario_are_drawn(tmp_path):
    data = _default()
    assert figures.plot_scenario_layout(data, tmp_path / "a" / "layout.png") == "layout.png"
    assert figures.plot_reach(data, tmp_path / "reach.png") == "reach.png"
    for f in (tmp_path / "a" / "layout.png", tmp_path / "reach.png"):
        assert f.read_bytes()[:8] == PNG


def test_bridge_lines_group_the_piers_of_a_design_by_station():
    data = _default()
    reach = sm.reach_from_scenario(data)
    lines = figures._bridge_lines(data, reach)
    assert set(lines) == {d for d in sm.design_names(data)
                          if sm.piers_of_design(data, d, reach).count}
    for name, stations in lines.items():
        s, _ = reach.centerline.project(sm.piers_of_design(data, name, reach).centres_xy_m)
        # every pier is on one of its design's lines, and the lines are apart
        assert all(min(abs(x - y) for y in stations) <= 5.0 for x in s)
        assert np.all(np.diff(stations) > 5.0)
