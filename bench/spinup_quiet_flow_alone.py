"""How far the flow model alone departs from its direct steady solution when the ice of a coupled
run is brought in by the porosity ramp, or moved (a diagnostic for coupled.spinup_quiet, not a
test).

    python bench/spinup_quiet_flow_alone.py RUN_FOLDER --at T ramp [--ramp S ...] [--shape ...]
    python bench/spinup_quiet_flow_alone.py RUN_FOLDER --at T settle [--ramp S ...] [--shape ...]
    python bench/spinup_quiet_flow_alone.py RUN_FOLDER --at T drift --speed U [--rise-s TAU]
                                            [--duration-s D] [--spacing-m DX]

RUN_FOLDER is a run of the staged_ramp scenario or of any scenario (its scenario.toml and
spinup/sections.csv or .sections.csv.partial);
T a model time at which its ice is settled at the measured porosity (in SETTLED). The ice
statistics of that window are the ice; there is no DEM and no coupling, so what is left is the
flow's own response.

``ramp``: from the steady open-water state, 1 s windows with the reported porosity lowered
linearly from 1.0 to the measured one over S seconds, as the spin-up does (--shape cosine or
quintic: a ramp with no rate at its ends instead), then 120 s held.
``settle``: the same ramp, then ``--hold-s`` held: the largest |d stage/dt| after the ramp and
when it first stays under SETTLED's default bound (1e-4 m/s) for 3 windows.
``drift``: from the direct steady solution with the ice held, the ice statistics translated
downstream (each field shifted in station, linear between sections, so the patch moves
smoothly) at the speed U (1 - exp(-t / TAU)) (TAU = 0: at U at once), with the ice velocity U;
--spacing-m builds the flow model on sections DX apart instead of the run's, with the statistics
interpolated onto them.

Each prints, at its end, the largest |stage - direct steady stage|
over the sections (the measure of coupled.spinup_quiet, the steady solve for the ice of that
window), in the ramp and after it, or over the drift.
"""
import argparse
import csv
import math
import tomllib
from pathlib import Path

import numpy as np

from floejam.hydraulics.ice import ICE_FIELDS, MASS_FIELD
from floejam.hydraulics.scenario_adapter import model_from_scenario
from floejam.hydraulics.solver import ConvergenceError
from floejam.orchestrator.spinup import RAMP_SHAPES, ramp_fraction


def steady_departure(model, memo):
    """max |stage - direct steady stage| for the model's current ice (Newton on the steady
    equations, from the previous steady solution when there is one)."""
    q0 = np.full(model.n, float(model.q[0]))
    start = memo.get("z", model.z)
    try:
        z, _, _, _ = model.scheme.newton(start.copy(), q0, model.ice, model.t, 1.0, 1.0, None,
                                         None, True, "in a steady solve of the diagnostic")
    except ConvergenceError:
        z, _, _, _ = model.scheme.newton(model.z.copy(), q0, model.ice, model.t, 1.0, 1.0,
                                         None, None, True, "in a steady solve of the diagnostic")
    memo["z"] = z
    return float(np.max(np.abs(model.z - z)))


def read_ice(run: Path, at_s: float, n: int) -> dict[str, np.ndarray]:
    """The ice statistics the run wrote at ``at_s``, with their stations (``station_m``)."""
    spin = run / "spinup"
    path = next(p for p in (spin / "sections.csv", spin / ".sections.csv.partial") if p.exists())
    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if abs(float(r["t_s"]) - at_s) < 1e-6]
    if not rows:
        raise SystemExit(f"no sections.csv rows at t = {at_s:g} s in {path}")
    return {k: np.array([float(r[k]) for r in rows])[:n]
            for k in tuple(ICE_FIELDS) + (MASS_FIELD, "station_m")}


# the reported-porosity fraction f(x) over the ramp's fraction of time x: the spin-up's own
# shapes (linear, cosine), and a quintic with no rate at its ends, for comparison
SHAPES = {**{name: (lambda x, name=name: ramp_fraction(x, name)) for name in RAMP_SHAPES},
          "quintic": lambda x: x ** 3 * (10.0 + x * (-15.0 + 6.0 * x))}


def ramp(data, ice, ramp_s, shape="linear", hold_s=120.0):
    model = model_from_scenario(data)
    model.initialize()
    ice = {k: v for k, v in ice.items() if k != "station_m"}
    has = ice["submerged_envelope_area_m2"] > 0
    memo, during, after = {}, 0.0, 0.0
    for w in range(int(round(ramp_s + hold_s))):
        f = SHAPES[shape](min(1.0, (w + 1.0) / ramp_s))
        ice["reported_porosity"] = np.where(has, 1.0 - f * (1.0 - ice["porosity"]), 1.0)
        model.advance(1.0, ice)
        d = steady_departure(model, memo)
        if w + 1 <= ramp_s:
            during = max(during, d)
        else:
            after = max(after, d)
    print(f"{shape} ramp {ramp_s:g} s: max departure {100 * during:.2f} cm in the ramp, "
          f"{100 * after:.2f} cm in the {hold_s:g} s after it")


def settle(data, ice, ramp_s, shape="linear", hold_s=2400.0, bound=1e-4, confirm=3):
    """After the ramp: the largest |d stage/dt| over the sections in the first and the last 300 s
    of the hold, and when it first stays below ``bound`` for ``confirm`` windows (SETTLED's
    criterion with the scenario defaults)."""
    model = model_from_scenario(data)
    model.initialize()
    ice = {k: v for k, v in ice.items() if k != "station_m"}
    has = ice["submerged_envelope_area_m2"] > 0
    z_prev, ok, settled, rates = model.z.copy(), 0, None, []
    for w in range(int(round(ramp_s + hold_s))):
        f = SHAPES[shape](min(1.0, (w + 1.0) / ramp_s))
        ice["reported_porosity"] = np.where(has, 1.0 - f * (1.0 - ice["porosity"]), 1.0)
        model.advance(1.0, ice)
        rate = float(np.max(np.abs(model.z - z_prev)))
        z_prev = model.z.copy()
        if w + 1 > ramp_s:
            rates.append(rate)
            ok = ok + 1 if rate < bound else 0
            if ok >= confirm and settled is None:
                settled = w + 1 - ramp_s
    rates = np.array(rates)
    when = f"after {settled:g} s" if settled is not None else "never"
    print(f"{shape} ramp {ramp_s:g} s: max |d stage/dt| {rates[:300].max():.1e} m/s in the first "
          f"300 s after it, {rates[-300:].max():.1e} in the last 300 s of {hold_s:g}; below "
          f"{bound:g} m/s for {confirm} windows {when}")


def drift(data, ice, speed, rise_s, duration_s):
    model = model_from_scenario(data)
    st = model.stations
    at = ice["station_m"]           # the run's sections (the model's may be finer: --spacing-m)
    solid = (1.0 - ice["porosity"]) * ice["submerged_envelope_area_m2"]

    def moved(x_m, u):
        def sh(a):
            return np.interp(st - x_m, at, a, left=0.0, right=0.0)
        env = sh(ice["submerged_envelope_area_m2"])
        has = env > 0
        p = np.where(has, 1.0 - np.minimum(sh(solid), env) / np.where(has, env, 1.0), 1.0)
        size = np.where(has, np.max(ice["mean_floe_size_m"]), 0.0)
        return {"covered_width_m": sh(ice["covered_width_m"]),
                "ice_concentration": np.clip(sh(ice["ice_concentration"]), 0.0, 1.0),
                "submerged_envelope_area_m2": env, "submerged_solid_ice_area_m2": (1 - p) * env,
                "porosity": p, "reported_porosity": p.copy(),
                "ice_velocity_ms": np.where(has, u, 0.0), "mean_floe_size_m": size,
                "water_drag_per_length_Npm": np.zeros_like(env),
                MASS_FIELD: sh(ice[MASS_FIELD])}

    model.initialize(ice=moved(0.0, 0.0))
    memo, x, worst = {}, 0.0, 0.0
    for w in range(int(round(duration_s))):
        t = w + 1.0
        u = speed * (1.0 - math.exp(-t / rise_s)) if rise_s > 0 else speed
        x += u
        model.advance(1.0, moved(x, u))
        worst = max(worst, steady_departure(model, memo))
    print(f"drift at {speed:g} m/s (rise {rise_s:g} s) for {duration_s:g} s: max departure "
          f"{100 * worst:.2f} cm")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--at", type=float, required=True, help="model time of the settled ice (s)")
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("ramp")
    r.add_argument("--ramp", type=float, nargs="+", default=[120.0, 300.0])
    r.add_argument("--shape", choices=sorted(SHAPES), nargs="+", default=["linear"])
    s = sub.add_parser("settle")
    s.add_argument("--ramp", type=float, nargs="+", default=[300.0])
    s.add_argument("--shape", choices=sorted(SHAPES), nargs="+", default=["linear"])
    s.add_argument("--hold-s", type=float, default=2400.0)
    d = sub.add_parser("drift")
    d.add_argument("--speed", type=float, nargs="+", default=[0.75])
    d.add_argument("--rise-s", type=float, default=12.0)
    d.add_argument("--duration-s", type=float, default=60.0)
    d.add_argument("--spacing-m", type=float, default=None,
                   help="the flow model's section spacing (default the run's), the ice "
                        "statistics interpolated onto it")
    a = ap.parse_args()
    data = tomllib.loads((a.run / "scenario.toml").read_text())
    n = model_from_scenario(data).n
    if a.what == "drift" and a.spacing_m is not None:
        data["geometry"]["channel"]["section_spacing_m"] = a.spacing_m
    if a.what == "ramp":
        for s in a.ramp:
            for shape in a.shape:
                ramp(data, read_ice(a.run, a.at, n), s, shape)
    elif a.what == "settle":
        for s in a.ramp:
            for shape in a.shape:
                settle(data, read_ice(a.run, a.at, n), s, shape, a.hold_s)
    else:
        for u in a.speed:
            drift(data, read_ice(a.run, a.at, n), u, a.rise_s, a.duration_s)


if __name__ == "__main__":
    main()
