#!/usr/bin/env python3
"""CPU and wall time of the engine's sphere-path variants on a peer raft scene, interleaved.

Runs floejam alone (no LAMMPS) on a peer start file with the settings of bench/peer_lammps.py
(the LAMMPS law, `lammps_verlet`, planar, skin 0.3 m, orientation off), each variant in a fresh
process: 300 untimed steps, then STEPS timed steps; the repeats go round the variants in turn.
Reports per variant the process CPU time (every thread) and wall time per particle-step, the
translational kinetic energy at the end (the variants must agree bitwise) and the load average.

Variants: `lean` (the default path), `fused` (fused_sphere_steps on), `sweep`
(sweep_sphere_steps on), `noprune` (grid_cell_pruning off), `general` (lean_body_pass off: the
general body pass).

    python bench/dem_sphere_variants.py --case poly2d --threads 1 --steps 2000 --reps 2 --variants lean noprune
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peer_lammps as pl  # noqa: E402  (the scenes, law and step of the side-by-side benchmark)

VARIANTS = ("lean", "fused", "sweep", "noprune", "general")


def worker(case: str, data: str, threads: int, steps: int, variant: str) -> None:
    import floejam.dem as dem

    eng = dem.engine_from_lammps_data(dem.read_lammps_data(data), dt_s=pl.DT, law_params=pl.LAW,
                                      periodic=(True, True, False), planar=True, threads=threads,
                                      integrator="lammps_verlet", skin_m=0.3)
    eng.track_orientation = False
    eng.fused_sphere_steps = variant == "fused"
    eng.sweep_sphere_steps = variant == "sweep"
    eng.lean_body_pass = variant != "general"
    eng.grid_cell_pruning = variant != "noprune"
    eng.run(300)
    t0, c0 = time.perf_counter(), time.process_time()
    eng.run(steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(json.dumps({"variant": variant, "particles": len(eng), "wall_s": wall, "cpu_s": cpu,
                      "ke_J": eng.energies()["translational_J"], "builds": eng.neighbour_stats()["builds"],
                      "load": os.getloadavg()[0]}))


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        a = sys.argv[2:]
        worker(a[0], a[1], int(a[2]), int(a[3]), a[4])
        return 0
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--case", choices=["mono2d", "poly2d"], default="mono2d")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--variants", nargs="+", choices=VARIANTS, default=["lean", "fused"])
    p.add_argument("--wait-policy", choices=["passive", "active"], default="passive")
    p.add_argument("--work", default="/tmp/floejam_sphere_variants")
    p.add_argument("--peer", default=str(pl.DEFAULT_PEER))
    args = p.parse_args()
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    data = work / pl.CASES[args.case][1]
    if not data.exists():
        subprocess.run([sys.executable, str(Path(args.peer) / "gen_data.py"), str(work)], check=True, capture_output=True)
    env = dict(os.environ, OMP_NUM_THREADS=str(args.threads), OMP_WAIT_POLICY=args.wait_policy)
    res: dict[str, list] = {v: [] for v in args.variants}
    for rep in range(args.reps):
        for v in args.variants:
            out = subprocess.run([sys.executable, __file__, "--worker", args.case, str(data), str(args.threads),
                                  str(args.steps), v], env=env, capture_output=True, text=True, check=True)
            rec = json.loads(out.stdout.strip().splitlines()[-1])
            res[v].append(rec)
            print(json.dumps({"rep": rep, **rec}), file=sys.stderr, flush=True)
    kes = {r["ke_J"] for v in args.variants for r in res[v]}
    for v in args.variants:
        n = res[v][0]["particles"]
        print(json.dumps({
            "case": args.case, "threads": args.threads, "variant": v, "steps": args.steps,
            "cpu_ns_per_particle_step": statistics.median(r["cpu_s"] for r in res[v]) / (args.steps * n) * 1e9,
            "wall_ns_per_particle_step": statistics.median(r["wall_s"] for r in res[v]) / (args.steps * n) * 1e9,
            "cpu_s_all": [r["cpu_s"] for r in res[v]], "wall_s_all": [r["wall_s"] for r in res[v]],
            "load": [r["load"] for r in res[v]], "all_variants_same_ke": len(kes) == 1}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
