"""The jam and boom cases of ``floejam verify coupled`` (issue 9): the coupled model, both nodes
and the orchestrator over localhost Zenoh, on the scenario files in ``scenarios/``.

``JAM_CASES`` maps case id to ``case(figure_dir=None, full=False)``:

- ``coupled.pass_wide_piers``: 3 m floes at 62% pass two piers 11 floe diameters apart without
  an arch, in each of 3 layout seeds (``full``: 6).
- ``coupled.arching_threshold``: floes at 60% driven through the gap between two piers whose
  outer faces meet the banks: no arch in any of 5 seeds at floe size / gap = 0.1; an arch in
  most of 5 at 0.5 with friction 0.5, and fewer with friction 0 (Calkins & Ashton, CRREL 76-42);
  ``full``: 10 seeds per setting.
- ``coupled.boom_force``: the retaining force behind a boom levels off at the force balance of a
  Janssen-type accumulation, tau B^2 / (2 lambda k0), within 25% (``full``: 3 seeds).

What counts as an arch is a measured criterion on the DEM's metrics (:func:`arch_events`): after
the ice front has reached the structure line, no floe crosses that line for ``ARCH_HOLD_S``
while at least ``ARCH_UPSTREAM_FRACTION`` of the floes placed are still upstream of it.

A layout seed sets ``scenario.seed`` (the floes' yaw) and shifts the hexagonal lattice by a
random fraction of its spacing along and across the channel (:func:`seeded_scenario`): the
floes are axisymmetric, so the yaw alone would leave the contacts as they were.
"""
from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
ARCH_HOLD_S = 15.0
ARCH_UPSTREAM_FRACTION = 0.10
# A run that takes longer than this is stopped and the case fails saying so.
RUN_TIMEOUT_S = 900.0
WATER_DENSITY_KG_M3 = 1000.0
GRAVITY_M_S2 = 9.81
# The boom's force balance describes a single-layer cover: floes arriving at its upstream end stop
# edge to edge instead of being drawn under it while the Froude number of the flow there is below
# about 0.08 (Kivisild 1959; Pariset & Hausser 1961, the juxtaposition limit; the literature puts
# it between 0.08 and 0.1). The case takes the lower value and applies it to the flow under the
# accumulation, which is faster than the flow reaching it.
SINGLE_LAYER_FROUDE = 0.08
# The balance's plateau is reached within 5% after three e-folding lengths B / (2 lambda k0).
PLATEAU_EFOLDS = 3.0


class CaseRunError(RuntimeError):
    """A coupled run of a case did not complete; the message carries the end of its log."""


# ------------------------------------------------------------------ scenarios
def load_scenario(name: str) -> dict:
    import tomllib

    return tomllib.loads((SCENARIO_DIR / name).read_text())


def hexagonal_spacing_m(diameter_m: float, concentration: float) -> float:
    """Centre spacing a of a hexagonal array of disks of diameter d at plan concentration c:
    c = (pi d^2 / 4) / (a^2 sqrt(3) / 2)."""
    return math.sqrt(math.pi * diameter_m ** 2 / (2.0 * math.sqrt(3.0) * concentration))


def seeded_scenario(base: Mapping, seed: int, **contact: float) -> dict:
    """The scenario for one layout seed: ``scenario.seed``, the lattice shifted by
    (u a, v a sqrt(3)/2) with u, v uniform in [-1/2, 1/2) from the seed, and contact keys set."""
    import copy

    data = copy.deepcopy(dict(base))
    data["scenario"]["seed"] = int(seed)
    ice = data["ice"]
    d = float(ice["populations"][0]["diameter_m"])
    a = hexagonal_spacing_m(d, float(ice["concentration"]))
    rng = np.random.default_rng(1000 + int(seed))
    du, dv = rng.uniform(-0.5, 0.5, 2)
    rect = ice["rectangle"]
    rect["center_station_m"] = float(rect["center_station_m"]) + float(du) * a
    rect["center_offset_m"] = float(rect.get("center_offset_m", 0.0)) \
        + float(dv) * a * math.sqrt(3.0) / 2.0
    data.setdefault("contact", {}).update({k: float(v) for k, v in contact.items()})
    return data


# ------------------------------------------------------------------ running
def run_scenario(data: Mapping, out: Path, label: str = "") -> Path:
    """Run ``floejam run`` on the scenario (both nodes started by it, loopback Zenoh) into
    ``out``; returns ``out``. A run that fails raises :class:`CaseRunError` with its log's end."""
    from floejam.orchestrator.scenario.tomlwrite import dumps

    out.parent.mkdir(parents=True, exist_ok=True)
    path = out.parent / f"{out.name}.toml"
    path.write_text(dumps(data))
    log = out.parent / f"{out.name}.log"
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    cmd = [sys.executable, "-m", "floejam.orchestrator", "run", str(path), "--out", str(out)]
    print(f"coupled case: running {label or out.name}", file=sys.stderr, flush=True)
    with log.open("w") as fh:
        try:
            done = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                  timeout=RUN_TIMEOUT_S, check=False)
        except subprocess.TimeoutExpired:
            raise CaseRunError(f"{label or out.name}: the run took more than {RUN_TIMEOUT_S:g} s "
                               f"(log {log})") from None
    if done.returncode != 0 or not (out / "summary.json").is_file():
        tail = "\n".join(log.read_text().splitlines()[-15:])
        raise CaseRunError(f"{label or out.name}: floejam run exited {done.returncode}; the end "
                           f"of its log:\n{tail}")
    return out


def read_csv(path: Path) -> list[dict[str, float]]:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for r in rows:
        conv = {}
        for k, v in r.items():
            try:
                conv[k] = float(v)
            except (TypeError, ValueError):
                conv[k] = v
        out.append(conv)
    return out


# ------------------------------------------------------------------ the arch criterion
def arch_events(metrics: Sequence[Mapping[str, float]], hold_s: float = ARCH_HOLD_S,
                upstream_fraction: float = ARCH_UPSTREAM_FRACTION) -> dict[str, Any]:
    """Whether the ice arched, from a design run's DEM metrics (``dem_metrics.csv`` rows).

    Upstream floes: placed minus those whose centre has crossed the structure line minus those
    taken out at a bank or the upstream end. After the ice front (``leading_edge_station_m``)
    has reached the line, an arch is a stretch of at least ``hold_s`` in which no floe crosses
    while at least ``upstream_fraction`` of the placed floes stay upstream."""
    t = np.array([m["t_s"] for m in metrics])
    passed = np.array([m["bridge_passed_floes"] for m in metrics])
    placed = float(metrics[0]["floes_placed"]) if metrics else 0.0
    removed = np.array([m["floes_removed_bank"] + m["floes_removed_upstream"] for m in metrics])
    upstream = placed - passed - removed
    line = np.array([m["bridge_line_station_m"] for m in metrics])
    front = np.array([m["leading_edge_station_m"] for m in metrics])
    reached = np.flatnonzero((front >= line) | (passed > 0))
    result = {"placed": placed, "passed_at_end": float(passed[-1]) if passed.size else 0.0,
              "upstream_at_end": float(upstream[-1]) if upstream.size else 0.0,
              "arrival_s": None, "arch": False, "arch_from_s": None, "longest_stop_s": 0.0}
    if not reached.size or placed == 0:
        return result
    k0 = int(reached[0])
    result["arrival_s"] = float(t[k0])
    start = k0
    longest = 0.0
    for k in range(k0, t.size):
        if passed[k] != passed[start] or upstream[k] < upstream_fraction * placed:
            start = k
            continue
        held = t[k] - t[start]
        longest = max(longest, held)
        if held >= hold_s and not result["arch"]:
            result["arch"], result["arch_from_s"] = True, float(t[start])
    result["longest_stop_s"] = float(longest)
    return result


def _design_arch(folder: Path, design: str) -> dict[str, Any]:
    return arch_events(read_csv(folder / design / "dem_metrics.csv"))


class _Workdir:
    """Where a case's runs go: a temporary folder removed afterwards, or, with
    ``FLOEJAM_COUPLED_WORKDIR`` set, a new folder inside that one which is kept (to look at)."""

    def __init__(self) -> None:
        self.keep = os.environ.get("FLOEJAM_COUPLED_WORKDIR")
        self._tmp: tempfile.TemporaryDirectory | None = None

    def __enter__(self) -> str:
        if self.keep:
            Path(self.keep).mkdir(parents=True, exist_ok=True)
            return tempfile.mkdtemp(prefix="floejam-coupled-", dir=self.keep)
        self._tmp = tempfile.TemporaryDirectory(prefix="floejam-coupled-")
        return self._tmp.name

    def __exit__(self, *exc) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()


def _workdir(figure_dir: Path | None) -> _Workdir:
    return _Workdir()


# ------------------------------------------------------------------ coupled.pass_wide_piers
def pass_wide_piers(figure_dir: Path | None = None, full: bool = False) -> dict[str, Any]:
    seeds = list(range(1, 7 if full else 4))
    base = load_scenario("jam_wide.toml")
    runs = []
    with _workdir(figure_dir) as tmp:
        for seed in seeds:
            out = run_scenario(seeded_scenario(base, seed), Path(tmp) / f"wide_{seed}",
                               f"pass_wide_piers seed {seed}")
            ev = _design_arch(out, "wide_piers")
            runs.append({"seed": seed, **ev,
                         "passed_fraction": ev["passed_at_end"] / max(ev["placed"], 1.0)})
    arches = sum(r["arch"] for r in runs)
    return {
        "measured": arches, "reference": 0, "error": arches, "tolerance": 0,
        "passed": arches == 0,
        "reference_source": "Hopkins & Daly 2003 (seed) section 2.4: a single layer of 3 m floes "
                            "passed the proposed piers, 'no tendency to form an arch due to the "
                            "large spacing between the piers relative to the floe diameter'; "
                            "Calkins & Ashton, CRREL 76-42: no arching at floe size / opening "
                            "<= 0.1",
        "details": {"seeds": runs, "arch_criterion": _criterion_text(),
                    "pier_spacing_floe_diameters": 33.0 / 3.0,
                    "measured_is": "number of seeds with an arch"},
    }


def _criterion_text() -> str:
    return (f"after the ice front reaches the structure line, no floe crosses it for "
            f"{ARCH_HOLD_S:g} s while at least {100 * ARCH_UPSTREAM_FRACTION:g}% of the placed "
            "floes are still upstream of it")


# ------------------------------------------------------------------ coupled.arching_threshold
def arching_threshold(figure_dir: Path | None = None, full: bool = False) -> dict[str, Any]:
    seeds = list(range(1, 11 if full else 6))
    rough = {"friction_floe": 0.5, "friction_pier": 0.5, "friction_bed": 0.5}
    smooth = {"friction_floe": 0.0, "friction_pier": 0.0, "friction_bed": 0.0}
    plan = {"ratio_0.1_mu_0.5": ("jam_gap_30m.toml", rough),
            "ratio_0.5_mu_0.5": ("jam_gap_6m.toml", rough),
            "ratio_0.5_mu_0": ("jam_gap_6m.toml", smooth)}
    settings: dict[str, list] = {k: [] for k in plan}
    with _workdir(figure_dir) as tmp:
        for seed in seeds:
            for key, (name, contact) in plan.items():
                data = seeded_scenario(load_scenario(name), seed, **contact)
                out = run_scenario(data, Path(tmp) / f"{key}_{seed}",
                                   f"arching_threshold {key} seed {seed}")
                settings[key].append({"seed": seed, **_design_arch(out, "gap")})
    n = len(seeds)
    freq = {k: sum(r["arch"] for r in v) / n for k, v in settings.items()}
    ok_small = freq["ratio_0.1_mu_0.5"] == 0.0
    ok_large = freq["ratio_0.5_mu_0.5"] > 0.5
    ok_smooth = freq["ratio_0.5_mu_0"] < freq["ratio_0.5_mu_0.5"]
    return {
        "measured": freq,
        "reference": {"ratio_0.1_mu_0.5": 0.0, "ratio_0.5_mu_0.5": "> 0.5",
                      "ratio_0.5_mu_0": "< the frequency with friction 0.5"},
        "error": {"no_arch_at_0.1": ok_small, "most_arch_at_0.5": ok_large,
                  "fewer_without_friction": ok_smooth},
        "tolerance": f"arch frequencies over {n} layout seeds per setting",
        "passed": ok_small and ok_large and ok_smooth,
        "reference_source": "Calkins & Ashton, CRREL Research Report 76-42 (arching of "
                            "fragmented ice covers): no arching when floe size / opening <= 0.1; "
                            "floes a large fraction of the opening arch, frictionless ones "
                            "seldom (issue 9, DESIGN section 8)",
        "details": {"seeds": settings, "arch_criterion": _criterion_text(),
                    "gap_m": {"ratio_0.1": 30.0, "ratio_0.5": 6.0}, "floe_diameter_m": 3.0,
                    "concentration": 0.6,
                    "friction_0_means": "floe-floe, floe-pier and floe-bank friction all 0"},
    }


# ------------------------------------------------------------------ coupled.boom_force
def rankine_active_coefficient(friction_angle_rad: float) -> float:
    """k0 = (1 - sin phi) / (1 + sin phi): lateral over longitudinal stress of a cohesionless
    granular mass at limiting equilibrium with the longitudinal stress the major one (Rankine)."""
    s = math.sin(friction_angle_rad)
    return (1.0 - s) / (1.0 + s)


def janssen_boom_force_N(tau_pa: float, width_m: float, wall_friction: float, k0: float,
                         length_m: float = math.inf) -> float:
    """Force on a boom behind an accumulation of length L in a channel of width B, from the
    force balance of a slice, B dN/dx = tau B - 2 lambda k0 N (N the longitudinal force per
    unit width, the lateral force per unit length k0 N on each bank, its friction lambda times
    that): N = tau B / (2 lambda k0) (1 - exp(-2 lambda k0 L / B)), the boom's force N B, so the
    plateau tau B^2 / (2 lambda k0) (Janssen 1895, as applied to ice covers held by booms by
    Pariset, Hausser & Gagnon 1966)."""
    c = 2.0 * wall_friction * k0
    return tau_pa * width_m ** 2 / c * (1.0 - math.exp(-c * length_m / width_m))


def under_cover_froude(discharge_m3s: float, under_ice_velocity_ms: float,
                       width_m: float) -> float:
    """Froude number U / sqrt(g h) of the flow under an ice cover, with the depth under it taken
    as the flow area under the ice over the width, h = Q / (U B)."""
    if under_ice_velocity_ms <= 0.0 or width_m <= 0.0:
        raise ValueError(f"under-ice velocity {under_ice_velocity_ms!r} m/s and width "
                         f"{width_m!r} m must be positive")
    depth = discharge_m3s / (under_ice_velocity_ms * width_m)
    return under_ice_velocity_ms / math.sqrt(GRAVITY_M_S2 * depth)


def boom_force(figure_dir: Path | None = None, full: bool = False) -> dict[str, Any]:
    seeds = list(range(1, 4 if full else 2))
    base = load_scenario("jam_boom.toml")
    runs = []
    with _workdir(figure_dir) as tmp:
        for seed in seeds:
            out = run_scenario(seeded_scenario(base, seed), Path(tmp) / f"boom_{seed}",
                               f"boom_force seed {seed}")
            runs.append(_boom_measure(out, load_scenario_from_run(out), seed, figure_dir))
    first = runs[0]
    errors = [r["relative_error"] for r in runs]
    worst = max(errors, key=abs)
    return {
        "measured": first["plateau_force_N"], "reference": first["kennedy_force_N"],
        "error": worst, "tolerance": 0.25,
        "passed": (all(abs(e) <= 0.25 for e in errors) and all(r["levelled_off"] for r in runs)
                   and all(r["long_enough"] and r["single_layer_regime"] for r in runs)),
        "reference_source": "force balance of an ice accumulation held by a boom, per unit width "
                            "tau B / (2 lambda k0) (issue 9 after Kennedy; the Janssen (1895) "
                            "slice balance as Pariset, Hausser & Gagnon (1966) apply it to ice "
                            "covers); lambda the floe-bank friction coefficient, k0 Rankine's "
                            "active coefficient for phi = atan(floe-floe friction)",
        "details": {"runs": runs,
                    "conditions": "the plateau within 25%, levelled off (at most 5% change over "
                                  "the last 30 s), the accumulation at least "
                                  f"{PLATEAU_EFOLDS:g} B / (2 lambda k0) long, and the Froude "
                                  "number under it at most "
                                  f"{SINGLE_LAYER_FROUDE:g} in every section (a single layer)"},
        **({"figure": first["figure"]} if first.get("figure") else {}),
    }


def load_scenario_from_run(folder: Path) -> dict:
    import tomllib

    return tomllib.loads((folder / "scenario.toml").read_text())


def _boom_measure(folder: Path, scen: Mapping, seed: int, figure_dir: Path | None) -> dict:
    """The boom's force (the plate's row in pier_loads.csv) against time, and tau, B, lambda,
    k0 of the accumulation behind it at the end of the run."""
    loads = [r for r in read_csv(folder / "boom" / "pier_loads.csv")]
    t = np.array([r["t_s"] for r in loads])
    fx = np.array([r["mean_force_x_N"] for r in loads])
    secs = read_csv(folder / "boom" / "sections.csv")
    t_last = max(r["t_s"] for r in secs)
    last = [r for r in secs if r["t_s"] == t_last]
    boom_station = float(scen["designs"]["boom"]["plates"][0]["station_m"])
    # the accumulation: sections upstream of the boom whose ice has stopped (|u_ice| < 5 cm/s)
    # and covers most of the width
    acc = [r for r in last if r["station_m"] < boom_station
           and r["ice_mass_per_length_kgpm"] > 0 and abs(r["ice_velocity_ms"]) < 0.05
           and r["ice_concentration"] > 0.3]
    if not acc:
        raise CaseRunError(f"boom_force seed {seed}: no stopped accumulation upstream of the "
                           f"boom at t = {t_last:g} s")
    width = float(np.mean([r["covered_width_m"] for r in acc]))
    drag = float(np.mean([r["water_drag_per_length_Npm"] for r in acc]))
    slope = float(np.mean([r.get("surface_slope", 0.0) for r in acc]))
    solid = float(np.mean([r["submerged_solid_ice_area_m2"] for r in acc]))
    tau_drag = drag / width
    tau_slope = WATER_DENSITY_KG_M3 * GRAVITY_M_S2 * solid * slope / width
    tau = tau_drag + tau_slope
    froude = [under_cover_froude(r["discharge_m3s"], r["under_ice_velocity_ms"],
                                 _water_width_m(scen, r["station_m"], r["stage_m"])) for r in acc]
    # the ice's mean thickness in each section (solid volume per length over the covered width):
    # a single layer of floes of thickness t shows about c t; a toe piled at the boom shows more
    thickness = [r["solid_ice_volume_per_length_m3pm"] / r["covered_width_m"] for r in acc]
    stations = sorted(r["station_m"] for r in acc)
    spacing = float(scen["geometry"]["channel"]["section_spacing_m"])
    length = boom_station - (stations[0] - 0.5 * spacing)
    mu_floe = float(scen["contact"]["friction_floe"])
    lam = float(scen["contact"]["friction_bed"])
    k0 = rankine_active_coefficient(math.atan(mu_floe))
    plateau_ref = janssen_boom_force_N(tau, width, lam, k0)
    at_length = janssen_boom_force_N(tau, width, lam, k0, length)
    efold = width / (2.0 * lam * k0)
    bed_width = float(scen["geometry"]["channel"]["bed_width_m"])
    tail = t >= t[-1] - 20.0
    plateau = float(np.mean(fx[tail]))
    before = (t >= t[-1] - 50.0) & (t < t[-1] - 30.0)
    change = (plateau - float(np.mean(fx[before]))) / plateau if before.any() and plateau else 1.0
    out = {"seed": seed, "plateau_force_N": plateau, "kennedy_force_N": plateau_ref,
           "relative_error": (plateau - plateau_ref) / plateau_ref,
           "janssen_force_at_length_N": at_length, "accumulation_length_m": length,
           "width_B_m": width, "tau_pa": tau, "tau_drag_pa": tau_drag, "tau_slope_pa": tau_slope,
           "lambda": lam, "k0": k0, "friction_floe": mu_floe,
           "change_over_last_30_s": change, "levelled_off": abs(change) <= 0.05,
           "efolding_length_m": efold, "length_in_efolding_lengths": length / efold,
           "long_enough": length >= PLATEAU_EFOLDS * efold,
           "under_cover_froude_max": max(froude), "under_cover_froude_mean": float(np.mean(froude)),
           "single_layer_regime": max(froude) <= SINGLE_LAYER_FROUDE,
           "mean_ice_thickness_m": {"min": min(thickness), "max": max(thickness)},
           "channel_bed_width_m": bed_width,
           "t_end_s": float(t[-1])}
    if figure_dir is not None:
        out["figure"] = _boom_figure(figure_dir, seed, t, fx, plateau_ref)
    return out


def _water_width_m(scen: Mapping, station_m: float, stage_m: float) -> float:
    """Top width of the generated channel's main section at a station for a stage inside its
    banks: the bed width plus the two side slopes over the depth (the bed rises upstream from its
    downstream elevation at the bed slope)."""
    ch = scen["geometry"]["channel"]
    bed = float(ch["bed_elevation_m"]) + float(ch.get("bed_slope", 0.0002)) \
        * (float(ch["length_m"]) - station_m)
    return float(ch["bed_width_m"]) + 2.0 * float(ch.get("bank_slope", 2.0)) * (stage_m - bed)


def _boom_figure(figure_dir: Path, seed: int, t, fx, ref) -> str | None:
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    figure_dir.mkdir(parents=True, exist_ok=True)
    name = f"coupled_boom_force_seed{seed}.png"
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, np.asarray(fx) / 1e3, label="boom, window mean (DEM)")
    ax.axhline(ref / 1e3, color="k", ls="--", label="tau B^2 / (2 lambda k0)")
    ax.axhspan(0.75 * ref / 1e3, 1.25 * ref / 1e3, color="0.9")
    ax.set_xlabel("time since the checkpoint (s)")
    ax.set_ylabel("streamwise force (kN)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(figure_dir / name, dpi=120)
    plt.close(fig)
    return name


JAM_CASES = {
    "coupled.pass_wide_piers": pass_wide_piers,
    "coupled.arching_threshold": arching_threshold,
    "coupled.boom_force": boom_force,
}
