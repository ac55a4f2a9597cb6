"""The DEM model of a resolved scenario: the engine, the channel and the floe bookkeeping.

The orchestrator sends the resolved scenario (every default filled in) with configure; this
module reads the keys the DEM needs with ``tomllib`` (docs/scenarios.md) and builds the model the
DEM node drives window by window. It needs neither the protocol nor Zenoh, so a script can build
and step the same model as the node does:

    model = model_from_scenario(parse_scenario(toml_text), design="two_piers")
    model.place_floes(stage_m)                       # when the spin-up reaches ICE_PLACED
    steps = model.advance(flow_start, flow_end, dt_s=1.0, hold_horizontal=True)
    stats = model.ice_statistics(flow_end, porosity_report_fraction=0.0,
                                 ice_velocity_is_water_velocity=True)
    loads, metrics = model.pier_loads(), model.metrics()

A flow (``flow_start``, ``flow_end``) is a mapping with the protocol's ``flow_state`` fields per
section (``stage_m``, ``under_ice_velocity_ms``, ...), at the start and the end of the window.

The engine calls this module makes beyond the engine's first part (docs/dem.md) are the fluid
forces (``Engine.set_centerline``, ``set_flow_window``, ``set_fluid``, ``set_horizontal_hold``,
``fluid_drag_forces``) and the structures (``Engine.add_piers``, ``add_triangles``,
``pier_load_window``). Where the installed engine lacks one, the call that needs it raises
:class:`MissingPhysicsError` naming the method, and nothing is faked in its place: a model
without floes (HYDRO_STEADY) needs none of them; placing floes and advancing them does.
"""
from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import layout as layout_mod
from . import section_stats
from .channel import (Centerline, ChannelError, Section, bed_elevation, bed_surface, boom_plate,
                      gate_across)

GRAVITY_M_S2 = 9.81
# The stable step the engine accepts is a fraction of the critical one; before any floe is
# placed there is no contact to limit it and the engine steps with this (it only advances time).
EMPTY_TIME_STEP_S = 0.01
PROVISIONAL_TIME_STEP_S = 1e-7
# Piers stand from the bed to this far above the highest point of the sections.
PIER_TOP_MARGIN_M = 5.0
FLOW_FIELDS = ("stage_m", "under_ice_velocity_ms", "stage_rate_ms", "surface_slope",
               "discharge_m3s")
PIER_FIELDS = ("mean_force_x_N", "mean_force_y_N", "mean_force_z_N", "max_force_x_N",
               "max_force_y_N", "max_force_z_N", "impulse_Ns", "max_overturning_moment_Nm")
PIER_SERIES_FIELDS = ("t_s", "pier", "force_x_N", "force_y_N", "force_z_N", "moment_x_Nm",
                      "moment_y_Nm", "moment_z_Nm")
# The interval of the full-rate pier series when the scenario gives none (the orchestrator's
# default for outputs.pier_series_interval_s).
DEFAULT_PIER_SERIES_INTERVAL_S = 0.01
# The protocol's floe_states fields: every floe's state and the loads on it at a frame.
FLOE_STATE_FIELDS = (
    "floe_id", "x_m", "y_m", "z_m", "orientation_w", "orientation_x", "orientation_y",
    "orientation_z", "radius_m", "thickness_m", "volume_m3", "velocity_x_ms", "velocity_y_ms",
    "velocity_z_ms", "station_m", "offset_m", "flow_direction_x", "flow_direction_y",
    *(f"{part}_force_{c}_N" for part in ("floe_contact", "upstream_contact", "structure_contact")
      for c in "xyz"),
    "pier_contact",
    *(f"{part}_force_{c}_N" for part in ("drag", "fluid") for c in "xyz"))
STATE_VERSION = 1


class ScenarioInputError(ValueError):
    """The resolved scenario cannot give a DEM model; the message names the key and the value."""


class MissingPhysicsError(RuntimeError):
    """The installed engine lacks a method this step of the model needs."""


# ------------------------------------------------------------------ reading the scenario
def parse_scenario(toml_text: str) -> dict:
    """The resolved scenario as a dict; bad TOML fails naming the line."""
    try:
        return tomllib.loads(toml_text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioInputError(f"the scenario is not valid TOML: {exc}") from None


def _get(data: Mapping, dotted: str, default: Any = ...) -> Any:
    node: Any = data
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            if default is not ...:
                return default
            raise ScenarioInputError(f"the resolved scenario has no key {dotted}")
        node = node[part]
    return node


def _num(data: Mapping, dotted: str, default: Any = ...) -> float:
    v = _get(data, dotted, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioInputError(f"{dotted} = {v!r}, expected a finite number")
    return float(v)


def _flag(data: Mapping, dotted: str, default: bool) -> bool:
    v = _get(data, dotted, default)
    if not isinstance(v, bool):
        raise ScenarioInputError(f"{dotted} = {v!r}, expected true or false")
    return v


# ------------------------------------------------------------------ the channel
@dataclass(frozen=True)
class Reach:
    """The channel as the DEM uses it: the centerline, the sections (the flow model's, so the
    section count and stations are the same), each section's lateral extent."""
    centerline: Centerline
    sections: tuple[Section, ...]

    @property
    def stations_m(self) -> np.ndarray:
        return np.array([s.station_m for s in self.sections])

    @property
    def lateral_extent_m(self) -> np.ndarray:
        return np.array([[s.offset_m[0], s.offset_m[-1]] for s in self.sections])

    @property
    def top_m(self) -> float:
        return float(max(s.elevation_m.max() for s in self.sections))


def section_count(data: Mapping) -> int:
    """Sections of a generated channel: round(length / spacing) + 1 (docs/scenarios.md)."""
    return round(_num(data, "geometry.channel.length_m")
                 / _num(data, "geometry.channel.section_spacing_m")) + 1


def _trapezoid(data: Mapping, bed_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The generated section (the same points as the flow model's): bed, banks at the bank
    slope up to bankfull, floodplains, valley walls ``floodplain_rise_m`` higher over 1 m."""
    c = "geometry.channel"
    hb = 0.5 * _num(data, f"{c}.bed_width_m")
    m = _num(data, f"{c}.bank_slope")
    full = _num(data, f"{c}.bankfull_depth_m")
    top = full + _num(data, f"{c}.floodplain_rise_m")
    fw = _num(data, f"{c}.floodplain_width_m")
    half = hb + m * full
    if fw > 0.0:
        off = [-(half + fw + 1.0), -(half + fw), -half, -hb, hb, half, half + fw, half + fw + 1.0]
        elev = [top, full, full, 0.0, 0.0, full, full, top]
    else:
        half = hb + m * top
        off, elev = [-half, -hb, hb, half], [top, 0.0, 0.0, top]
    return np.array(off), np.array(elev) + bed_m


def _generated_centerline(data: Mapping) -> np.ndarray:
    """(0, 0) heading +x; one circular bend (positive turns left) sampled every degree."""
    c = "geometry.channel"
    length = _num(data, f"{c}.length_m")
    angle = math.radians(_num(data, f"{c}.bend_angle_deg", 0.0))
    if angle == 0.0:
        return np.array([[0.0, 0.0], [length, 0.0]])
    radius = _num(data, f"{c}.bend_radius_m", 300.0)
    start = _num(data, f"{c}.bend_station_m", 0.0)
    arc = radius * abs(angle)
    if start + arc > length:
        raise ScenarioInputError(f"the bend of geometry.channel (from station {start:g} m, "
                                 f"{arc:g} m of arc) ends beyond length_m = {length:g} m")
    pts = [[0.0, 0.0]] if start > 0.0 else []
    sign = 1.0 if angle > 0 else -1.0
    # centre of the bend: to the left of +x for a left turn
    cx, cy = start, sign * radius
    k = max(2, int(math.ceil(math.degrees(abs(angle)))) + 1)
    for phi in np.linspace(0.0, abs(angle), k):
        pts.append([cx + radius * math.sin(phi), cy - sign * radius * math.cos(phi)])
    rest = length - start - arc
    if rest > 0.0:
        heading = sign * abs(angle)
        pts.append([pts[-1][0] + rest * math.cos(heading), pts[-1][1] + rest * math.sin(heading)])
    return np.array(pts)


def _reach_from_files(data: Mapping) -> Reach:
    import csv

    sections_file = Path(_get(data, "geometry.sections_file"))
    centerline_file = Path(_get(data, "geometry.centerline_file"))
    groups: list[tuple[float, list[tuple[float, float]]]] = []
    try:
        with sections_file.open(newline="") as fh:
            for line, row in enumerate(csv.DictReader(fh), start=2):
                try:
                    st, off, z = float(row["station_m"]), float(row["offset_m"]), \
                        float(row["elevation_m"])
                except (KeyError, TypeError, ValueError):
                    raise ScenarioInputError(f"geometry.sections_file {sections_file} line "
                                             f"{line}: expected numbers in station_m, offset_m, "
                                             f"elevation_m, got {dict(row)}") from None
                if not groups or groups[-1][0] != st:
                    groups.append((st, []))
                groups[-1][1].append((off, z))
        with centerline_file.open(newline="") as fh:
            xy = np.array([[float(r["x_m"]), float(r["y_m"])] for r in csv.DictReader(fh)])
    except OSError as exc:
        raise ScenarioInputError(f"cannot read the channel files: {exc}") from None
    except (KeyError, TypeError, ValueError):
        raise ScenarioInputError(f"geometry.centerline_file {centerline_file}: expected the "
                                 "columns x_m, y_m with numbers") from None
    secs = tuple(Section(st, np.array(p)[:, 0], np.array(p)[:, 1], f"XS{j}")
                 for j, (st, p) in enumerate(groups))
    return Reach(Centerline(xy), secs)


def reach_from_scenario(data: Mapping) -> Reach:
    """The centerline and the sections of the scenario's ``[geometry]``."""
    kind = _get(data, "geometry.kind")
    try:
        if kind == "generated":
            c = "geometry.channel"
            length = _num(data, f"{c}.length_m")
            n = section_count(data)
            slope = _num(data, f"{c}.bed_slope")
            z_down = _num(data, f"{c}.bed_elevation_m")
            secs = []
            for j in range(n):
                s = length * j / (n - 1)
                off, elev = _trapezoid(data, z_down + slope * (length - s))
                secs.append(Section(s, off, elev, f"XS{j}"))
            return Reach(Centerline(_generated_centerline(data)), tuple(secs))
        if kind == "files":
            return _reach_from_files(data)
    except ChannelError as exc:
        raise ScenarioInputError(f"geometry: {exc}") from None
    raise ScenarioInputError(f"geometry.kind = {kind!r}, expected 'generated' or 'files'")


# ------------------------------------------------------------------ structures
@dataclass(frozen=True)
class Piers:
    centres_xy_m: np.ndarray     # (P, 2)
    radius_m: np.ndarray         # (P,)
    z_bed_m: np.ndarray          # (P,)
    z_top_m: np.ndarray          # (P,)

    @property
    def count(self) -> int:
        return int(self.radius_m.size)


def design_names(data: Mapping) -> list[str]:
    return sorted(_get(data, "designs", {}))


def piers_of_design(data: Mapping, design: str | None, reach: Reach) -> Piers:
    """The design's piers (none for the spin-up and the baseline), from the bed to well above
    the sections' highest point."""
    empty = Piers(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0))
    if not design or design == "baseline":
        return empty
    designs = _get(data, "designs", {})
    if design not in designs:
        raise ScenarioInputError(f"design {design!r} is not in the scenario; its designs: "
                                 f"{', '.join(sorted(designs)) or '(none)'}")
    piers = designs[design].get("piers", [])
    if not piers:
        return empty
    xy = np.array([[_num(p, "x_m"), _num(p, "y_m")] for p in piers])
    r = np.array([0.5 * _num(p, "diameter_m") for p in piers])
    s, n = reach.centerline.project(xy)
    bed = bed_elevation(reach.centerline, reach.sections, s, n)
    if not np.all(np.isfinite(bed)):
        k = int(np.flatnonzero(~np.isfinite(bed))[0])
        raise ScenarioInputError(f"designs.{design}.piers[{k}] at ({xy[k, 0]:g}, {xy[k, 1]:g}) "
                                 "m is not on the channel's sections")
    return Piers(xy, r, bed, np.full(r.size, reach.top_m + PIER_TOP_MARGIN_M))


@dataclass(frozen=True)
class Plates:
    """Booms and gates (DESIGN section 2): per plate its triangles (T, 3, 3) from below the bed
    to above the sections' highest point, and the point its overturning moment is taken about
    (the bed under the plate's middle)."""
    triangles_m: tuple[np.ndarray, ...]
    base_m: np.ndarray           # (Q, 3)

    @property
    def count(self) -> int:
        return len(self.triangles_m)


# Plates reach from this far below the reach's lowest bed point, so no floe slips under one.
PLATE_BOTTOM_MARGIN_M = 1.0


def plates_of_design(data: Mapping, design: str | None, reach: Reach) -> Plates:
    """The design's plates (none for the spin-up and the baseline): ``kind = "points"`` a plate
    between two plan points; ``kind = "across"`` one along the section line at ``station_m``,
    between the given offsets or from the lofted section's left end to its right end."""
    empty = Plates((), np.zeros((0, 3)))
    if not design or design == "baseline":
        return empty
    plates = _get(data, f"designs.{design}", {}).get("plates", [])
    if not plates:
        return empty
    cl, secs = reach.centerline, reach.sections
    bottom = float(min(s.elevation_m.min() for s in secs)) - PLATE_BOTTOM_MARGIN_M
    top = reach.top_m + PIER_TOP_MARGIN_M
    tris, bases = [], []
    for i, q in enumerate(plates):
        key = f"designs.{design}.plates[{i}]"
        kind = q.get("kind", "points")
        try:
            if kind == "points":
                ends = np.array([[_num(q, "x1_m"), _num(q, "y1_m")],
                                 [_num(q, "x2_m"), _num(q, "y2_m")]])
                if np.array_equal(ends[0], ends[1]):
                    raise ScenarioInputError(f"{key}: the two ends are the same point")
                v = np.array([[*ends[0], bottom], [*ends[1], bottom], [*ends[1], top],
                              [*ends[0], top]])
                t = v[np.array([[0, 1, 2], [0, 2, 3]])]
                mid = ends.mean(axis=0)
            elif kind == "across":
                st = _num(q, "station_m")
                lo, hi = q.get("offset_left_m"), q.get("offset_right_m")
                if lo is None and hi is None:
                    surf = gate_across(cl, secs, st, top)
                else:
                    ext = _lateral_extent_at(reach, st)
                    left = _num(q, "offset_left_m") if lo is not None else ext[0]
                    right = _num(q, "offset_right_m") if hi is not None else ext[1]
                    surf = boom_plate(cl, st, left, right, bottom, top)
                t = surf.vertices_m[surf.triangles]
                mid = surf.vertices_m[:, :2].mean(axis=0)
            else:
                raise ScenarioInputError(f"{key}.kind = {kind!r}, expected 'points' or 'across'")
        except ChannelError as exc:
            raise ScenarioInputError(f"{key}: {exc}") from None
        s, n = cl.project(mid.reshape(1, 2))
        z = bed_elevation(cl, secs, s, n)
        tris.append(np.ascontiguousarray(t, dtype=float))
        bases.append([mid[0], mid[1], float(z[0]) if np.isfinite(z[0]) else bottom])
    return Plates(tuple(tris), np.array(bases, dtype=float))


def _lateral_extent_at(reach: Reach, station_m: float) -> tuple[float, float]:
    st = reach.stations_m
    ext = reach.lateral_extent_m
    return float(np.interp(station_m, st, ext[:, 0])), float(np.interp(station_m, st, ext[:, 1]))


def bridge_line_station_m(data: Mapping, reach: Reach) -> float:
    """``spinup.structure_station_m``, else the most upstream front of any design's pier or
    plate, else the reach's downstream end (the protocol's bridge_line_station_m)."""
    given = _get(data, "spinup.structure_station_m", None)
    if given is not None:
        return _num(data, "spinup.structure_station_m")
    fronts: list[float] = []
    for d in _get(data, "designs", {}).values():
        for p in d.get("piers", []):
            s, _ = reach.centerline.project(np.array([[_num(p, "x_m"), _num(p, "y_m")]]))
            fronts.append(float(s[0]) - 0.5 * _num(p, "diameter_m"))
        for q in d.get("plates", []):
            if q.get("kind", "points") == "points":
                s, _ = reach.centerline.project(np.array([[q["x1_m"], q["y1_m"]],
                                                          [q["x2_m"], q["y2_m"]]], dtype=float))
                fronts.append(float(np.min(s)))
            else:
                fronts.append(_num(q, "station_m"))
    fronts = [f for f in fronts if math.isfinite(f)]
    return min(fronts) if fronts else float(reach.stations_m[-1])


# ------------------------------------------------------------------ the engine
def _require(engine: Any, name: str, what: str) -> Any:
    method = getattr(engine, name, None)
    if method is None:
        raise MissingPhysicsError(f"this build of floejam.dem has no Engine.{name} ({what}); "
                                  "the DEM cannot do this without it")
    return method


def _law_name(data: Mapping, laws: list[dict]) -> str:
    law = _get(data, "contact.law", "seed")
    names = [entry["name"] for entry in laws]
    if law == "lammps_hooke_history":
        wanted = [n for n in names if "hooke" in n and "lammps" in n]
    elif law == "seed":
        wanted = [n for n in names if n.split("/")[0] == "seed" or n == "seed"
                  or "seed" in n.split("/")]
    else:
        raise ScenarioInputError(f"contact.law = {law!r}, expected 'seed' or "
                                 "'lammps_hooke_history'")
    if not wanted:
        raise MissingPhysicsError(f"contact.law = {law!r}: the engine's registry has no such "
                                  f"law (it lists {', '.join(names)})")
    return wanted[0]


def _law_params(data: Mapping, law: dict, h_min_m: float, m_min_kg: float) -> dict:
    """The scenario's contact keys in the parameters the law lists. The LAMMPS law takes one
    stiffness and a damping rate per unit effective mass, so they are set for the thinnest and
    lightest pair of floes (E_contact h_min, the damping ratio of that pair)."""
    kn = _num(data, "contact.stiffness_modulus_pa", 1e7) * h_min_m
    zeta = _num(data, "contact.damping_ratio", 0.9)
    meff = 0.5 * m_min_kg
    offered = {
        "kn": kn, "kt": _num(data, "contact.tangential_stiffness_ratio", 0.6) * kn,
        "gamma_n": 2.0 * zeta * math.sqrt(kn / meff) if meff > 0 else 0.0,
        "mu": _num(data, "contact.friction_floe", 0.5),
        "stiffness_modulus_pa": _num(data, "contact.stiffness_modulus_pa", 1e7),
        "E_contact": _num(data, "contact.stiffness_modulus_pa", 1e7),
        "tangential_stiffness_ratio": _num(data, "contact.tangential_stiffness_ratio", 0.6),
        "kt_ratio": _num(data, "contact.tangential_stiffness_ratio", 0.6),
        "damping_ratio": zeta,
        "friction_floe": _num(data, "contact.friction_floe", 0.5),
        "friction_pier": _num(data, "contact.friction_pier", 0.5),
        "friction_bed": _num(data, "contact.friction_bed", 0.5),
        "pier_friction": _num(data, "contact.friction_pier", 0.5),
        "bed_friction": _num(data, "contact.friction_bed", 0.5),
        "fast_path": 1.0 if _flag(data, "contact.horizontal_fast_path", True) else 0.0,
    }
    listed = [p["name"] if isinstance(p, Mapping) else str(p) for p in law.get("parameters", [])]
    return {k: v for k, v in offered.items() if k in listed}


def fluid_switches(data: Mapping) -> dict:
    """The scenario's ``[fluid]`` table in the names ``Engine.set_fluid`` takes."""
    return {
        "water_density_kg_m3": _num(data, "fluid.water_density_kg_m3", 1000.0),
        "cd_normal": _num(data, "fluid.drag_normal", 1.17),
        "cd_tangential": _num(data, "fluid.drag_tangential", 0.1),
        "drag_convention": str(_get(data, "fluid.drag_convention", "standard")),
        "froude_krylov": _flag(data, "fluid.froude_krylov", False),
        "added_mass": _flag(data, "fluid.added_mass", True),
        "radiation_damping": _flag(data, "fluid.radiation_damping", True),
        "vertical_water_velocity": _flag(data, "fluid.vertical_drag", True),
        "update_interval_s": _interval(data, "fluid.update_interval_s", FLUID_UPDATE_INTERVAL_S),
    }


#: Default time between the fluid loads' evaluations (s; scenario key fluid.update_interval_s).
FLUID_UPDATE_INTERVAL_S = 0.01


def _interval(data: Mapping, dotted: str, default: float) -> float:
    v = _num(data, dotted, default)
    if not 0.0 <= v <= 1.0:
        raise ScenarioInputError(f"{dotted} = {v!r}, expected a time from 0 to 1 s")
    return v


def fluid_update_steps(interval_s: float, dt_s: float) -> int:
    """The fluid update interval in whole steps of ``dt_s`` (rounded down, at least 1)."""
    if interval_s <= 0.0:
        return 1
    return max(1, int(math.floor(interval_s / dt_s * (1.0 + 1e-12))))


def engine_fluid_settings(fluid: Mapping, dt_s: float) -> dict:
    """The scenario's fluid switches as ``Engine.set_fluid`` takes them at the step ``dt_s``."""
    out = {k: v for k, v in fluid.items() if k != "update_interval_s"}
    out["update_interval"] = fluid_update_steps(float(fluid.get("update_interval_s", 0.0)), dt_s)
    return out


# ------------------------------------------------------------------ the model
@dataclass
class Bookkeeping:
    """Floe counts of the protocol's dem_metrics; cumulative since configure, part of the
    state. ``out`` holds the ids taken out of the reach (passed or removed) with the reason."""
    placed: int = 0
    passed_downstream: int = 0
    removed_bank: int = 0
    removed_upstream: int = 0
    out: dict[int, str] = field(default_factory=dict)
    bridge_passed: set[int] = field(default_factory=set)
    bridge_passed_volume_m3: float = 0.0


class DemModel:
    """The DEM of one scenario (and design): an engine, the channel, the floes' bookkeeping."""

    def __init__(self, data: Mapping, design: str | None = None, *, engine_factory=None,
                 threads: int | None = None):
        from . import _core

        self.data = data
        self.design = design or None
        self.reach = reach_from_scenario(data)
        self.piers = piers_of_design(data, design, self.reach)
        self.plates = plates_of_design(data, design, self.reach)
        self.bridge_line_m = bridge_line_station_m(data, self.reach)
        self.seed = int(_get(data, "scenario.seed", 1))
        self.ice_density = _num(data, "ice.density_kg_m3", 917.0)
        self.fluid = fluid_switches(data)
        self.max_dt = _get(data, "contact.max_time_step_s", None)
        if self.max_dt is not None:
            self.max_dt = _num(data, "contact.max_time_step_s")
        self.pier_series_interval_s = _num(data, "outputs.pier_series_interval_s",
                                           DEFAULT_PIER_SERIES_INTERVAL_S)
        if not self.pier_series_interval_s > 0:
            raise ScenarioInputError(f"outputs.pier_series_interval_s = "
                                     f"{self.pier_series_interval_s!r}: expected a number > 0 (s)")
        self._window_series: dict[str, np.ndarray] | None = None
        self.particles_interval_s = _num(data, "outputs.particles_interval_s", 0.0)
        if not self.particles_interval_s >= 0:
            raise ScenarioInputError(f"outputs.particles_interval_s = "
                                     f"{self.particles_interval_s!r}: expected a number >= 0 (s; "
                                     "0 writes no particle frames)")
        # Build the layout now, so a bad [ice] table fails at configure, not in ICE_PLACED.
        try:
            self.layout = layout_mod.layout_from_scenario(_get(data, "ice"), self.seed)
        except layout_mod.LayoutError as exc:
            raise ScenarioInputError(f"ice: {exc}") from None
        self.laws = _core.contact_laws()
        law = _law_name(data, self.laws)
        spec = next(entry for entry in self.laws if entry["name"] == law)
        r1, r2 = self.layout.core_radius_m, self.layout.dilation_radius_m
        k = int(np.argmin(layout_mod.floe_volume_m3(r1, r2))) if r1.size else 0
        m_min = float(layout_mod.floe_volume_m3(r1[k], r2[k])) * self.ice_density if r1.size \
            else 0.0
        h_min = float(2.0 * r2.min()) if r2.size else 1.0
        make = engine_factory or _core.Engine
        # 0: OpenMP's default (OMP_NUM_THREADS, else one per core)
        threads = int(_get(data, "run.dem_threads", 0)) if threads is None else threads
        self.engine = make(dt_s=self.max_dt or EMPTY_TIME_STEP_S, contact_law=law,
                           law_params=_law_params(data, spec, h_min, m_min),
                           gravity=(0.0, 0.0, -GRAVITY_M_S2), threads=threads)
        self.book = Bookkeeping()
        self.laid_out = False             # the layout has been placed (whatever it kept)
        self._structures_added = False
        self._volume = {}                 # id -> solid volume of the floe (m3)

    # ------------------------------------------------------------ geometry of the model
    @property
    def n_sections(self) -> int:
        return len(self.reach.sections)

    @property
    def stations_m(self) -> np.ndarray:
        return self.reach.stations_m

    @property
    def n_piers(self) -> int:
        return self.piers.count

    @property
    def n_plates(self) -> int:
        return self.plates.count

    @property
    def n_structures(self) -> int:
        """Rows of the pier_loads block: the design's piers, then its plates."""
        return self.piers.count + self.plates.count

    @property
    def has_floes(self) -> bool:
        return self.engine.n_bodies > 0

    def _add_structures(self) -> None:
        """Bed, banks and piers go into the engine with the first floes: an engine without
        floes needs no contact partner, so the spin-up's first windows need none of them."""
        if self._structures_added:
            return
        eng = self.engine
        self._set_fluid()
        surf = bed_surface(self.reach.centerline, self.reach.sections)
        _require(eng, "add_triangles", "the bed and banks")(
            np.ascontiguousarray(surf.vertices_m[surf.triangles]))
        self._add_piers()
        self._add_plates()
        self._structures_added = True

    def _add_plates(self) -> None:
        """The design's plates, each one structure of the engine whose loads it sums."""
        for tris, base in zip(self.plates.triangles_m, self.plates.base_m):
            _require(self.engine, "add_plate", "the design's booms and gates")(
                tris, np.ascontiguousarray(base))

    def _add_piers(self) -> None:
        """The design's piers, with the engine recording their loads every step (the window's
        peak vector and impulse are taken from that series, see :meth:`pier_loads`)."""
        if not self.n_piers:
            return
        eng = self.engine
        _require(eng, "add_piers", "the design's piers")(
            self.piers.centres_xy_m, self.piers.radius_m, self.piers.z_bed_m, self.piers.z_top_m)
        _require(eng, "set_pier_series_interval", "the per-step pier loads")(1)

    def _set_fluid(self) -> None:
        """The centerline and the fluid switches: configuration, which the engine's snapshot
        does not carry, so they are set again after a restore."""
        eng = self.engine
        _require(eng, "set_centerline", "the centerline the fluid forces follow")(
            np.ascontiguousarray(self.reach.centerline.xy))
        _require(eng, "set_fluid", "the fluid-force settings")(**engine_fluid_settings(self.fluid, eng.dt_s))

    # ------------------------------------------------------------ ICE_PLACED
    #: Engine methods floes need, beyond the engine's first part (docs/dem.md): what they do.
    FLOE_PHYSICS = {
        "set_centerline": "the centerline the fluid forces follow",
        "set_flow_window": "the water around the floes over a window",
        "set_fluid": "the fluid-force settings",
        "set_horizontal_hold": "holding floes horizontally during the spin-up",
        "fluid_drag_forces": "the water's drag on each floe",
        "add_triangles": "the bed and banks",
        "add_piers": "the design's piers",
        "pier_load_window": "the loads on the piers",
        "set_pier_series_interval": "the per-step pier loads",
        "take_pier_series": "the per-step pier loads",
        "pier_loads": "the pier loads of the last step",
        "add_plate": "the design's booms and gates",
        "plate_load_window": "the loads on the plates",
    }

    def missing_physics(self) -> list[str]:
        """The engine methods of :attr:`FLOE_PHYSICS` this build lacks (piers' only with piers)."""
        pier_only = ("add_piers", "pier_load_window", "set_pier_series_interval",
                     "take_pier_series", "pier_loads")
        plate_only = ("add_plate", "plate_load_window")
        need = [k for k in self.FLOE_PHYSICS if (self.n_piers or k not in pier_only)
                and (self.n_plates or k not in plate_only)]
        return [k for k in need if not hasattr(self.engine, k)]

    def place_floes(self, stage_m: np.ndarray) -> dict:
        """Lay out the scenario's floes, clipped to the channel at the given stages and placed
        at their equilibrium draft; returns how many were kept and discarded."""
        if self.laid_out:
            raise RuntimeError("the floes are placed already")
        missing = self.missing_physics()
        if missing:
            raise MissingPhysicsError(
                "floes cannot be placed: this build of floejam.dem has no "
                + ", ".join(f"Engine.{k} ({self.FLOE_PHYSICS[k]})" for k in missing))
        stage = np.asarray(stage_m, dtype=float)
        if stage.shape != (self.n_sections,):
            raise ValueError(f"stage_m: {stage.shape}, expected ({self.n_sections},)")
        try:
            placed = layout_mod.place_from_scenario(
                self.layout, _get(self.data, "ice"), self.reach.centerline, self.reach.sections,
                (self.stations_m, stage), water_density_kg_m3=self.fluid["water_density_kg_m3"])
        except layout_mod.LayoutError as exc:
            raise ScenarioInputError(f"ice.rectangle: {exc}") from None
        self._add_structures()
        lay = placed.layout
        if lay.count:
            # The engine refuses floes its current step would make unstable; their stable step
            # is known once they are in, so they go in under a step far below any contact's.
            self.engine.set_time_step(PROVISIONAL_TIME_STEP_S)
            self.engine.add_floes(**lay.engine_arrays(self.ice_density))
            self._fit_time_step()
        self.book.placed = lay.count
        self.laid_out = True
        vol = layout_mod.floe_volume_m3(lay.core_radius_m, lay.dilation_radius_m)
        self._volume = {int(i): float(v) for i, v in zip(range(lay.count), vol)}
        return {"placed": lay.count, **placed.discarded}

    def _fit_time_step(self) -> None:
        info = self.engine.stable_time_step()
        dt = float(info["dt_max_s"])
        if self.max_dt is not None:
            dt = min(dt, self.max_dt)
        self.engine.set_time_step(dt)

    # ------------------------------------------------------------ a window
    def advance(self, flow_start: Mapping, flow_end: Mapping, dt_s: float,
                hold_horizontal: bool) -> int:
        """Advance the engine by ``dt_s`` (a whole number of its steps, the step shortened if
        need be) with the flow linear in time from ``flow_start`` to ``flow_end``."""
        eng = self.engine
        steps = max(1, int(math.ceil(dt_s / eng.dt_s * (1.0 - 1e-12))))
        if self.has_floes:
            if flow_start is None or flow_end is None:
                raise RuntimeError("the floes need the flow at the window's start and end")
            h = dt_s / steps
            if h != eng.dt_s:
                eng.set_time_step(h)
            # The fluid loads of the last evaluation are not in the engine's snapshot, and
            # the vertical water velocity (d stage / dt) changes at a window boundary, so every
            # window starts with the loads evaluated afresh under its own flow: a restored
            # engine then continues exactly as the uninterrupted one.
            self._set_fluid()
            t0 = float(eng.time_s)
            t1 = t0 + steps * eng.dt_s
            _require(eng, "set_horizontal_hold", "holding floes horizontally during the "
                     "spin-up")(bool(hold_horizontal))
            st = np.ascontiguousarray(self.stations_m)
            _require(eng, "set_flow_window", "the water around the floes over a window")(
                t0, t1, st,
                np.ascontiguousarray(flow_start["stage_m"], dtype=float),
                np.ascontiguousarray(flow_end["stage_m"], dtype=float),
                np.ascontiguousarray(flow_start["under_ice_velocity_ms"], dtype=float),
                np.ascontiguousarray(flow_end["under_ice_velocity_ms"], dtype=float))
        else:
            # No floes: nothing to move; the clock advances by the window.
            h = dt_s / steps
            if h != eng.dt_s:
                eng.set_time_step(h)
        loads_from = None
        if self.n_piers and self._structures_added:
            loads_from = (float(eng.time_s), np.array(eng.pier_loads()["force_N"], dtype=float))
        eng.run(steps)
        if loads_from is not None:
            self._window_loads = self._series_loads(*loads_from)
        self._account()
        return steps

    def _series_loads(self, t0: float, f0: np.ndarray) -> dict:
        """Per pier over the window, from the engine's per-step series: the force vector at the
        step its magnitude peaked, and the trapezoidal integral of the magnitude (the engine's
        own impulse is of the vector, the same rule)."""
        P = self.n_piers
        rows = np.asarray(self.engine.take_pier_series(), dtype=float).reshape(-1, 1 + 6 * P)
        t = np.concatenate([[t0], rows[:, 0]])
        f = np.concatenate([f0.reshape(1, P, 3), rows[:, 1:].reshape(-1, P, 6)[:, :, :3]])
        mag = np.linalg.norm(f, axis=2)                       # (K + 1, P)
        impulse = np.sum(0.5 * np.diff(t)[:, None] * (mag[1:] + mag[:-1]), axis=0)
        self._window_series = self._sampled_series(t0, rows)
        if rows.shape[0] == 0:
            return {"peak": np.zeros((P, 3)), "peak_magnitude": np.zeros(P), "impulse": impulse}
        k = np.argmax(mag[1:], axis=0) + 1
        return {"peak": f[k, np.arange(P)], "peak_magnitude": mag[k, np.arange(P)],
                "impulse": impulse}

    def _sampled_series(self, t0: float, rows: np.ndarray) -> dict[str, np.ndarray]:
        """The window's per-step series thinned to the scenario's interval: for each multiple of
        ``outputs.pier_series_interval_s``, the step whose end is nearest to it (every step when
        the interval is shorter than the step). Chosen by the engine's clock alone, so a restored
        run samples the same steps; long format, one row per (sample, pier)."""
        P = self.n_piers
        t = rows[:, 0]
        before = np.concatenate([[t0], t[:-1]])
        # A multiple in (t_prev + h/2, t + h/2] is nearest to t. The half step also keeps a
        # multiple at a window's end in that window when the clock, a sum of many steps, reads
        # a little short of it (5e-9 s after 700,000 steps in the default scenario).
        iv = self.pier_series_interval_s
        half = 0.5 * float(self.engine.dt_s)
        keep = np.floor((t + half) / iv) > np.floor((before + half) / iv)
        picked = rows[keep].reshape(-1, 1 + 6 * P)
        per = picked[:, 1:].reshape(-1, P, 6)
        out = {"t_s": np.repeat(picked[:, 0], P),
               "pier": np.tile(np.arange(P, dtype=float), picked.shape[0])}
        for d, c in enumerate("xyz"):
            out[f"force_{c}_N"] = per[:, :, d].reshape(-1)
            out[f"moment_{c}_Nm"] = per[:, :, 3 + d].reshape(-1)
        return out

    def pier_series(self) -> dict[str, np.ndarray]:
        """The full-rate pier loads of the window since the last call (the protocol's
        pier_series fields): empty without piers or before the piers are in the engine."""
        s, self._window_series = self._window_series, None
        if s is None:
            return {k: np.zeros(0) for k in PIER_SERIES_FIELDS}
        return {k: s[k] for k in PIER_SERIES_FIELDS}

    # ------------------------------------------------------------ particle frames
    def frame_due(self, t_end_s: float, window_s: float) -> bool:
        """Whether the window ending at ``t_end_s`` ends on a multiple of
        ``outputs.particles_interval_s`` (to half a window: the clock is a sum of steps)."""
        iv = self.particles_interval_s
        if not iv > 0 or not self.has_floes:
            return False
        k = round(t_end_s / iv)
        return k >= 1 and abs(t_end_s - k * iv) <= 0.5 * window_s

    def floe_states(self, t_end_s: float, window_s: float) -> dict[str, np.ndarray]:
        """The protocol's floe_states at the end of a window: every floe in the engine (the
        reach: floes taken out are removed) at a window that :meth:`frame_due`, else zero
        rows. The loads are those of the last force evaluation; the fluid's of its last
        evaluation, which the update interval makes the run's last step."""
        if not self.frame_due(t_end_s, window_s):
            return {k: np.zeros(0) for k in FLOE_STATE_FIELDS}
        eng = self.engine
        ids = np.asarray(eng.ids, dtype=np.int64)
        n = ids.size
        pos = np.asarray(eng.positions, dtype=float).reshape(n, 3)
        q = np.asarray(eng.orientations, dtype=float).reshape(n, 4)
        vel = np.asarray(eng.velocities, dtype=float).reshape(n, 3)
        rim = np.asarray(eng.dilations, dtype=float)
        s, off = self._channel_coordinates()
        tangent = np.asarray(self.reach.centerline.tangent_at(s), dtype=float).reshape(n, 2)
        out = {"floe_id": ids.astype(float), "x_m": pos[:, 0], "y_m": pos[:, 1],
               "z_m": pos[:, 2], "radius_m": np.asarray(eng.core_radii, dtype=float) + rim,
               "thickness_m": 2.0 * rim,
               "volume_m3": np.array([self._volume.get(int(i), np.nan) for i in ids]),
               "station_m": s, "offset_m": off,
               "flow_direction_x": tangent[:, 0], "flow_direction_y": tangent[:, 1]}
        for d, c in enumerate("wxyz"):
            out[f"orientation_{c}"] = q[:, d]
        for d, c in enumerate("xyz"):
            out[f"velocity_{c}_ms"] = vel[:, d]
        floe, upstream, structure, pier = self._contact_loads(ids, s)
        drag = self._fluid_rows("fluid_drag_forces", n)
        fluid = self._fluid_rows("fluid_forces", n)
        for name, v in (("floe_contact", floe), ("upstream_contact", upstream),
                        ("structure_contact", structure), ("drag", drag), ("fluid", fluid)):
            for d, c in enumerate("xyz"):
                out[f"{name}_force_{c}_N"] = v[:, d]
        out["pier_contact"] = pier
        return {k: np.ascontiguousarray(out[k], dtype=float) for k in FLOE_STATE_FIELDS}

    def _fluid_rows(self, name: str, n: int) -> np.ndarray:
        v = np.asarray(getattr(self.engine, name), dtype=float)
        return v.reshape(n, 3) if v.size == 3 * n else np.zeros((n, 3))

    def _contact_loads(self, ids: np.ndarray, station_m: np.ndarray):
        """Per floe (rows in ``ids`` order): the force from other floes, its part from floes
        whose centres lie upstream (smaller station), the force from structures, and 1 + the
        pier pressing hardest (0: none)."""
        eng = self.engine
        n = ids.size
        floe, upstream, structure = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        c = eng.contacts()
        a = np.searchsorted(ids, np.asarray(c["id_a"], dtype=np.int64))
        b_id = np.asarray(c["id_b"], dtype=np.int64)
        f = np.asarray(c["force_on_a_N"], dtype=float).reshape(-1, 3)
        wall = b_id < 0                      # a plane wall of a law without structure contacts
        np.add.at(structure, a[wall], f[wall])
        a, b, f = a[~wall], np.searchsorted(ids, b_id[~wall]), f[~wall]
        np.add.at(floe, a, f)
        np.add.at(floe, b, -f)
        a_up = station_m[b] < station_m[a]   # b lies upstream of a: b presses on a's upstream side
        np.add.at(upstream, a[a_up], f[a_up])
        b_up = station_m[a] < station_m[b]
        np.add.at(upstream, b[b_up], -f[b_up])
        pier = np.zeros(n)
        if hasattr(eng, "structure_contacts") and self._structures_added:
            sc = eng.structure_contacts()
            r = np.searchsorted(ids, np.asarray(sc["id"], dtype=np.int64))
            fs = np.asarray(sc["force_on_floe_N"], dtype=float).reshape(-1, 3)
            np.add.at(structure, r, fs)
            on_pier = np.asarray(sc["kind"]) == 1
            best = np.zeros(n)
            mag = np.linalg.norm(fs, axis=1)
            for row, k, m in zip(r[on_pier], np.asarray(sc["index"])[on_pier], mag[on_pier]):
                if m > best[row] or pier[row] == 0:
                    best[row], pier[row] = m, float(k) + 1.0
        return floe, upstream, structure, pier

    # ------------------------------------------------------------ floes in and out of the reach
    def _channel_coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(self.engine.positions)
        if p.shape[0] == 0:
            return np.zeros(0), np.zeros(0)
        return self.reach.centerline.project(p[:, :2])

    def _in_reach(self) -> np.ndarray:
        ids = np.asarray(self.engine.ids)
        return np.array([int(i) not in self.book.out for i in ids], dtype=bool)

    def _account(self) -> None:
        """Take out of the reach (once, with the reason) the floes whose centre has crossed an
        end or a bank, count the first crossing of the bridge line, and remove the floes taken
        out from the engine: outside the reach there is no flow to carry them, and the counts
        (in the reach, passed, removed) then add up to the floes placed with the engine holding
        exactly those in the reach."""
        if not self.has_floes:
            return
        left = self._mark_out()
        if left:
            _require(self.engine, "remove_floes", "taking floes that left the reach out of "
                     "the engine")(np.array(sorted(left), dtype=np.int64))

    def _mark_out(self) -> list[int]:
        """The bookkeeping of :meth:`_account`; returns the ids taken out in this call."""
        left: list[int] = []
        s, n = self._channel_coordinates()
        ids = np.asarray(self.engine.ids)
        secs = self.reach.sections
        st = self.stations_m
        lo = np.interp(s, st, [x.offset_m[0] for x in secs])
        hi = np.interp(s, st, [x.offset_m[-1] for x in secs])
        for k, fid in enumerate(ids.tolist()):
            if fid in self.book.out:
                continue
            if not np.isfinite(s[k]) or not (lo[k] <= n[k] <= hi[k]):
                if np.isfinite(s[k]) and s[k] > st[-1]:
                    reason = "downstream"
                elif np.isfinite(s[k]) and s[k] < st[0]:
                    reason = "upstream"
                else:
                    reason = "bank"
            elif s[k] > st[-1]:
                reason = "downstream"
            elif s[k] < st[0]:
                reason = "upstream"
            else:
                reason = ""
            if np.isfinite(s[k]) and s[k] > self.bridge_line_m and \
                    fid not in self.book.bridge_passed:
                self.book.bridge_passed.add(fid)
                self.book.bridge_passed_volume_m3 += self._volume.get(fid, 0.0)
            if reason:
                self.book.out[fid] = reason
                left.append(fid)
                if reason == "downstream":
                    self.book.passed_downstream += 1
                elif reason == "upstream":
                    self.book.removed_upstream += 1
                else:
                    self.book.removed_bank += 1
        return left

    # ------------------------------------------------------------ outputs
    def ice_statistics(self, flow: Mapping, porosity_report_fraction: float,
                       ice_velocity_is_water_velocity: bool) -> dict[str, np.ndarray]:
        """The protocol's ice_statistics per section at the end of the window, for the stage
        of ``flow``; reported porosity 1 - f (1 - p); with the flag set the ice velocity is the
        water velocity and the drag on the ice zero, so the flow feels neither."""
        J = self.n_sections
        stage = np.asarray(flow["stage_m"], dtype=float) if flow is not None else None
        keep = self._in_reach() if self.has_floes else np.zeros(0, dtype=bool)
        if not keep.any():
            out = {f: np.zeros(J) for f in section_stats.FIELDS}
            out["porosity"][:] = 1.0
            out["reported_porosity"][:] = 1.0
            return out
        if stage is None:
            raise RuntimeError("ice statistics of floes need the stage, and no flow has come")
        eng = self.engine
        drag = np.asarray(_require(eng, "fluid_drag_forces", "the water's drag on each floe"))
        drag = drag[keep]
        out = section_stats.section_statistics(
            self.reach.centerline, self.stations_m, stage, self.reach.lateral_extent_m,
            centre_m=np.asarray(eng.positions)[keep], quat=np.asarray(eng.orientations)[keep],
            core_radius_m=np.asarray(eng.core_radii)[keep],
            dilation_m=np.asarray(eng.dilations)[keep], mass_kg=np.asarray(eng.masses)[keep],
            velocity_ms=np.asarray(eng.velocities)[keep], water_drag_N=drag)
        out = {k: np.array(v, dtype=float) for k, v in out.items()}
        f = float(porosity_report_fraction)
        out["reported_porosity"] = np.clip(1.0 - f * (1.0 - out["porosity"]), 0.0, 1.0)
        if ice_velocity_is_water_velocity:
            has = out["ice_mass_per_length_kgpm"] > 0
            u = np.asarray(flow["under_ice_velocity_ms"], dtype=float)
            out["ice_velocity_ms"] = np.where(has, u, 0.0)
            out["water_drag_per_length_Npm"] = np.zeros(J)
        return out

    def pier_loads(self) -> dict[str, np.ndarray]:
        """Per structure over the window since the last call, the protocol's pier_loads
        fields: the design's piers, then its plates (booms and gates, :meth:`plate_loads`)."""
        piers = self._pier_rows()
        plates = self.plate_loads()
        return {k: np.concatenate([piers[k], plates[k]]) for k in PIER_FIELDS}

    def plate_loads(self) -> dict[str, np.ndarray]:
        """Per plate over the window since the last call, in the pier_loads fields: the mean
        force vector, the force vector at the step its magnitude peaked, the time integral of
        the magnitude (as the piers'), the largest overturning moment about the bed under the
        plate's middle."""
        Q = self.n_plates
        if Q == 0 or not self._structures_added:
            return {k: np.zeros(Q) for k in PIER_FIELDS}
        w = _require(self.engine, "plate_load_window", "the loads on the plates")(reset=True)
        mean = np.asarray(w["mean_force_N"], dtype=float).reshape(Q, 3)
        peak = np.asarray(w["peak_force_N"], dtype=float).reshape(Q, 3)
        return {"mean_force_x_N": mean[:, 0], "mean_force_y_N": mean[:, 1],
                "mean_force_z_N": mean[:, 2], "max_force_x_N": peak[:, 0],
                "max_force_y_N": peak[:, 1], "max_force_z_N": peak[:, 2],
                "impulse_Ns": np.asarray(w["magnitude_impulse_Ns"], dtype=float),
                "max_overturning_moment_Nm": np.asarray(w["max_moment_Nm"], dtype=float)}

    def _pier_rows(self) -> dict[str, np.ndarray]:
        P = self.n_piers
        if P == 0 or not self._structures_added:
            # No pier, or piers and not yet a floe in the engine (the structures go in with
            # the first floes): no contact, so the loads are exactly zero.
            return {k: np.zeros(P) for k in PIER_FIELDS}
        w = _require(self.engine, "pier_load_window", "the loads on the piers")(reset=True)
        mean = np.asarray(w["mean_force_N"], dtype=float).reshape(P, 3)
        s = getattr(self, "_window_loads", None)
        if s is None:
            raise RuntimeError("pier loads asked before a window with piers has been advanced")
        self._window_loads = None
        # The engine keeps the window's largest |force| itself; the series must agree with it.
        if not np.array_equal(np.asarray(w["max_force_N"], dtype=float), s["peak_magnitude"]):
            raise RuntimeError(f"the pier series' peak forces {s['peak_magnitude'].tolist()} N "
                               f"differ from the engine's window maxima "
                               f"{np.asarray(w['max_force_N']).tolist()} N")
        return {"mean_force_x_N": mean[:, 0], "mean_force_y_N": mean[:, 1],
                "mean_force_z_N": mean[:, 2], "max_force_x_N": s["peak"][:, 0],
                "max_force_y_N": s["peak"][:, 1], "max_force_z_N": s["peak"][:, 2],
                "impulse_Ns": s["impulse"],
                "max_overturning_moment_Nm": np.asarray(w["max_moment_Nm"], dtype=float)}

    def metrics(self) -> dict[str, float]:
        """The protocol's dem_metrics at the end of the window."""
        eng = self.engine
        b = self.book
        keep = self._in_reach() if self.has_floes else np.zeros(0, dtype=bool)
        vz = hs = 0.0
        edge = float(self.stations_m[0])
        if keep.any():
            v = np.asarray(eng.velocities)[keep]
            vz = float(np.max(np.abs(v[:, 2])))
            hs = float(np.max(np.hypot(v[:, 0], v[:, 1])))
            s, _ = self._channel_coordinates()
            edge = float(np.max(s[keep] + np.asarray(eng.radii)[keep]))
        stable = eng.stable_time_step()["dt_max_s"] if self.has_floes else eng.dt_s
        return {
            "floes_in_reach": float(keep.sum()), "floes_placed": float(b.placed),
            "floes_passed_downstream": float(b.passed_downstream),
            "floes_removed_bank": float(b.removed_bank),
            "floes_removed_upstream": float(b.removed_upstream),
            "max_vertical_floe_speed_ms": vz, "max_horizontal_floe_speed_ms": hs,
            "leading_edge_station_m": edge, "bridge_line_station_m": float(self.bridge_line_m),
            "bridge_passed_floes": float(len(b.bridge_passed)),
            "bridge_passed_solid_ice_volume_m3": float(b.bridge_passed_volume_m3),
            "engine_steps": float(eng.step_count), "time_step_s": float(eng.dt_s),
            "stable_time_step_s": float(min(stable, 1e300)),
        }

    # ------------------------------------------------------------ state
    def snapshot(self) -> dict:
        """The engine's snapshot and the bookkeeping; restores bit for bit."""
        b = self.book
        return {"version": STATE_VERSION, "engine": bytes(self.engine.snapshot()),
                "placed": b.placed, "passed_downstream": b.passed_downstream,
                "removed_bank": b.removed_bank, "removed_upstream": b.removed_upstream,
                "out": [[k, v] for k, v in sorted(b.out.items())],
                "bridge_passed": sorted(b.bridge_passed),
                "bridge_passed_volume_m3": b.bridge_passed_volume_m3,
                "structures_added": self._structures_added, "laid_out": self.laid_out,
                "volume": [[k, v] for k, v in sorted(self._volume.items())]}

    def restore(self, state: Mapping) -> None:
        if state.get("version") != STATE_VERSION:
            raise ValueError(f"DEM model state version {state.get('version')!r}, this model "
                             f"reads {STATE_VERSION}")
        eng = self.engine
        eng.restore(bytes(state["engine"]))
        if state["structures_added"]:
            # The engine's snapshot holds the bed, the banks and the piers it had; the
            # centerline and the fluid switches are set again, and a design run started from the
            # spin-up's state (no piers) gets the design's piers now.
            self._set_fluid()
            have = int(getattr(eng, "n_piers", 0))
            if have == 0:
                self._add_piers()
            elif have != self.n_piers:
                raise ValueError(f"the state holds {have} piers and design {self.design!r} has "
                                 f"{self.n_piers}; a state with piers restores only into its "
                                 "own design")
            have = int(getattr(eng, "n_plates", 0))
            if have == 0:
                self._add_plates()
            elif have != self.n_plates:
                raise ValueError(f"the state holds {have} plates and design {self.design!r} "
                                 f"has {self.n_plates}; a state with plates restores only into "
                                 "its own design")
            self._structures_added = True
        self.book = Bookkeeping(int(state["placed"]), int(state["passed_downstream"]),
                                int(state["removed_bank"]), int(state["removed_upstream"]),
                                {int(k): str(v) for k, v in state["out"]},
                                {int(i) for i in state["bridge_passed"]},
                                float(state["bridge_passed_volume_m3"]))
        self._volume = {int(k): float(v) for k, v in state["volume"]}
        self.laid_out = bool(state["laid_out"])


def model_from_scenario(data: Mapping, design: str | None = None, **kwargs) -> DemModel:
    """The DEM model of a resolved scenario (and design), without floes until
    :meth:`DemModel.place_floes`."""
    return DemModel(data, design, **kwargs)
