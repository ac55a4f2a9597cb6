#!/usr/bin/env python3
"""Generate the synthetic Buckland reach and the study's scenario files.

    python scenarios/buckland/make_reach.py            # rewrite the files next to this script
    python scenarios/buckland/make_reach.py --check    # fail if a committed file differs
    python scenarios/buckland/make_reach.py --keep-geometry   # piers and scenarios on the CSV
                                                              # files in geometry/ (a survey)

The real survey of the Buckland River is not public. This script builds a reach that honours what
the paper states (Hopkins & Daly, section 2; DESIGN section 7) and writes it in the same CSV form a
survey would take (docs/buckland.md says what is synthetic and what comes from the paper):

- ``geometry/centerline.csv`` (``x_m, y_m``, upstream end first) and ``geometry/sections.csv``
  (``section, station_m, offset_m, elevation_m, manning_n``), read by the flow model and by the
  DEM's channel module alike;
- ``geometry/bridge_lines.csv``: the two section lines of the bridge and where the piers of each
  design stand on them (station, offset, x, y), for the report and the checks;
- one scenario per ice condition (``single_layer``, ``double_layer``, ``mixture``) with the four
  designs and the baseline, its reduced version in ``reduced/``, and the two other downstream
  conditions of the paper in ``variants/`` and ``reduced/variants/``.

Only the standard library and numpy are used, and nothing random: the output is the same on every
machine, so the committed files are exactly what this script writes.
"""
from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

# ---------------------------------------------------------------- what the paper states
DISCHARGE_M3S = 169.0              # section 2.4: constant upstream discharge, 169 m3/s
DOWNSTREAM_STAGE_M = 26.7          # section 2.4: the boundary condition the paper discusses
DOWNSTREAM_STAGE_LOW_M = 24.7      # section 2.4: the second fixed-stage condition
BANKFULL_STAGE_M = 26.8            # section 2.4: bankfull stage at the bridge
THALWEG_AT_BRIDGE_M = 18.6         # section 2.4: thalweg at the bridge location
ICE_REACH_M = 800.0                # section 2.4: the ice covered an 800 m stretch
SMALL_FLOE_M = 3.0                 # section 2.4 (10 ft in section 2.2)
LARGE_FLOES_M = (15.0, 30.0, 60.0)  # 50, 100, 200 ft
LARGE_SHARES = (0.26, 0.45, 0.29)  # section 2.2
LARGE_CONCENTRATION = 0.50         # section 2.2
ARRAY_CONCENTRATION = 0.62         # section 2.2
PIER_SMALL_M = 1.83                # section 2.4: bridges 1, 3 and 4
PIER_LARGE_M = 2.44                # section 2.4: bridge 2

# ---------------------------------------------------------------- synthetic choices
# (each one is listed in docs/buckland.md)
BANKFULL_WIDTH_M = 106.0           # between the bank tops; the paper's 7,224 floes of 3 m at
                                   # 62% on an 800 m reach imply about 103 m of covered width
BED_SLOPE = 5e-5                   # a flat lowland river; also the normal-depth variant's slope
MANNING_CHANNEL = 0.030
MANNING_FLOODPLAIN = 0.060         # willow and shrub floodplain
BANK_SLOPE = 2.5                   # horizontal over vertical, straight reaches
BAR_SLOPE = 4.5                    # inner bank (point bar) in the bend
CUT_BANK_SLOPE = 1.5               # outer bank in the bend
THALWEG_SHIFT_M = 18.0             # thalweg moved towards the outer bank in the bend
TOE_DEPTH_M = 7.4                  # depth below the bank top at the foot of a straight bank
FLOODPLAIN_WIDTH_M = 30.0
FLOODPLAIN_RISE_M = 0.8            # the floodplain rises away from the bank top
VALLEY_WALL_SLOPE = 3.0
SECTION_TOP_ABOVE_BANK_M = 5.2     # the sections reach 32.0 m at the bridge

UPSTREAM_OPEN_M = 400.0            # open water above the ice
BEND_CHORD_M = 5.0                 # chord of the centerline polyline in the bend
BEND_CHORDS = 96                   # 96 chords of 5 m turn the channel by BEND_ANGLE_DEG
BEND_ANGLE_DEG = 90.0              # to the left, looking downstream
DOWNSTREAM_OPEN_M = 1320.0         # from the end of the bend to the downstream boundary
SECTION_SPACING_M = 10.0
BRIDGE_LINE_SPACING_M = 30.0       # DESIGN section 7
BRIDGE_UPSTREAM_AFTER_BEND_START_M = 220.0   # the bend's apex is 240 m into it
GROUP_PIER_SPACING_M = 4.0         # DESIGN section 7: centre spacing within a group of three

REDUCED_ICE_REACH_M = 300.0        # long enough to hold two 60 m floes at the stated shares
RECTANGLE_EXTRA_WIDTH_M = 0.0      # the layout rectangle is as wide as the bankfull channel; the
                                   # water's edges, just inside the bank tops, clip it

BEND_START_M = UPSTREAM_OPEN_M + ICE_REACH_M
BEND_LENGTH_M = BEND_CHORD_M * BEND_CHORDS
BEND_RADIUS_M = BEND_CHORD_M / (2.0 * math.sin(math.radians(BEND_ANGLE_DEG / BEND_CHORDS) / 2.0))
REACH_LENGTH_M = BEND_START_M + BEND_LENGTH_M + DOWNSTREAM_OPEN_M
BRIDGE_UPSTREAM_M = BEND_START_M + BRIDGE_UPSTREAM_AFTER_BEND_START_M
BRIDGE_DOWNSTREAM_M = BRIDGE_UPSTREAM_M + BRIDGE_LINE_SPACING_M
BRIDGE_MID_M = 0.5 * (BRIDGE_UPSTREAM_M + BRIDGE_DOWNSTREAM_M)


# ---------------------------------------------------------------- centerline
def centerline() -> np.ndarray:
    """Straight along +x from (0, 0), a circular bend to the left sampled by equal chords, then
    straight again. Every vertex station is a whole multiple of the chord, so the sections and
    both bridge lines fall on vertices, where the section line is exactly the bend's radius."""
    pts = [(0.0, 0.0), (BEND_START_M, 0.0)]
    step = math.radians(BEND_ANGLE_DEG / BEND_CHORDS)
    cx, cy = BEND_START_M, BEND_RADIUS_M            # centre of the bend, left of the channel
    for k in range(1, BEND_CHORDS + 1):
        a = k * step
        pts.append((cx + BEND_RADIUS_M * math.sin(a), cy - BEND_RADIUS_M * math.cos(a)))
    heading = math.radians(BEND_ANGLE_DEG)
    ex, ey = pts[-1]
    pts.append((ex + DOWNSTREAM_OPEN_M * math.cos(heading),
                ey + DOWNSTREAM_OPEN_M * math.sin(heading)))
    return np.array(pts)


def vertex_stations(xy: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])


def section_line(xy: np.ndarray, station_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Point of the centerline at a station and the section direction ``N`` there, as
    ``floejam.dem.channel.Centerline`` defines them: the mitre normal (at an interior vertex the
    bisector of the two segments' right-hand normals, scaled to a unit component along each),
    linear along each segment. A point at offset ``n`` on the section line is ``c + n N``, which
    the DEM projects back to exactly this station and offset."""
    s = vertex_stations(xy)
    if not 0.0 <= station_m <= s[-1]:
        raise ValueError(f"station {station_m} m is outside the centerline (0 to {s[-1]:g} m)")
    d = np.diff(xy, axis=0) / np.diff(s)[:, None]
    normal = np.column_stack([d[:, 1], -d[:, 0]])
    mitre = np.empty_like(xy)
    mitre[0], mitre[-1] = normal[0], normal[-1]
    mitre[1:-1] = (normal[:-1] + normal[1:]) / (1.0 + np.einsum("ij,ij->i", normal[:-1],
                                                                normal[1:]))[:, None]
    i = min(int(np.searchsorted(s, station_m, side="right")) - 1, len(s) - 2)
    f = (station_m - s[i]) / (s[i + 1] - s[i])
    return xy[i] + f * (xy[i + 1] - xy[i]), mitre[i] + f * (mitre[i + 1] - mitre[i])


# ---------------------------------------------------------------- cross sections
def bend_weight(station_m: float) -> float:
    """How far the section has turned from the straight-reach shape to the bend shape: 0 in the
    straight reaches, 1 from a quarter into the bend to its end, smooth (cosine) ramps over the
    first quarter of the bend and over 200 m after it."""
    a, b = BEND_START_M, BEND_START_M + BEND_LENGTH_M / 4.0
    c, d = BEND_START_M + BEND_LENGTH_M, BEND_START_M + BEND_LENGTH_M + 200.0
    if station_m <= a or station_m >= d:
        return 0.0
    if station_m < b:
        return 0.5 - 0.5 * math.cos(math.pi * (station_m - a) / (b - a))
    if station_m <= c:
        return 1.0
    return 0.5 + 0.5 * math.cos(math.pi * (station_m - c) / (d - c))


def bank_top_m(station_m: float) -> float:
    return BANKFULL_STAGE_M + BED_SLOPE * (BRIDGE_MID_M - station_m)


def section_points(station_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets (left to right looking downstream), elevations and Manning's n of the segments.

    The main channel is 106 m wide between its bank tops at every station; its thalweg lies
    8.2 m below the bank tops (18.6 m at the bridge). In the straight reaches the channel is a
    symmetric trapezoid with a slightly dished bed; in the bend the thalweg moves towards the
    outer (right) bank under a steep cut bank, with a gentle point bar on the inner bank."""
    w = bend_weight(station_m)
    top = bank_top_m(station_m)
    half = BANKFULL_WIDTH_M / 2.0
    depth = BANKFULL_STAGE_M - THALWEG_AT_BRIDGE_M
    # (offset, depth below the bank top) of the main channel, straight and bend shapes, with the
    # same number of points so that they blend point by point.
    straight = [(-half, 0.0), (-half + BANK_SLOPE * TOE_DEPTH_M, TOE_DEPTH_M), (-15.0, 8.0),
                (0.0, depth), (15.0, 8.0), (half - BANK_SLOPE * TOE_DEPTH_M, TOE_DEPTH_M),
                (half, 0.0)]
    shift = THALWEG_SHIFT_M
    bend = [(-half, 0.0), (-half + BAR_SLOPE * 4.0, 4.0), (shift - 25.0, 7.2),
            (shift, depth), (shift + 12.0, 8.0), (half - CUT_BANK_SLOPE * TOE_DEPTH_M, TOE_DEPTH_M),
            (half, 0.0)]
    main = [((1 - w) * a[0] + w * b[0], (1 - w) * a[1] + w * b[1]) for a, b in zip(straight, bend)]
    fp_edge = half + FLOODPLAIN_WIDTH_M
    wall = fp_edge + VALLEY_WALL_SLOPE * (SECTION_TOP_ABOVE_BANK_M - FLOODPLAIN_RISE_M)
    off = [-wall, -fp_edge] + [p[0] for p in main] + [fp_edge, wall]
    elev = ([top + SECTION_TOP_ABOVE_BANK_M, top + FLOODPLAIN_RISE_M]
            + [top - p[1] for p in main]
            + [top + FLOODPLAIN_RISE_M, top + SECTION_TOP_ABOVE_BANK_M])
    n_main = len(main) - 1
    manning = [MANNING_FLOODPLAIN, MANNING_FLOODPLAIN] + [MANNING_CHANNEL] * n_main + [
        MANNING_FLOODPLAIN, MANNING_FLOODPLAIN]
    off_a, elev_a = np.round(np.array(off), 4), np.round(np.array(elev), 4)
    assert np.all(np.diff(off_a) > 0), f"offsets of the section at {station_m} m do not increase"
    return off_a, elev_a, np.array(manning)


def section_stations() -> np.ndarray:
    n = round(REACH_LENGTH_M / SECTION_SPACING_M)
    return np.round(np.linspace(0.0, REACH_LENGTH_M, n + 1), 6)


def bank_tops_on_section(offset_m: np.ndarray, elevation_m: np.ndarray,
                         stage_m: float) -> tuple[float, float]:
    """Offsets where a stage meets the banks either side of the section's lowest point: the
    water's edges at bankfull when ``stage_m`` is the bankfull stage. Works on any section
    polyline, so a surveyed section gives its own."""
    off, elev = np.asarray(offset_m, float), np.asarray(elevation_m, float)
    low = int(np.argmin(elev))
    def crossing(pairs):
        for i, j in pairs:
            if elev[j] >= stage_m > elev[i]:
                return off[i] + (stage_m - elev[i]) * (off[j] - off[i]) / (elev[j] - elev[i])
        raise ValueError(f"the section never reaches the stage {stage_m} m on one side")
    left = crossing([(i, i - 1) for i in range(low, 0, -1)])
    right = crossing([(i, i + 1) for i in range(low, len(off) - 1)])
    return float(left), float(right)


def parse_geometry(centerline_text: str, sections_text: str):
    """The centerline (n x 2) and the sections (station -> offsets, elevations) of the two CSV
    files' text."""
    xy = np.array([[float(r["x_m"]), float(r["y_m"])]
                   for r in csv.DictReader(io.StringIO(centerline_text))])
    sections: dict[float, list[tuple[float, float]]] = {}
    for r in csv.DictReader(io.StringIO(sections_text)):
        sections.setdefault(float(r["station_m"]), []).append(
            (float(r["offset_m"]), float(r["elevation_m"])))
    return xy, {st: (np.array(p)[:, 0], np.array(p)[:, 1]) for st, p in sections.items()}


def read_geometry(folder: Path):
    """``parse_geometry`` of the files ``centerline.csv`` and ``sections.csv`` in a folder."""
    return parse_geometry((folder / "centerline.csv").read_text(encoding="utf-8"),
                          (folder / "sections.csv").read_text(encoding="utf-8"))


# ---------------------------------------------------------------- bridge designs
def _on_line(xy: np.ndarray, station_m: float, offsets: list[float], diameter_m: float):
    c, n = section_line(xy, station_m)
    return [{"station_m": station_m, "offset_m": float(o), "x_m": float(c[0] + o * n[0]),
             "y_m": float(c[1] + o * n[1]), "diameter_m": diameter_m} for o in offsets]


def designs(geometry=None, upstream_m: float = BRIDGE_UPSTREAM_M,
            downstream_m: float = BRIDGE_DOWNSTREAM_M) -> dict[str, dict]:
    """The four designs of the paper's section 2.4, placed on the geometry's section lines at
    the two stations by the rules of DESIGN section 7: spans equal between the bank tops (the
    thirds for two piers, mid-channel for one, five equal spans between the bank tops and the
    centres of four groups), a group being three piers along the line at 4 m centre spacing.
    The bank tops are where each line's section meets the bankfull stage there (26.8 m at the
    bridge, falling with the bed slope); ``geometry`` is ``read_geometry``'s result (default:
    the files next to this script)."""
    xy, sections = geometry if geometry is not None else read_geometry(HERE / "geometry")

    def width(station):
        if station not in sections:
            raise ValueError(f"no section at the bridge line {station} m: the section file "
                             "needs one on each line")
        off, elev = sections[station]
        return bank_tops_on_section(off, elev, float(np.round(bank_top_m(station), 4)))

    out = {}
    lo, hi = width(downstream_m)
    groups = [lo + (hi - lo) * k / 5.0 for k in (1, 2, 3, 4)]
    offs = [g + GROUP_PIER_SPACING_M * j for g in groups for j in (-1, 0, 1)]
    out["bridge_1"] = {
        "description": "Twelve 1.83 m piers in four groups of three on the downstream line "
                       "(groups at the fifths of the bankfull width, 4 m centre spacing).",
        "line": "downstream", "piers": _on_line(xy, downstream_m, offs, PIER_SMALL_M)}
    lo, hi = width(upstream_m)
    out["bridge_2"] = {
        "description": "One 2.44 m pier mid-channel on the upstream line.",
        "line": "upstream", "piers": _on_line(xy, upstream_m, [0.5 * (lo + hi)], PIER_LARGE_M)}
    out["bridge_3"] = {
        "description": "Two 1.83 m piers at the thirds of the bankfull width on the upstream line.",
        "line": "upstream",
        "piers": _on_line(xy, upstream_m, [lo + (hi - lo) / 3, lo + 2 * (hi - lo) / 3],
                          PIER_SMALL_M)}
    lo, hi = width(downstream_m)
    out["bridge_4"] = {
        "description": "Two 1.83 m piers at the thirds of the bankfull width on the downstream "
                       "line.",
        "line": "downstream",
        "piers": _on_line(xy, downstream_m, [lo + (hi - lo) / 3, lo + 2 * (hi - lo) / 3],
                          PIER_SMALL_M)}
    return out


# ---------------------------------------------------------------- writers
def _f(v: float) -> str:
    """A number as the files hold it: rounded to 0.1 mm and written without trailing zeros."""
    text = f"{round(float(v), 4):.4f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def centerline_csv(xy: np.ndarray) -> str:
    lines = ["x_m,y_m"] + [f"{_f(x)},{_f(y)}" for x, y in xy]
    return "\n".join(lines) + "\n"


def sections_csv() -> str:
    lines = ["section,station_m,offset_m,elevation_m,manning_n"]
    for j, st in enumerate(section_stations()):
        off, elev, n = section_points(float(st))
        name = f"XS{j:03d}"
        for k in range(off.size):
            nn = _f(n[k]) if k < n.size else ""
            lines.append(f"{name},{_f(st)},{_f(off[k])},{_f(elev[k])},{nn}")
    return "\n".join(lines) + "\n"


def bridge_lines_csv(plan: dict[str, dict]) -> str:
    lines = ["design,line,pier,station_m,offset_m,x_m,y_m,diameter_m"]
    for name, d in plan.items():
        for i, p in enumerate(d["piers"]):
            lines.append(f"{name},{d['line']},{i},{_f(p['station_m'])},{_f(p['offset_m'])},"
                         f"{_f(p['x_m'])},{_f(p['y_m'])},{_f(p['diameter_m'])}")
    return "\n".join(lines) + "\n"


ICE_CONDITIONS = {
    "single_layer": "a single layer of 3 m floes, 1 m thick, in a hexagonal array at 62%",
    "double_layer": "a double layer of 3 m floes (a second 62% layer dropped on the first)",
    "mixture": "15, 30 and 60 m floes at 50% (area shares 26/45/29%), the gaps filled with "
               "three layers of 3 m floes",
}
DOWNSTREAM = {
    "stage_26_7": ('kind = "stage"\nstage_m = 26.7',
                   "a constant downstream stage of 26.7 m (the paper's flood case)"),
    "stage_24_7": ('kind = "stage"\nstage_m = 24.7', "a constant downstream stage of 24.7 m"),
    "normal_depth": (f'kind = "normal_depth"\nfriction_slope = {BED_SLOPE:g}',
                     "normal depth at the downstream boundary (friction slope = bed slope)"),
}


def _ice_toml(condition: str, ice_length_m: float) -> str:
    centre = BEND_START_M - ice_length_m / 2.0
    width = BANKFULL_WIDTH_M + RECTANGLE_EXTRA_WIDTH_M
    rect = (f"[ice.rectangle]\nlength_m = {_f(ice_length_m)}\nwidth_m = {_f(width)}\n"
            f"center_station_m = {_f(centre)}\n")
    small = (f'name = "small_3m"\ndiameter_m = {_f(SMALL_FLOE_M)}\nthickness_m = 1.0\n')
    if condition in ("single_layer", "double_layer"):
        layers = 1 if condition == "single_layer" else 2
        return (f'[ice]\nlayout = "hexagonal"\nconcentration = {ARRAY_CONCENTRATION}\n'
                f"layers = {layers}\nrandom_orientation = true\n\n{rect}\n"
                f'[[ice.populations]]\n{small}role = "array"\n')
    text = (f'[ice]\nlayout = "mixture"\nconcentration = {LARGE_CONCENTRATION}\n'
            f"fill_layers = 3\nfill_packing = 0.88\nrandom_orientation = true\n\n{rect}")
    for d, share in zip(LARGE_FLOES_M, LARGE_SHARES):
        text += (f'\n[[ice.populations]]\nname = "large_{d:.0f}m"\nrole = "large"\n'
                 f"diameter_m = {_f(d)}\nthickness_m = 1.0\narea_share = {share}\n")
    text += f'\n[[ice.populations]]\n{small}role = "fill"\n'
    return text


def scenario_toml(condition: str, reduced: bool, downstream: str, geometry_dir: str,
                  plan: dict[str, dict]) -> str:
    ice_length = REDUCED_ICE_REACH_M if reduced else ICE_REACH_M
    name = f"buckland_{condition}" + ("_reduced" if reduced else "")
    if downstream != "stage_26_7":
        name += f"_{downstream}"
    bc_toml, bc_doc = DOWNSTREAM[downstream]
    size = (f"the reduced study: a {ice_length:.0f} m ice reach instead of 800 m, same floes, "
            "piers and physics" if reduced else f"the full study: an {ice_length:.0f} m ice reach")
    duration = 1200.0 if reduced else 3600.0
    particles = 10.0 if reduced else 30.0
    out = [
        "# Generated by scenarios/buckland/make_reach.py; edit that script, not this file.",
        "# The synthetic Buckland reach (docs/buckland.md), one ice condition with every bridge",
        "# design of the paper's section 2.4 and the no-pier baseline.",
        "",
        "[scenario]",
        f'name = "{name}"',
        f'description = "Buckland-like reach, {ICE_CONDITIONS[condition]}; {bc_doc}; {size}."',
        "seed = 1",
        "",
        "[geometry]",
        'kind = "files"',
        f'centerline_file = "{geometry_dir}/centerline.csv"',
        f'sections_file = "{geometry_dir}/sections.csv"',
        "",
        "[flow]",
        "time_step_s = 1.0",
        "",
        "[flow.upstream]",
        'kind = "discharge"',
        f"discharge_m3s = {DISCHARGE_M3S}",
        "",
        "[flow.downstream]",
        bc_toml,
        "",
        _ice_toml(condition, ice_length),
        "[spinup]",
        "# The upstream bridge line: the leading edge of the ice starts 220 m above it, at the",
        "# start of the bend, and the checkpoint is written 50 m above it.",
        f"structure_station_m = {_f(BRIDGE_UPSTREAM_M)}",
        "release_distance_m = 50.0",
        "# The reach rings for a long time after the ice is brought in (a 3 km pool, 8 m deep,",
        "# little friction): a 1,500 s ramp that starts and ends with no rate leaves d stage/dt",
        "# under SETTLED's bound at once; the default 300 s linear ramp leaves 6e-4 to 1.6e-3 m/s",
        "# for the whole SETTLED timeout (docs/buckland.md).",
        "porosity_ramp_s = 1500.0",
        'porosity_ramp_shape = "cosine"',
        "",
    ]
    for dname, d in plan.items():
        out += [f"[designs.{dname}]", f'description = "{d["description"]}"', ""]
        for p in d["piers"]:
            out += [f"[[designs.{dname}.piers]]",
                    f"# {d['line']} line, station {_f(p['station_m'])} m, offset "
                    f"{_f(p['offset_m'])} m",
                    f"x_m = {_f(p['x_m'])}", f"y_m = {_f(p['y_m'])}",
                    f"diameter_m = {_f(p['diameter_m'])}", ""]
    out += [
        "[coupling]",
        "window_s = 1.0",
        "",
        "[run]",
        f"duration_s = {duration}",
        "include_baseline = true",
        "",
        "[outputs]",
        "section_interval_s = 10.0",
        f"particles_interval_s = {particles}",
        "",
    ]
    return "\n".join(out)


def all_files(keep_geometry: bool = False) -> dict[Path, str]:
    """Every file, by path. The piers are placed on the geometry as the CSV files hold it: the
    synthetic reach, or with ``keep_geometry`` the files already in ``geometry/`` (a survey)."""
    geo = HERE / "geometry"
    files: dict[Path, str] = {}
    if keep_geometry:
        geometry = read_geometry(geo)
    else:
        files[geo / "centerline.csv"] = centerline_csv(centerline())
        files[geo / "sections.csv"] = sections_csv()
        geometry = parse_geometry(files[geo / "centerline.csv"], files[geo / "sections.csv"])
    plan = designs(geometry)
    files[geo / "bridge_lines.csv"] = bridge_lines_csv(plan)
    for reduced, folder, rel in ((False, HERE, "geometry"),
                                 (True, HERE / "reduced", "../geometry")):
        for cond in ICE_CONDITIONS:
            files[folder / f"{cond}.toml"] = scenario_toml(cond, reduced, "stage_26_7", rel, plan)
            for bc in ("stage_24_7", "normal_depth"):
                files[folder / "variants" / f"{cond}_{bc}.toml"] = scenario_toml(
                    cond, reduced, bc, "../" + rel, plan)
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="compare with the files on disk instead of writing them")
    ap.add_argument("--keep-geometry", action="store_true",
                    help="leave geometry/centerline.csv and sections.csv as they are (a survey) "
                         "and place the piers and write the scenarios on them")
    args = ap.parse_args(argv)
    stale = []
    files = all_files(args.keep_geometry)
    for path, text in files.items():
        if args.check:
            if not path.is_file() or path.read_text(encoding="utf-8") != text:
                stale.append(path)
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    if stale:
        print("make_reach.py: out of date: " + ", ".join(str(p.relative_to(HERE)) for p in stale),
              file=sys.stderr)
        return 1
    if not args.check:
        print(f"make_reach.py: wrote {len(files)} files under {HERE}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
