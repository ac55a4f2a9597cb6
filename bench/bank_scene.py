#!/usr/bin/env python3
"""Time of the structure pass on floes resting on and sliding down banks: the scene of
dem_cpp/tests/test_structure_shortcuts.py (72 tilted 3 m and 8 m floes dropped onto 2.5:1 banks
and a flat bed of 4 m strips, with friction), 500 untimed steps, then --steps timed ones, --reps
times from a fresh engine; the median wall time is reported with the structure contacts at the
end. Swap the installed engine module between runs to compare two builds.

    python bench/bank_scene.py --threads 1 --json
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "dem_cpp" / "tests"))
import test_structure_shortcuts as scene_mod  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=2500)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    walls = []
    for _ in range(a.reps):
        e = scene_mod.scene(True, a.threads)
        e.run(500)
        t0 = time.perf_counter()
        e.run(a.steps)
        walls.append(time.perf_counter() - t0)
    out = {"floes": int(e.n_bodies), "threads": a.threads, "steps": a.steps, "wall_s": walls,
           "median_wall_s": float(np.median(walls)), "structure_contacts": int(len(e.structure_contacts()["id"]))}
    if a.json:
        print(json.dumps(out))
    else:
        print(f"{out['floes']} floes, {a.threads} threads: {a.steps} steps in {out['median_wall_s']:.3f} s "
              f"(median of {a.reps}), {out['structure_contacts']} structure contacts at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
