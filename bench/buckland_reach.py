#!/usr/bin/env python3
"""Figures of the synthetic Buckland reach: steady stages, margins, bend, floe counts.

    python bench/buckland_reach.py [--seeds 3] [--out table.md] [--figure plan.png]

Reads the committed files of scenarios/buckland with the project's own readers (the flow model,
the DEM's channel and layout modules) and prints a Markdown table of:
- the open-water steady state at 169 m3/s for each downstream condition: stage and depth over the
  thalweg at both bridge lines, the least height of a section's top above the water;
- the stage after three hours under stationary accumulations over the whole 800 m ice reach
  (submerged envelope 1, 3, 5 and 7 m thick at porosity 0.4, placed at once), to show how much
  of the margin ice can use;
- the bend's radius against three half-widths;
- the layout floe counts (kept on the channel at the open-water stage) for each ice condition,
  full and reduced, for the given number of seeds, beside the paper's.
"""
from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from floejam.dem import layout
from floejam.dem.channel import Centerline, Section
from floejam.hydraulics import HydraulicModel
from floejam.hydraulics.geometry import read_sections_csv

ROOT = Path(__file__).resolve().parents[1]
BUCK = ROOT / "scenarios" / "buckland"
GEO = BUCK / "geometry"
PAPER = {"single_layer": "7,224", "double_layer": "2 x 7,224", "mixture": "101 + 15,332"}


def model(channel, downstream, max_step_s=30.0):
    m = HydraulicModel(channel, {"upstream": {"kind": "discharge", "discharge_m3s": 169.0},
                                 "downstream": downstream, "max_step_s": max_step_s})
    m.initialize()
    return m


def accumulation(st, rect, thickness_m, porosity=0.4):
    icy = np.abs(st - rect["center_station_m"]) <= rect["length_m"] / 2
    n, p = st.size, np.where(icy, porosity, 1.0)
    env = np.where(icy, thickness_m * rect["width_m"], 0.0)
    return {"covered_width_m": np.where(icy, rect["width_m"], 0.0),
            "ice_concentration": np.where(icy, 1.0, 0.0), "submerged_envelope_area_m2": env,
            "submerged_solid_ice_area_m2": (1 - p) * env, "porosity": p,
            "ice_velocity_ms": np.zeros(n), "mean_floe_size_m": np.full(n, 3.0),
            "water_drag_per_length_Npm": np.zeros(n), "reported_porosity": p}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="layout seeds 1..N (default 3)")
    ap.add_argument("--out", type=Path, help="also write the tables to this file")
    ap.add_argument("--figure", type=Path,
                    help="also draw the plan of the reach and of the bridge (PNG) to this file")
    args = ap.parse_args(argv)
    lines: list[str] = []
    say = lines.append

    channel = read_sections_csv(GEO / "sections.csv", GEO / "centerline.csv")
    st = np.array([s.station_m for s in channel.sections])
    bed = np.array([s.elevation_m.min() for s in channel.sections])
    tops = np.array([min(s.elevation_m[0], s.elevation_m[-1]) for s in channel.sections])
    full = tomllib.loads((BUCK / "single_layer.toml").read_text())
    bridge = [full["spinup"]["structure_station_m"], full["spinup"]["structure_station_m"] + 30.0]
    jb = [int(np.argmin(np.abs(st - b))) for b in bridge]

    say("## Open-water steady state, 169 m3/s\n")
    say("| downstream condition | stage at the lines (m) | depth over the thalweg (m) | "
        "velocity (m/s) | least section top above the water (m) |")
    say("|---|---|---|---|---|")
    conditions = [("stage 26.7 m", {"kind": "stage", "stage_m": 26.7}),
                  ("stage 24.7 m", {"kind": "stage", "stage_m": 24.7}),
                  ("normal depth, S = 5e-5", {"kind": "normal_depth", "friction_slope": 5e-5})]
    for label, down in conditions:
        o = model(channel, down).outputs()
        z = o["stage_m"]
        say(f"| {label} | {z[jb[0]]:.3f} / {z[jb[1]]:.3f} | {z[jb[0]] - bed[jb[0]]:.3f} / "
            f"{z[jb[1]] - bed[jb[1]]:.3f} | {o['velocity_ms'][jb[0]]:.3f} | "
            f"{(tops - z).min():.2f} |")

    say("\n## Stationary accumulation over the 800 m ice reach (26.7 m downstream)\n")
    say("| submerged envelope (m) | highest stage (m) | largest rise over open water (m) | "
        "stage at the upstream line (m) | least section top above the water (m) | "
        "largest d(stage)/dt at the end (m/s) |")
    say("|---|---|---|---|---|---|")
    rect = full["ice"]["rectangle"]
    for thick in (1.0, 3.0, 5.0, 7.0):
        m = model(channel, {"kind": "stage", "stage_m": 26.7})
        z0 = m.outputs()["stage_m"].copy()
        ice = accumulation(st, rect, thick)
        for _ in range(180):
            m.advance(60.0, ice)
        o = m.outputs()
        z = o["stage_m"]
        steady = np.abs(o["stage_rate_ms"]).max()
        say(f"| {thick:g} | {z.max():.3f} | {(z - z0).max():.3f} | {z[jb[0]]:.3f} | "
            f"{(tops - z).min():.2f} | {steady:.1e} |")

    cl = Centerline(channel.centerline_xy_m)
    xy = cl.xy
    a, b, c = xy[:-2], xy[1:-1], xy[2:]
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    bend = cross > 1e-9
    r = (np.hypot(*(b - a).T) * np.hypot(*(c - b).T) * np.hypot(*(a - c).T))[bend] / (
        2 * cross[bend])
    whole_half = max(np.abs(s.offset_m).max() for s in channel.sections)
    say(f"\n## Bend\n\nradius {np.median(r):.2f} m (smallest from the 0.1 mm coordinates "
        f"{r.min():.2f} m); three half-widths of the whole section {3 * whole_half:.1f} m, "
        f"of the 106 m river {3 * 53.0:.1f} m\n")

    say("## Floe counts kept on the channel (open-water stage)\n")
    say("| scenario | seed | in the rectangle | kept | paper | layout + placement (s) |")
    say("|---|---|---|---|---|---|")
    sections = [Section(s.station_m, s.offset_m, s.elevation_m, s.name) for s in channel.sections]
    stage = (st, model(channel, {"kind": "stage", "stage_m": 26.7}).outputs()["stage_m"])
    for folder, tag in ((BUCK, ""), (BUCK / "reduced", "reduced/")):
        for name in ("single_layer", "double_layer", "mixture"):
            sc = tomllib.loads((folder / f"{name}.toml").read_text())
            for seed in range(1, args.seeds + 1):
                t0 = time.perf_counter()
                lay = layout.layout_from_scenario(sc["ice"], seed)
                placed = layout.place_from_scenario(lay, sc["ice"], cl, sections, stage)
                dt = time.perf_counter() - t0

                def show(counts):
                    return ", ".join(f"{k} {v:,}" for k, v in counts.items())
                say(f"| {tag}{name} | {seed} | {show(lay.counts())} | "
                    f"{show(placed.layout.counts())} | {PAPER[name] if not tag else ''} | "
                    f"{dt:.1f} |")
    if args.figure:
        from floejam.dem import figures

        plotted = dict(full, geometry={
            k: (str((BUCK / v).resolve()) if k.endswith("_file") else v)
            for k, v in full["geometry"].items()})
        figures.plot_reach(plotted, args.figure)
    text = "\n".join(lines) + "\n"
    sys.stdout.write(text)
    if args.out:
        args.out.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
