"""Plan-view pictures of a scenario, drawn from the scenario alone (nothing is simulated): the
ice layout in its rectangle before it is clipped to the channel (the seed's figures 1 to 3;
:func:`floejam.dem.layout.plot_layout`) and the reach with each design's piers and bridge lines
(the seed's figures 4 and 5; :func:`plot_reach`). matplotlib is imported only when a figure is
drawn.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from . import layout as layout_mod
from .scenario_model import (bridge_line_station_m, design_names, piers_of_design,
                             reach_from_scenario)


def plot_scenario_layout(data: Mapping, path: str | Path, title: str = "") -> str:
    """The scenario's ice layout (its ``[ice]`` table and ``scenario.seed``) in its rectangle."""
    lay = layout_mod.layout_from_scenario(data["ice"], int(data.get("scenario", {}).get("seed", 1)))
    m = layout_mod.measure(lay)
    conc = ", ".join(f"{c:.3f}" for c in m["concentration_by_layer"].values())
    text = title or (f"{lay.count} floes in the {lay.length_m:g} m x {lay.width_m:g} m rectangle"
                     f" before clipping; concentration by layer {conc}")
    return layout_mod.plot_layout(lay, path, text)


def _bridge_lines(data: Mapping, reach) -> dict[str, list[float]]:
    """Per design with piers, the stations of its pier lines (piers within 5 m of station of each
    other share a line)."""
    lines: dict[str, list[float]] = {}
    for name in design_names(data):
        if name == "baseline":
            continue
        piers = piers_of_design(data, name, reach)
        if not piers.count:
            continue
        s, _ = reach.centerline.project(piers.centres_xy_m)
        stations: list[float] = []
        for x in sorted(float(v) for v in s):
            if not stations or x - stations[-1] > 5.0:
                stations.append(x)
        lines[name] = stations
    return lines


def plot_reach(data: Mapping, path: str | Path, title: str = "") -> str:
    """The whole reach in plan (the sections' extent, the centerline, the thalweg, where the ice
    rectangle lies, every design's bridge lines), and below it one close-up per design with its
    piers to scale on their section lines (the seed's figures 4 and 5)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    reach = reach_from_scenario(data)
    cl = reach.centerline
    st = reach.stations_m
    ext = reach.lateral_extent_m
    outline = np.vstack([cl.to_xy(st, ext[:, 0]), cl.to_xy(st, ext[:, 1])[::-1]])
    thalweg = cl.to_xy(st, np.array([s.offset_m[int(np.argmin(s.elevation_m))]
                                     for s in reach.sections]))
    lines = _bridge_lines(data, reach)
    colours = plt.get_cmap("tab10")

    def section_line(s):
        return cl.to_xy(np.array([s, s]), np.array([np.interp(s, st, ext[:, 0]),
                                                    np.interp(s, st, ext[:, 1])]))

    def channel(ax):
        ax.add_patch(Polygon(outline, closed=True, facecolor="#dcecf7", edgecolor="#5b7f99",
                             lw=0.6, label="sections' extent"))
        ax.plot(*cl.xy.T, color="grey", lw=0.6, ls="--", label="centerline")
        ax.plot(*thalweg.T, color="#2a5d84", lw=0.8, label="thalweg")
        ax.set_aspect("equal")

    n = len(lines)
    fig = plt.figure(figsize=(14, 7.5 if n else 6))
    grid = fig.add_gridspec(2 if n else 1, max(n, 1), height_ratios=[1.6, 1] if n else [1])
    top = fig.add_subplot(grid[0, :])
    channel(top)
    ice = data.get("ice", {}).get("rectangle", {})
    if "center_station_m" in ice:
        s0, half = float(ice["center_station_m"]), 0.5 * float(ice.get("length_m", 0.0))
        ss = np.linspace(max(st[0], s0 - half), min(st[-1], s0 + half), 50)
        box = np.vstack([cl.to_xy(ss, np.interp(ss, st, ext[:, 0])),
                         cl.to_xy(ss[::-1], np.interp(ss[::-1], st, ext[:, 1]))])
        top.fill(*box.T, facecolor="none", edgecolor="k", hatch="///", lw=0.5,
                 label="ice rectangle's stations")
    for j, (name, stations) in enumerate(lines.items()):
        for s in stations:
            top.plot(*section_line(s).T, color=colours(j % 10), lw=1.2,
                     label=f"{name} ({s:.0f} m)")
    top.autoscale_view()
    top.legend(fontsize=7, loc="best")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title(title or f"the reach: {st[-1] - st[0]:.0f} m along the centerline, "
                  f"bridge line at {bridge_line_station_m(data, reach):.0f} m")
    for j, (name, stations) in enumerate(lines.items()):
        ax = fig.add_subplot(grid[1, j])
        channel(ax)
        piers = piers_of_design(data, name, reach)
        for s in stations:
            ax.plot(*section_line(s).T, color=colours(j % 10), lw=0.8)
        for (x, y), r in zip(piers.centres_xy_m, piers.radius_m):
            ax.add_patch(Circle((x, y), r, facecolor=colours(j % 10), edgecolor="k", lw=0.5))
        ends = np.vstack([section_line(s) for s in stations])
        lo, hi = ends.min(axis=0), ends.max(axis=0)
        half = 0.55 * float(np.max(hi - lo))
        mid = 0.5 * (lo + hi)
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        diam = ", ".join(sorted({f"{2 * r:g} m" for r in piers.radius_m}))
        ax.set_title(f"{name}: {piers.count} pier{'s' if piers.count != 1 else ''} of {diam}",
                     fontsize=9)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name
