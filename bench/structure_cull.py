#!/usr/bin/env python3
"""The seed law's structure-pass shortcuts (plane_cull, structure_cache) against the full pass, on the Buckland reach.

The scene: a reduced Buckland scenario (default `scenarios/buckland/reduced/single_layer.toml`,
2,681 floes of 3 m x 1 m placed at their draft over the bed and bank triangles of the bent
channel, about a third of them over the bank slopes), built by the DEM node's own model and
advanced by 1 s windows in the open-water steady flow (the flow model's direct steady solve at
169 m3/s and 26.7 m downstream), held horizontally (as in the spin-up's porosity ramp) or free.
Each window is run with the shortcut (`--shortcut`, default plane_cull) on and off from the same
state, every other switch at its default; reported: the wall time per window of each, their
ratio, the DEM's contact-force phase, and whether the two states are bitwise the same after
every window.

    python bench/structure_cull.py --windows 5 --threads 2 --json
    python bench/structure_cull.py --shortcut structure_cache --windows 5 --threads 2
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from floejam.dem import _core
from floejam.dem.scenario_model import model_from_scenario
from floejam.hydraulics import HydraulicModel
from floejam.hydraulics.geometry import read_sections_csv
from floejam.orchestrator import scenario as scen

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("positions", "velocities", "angular_momenta", "orientations")


def steady_flow(data: dict) -> dict:
    g = data["geometry"]
    channel = read_sections_csv(Path(g["sections_file"]), Path(g["centerline_file"]))
    m = HydraulicModel(channel, {"upstream": {"kind": "discharge", "discharge_m3s": 169.0},
                                 "downstream": {"kind": "stage", "stage_m": 26.7},
                                 "max_step_s": 30.0})
    m.initialize()
    o = m.outputs()
    return {"stage_m": np.asarray(o["stage_m"], float),
            "under_ice_velocity_ms": np.asarray(o["velocity_ms"], float)}


SHORTCUTS = ("plane_cull", "structure_cache")


def build(data: dict, cull: bool, threads: int, flow: dict, shortcut: str = "plane_cull"):
    def make(**kw):
        kw["law_params"] = dict(kw["law_params"], **{shortcut: 1.0 if cull else 0.0})
        return _core.Engine(**kw)

    m = model_from_scenario(data, None, threads=threads, engine_factory=make)
    m.place_floes(flow["stage_m"])
    m.engine.phase_timing = True
    return m


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path,
                    default=ROOT / "scenarios" / "buckland" / "reduced" / "single_layer.toml")
    ap.add_argument("--windows", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--held", action="store_true", help="hold the floes horizontally")
    ap.add_argument("--shortcut", choices=SHORTCUTS, default="plane_cull", help="the switch compared on against off")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    data = scen.load(args.scenario).data
    flow = steady_flow(data)
    models = {c: build(data, c, args.threads, flow, args.shortcut) for c in (True, False)}
    rows = []
    for w in range(args.windows):
        row = {"window": w}
        for c, m in models.items():
            m.engine.reset_phase_times()
            t0 = time.perf_counter()
            m.advance(flow, flow, 1.0, args.held)
            row["cull_s" if c else "full_s"] = time.perf_counter() - t0
            row["cull_contact_s" if c else "full_contact_s"] = \
                m.engine.phase_times()["contact_forces_s"]
        a, b = models[True].engine, models[False].engine
        row["bitwise_same"] = all(np.array_equal(np.asarray(getattr(a, f)),
                                                 np.asarray(getattr(b, f))) for f in FIELDS)
        row["touching_structures"] = int(np.unique(a.structure_contacts()["id"]).size)
        rows.append(row)
        print(f"window {w}: {args.shortcut} on {row['cull_s']:.2f} s, off {row['full_s']:.2f} s, "
              f"ratio {row['full_s'] / row['cull_s']:.2f}, same: {row['bitwise_same']}, "
              f"floes on structures {row['touching_structures']}", file=sys.stderr)
    cull = float(np.median([r["cull_s"] for r in rows]))
    full = float(np.median([r["full_s"] for r in rows]))
    out = {"scenario": str(args.scenario), "shortcut": args.shortcut, "floes": int(models[True].engine.n_bodies),
           "threads": args.threads, "held": args.held, "windows": rows,
           "median_cull_s": cull, "median_full_s": full, "speedup": full / cull,
           "all_bitwise_same": all(r["bitwise_same"] for r in rows)}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{out['floes']} floes, {args.threads} threads, held {args.held}: median window "
              f"{cull:.2f} s with {args.shortcut}, {full:.2f} s without ({full / cull:.2f}x); states "
              f"bitwise the same after every window: {out['all_bitwise_same']}")
    return 0 if out["all_bitwise_same"] else 1


if __name__ == "__main__":
    sys.exit(main())
