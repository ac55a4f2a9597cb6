#!/usr/bin/env python3
"""The floe-floe contact geometry alone, on the near pairs of bench/dem_throughput.py's settled scenes.

Takes the settled `mono` or `mixed` scene from dem_throughput's snapshot cache (made there by
`--settle-s`, 300 s for mono and 20 s for mixed by default; made here if missing), runs it a few
steps, writes every pair whose bounding spheres overlap in two consecutive states, compiles
`bench/pair_geometry/harness.cpp` against the engine's headers (`--include`, default
`dem_cpp/cpp`: point it at another copy of those sources to compare two versions) with the
engine's release flags, and runs it: the first state seeds each touching pair's rim-to-rim search
as the engine does, the second is timed. Reported: nanoseconds per pair (one thread), the shares
of pairs on the fast path and through GJK, and with `--compare OTHER_DIR` the largest differences
of distance, normal and contact point between the two header versions.

    python bench/pair_geometry.py --scene mono --json
    python bench/pair_geometry.py --scene mono --compare /tmp/old/dem_cpp/cpp
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
import dem_throughput as dt  # noqa: E402

SETTLE_S = {"mono": 300.0, "mixed": 20.0}
FLAGS = ["-O3", "-DNDEBUG", "-fno-math-errno", "-ffp-contract=off", "-std=c++17"]


def near_pairs(scene: str, cache: Path, settle_s: float) -> np.ndarray:
    from scipy.spatial import cKDTree
    length, width = dt.SCENES[scene]
    layout = dt.scene_layout(scene, length, width)
    snap = dt.settled_snapshot(scene, layout, length, width, 2, "seed", settle_s, cache)
    e = dt.engine_for(layout, length, width, 2, "seed", snap)
    e.run(5)
    x0, q0 = np.array(e.positions), np.array(e.orientations)
    e.run(1)
    x1, q1 = np.array(e.positions), np.array(e.orientations)
    r1, r2, rad = np.asarray(e.core_radii), np.asarray(e.dilations), np.asarray(e.radii)
    pairs = cKDTree(x1).query_pairs(2.0 * rad.max(), output_type="ndarray")
    d = np.linalg.norm(x1[pairs[:, 0]] - x1[pairs[:, 1]], axis=1)
    near = pairs[d < rad[pairs[:, 0]] + rad[pairs[:, 1]]]
    i, j = near[:, 0], near[:, 1]
    return np.stack([np.c_[x[i], q[i], r1[i], r2[i], x[j], q[j], r1[j], r2[j]] for x, q in ((x0, q0), (x1, q1))])


def compile_harness(include: Path, out: Path) -> None:
    cxx = shutil.which("c++") or shutil.which("g++")
    if cxx is None:
        raise SystemExit("no C++ compiler (c++ or g++) on PATH")
    src = ROOT / "bench" / "pair_geometry" / "harness.cpp"
    subprocess.run([cxx, *FLAGS, f"-I{include}", str(src), "-o", str(out)], check=True)


def run(exe: Path, pairs: Path, reps: int, dump: Path | None) -> dict:
    cmd = [str(exe), str(pairs), str(reps)] + ([str(dump)] if dump else [])
    return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", choices=sorted(dt.SCENES), default="mono")
    ap.add_argument("--settle-s", type=float, help="seconds of drift of the settled scene (default: 300 mono, 20 mixed)")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/floejam_dem_throughput"))
    ap.add_argument("--include", type=Path, default=ROOT / "dem_cpp" / "cpp", help="the engine's header folder")
    ap.add_argument("--compare", type=Path, help="a second header folder, timed and compared pair by pair")
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    settle = a.settle_s if a.settle_s is not None else SETTLE_S[a.scene]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        pairs = tmp / "pairs.bin"
        near_pairs(a.scene, a.cache, settle).astype("<f8").tofile(pairs)
        out = {"scene": a.scene, "settle_s": settle}
        versions = {"this": a.include} | ({"other": a.compare} if a.compare else {})
        dumps = {}
        for name, inc in versions.items():
            exe = tmp / f"harness_{name}"
            compile_harness(inc, exe)
            dumps[name] = tmp / f"{name}.bin"
            out[name] = run(exe, pairs, a.reps, dumps[name])
            out[name]["include"] = str(inc)
        if a.compare:
            p, q = (np.fromfile(dumps[k]).reshape(-1, 9) for k in ("this", "other"))
            out["max_abs_difference"] = {
                "distance_m": float(np.abs(p[:, 0] - q[:, 0]).max()),
                "normal": float(np.linalg.norm(p[:, 1:4] - q[:, 1:4], axis=1).max()),
                "point_m": float(np.linalg.norm(p[:, 4:7] - q[:, 4:7], axis=1).max()),
            }
    if a.json:
        print(json.dumps(out))
    else:
        for name in versions:
            r = out[name]
            print(f"{a.scene} {name}: {r['pairs']} pairs ({r['touching']} touching), {r['ns_per_pair']:.0f} ns per pair, "
                  f"fast path {r['fast_path_share']:.3f}, GJK {r['gjk_share']:.4f}  [{r['include']}]")
        if a.compare:
            print("largest differences:", out["max_abs_difference"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
