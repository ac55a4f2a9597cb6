#!/usr/bin/env python3
"""Throughput of the DEM engine with the fluid on, its phase shares, and the cost of each fluid term (issue 6).

Scenes, on a straight channel along x (centerline y = W / 2) with plane walls for the banks
(y = 0, y = W) and a boom across the downstream end (x = L), a current of 1 m/s and a surface
slope of 1e-4 over a 2 m deep flow, every fluid term on, the seed's contact law between dilated
disks (seed/hopkins_daly with the scenario defaults: E_contact 1e7 Pa, damping ratio 0.9,
k_t = 0.6 k_n, friction 0.5 floe-floe and against the walls, the horizontal fast path on), the
engine's accepted stable step:

- ``mono``: 3 m floes, 1 m thick, on a hexagonal array at 62 % (floejam.dem.layout.hexagonal_array)
  in an 800 m x 100 m reach: about 7,000 floes. ``--settle-s`` seconds of drift before the timed
  steps let the current pack them against the boom (the snapshot of the settled scene is kept in
  ``--cache`` and reused);
- ``mixed``: 15, 30 and 60 m floes (1, 2 and 4 m thick; area shares 26/45/29 % as in the LAMMPS peer's
  poly2d scene) at 50 %, then three layers of 3 m floes in the gaps (floejam.dem.layout.mixture)
  in a 550 m x 200 m reach: about 15,400 floes. Layer 0 floats at its draft, the layers above
  start 0.2 m above the one below.

For each scene and thread count: ``--warmup`` steps, then ``--steps`` timed steps, ``--reps``
times (interleaved: every term on, the fluid off, each term off in turn), the median reported;
wall-clock and process CPU time. The time shares come from the engine's phase timers
(Engine.phase_timing) on a further run of ``--steps`` steps, with the overhead of the timers
measured against the same steps without them.

Output (one JSON object per scene and thread count with --json): scene, floes, threads, steps,
floe_steps_per_s (wall), cpu_floe_steps_per_s, contacts_per_floe (floe-floe contacts counted
at both floes, then with the walls), bytes_per_floe (snapshot bytes per floe plus the fluid's
per-floe state, which the snapshot does not hold), time_share (neighbour search, contact forces
with the contact geometry inside it, fluid forces, integration, other), and the cost of each
fluid term (microseconds per floe-step with the term on minus with it off, wall clock).

    python bench/dem_throughput.py --json --threads 2
    python bench/dem_throughput.py --scene mono --threads 2 --steps 400 --settle-s 20
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

import floejam.dem as dem
from floejam.dem import layout as lay
from floejam.dem.scenario_model import FLUID_UPDATE_INTERVAL_S, fluid_update_steps

CURRENT_M_S = 1.0
SLOPE = 1e-4
DEPTH_M = 2.0
SEED_LAW = {"E_contact": 1.0e7, "damping_ratio": 0.9, "kt_ratio": 0.6, "mu": 0.5, "pier_friction": 0.5,
            "bed_friction": 0.5, "fast_path": 1.0}
KN = 1.0e7
M3 = dem.floe_mass_properties(1.0, 0.5, 917.0)["mass_kg"]
LAMMPS_LAW = {"kn": KN, "gamma_n": 2.0 * math.sqrt(2.0 * KN / M3), "mu": 0.5}
TERMS = ("buoyancy", "drag", "rotational_drag", "added_mass", "radiation_damping")
# per floe, the fluid's state outside the snapshot: force, torque, drag (3 each), station, offset,
# six kick factors (float64) and a segment hint (int32)
FLUID_STATE_BYTES = (9 + 2 + 6) * 8 + 4
SCENES = {"mono": (800.0, 100.0), "mixed": (550.0, 200.0)}
# the fluid loads' update interval (s; the scenarios' default, fluid.update_interval_s), in whole
# steps of the engine's step; 0: every step (--fluid-interval-s)
FLUID_INTERVAL_S = [FLUID_UPDATE_INTERVAL_S]
LAYER_GAP_M = 0.2
# --shortcut KEY=0|1: the seed law's switches that skip work with the same results (bitwise, or
# to rounding for warm_rims), set on every engine; the settled snapshot's cache key leaves them out
SHORTCUTS = ("slab_test", "warm_rims", "plane_cull")
SHORTCUT_SET: dict[str, float] = {}


def scene_layout(name: str, length: float, width: float, seed: int = 1) -> lay.Layout:
    small = lay.Population("3m", 3.0, 1.0)
    if name == "mono":
        # the array's edge floes are centred on the rectangle's edges: a rectangle smaller by a
        # floe diameter and a margin keeps them off the walls
        return lay.hexagonal_array(length - 3.4, width - 3.4, small, 0.62, seed=seed)
    if name == "mixed":
        large = [lay.Population("15m", 15.0, 1.0, 0.26), lay.Population("30m", 30.0, 2.0, 0.45),
                 lay.Population("60m", 60.0, 4.0, 0.29)]
        return lay.mixture(length, width, large, 0.5, small, seed=seed, fill_layers=3, layer_gap_m=LAYER_GAP_M)
    raise ValueError(f"unknown scene {name!r}; known: {', '.join(SCENES)}")


def stage_at(x: np.ndarray) -> np.ndarray:
    return DEPTH_M - SLOPE * (x + 10.0)


def build(layout: lay.Layout, length: float, width: float, threads: int, law: str, **fluid) -> dem.Engine:
    arrays = layout.engine_arrays()
    # the layouts' rectangles are centred on y = 0: centre the floes' extent in the channel, and
    # refuse a layout that reaches a wall
    r = layout.plan_radius_m
    p0 = layout.position_m
    lo, hi = np.min(p0[:, :2] - r[:, None], axis=0), np.max(p0[:, :2] + r[:, None], axis=0)
    shift = np.array([0.5 * length, 0.5 * width]) - 0.5 * (lo + hi)
    if np.any(hi - lo >= [length, width]):
        raise ValueError(f"the layout ({hi - lo} m) does not fit between the walls ({length} x {width} m)")
    arrays["positions"] = arrays["positions"].copy()
    arrays["positions"][:, :2] += shift
    # every floe level at its draft, the layers above the first stacked with a gap (the engine's
    # place_at_draft would put every layer at the waterline)
    draft = lay.equilibrium_draft_m(layout.core_radius_m, layout.dilation_radius_m)
    pos = arrays["positions"]
    pos[:, 2] = stage_at(pos[:, 0]) - draft + layout.dilation_radius_m
    above = layout.layer > 0
    if np.any(above):
        base = stage_at(pos[above, 0]) - draft[above] + layout.dilation_radius_m[above]
        pos[above, 2] = base + layout.layer[above] * (2.0 * layout.dilation_radius_m[above] + LAYER_GAP_M)
    arrays["positions"] = pos
    if law == "seed":
        eng = dem.Engine(dt_s=1e-6, contact_law="seed/hopkins_daly", law_params={**SEED_LAW, **SHORTCUT_SET},
                         gravity=(0.0, 0.0, -9.81), threads=threads)
    else:
        eng = dem.Engine(dt_s=1e-5, law_params=LAMMPS_LAW, gravity=(0.0, 0.0, -9.81), threads=threads)
    eng.add_floes(**arrays)
    eng.add_plane_wall((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    eng.add_plane_wall((0.0, width, 0.0), (0.0, -1.0, 0.0))
    eng.add_plane_wall((length, 0.0, 0.0), (-1.0, 0.0, 0.0))
    set_flow(eng, length, width)
    if not np.any(above):
        eng.place_at_draft()
    if fluid:
        eng.set_fluid(**fluid)
    eng.set_time_step(eng.stable_time_step()["dt_max_s"])
    set_interval(eng, fluid)
    return eng


def set_interval(eng: dem.Engine, fluid: dict) -> None:
    """The fluid's update interval (--fluid-interval-s) unless the variant names its own or has
    the fluid off; a restore drops it with the other fluid settings."""
    if "update_interval" not in fluid and fluid.get("enabled", True):
        eng.set_fluid(update_interval=fluid_update_steps(FLUID_INTERVAL_S[0], eng.dt_s))


def set_flow(eng: dem.Engine, length: float, width: float, **fluid) -> None:
    """The channel's centerline, the steady flow window and the fluid switches (every term on,
    then the ones in ``fluid``)."""
    eng.set_centerline(np.array([[-10.0, 0.5 * width], [length + 10.0, 0.5 * width]]))
    st = np.array([0.0, length + 20.0])
    stage = DEPTH_M - SLOPE * st
    eng.set_flow_window(0.0, 1e12, st, stage, stage, CURRENT_M_S, CURRENT_M_S)
    eng.set_fluid()
    if fluid:
        eng.set_fluid(**fluid)


def settled_snapshot(scene: str, layout, length, width, threads, law, settle_s: float, cache: Path) -> bytes | None:
    """The scene after settle_s of drift with every term on (cached by its parameters)."""
    if settle_s <= 0.0:
        return None
    key = hashlib.sha1(json.dumps([scene, length, width, law, settle_s, dem.build_info()["version"],
                                   SEED_LAW, CURRENT_M_S, SLOPE, FLUID_INTERVAL_S[0]]).encode()).hexdigest()[:16]
    path = cache / f"{scene}_{key}.snap"
    if path.exists():
        return path.read_bytes()
    eng = build(layout, length, width, threads, law)
    steps = int(math.ceil(settle_s / eng.dt_s))
    print(f"settling {scene}: {steps} steps ({settle_s} s) ...", file=sys.stderr, flush=True)
    done, chunk = 0, 2000
    t0 = time.perf_counter()
    while done < steps:
        k = min(chunk, steps - done)
        eng.run(k)
        done += k
        print(f"  {done}/{steps} steps, {time.perf_counter() - t0:.0f} s, "
              f"{len(eng.contacts()['id_a'])} contacts", file=sys.stderr, flush=True)
    snap = eng.snapshot()
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(snap)
    os.replace(tmp, path)
    return snap


def engine_for(layout, length, width, threads, law, snap, **fluid) -> dem.Engine:
    eng = build(layout, length, width, threads, law, **fluid)
    if snap is not None:
        # the snapshot holds the bodies, walls, contacts, time and step, not the fluid switches
        # and the flow window: they are set again
        eng.restore(snap)
        set_flow(eng, length, width, **fluid)
        set_interval(eng, fluid)
    return eng


def timed_run(eng: dem.Engine, warmup: int, steps: int, timers: bool = False) -> tuple[float, float]:
    eng.run(warmup)
    eng.phase_timing = timers
    eng.reset_phase_times()
    t0, c0 = time.perf_counter(), time.process_time()
    eng.run(steps)
    return time.perf_counter() - t0, time.process_time() - c0


def contact_counts(eng: dem.Engine) -> tuple[int, int]:
    c = eng.contacts()
    walls = int(np.sum(c["id_b"] < 0))
    return len(c["id_a"]) - walls, walls


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", "--scenes", dest="scenes", nargs="+", default=["mono", "mixed"], choices=sorted(SCENES))
    ap.add_argument("--threads", nargs="+", type=int, default=[2])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--law", choices=["seed", "lammps"], default="seed",
                    help="seed: the seed's law on the disks (the product); lammps: gran/hooke/history on the "
                         "floes' bounding spheres (the benchmark's earlier scenes)")
    ap.add_argument("--settle-s", type=float, default=0.0, help="simulated seconds of drift before timing")
    ap.add_argument("--cache", default="/tmp/floejam_dem_throughput", help="folder for settled snapshots")
    ap.add_argument("--terms", choices=["on", "off"], default="on", help="measure each fluid term on against off")
    ap.add_argument("--fluid-interval-s", type=float, default=FLUID_INTERVAL_S[0],
                    help="the fluid loads' update interval in seconds (whole steps; 0: every step); the run "
                         "with the fluid evaluated every step is timed beside it")
    ap.add_argument("--shortcut", action="append", default=[], metavar="KEY=0|1",
                    help=f"set one of the seed law's shortcut switches ({', '.join(SHORTCUTS)}) on every engine")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    for item in a.shortcut:
        key, _, val = item.partition("=")
        if key not in SHORTCUTS or val not in ("0", "1"):
            ap.error(f"--shortcut {item!r}: expected KEY=0 or KEY=1 with KEY one of {', '.join(SHORTCUTS)}")
        SHORTCUT_SET[key] = float(val)
    if not (a.fluid_interval_s >= 0.0):
        ap.error("--fluid-interval-s must be >= 0")
    FLUID_INTERVAL_S[0] = a.fluid_interval_s
    for scene in a.scenes:
        length, width = SCENES[scene]
        layout = scene_layout(scene, length, width)
        n = layout.count
        for th in a.threads:
            snap = settled_snapshot(scene, layout, length, width, th, a.law, a.settle_s, Path(a.cache))
            variants = {"on": {}, "fluid_off": {"enabled": False}}
            if a.fluid_interval_s > 0.0:
                variants["every_step"] = {"update_interval": 1}
            if a.terms == "on":
                variants.update({f"no_{t}": {t: False} for t in TERMS})
            wall = {k: [] for k in variants}
            cpu = {k: [] for k in variants}
            timer_wall, timer_cpu = [], []
            phases = None
            eng = None
            for _ in range(a.reps):
                for name, fl in variants.items():
                    e = engine_for(layout, length, width, th, a.law, snap, **fl)
                    w, c = timed_run(e, a.warmup, a.steps)
                    wall[name].append(w)
                    cpu[name].append(c)
                    if name == "on":
                        eng = e
                        # the same engine, timers on, for the shares and the timers' overhead
                        w2, c2 = timed_run(e, 0, a.steps, timers=True)
                        timer_wall.append(w2)
                        timer_cpu.append(c2)
                        p = e.phase_times()
                        phases = p if phases is None else {k: phases[k] + p[k] for k in p}
            med = {k: float(np.median(v)) for k, v in wall.items()}
            medc = {k: float(np.median(v)) for k, v in cpu.items()}
            ff, fw = contact_counts(eng)
            tot = phases["total_s"]
            share = {k[:-2]: phases[k] / tot for k in ("neighbour_search_s", "contact_forces_s", "contact_geometry_s",
                                                       "fluid_forces_s", "integration_s", "fused_sphere_step_s",
                                                       "other_s")}
            fs = n * a.steps
            out = {
                "scene": scene, "floes": n, "threads": th, "steps": a.steps, "reps": a.reps, "law": a.law,
                "settle_s": a.settle_s, "dt_s": eng.dt_s, "load_average": os.getloadavg(),
                "floe_steps_per_s": fs / med["on"],
                "cpu_floe_steps_per_s": fs / medc["on"],
                "floe_steps_per_s_fluid_off": fs / med["fluid_off"],
                "fluid_interval_s": a.fluid_interval_s,
                "fluid_update_interval_steps": eng.fluid_settings()["update_interval"],
                "fluid_interval_used_steps": eng.fluid_interval_used,
                "floe_steps_per_s_fluid_every_step": fs / med.get("every_step", med["on"]),
                "wall_s_all": wall["on"], "cpu_s_all": cpu["on"],
                "timers_on_wall_s_all": timer_wall, "timers_on_cpu_s_all": timer_cpu,
                "contacts_per_floe": 2.0 * ff / n,
                "wall_contacts_per_floe": fw / n,
                "bytes_per_floe": len(eng.snapshot()) / n + FLUID_STATE_BYTES,
                "time_share": share,
                "phase_times_s": phases,
                "fluid_us_per_floe_step": 1e6 * (med["on"] - med["fluid_off"]) / fs,
                "term_cost_us_per_floe_step": {t: 1e6 * (med["on"] - med[f"no_{t}"]) / fs
                                               for t in TERMS if f"no_{t}" in med},
                "term_cost_cpu_us_per_floe_step": {t: 1e6 * (medc["on"] - medc[f"no_{t}"]) / fs
                                                   for t in TERMS if f"no_{t}" in medc},
                "counts": layout.counts(),
                "shortcuts": dict(SHORTCUT_SET),
                "max_speed_m_s": float(np.max(np.linalg.norm(eng.velocities, axis=1))),
            }
            if a.json:
                print(json.dumps(out), flush=True)
            else:
                print(f"{scene:6s} N={n:6d} threads={th}: {out['floe_steps_per_s']:.3g} floe-steps/s wall, "
                      f"{out['cpu_floe_steps_per_s']:.3g} CPU (fluid off {out['floe_steps_per_s_fluid_off']:.3g}, "
                      f"fluid every step {out['floe_steps_per_s_fluid_every_step']:.3g}); "
                      f"contacts/floe {out['contacts_per_floe']:.2f}; shares "
                      + ", ".join(f"{k} {v:.2f}" for k, v in share.items())
                      + "; terms (us/floe-step) "
                      + ", ".join(f"{k} {v:.3f}" for k, v in out["term_cost_us_per_floe_step"].items()),
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
