#!/usr/bin/env python3
"""Side-by-side throughput of floejam's DEM and LAMMPS (GRANULAR + OPENMP) on the peer raft scenes.

Both codes start from the same data files (written by the peer's gen_data.py), with the same
contact law (gran/hooke/history; floejam's `lammps/gran_hooke_history`), the same parameters
and step, LAMMPS's velocity-Verlet order (floejam integrator `lammps_verlet`), motion held in
the plane for the 2D cases, and the same protocol: 1000 untimed warm-up steps, then 10,000
timed steps with a set-up force evaluation in between (LAMMPS runs one at every `run`).
Runs are interleaved (for each repeat: each case, each thread count, LAMMPS then floejam)
and the median of the repeats is reported. LAMMPS runs as one MPI rank with
`-sf omp -pk omp N` and OMP_NUM_THREADS=N; the newton setting and the OpenMP wait policy
(the same for both codes) are stated in every record. floejam's orientation update is off
unless `--orientation on`: LAMMPS nve/sphere integrates no orientation, and a sphere's
orientation enters nothing else (positions and velocities are bitwise the same).

    python bench/peer_lammps.py --json                 # mono2d and poly2d, 1 and 2 threads, 5 repeats
    python bench/peer_lammps.py --cases mono2d --threads 2 --reps 3
    python bench/peer_lammps.py --json --cases mono2d_disks poly2d_disks --threads 2 --reps 3

The cases mono2d_disks and poly2d_disks run floejam with dilated disks of d/h = 3 under the
seed's law on the same start files, against LAMMPS's spheres (DISK_DOC below says how); their
records add the disk run's CPU time, contacts per floe and the engine's phase shares.

Needs LAMMPS installed as ../shared/peer/README.md says (venv /tmp/lmp). The machine this
runs on may be shared: every figure is wall-clock time and inherits that noise.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PEER = REPO.parent / "shared" / "peer" / "lammps"

KN = 1.0e7
M_SMALL = 917.0 * math.pi / 6.0 * 3.0**3
GAMMA_N = 2.0 * math.sqrt(2.0 * KN / M_SMALL)
DT = math.sqrt(M_SMALL / KN) / 20.0
LAW = {"kn": KN, "kt": 2.0 / 7.0 * KN, "gamma_n": GAMMA_N, "mu": 0.5, "damp_tangential": 1.0}

# case -> (LAMMPS input, data file, extra LAMMPS vars, 2D?); the *_disks cases run LAMMPS's
# sphere case on the same start file and floejam with dilated disks (DISK_DOC)
CASES = {
    "mono2d": ("mono2d.in", "mono2d.data", [], True),
    "poly2d": ("poly2d.in", "poly2d.data", ["-var", "nstyle", "multi"], True),
    "mono3d": ("mono3d.in", "mono3d.data", [], False),
    "mono2d_disks": ("mono2d.in", "mono2d.data", [], True),
    "poly2d_disks": ("poly2d.in", "poly2d.data", ["-var", "nstyle", "multi"], True),
}

DISK_DOC = """\
Disk cases (issue 5): each sphere of diameter d in the start file becomes a dilated disk of the
same plan diameter and d/h = 3: thickness h = d / 3, dilation R2 = h / 2 = d / 6, core radius
R1 = d / 2 - R2 = d / 3, same centre, density, velocity and spin. The seed's contact law
(seed/hopkins_daly) with k_n = E_contact h_min, E_contact = 1e7 Pa, so a 3 m pair has LAMMPS's
k_n = 1e7 N/m (larger floes are stiffer by their thickness), damping ratio 0.9 (the law needs
< 1; LAMMPS's pair is critical), k_t = 0.6 k_n, friction 0.5, the face manifold on and the
fast path off (the law's defaults). The product's integrator (splitting), planar mode off,
floes free to tilt, no gravity, no water, no walls: the raft floats in space like LAMMPS's 2D
scene. Nothing pushes a floe out of the plane (every force and velocity starts horizontal), so
the floes stay level. The step is the smaller of LAMMPS's and the engine's stable step for the
disks; throughput is per step."""
SEED_LAW = {"E_contact": 1.0e7, "damping_ratio": 0.9, "kt_ratio": 0.6, "mu": 0.5}


def run_lammps(args, case: str, threads: int, work: Path, tag: str) -> dict:
    infile, data, extra, _ = CASES[case]
    lmp = Path(args.lammps_venv) / "bin" / "lmp"
    env = omp_env(threads, args.wait_policy)
    env["LD_LIBRARY_PATH"] = str(Path(args.lammps_venv) / "lib") + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
    log = work / f"lmp_{tag}.log"
    cmd = [str(lmp), "-sf", "omp", "-pk", "omp", str(threads), "-nocite", "-in", str(Path(args.peer) / infile),
           "-log", str(log), "-screen", "none", "-var", "dir", str(args.peer), "-var", "data", str(work / data),
           "-var", "newt", args.newton, "-var", "nwarm", str(args.nwarm), "-var", "nrun", str(args.nrun),
           "-var", "dump", str(work / f"lmp_{tag}.dump"), *extra]
    subprocess.run(cmd, env=env, check=True)
    text = log.read_text()
    loops = [float(x) for x in re.findall(r"Loop time of ([0-9.eE+-]+)", text)]
    # LAMMPS's "CPU use": the process CPU time (every thread) over the loop's wall time
    cpu_pct = [float(x) for x in re.findall(r"([0-9.]+)% CPU use", text)]
    atoms = int(re.search(r"Loop time of [0-9.eE+-]+ on \d+ procs for (\d+) steps with (\d+) atoms", text).group(2))
    # thermo table of the timed run: the last block between a "Step" header and "Loop time"
    blocks = re.findall(r"\n\s*Step\s+Atoms\s+KinEng[^\n]*\n(.*?)\nLoop time", text, re.S)
    ke = [(int(ln.split()[0]), float(ln.split()[2])) for ln in blocks[-1].strip().splitlines() if ln.split()[0].isdigit()]
    return {"loop_s": loops[-1], "cpu_s": loops[-1] * cpu_pct[-1] / 100.0 if cpu_pct else None,
            "atoms": atoms, "ke": ke, "load": os.getloadavg()[0]}


def floejam_worker(argv: list[str]) -> None:
    """Runs in a child process so each code gets the same fresh-process conditions."""
    case, threads, data_path, nwarm, nrun = argv[0], int(argv[1]), argv[2], int(argv[3]), int(argv[4])
    orientation = argv[5] == "on" if len(argv) > 5 else True
    fused = argv[6] == "on" if len(argv) > 6 else False
    import floejam.dem as dem

    two_d = CASES[case][3]
    data = dem.read_lammps_data(data_path)
    if case.endswith("_disks"):
        disk_worker(dem, data, threads, nwarm, nrun, argv[7] == "on" if len(argv) > 7 else True,
                    argv[8] == "on" if len(argv) > 8 else True)
        return
    kw = dict(dt_s=DT, law_params=LAW, periodic=(True, True, False), planar=two_d, threads=threads,
              integrator="lammps_verlet", skin_m=0.3)
    if not two_d:
        kw["gravity"] = (0.0, 0.0, -9.81)
    eng = dem.engine_from_lammps_data(data, **kw)
    if not two_d:
        eng.add_plane_wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    # LAMMPS nve/sphere integrates no orientation; a sphere's orientation changes nothing else
    # (floejam's track_orientation switch, tests/test_lean_pass.py)
    eng.track_orientation = orientation
    eng.fused_sphere_steps = fused
    eng.run(nwarm)
    eng.setup_forces()  # LAMMPS evaluates forces (without a history update) at every `run`
    ke = [(nwarm, eng.energies()["translational_J"])]
    elapsed = 0.0
    cpu = 0.0  # CPU time of the whole process (every thread), as LAMMPS's "CPU use" counts it
    chunk = 1000
    done = 0
    while done < nrun:
        k = min(chunk, nrun - done)
        t0, c0 = time.perf_counter(), time.process_time()
        eng.run(k)
        elapsed += time.perf_counter() - t0
        cpu += time.process_time() - c0
        done += k
        ke.append((nwarm + done, eng.energies()["translational_J"]))
    print(json.dumps({"loop_s": elapsed, "cpu_s": cpu, "atoms": len(eng), "ke": ke, "neighbour": eng.neighbour_stats(),
                      "build": dem.build_info(), "lean_path": eng.lean_path_applies,
                      "track_orientation": eng.track_orientation, "fused_sphere_steps": eng.fused_sphere_steps,
                      "spatial_order": eng.spatial_order, "thread_affinity": eng.thread_affinity,
                      "cross_class_from_large": eng.cross_class_from_large,
                      "load": os.getloadavg()[0]}))


def disk_worker(dem, data, threads: int, nwarm: int, nrun: int, phases: bool, fast_path: bool = True) -> None:
    d = data.diameters_m
    r2 = d / 6.0
    r1 = 0.5 * d - r2
    law = dict(SEED_LAW, fast_path=1.0 if fast_path else 0.0)
    eng = dem.Engine(dt_s=1e-6, contact_law="seed/hopkins_daly", law_params=law, integrator="splitting",
                     planar=False, periodic=(True, True, False), box_lo=data.box_lo, box_hi=data.box_hi,
                     gravity=(0.0, 0.0, 0.0), skin_m=0.3, threads=threads)
    eng.add_floes(data.ids, data.positions_m, core_radius_m=r1, dilation_m=r2,
                  density_kg_m3=data.densities_kg_m3, velocities=data.velocities_m_s,
                  angular_velocities=data.angular_velocities_rad_s)
    stable = eng.stable_time_step()
    eng.set_time_step(min(DT, stable["dt_max_s"]))
    eng.run(nwarm)
    ke = [(nwarm, eng.energies()["translational_J"])]
    elapsed = cpu = 0.0
    chunk = 1000
    done = 0
    contacts = []
    while done < nrun:
        k = min(chunk, nrun - done)
        t0, c0 = time.perf_counter(), time.process_time()
        eng.run(k)
        elapsed += time.perf_counter() - t0
        cpu += time.process_time() - c0
        done += k
        ke.append((nwarm + done, eng.energies()["translational_J"]))
        contacts.append(len(eng.contacts()["id_a"]))
    out = {"loop_s": elapsed, "cpu_s": cpu, "atoms": len(eng), "ke": ke, "neighbour": eng.neighbour_stats(),
           "build": dem.build_info(), "load": os.getloadavg()[0], "dt_s": eng.dt_s, "stable_step": stable,
           "contacts_per_floe": 2.0 * statistics.mean(contacts) / len(eng),
           "max_tilt_rad": float(np.max(np.arccos(np.clip(np.abs(1.0 - 2.0 * (eng.orientations[:, 1] ** 2 + eng.orientations[:, 2] ** 2)), 0.0, 1.0))))}
    if phases:
        # time shares from the engine's phase timers, on a further chunk (the timed run above is
        # with the timers off)
        eng.phase_timing = True
        eng.reset_phase_times()
        eng.run(chunk)
        out["phase_times"] = eng.phase_times()
    print(json.dumps(out))


def omp_env(threads: int, policy: str) -> dict:
    """The environment of a run: N OpenMP threads and the wait policy ("default": left unset, as
    the peer's RESULTS.md ran LAMMPS; libgomp then spins briefly before it sleeps)."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    env.pop("OMP_WAIT_POLICY", None)
    if policy != "default":
        env["OMP_WAIT_POLICY"] = policy
    return env


def run_floejam(args, case: str, threads: int, work: Path) -> dict:
    env = omp_env(threads, args.wait_policy)
    out = subprocess.run([sys.executable, __file__, "--worker", case, str(threads), str(work / CASES[case][1]),
                          str(args.nwarm), str(args.nrun), args.orientation, args.fused, args.phase_times,
                          args.fast_path],
                         env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def ke_rel_diff(a: list, b: list) -> float:
    da, db = dict(a), dict(b)
    common = sorted(set(da) & set(db))
    return max(abs(da[s] - db[s]) / abs(db[s]) for s in common) if common else float("nan")


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        floejam_worker(sys.argv[2:])
        return 0
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", nargs="+", default=["mono2d", "poly2d"], choices=sorted(CASES))
    p.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--nwarm", type=int, default=1000)
    p.add_argument("--nrun", type=int, default=10000)
    p.add_argument("--newton", choices=["off", "on"], default="off")
    p.add_argument("--lammps-venv", default="/tmp/lmp")
    p.add_argument("--peer", default=str(DEFAULT_PEER), help="folder with the peer's LAMMPS inputs and gen_data.py")
    p.add_argument("--work", default="/tmp/floejam_peer_lammps")
    p.add_argument("--wait-policy", choices=["default", "passive", "active"], default="default",
                   help="OMP_WAIT_POLICY for both codes: default leaves it unset, as the peer's RESULTS.md ran "
                        "LAMMPS (passive slows LAMMPS's many short parallel regions 2-3x at 2 threads on a quiet "
                        "machine, so it flatters floejam; on an oversubscribed machine spinning slows both)")
    p.add_argument("--orientation", choices=["off", "on"], default="off",
                   help="floejam's track_orientation: LAMMPS nve/sphere integrates no orientation, so off "
                        "compares the same work; positions and velocities are bitwise the same either way")
    p.add_argument("--fused", choices=["off", "on"], default="off",
                   help="floejam's fused_sphere_steps (one loop per step, pairs from both sides); off: a pair "
                        "loop and a body loop per step. Results are bitwise the same")
    p.add_argument("--phase-times", choices=["off", "on"], default="on",
                   help="disk cases: after the timed run, 1000 more steps with the engine's phase timers on "
                        "for the time shares (contact geometry among them)")
    p.add_argument("--fast-path", choices=["off", "on"], default="on",
                   help="disk cases: the seed law's closed-form distance for two nearly horizontal floes "
                        "within its proven error bound (on: the scenarios' default, "
                        "contact.horizontal_fast_path; off: the general method for every pair)")
    p.add_argument("--json", action="store_true", help="one JSON object per case and thread count")
    args = p.parse_args()
    if not (Path(args.lammps_venv) / "bin" / "lmp").exists():
        print(f"LAMMPS not found at {args.lammps_venv}/bin/lmp; install it as {args.peer}/../README.md says", file=sys.stderr)
        return 2
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    subprocess.run([sys.executable, str(Path(args.peer) / "gen_data.py"), str(work)], check=True, capture_output=True)
    runs: dict[tuple[str, int], dict[str, list]] = {}
    for rep in range(args.reps):
        for case in args.cases:
            for t in args.threads:
                r = runs.setdefault((case, t), {"lammps": [], "floejam": []})
                r["lammps"].append(run_lammps(args, case, t, work, f"{case}_t{t}_r{rep}"))
                r["floejam"].append(run_floejam(args, case, t, work))
                if not args.json:
                    print(f"rep {rep} {case} threads={t}: lammps {r['lammps'][-1]['loop_s']:.3f} s, "
                          f"floejam {r['floejam'][-1]['loop_s']:.3f} s", file=sys.stderr)
    for case in args.cases:
        for t in args.threads:
            r = runs[(case, t)]
            n = r["lammps"][0]["atoms"]
            lam = statistics.median(x["loop_s"] for x in r["lammps"])
            fj = statistics.median(x["loop_s"] for x in r["floejam"])
            # LAMMPS's own spread: its KE history at this thread count against the other counts
            other = [runs[(case, u)]["lammps"][0]["ke"] for u in args.threads if u != t]
            disks = case.endswith("_disks")
            rec = {
                "case": case + ("_multi" if case == "poly2d" else ""),
                "threads": t,
                "particles": n,
                "steps": args.nrun,
                "newton": args.newton,
                "omp_wait_policy": args.wait_policy,
                "floejam_track_orientation": r["floejam"][0].get("track_orientation"),
                "floejam_lean_path": r["floejam"][0].get("lean_path"),
                "floejam_fused_sphere_steps": r["floejam"][0].get("fused_sphere_steps"),
                "floejam_spatial_order": r["floejam"][0].get("spatial_order"),
                "floejam_thread_affinity": r["floejam"][0].get("thread_affinity"),
                "floejam_cross_class_from_large": r["floejam"][0].get("cross_class_from_large"),
                "reps": args.reps,
                "floejam_particle_steps_per_s": n * args.nrun / fj,
                "lammps_particle_steps_per_s": n * args.nrun / lam,
                "ratio": lam / fj,
                "floejam_loop_s_median": fj,
                "lammps_loop_s_median": lam,
                "floejam_loop_s_all": [x["loop_s"] for x in r["floejam"]],
                "lammps_loop_s_all": [x["loop_s"] for x in r["lammps"]],
                # per repeat, the pair run back to back: wall ratio, and the ratio of CPU seconds
                # (all threads), which the other work on a shared machine disturbs less
                "ratio_per_rep": [a["loop_s"] / b["loop_s"] for a, b in zip(r["lammps"], r["floejam"])],
                "floejam_cpu_s_all": [x["cpu_s"] for x in r["floejam"]],
                "lammps_cpu_s_all": [x["cpu_s"] for x in r["lammps"]],
                "cpu_ratio": (statistics.median(x["cpu_s"] for x in r["lammps"])
                              / statistics.median(x["cpu_s"] for x in r["floejam"]))
                             if all(x["cpu_s"] for x in r["lammps"]) else None,
                "load_average_1min": [x["load"] for x in r["lammps"] + r["floejam"]],
                # disks are other bodies under another law: their kinetic energy is not LAMMPS's
                "ke_max_rel_diff_vs_lammps": None if disks else ke_rel_diff(r["floejam"][0]["ke"], r["lammps"][0]["ke"]),
                "lammps_ke_max_rel_diff_across_threads": max((ke_rel_diff(r["lammps"][0]["ke"], o) for o in other), default=None),
                "floejam_neighbour": r["floejam"][0]["neighbour"],
                "ke_history_floejam": r["floejam"][0]["ke"],
                "ke_history_lammps": r["lammps"][0]["ke"],
            }
            if disks:
                f0 = r["floejam"][0]
                rec.update({
                    "floejam_shape": "dilated disk, same plan diameter as the sphere, d/h = 3 (R1 = d/3, R2 = d/6)",
                    "floejam_law": {"name": "seed/hopkins_daly", **SEED_LAW, "fast_path": args.fast_path == "on"},
                    "floejam_dt_s": f0["dt_s"], "lammps_dt_s": DT,
                    "floejam_cpu_s_all": [x["cpu_s"] for x in r["floejam"]],
                    "lammps_cpu_s_all": [x["cpu_s"] for x in r["lammps"]],
                    # on a loaded machine the CPU times are the steadier figures: LAMMPS's CPU
                    # time over floejam's, each the median of the repeats (both include every thread)
                    "cpu_ratio": (statistics.median(x["cpu_s"] for x in r["lammps"])
                                  / statistics.median(x["cpu_s"] for x in r["floejam"]))
                                 if all(x["cpu_s"] for x in r["lammps"]) else None,
                    "pair_ratio_all": [lx["loop_s"] / fx["loop_s"] for lx, fx in zip(r["lammps"], r["floejam"])],
                    "floejam_contacts_per_floe": statistics.median(x["contacts_per_floe"] for x in r["floejam"]),
                    "floejam_max_tilt_rad": max(x["max_tilt_rad"] for x in r["floejam"]),
                    "floejam_phase_times": [x.get("phase_times") for x in r["floejam"]],
                })
                pts = [x.get("phase_times") for x in r["floejam"] if x.get("phase_times")]
                if pts:
                    tot = sum(q["total_s"] for q in pts)
                    rec["floejam_time_share"] = {k[:-2]: sum(q[k] for q in pts) / tot for k in
                                                 ("neighbour_search_s", "contact_forces_s", "contact_geometry_s",
                                                  "integration_s", "other_s")}
            if args.json:
                print(json.dumps(rec))
            else:
                tail = f"CPU ratio {rec['cpu_ratio']:.2f}  " if rec.get("cpu_ratio") else ""
                tail += (f"shares {rec.get('floejam_time_share')}" if disks
                         else f"KE diff {rec['ke_max_rel_diff_vs_lammps']:.2e}")
                print(f"{rec['case']:14s} threads={t} floejam {rec['floejam_particle_steps_per_s'] / 1e6:7.2f} M/s  "
                      f"lammps {rec['lammps_particle_steps_per_s'] / 1e6:7.2f} M/s  ratio {rec['ratio']:.2f}  " + tail)
    return 0


if __name__ == "__main__":
    sys.exit(main())
