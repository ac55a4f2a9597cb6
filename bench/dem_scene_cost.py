#!/usr/bin/env python3
"""Where the DEM's time goes on the default scenario, and its real-time factor.

The scene is the one `make demo` runs: scenarios/default.toml (319 floes of 3 m x 1 m placed at
their draft in the 800 m channel, bed and bank triangles, the two piers of design ``two_piers``,
every fluid term on, the seed contact law at E_contact 1e7 Pa), built by the DEM node's own model
(floejam.dem.scenario_model.DemModel) and advanced by 1 s windows in a steady flow: the stage at
the normal depth (2.5 m over the bed everywhere) and the section velocity Q / A.

For each thread count: ``--warmup`` windows (the floes settle from their draft), then ``--windows``
timed windows; the median of ``--reps`` interleaved repeats. Reported per run: steps per window,
the step, wall and process CPU seconds per simulated second, ns per floe-step (wall and CPU) and
the real-time factor (simulated s per wall s) of the DEM alone.

Time shares (``--shares``, one thread): the fluid kernel and the hydrostatics alone are timed on
the scene's own poses through floejam.dem._core.fluid (the same inline functions the engine calls
per floe), and the engine is run again with the fluid off (floes then sink: only the first steps
are kept, ``--share-steps``) and with the structures removed (a second engine without triangles
and piers). Shares are of the CPU time of one full step.

    python bench/dem_scene_cost.py --threads 1 2 --shares --json
    python bench/dem_scene_cost.py --compare-full 10   # the closed form against the full computation
    python bench/dem_scene_cost.py --compare-interval 10   # the fluid's update interval against every step
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from floejam.dem import _core
from floejam.dem import scenario_model as sm

ROOT = Path(__file__).resolve().parents[1]
DEPTH_M = 2.5


def cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def load(path: Path) -> dict:
    return sm.parse_scenario(path.read_text())


def steady_flow(model: sm.DemModel, data: dict) -> dict:
    st = model.stations_m
    length = float(data["geometry"]["channel"]["length_m"])
    bed = float(data["geometry"]["channel"]["bed_elevation_m"]) + float(
        data["geometry"]["channel"]["bed_slope"]) * (length - st)
    b = float(data["geometry"]["channel"]["bed_width_m"])
    m = float(data["geometry"]["channel"]["bank_slope"])
    area = DEPTH_M * (b + m * DEPTH_M)
    q = float(data["flow"]["upstream"]["discharge_m3s"])
    return {"stage_m": bed + DEPTH_M, "under_ice_velocity_ms": np.full(st.shape, q / area)}


def build(data: dict, threads: int, design: str | None = "two_piers") -> tuple[sm.DemModel, dict]:
    model = sm.DemModel(data, design, threads=threads)
    flow = steady_flow(model, data)
    model.place_floes(flow["stage_m"])
    return model, flow


def timed_run(data: dict, threads: int, warmup: int, windows: int) -> dict:
    model, flow = build(data, threads)
    for _ in range(warmup):
        model.advance(flow, flow, 1.0, hold_horizontal=False)
    eng = model.engine
    n = eng.n_bodies
    s0 = eng.step_count
    t0, c0 = time.perf_counter(), cpu_s()
    for _ in range(windows):
        model.advance(flow, flow, 1.0, hold_horizontal=False)
    wall, cpu = time.perf_counter() - t0, cpu_s() - c0
    steps = eng.step_count - s0
    return {"floes": n, "steps": steps, "dt_s": eng.dt_s, "wall_s": wall, "cpu_s": cpu,
            "ns_per_floe_step_wall": 1e9 * wall / (n * steps),
            "ns_per_floe_step_cpu": 1e9 * cpu / (n * steps),
            "real_time_factor": windows / wall,
            "stable": eng.stable_time_step(), "model": model, "flow": flow}


def kernel_ns(model: sm.DemModel, flow: dict, reps: int = 50) -> dict:
    """The fluid kernel and the hydrostatics on the scene's poses, ns per floe (one thread)."""
    eng = model.engine
    K = _core.fluid
    x = np.array(eng.positions)
    q = np.array(eng.orientations)
    v = np.array(eng.velocities)
    w = np.array(eng.angular_velocities)
    r1 = np.array(eng.core_radii)
    r2 = np.array(eng.dilations)
    stage = np.interp(x[:, 0], model.stations_m, flow["stage_m"])
    slope = float(np.polyfit(model.stations_m, flow["stage_m"], 1)[0])
    n = len(x)
    tan = np.tile([1.0, 0.0, 0.0], (n, 1))
    out = {}
    for name, call in (
            ("hydrostatics", lambda: K.hydrostatics(x, q, r1, r2, stage, -slope, tan)),
            ("fluid_loads", lambda: K.fluid_loads(x, q, v, w, r1, r2, stage, -slope, tan))):
        call()
        best = math.inf
        for _ in range(5):
            t0 = time.process_time()
            for _ in range(reps):
                call()
            best = min(best, (time.process_time() - t0) / (reps * n))
        out[name] = 1e9 * best
    h = K.hydrostatics(x, q, r1, r2, stage, -slope, tan)
    tilt = np.asarray(h["tilt_rad"])
    out["tilt_rad_max"] = float(tilt.max())
    out["tilt_rad_median"] = float(np.median(tilt))
    return out


def short_cost(model: sm.DemModel, steps: int, **fluid) -> float:
    """CPU ns per floe-step of `steps` steps from the model's current state (restored after)."""
    eng = model.engine
    snap = model.snapshot()
    if fluid:
        eng.set_fluid(**{**sm.engine_fluid_settings(model.fluid, eng.dt_s), **fluid})
    eng.run(2)
    c0 = cpu_s()
    eng.run(steps)
    c = cpu_s() - c0
    model.restore(snap)
    return 1e9 * c / (eng.n_bodies * steps)


def compare_full(data: dict, windows: int) -> dict:
    """The scene with the closed-form hydrostatics against the full computation
    (level_hydrostatics off): the largest differences of positions, velocities and the fluid
    forces after `windows` windows, and the CPU time of each."""
    out = {}
    states = {}
    for name, level in (("closed_form", True), ("full", False)):
        model = sm.DemModel(data, "two_piers", threads=1)
        model.fluid = {**model.fluid, "level_hydrostatics": level}
        flow = steady_flow(model, data)
        model.place_floes(flow["stage_m"])
        c0 = cpu_s()
        for _ in range(windows):
            model.advance(flow, flow, 1.0, hold_horizontal=False)
        out[f"cpu_s_{name}"] = cpu_s() - c0
        e = model.engine
        states[name] = (np.array(e.positions), np.array(e.velocities), np.array(e.fluid_forces))
    (x1, v1, f1), (x2, v2, f2) = states["closed_form"], states["full"]
    out["max_position_difference_m"] = float(np.max(np.abs(x1 - x2)))
    out["max_velocity_difference_m_s"] = float(np.max(np.abs(v1 - v2)))
    out["max_fluid_force_difference_rel"] = float(np.max(np.abs(f1 - f2)) / np.max(np.abs(f2)))
    out["windows"] = windows
    return out


def interval_run(data: dict, windows: int, interval_s: float, nudge_m_s: float = 0.0) -> dict:
    """The scene over `windows` 1 s windows with the fluid's update interval `interval_s` (0:
    every step); `nudge_m_s` adds that much to the first floe's x velocity after placement (the
    chaos baseline: how far a rounding-size change alone carries the floes)."""
    model = sm.DemModel(data, "two_piers", threads=1)
    model.fluid = {**model.fluid, "update_interval_s": interval_s}
    flow = steady_flow(model, data)
    model.place_floes(flow["stage_m"])
    e = model.engine
    if nudge_m_s:
        v = np.array(e.velocities)
        v[0, 0] += nudge_m_s
        e.set_velocities(v)
    impulse = 0.0
    c0 = cpu_s()
    for _ in range(windows):
        model.advance(flow, flow, 1.0, hold_horizontal=False)
        impulse += float(np.sum(model.pier_loads()["impulse_Ns"]))
    cpu = cpu_s() - c0
    stats = model.ice_statistics(flow, 1.0, False)
    return {"cpu_s": cpu, "x": np.array(e.positions), "v": np.array(e.velocities), "f": np.array(e.fluid_forces),
            "impulse_Ns": impulse, "drag_N": float(np.sum(stats["water_drag_per_length_Npm"])),
            "mean_speed_m_s": float(np.mean(np.linalg.norm(np.array(e.velocities)[:, :2], axis=1))),
            "interval_used": int(e.fluid_interval_used), "dt_s": float(e.dt_s)}


def compare_interval(data: dict, windows: int, interval_s: float) -> dict:
    """The fluid's update interval against the exact computation (every step) on the scene, beside
    the difference a 1e-12 m/s nudge of one floe makes to the exact run (the chaos baseline)."""
    runs = {"interval": interval_run(data, windows, interval_s), "every_step": interval_run(data, windows, 0.0),
            "every_step_nudged": interval_run(data, windows, 0.0, 1e-12)}
    ref = runs["every_step"]
    out = {"windows": windows, "interval_s": interval_s, "interval_steps": runs["interval"]["interval_used"],
           "dt_s": ref["dt_s"], "floes": int(ref["x"].shape[0])}
    for name in ("interval", "every_step_nudged"):
        r = runs[name]
        out[name] = {
            "max_position_difference_m": float(np.max(np.abs(r["x"] - ref["x"]))),
            "median_position_difference_m": float(np.median(np.linalg.norm(r["x"] - ref["x"], axis=1))),
            "max_height_difference_m": float(np.max(np.abs(r["x"][:, 2] - ref["x"][:, 2]))),
            "max_velocity_difference_m_s": float(np.max(np.abs(r["v"] - ref["v"]))),
            "max_fluid_force_difference_rel": float(np.max(np.abs(r["f"] - ref["f"])) / np.max(np.abs(ref["f"]))),
            "pier_impulse_rel": (r["impulse_Ns"] - ref["impulse_Ns"]) / ref["impulse_Ns"] if ref["impulse_Ns"] else None,
            "section_drag_rel": (r["drag_N"] - ref["drag_N"]) / ref["drag_N"] if ref["drag_N"] else None,
            "mean_speed_rel": (r["mean_speed_m_s"] - ref["mean_speed_m_s"]) / ref["mean_speed_m_s"],
        }
    out["cpu_s"] = {k: r["cpu_s"] for k, r in runs.items()}
    out["speedup_cpu"] = ref["cpu_s"] / runs["interval"]["cpu_s"]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "default.toml")
    ap.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--windows", type=int, default=3)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--shares", action="store_true")
    ap.add_argument("--share-steps", type=int, default=300)
    ap.add_argument("--compare-full", type=int, default=0, metavar="WINDOWS",
                    help="only compare the closed-form hydrostatics with the full computation over WINDOWS windows")
    ap.add_argument("--compare-interval", type=int, default=0, metavar="WINDOWS",
                    help="only compare the fluid's update interval (the scenario's, fluid.update_interval_s) "
                         "with the fluid evaluated every step over WINDOWS windows")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    data = load(a.scenario)
    if a.compare_interval:
        interval = sm.fluid_switches(data)["update_interval_s"]
        print(json.dumps(compare_interval(data, a.compare_interval, interval)), flush=True)
        return 0
    if a.compare_full:
        print(json.dumps(compare_full(data, a.compare_full)), flush=True)
        return 0
    runs: dict[int, list[dict]] = {th: [] for th in a.threads}
    for _ in range(a.reps):  # interleaved
        for th in a.threads:
            runs[th].append(timed_run(data, th, a.warmup, a.windows))
    for th in a.threads:
        rs = sorted(runs[th], key=lambda r: r["cpu_s"])
        med = rs[len(rs) // 2]
        out = {k: v for k, v in med.items() if k not in ("model", "flow", "stable")}
        out.update(threads=th, load_average=os.getloadavg(), steps_per_window=med["steps"] / a.windows,
                   limiting_mode=med["stable"]["limiting_mode"], dt_max_s=med["stable"]["dt_max_s"],
                   runs_ns_per_floe_step_wall=[round(r["ns_per_floe_step_wall"]) for r in runs[th]],
                   runs_ns_per_floe_step_cpu=[round(r["ns_per_floe_step_cpu"]) for r in runs[th]])
        if a.shares and th == 1:
            model, flow = med["model"], med["flow"]
            full = short_cost(model, a.share_steps)
            k = kernel_ns(model, flow)
            off = short_cost(model, a.share_steps, enabled=False)
            # the same floes without bed, banks and piers
            nost = sm.DemModel(data, None, threads=1)
            nost._add_structures = lambda: nost._set_fluid()  # noqa: SLF001 (bench only)
            nost.place_floes(flow["stage_m"])
            for _ in range(a.warmup):
                nost.advance(flow, flow, 1.0, hold_horizontal=False)
            no_struct = short_cost(nost, a.share_steps)
            out["shares"] = {
                "full_ns_per_floe_step_cpu": full,
                "hydrostatics_kernel_ns_per_floe": k["hydrostatics"],
                "fluid_kernel_ns_per_floe": k["fluid_loads"],
                "fluid_off_ns_per_floe_step_cpu": off,
                "no_structures_ns_per_floe_step_cpu": no_struct,
                "share_hydrostatics": k["hydrostatics"] / full,
                "share_fluid_kernel": k["fluid_loads"] / full,
                "share_fluid_engine": (full - off) / full,
                "share_structures": (full - no_struct) / full,
                "tilt_rad_max": k["tilt_rad_max"], "tilt_rad_median": k["tilt_rad_median"],
            }
        if a.json:
            print(json.dumps(out), flush=True)
        else:
            print(f"threads={th} floes={out['floes']} dt={out['dt_s']:.4g} s ({out['steps_per_window']:.0f}"
                  f" steps/s, {out['limiting_mode']}): {out['ns_per_floe_step_wall']:.0f} ns/floe-step wall"
                  f" {out['runs_ns_per_floe_step_wall']}, {out['ns_per_floe_step_cpu']:.0f} CPU"
                  f" {out['runs_ns_per_floe_step_cpu']}; real-time factor {out['real_time_factor']:.2f};"
                  f" load {out['load_average'][0]:.1f}", flush=True)
            if "shares" in out:
                print("  " + json.dumps({k: float(f"{v:.3g}") for k, v in out["shares"].items()}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
