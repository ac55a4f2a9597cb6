"""Check a run folder written by `floejam run` in the compose services.

    python3 docker/check_run_folder.py RUN_DIR

The layout is the one `floejam.orchestrator.runfolder` documents and the integration tests
(tests/test_integration_run.py) check on a run of the real processes:

- no RUNNING or FAILED marker, and no file left under a temporary name (`.NAME.partial`,
  `.NAME.*.tmp`);
- `scenario.toml`, the resolved scenario, readable as TOML;
- `manifest.json` with status "complete", a non-empty list of designs and both nodes, dem and
  hydraulics, under "nodes" (a run that drove nodes started elsewhere with `--connect`, as the
  compose services do, lists no nodes);
- `summary.json` (written last) with a result, jam verdict included, for every design the
  manifest lists;
- `coupling.csv` with a row per window, its parts in the order run: the spin-up (unless the run
  was resumed from a checkpoint), then every design;
- for the spin-up (same condition) and every design, `PART/sections.csv` and
  `PART/dem_metrics.csv` with a header and rows, and for every design `PART/pier_loads.csv` with
  a header (a design without piers has no rows);
- `checkpoint/spinup.ckpt`, not empty.

Files and keys it does not name are allowed, so the run may write more than this without the
check failing. Exit status 0 when all holds; otherwise one line per problem and status 1.
Standard library only, so the host's python3 runs it on the volume.
"""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

UNFINISHED_SUFFIXES = (".tmp", ".partial")
NODES = ("dem", "hydraulics")


def _json(path: Path, found: list[str]):
    if not path.is_file():
        found.append(f"{path}: missing")
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        found.append(f"{path}: not valid JSON ({exc})")
        return None


def _csv(path: Path, found: list[str], rows_needed: bool) -> list[dict[str, str]] | None:
    """The rows of a CSV series; a problem when it is missing, has no header, or (when
    rows_needed) no rows."""
    if not path.is_file():
        found.append(f"{path}: missing")
        return None
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            header = reader.fieldnames
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        found.append(f"{path}: not a readable CSV file ({exc})")
        return None
    if not header:
        found.append(f"{path}: empty (no header)")
        return None
    if rows_needed and not rows:
        found.append(f"{path}: a header and no rows")
    return rows


def _check_toml(path: Path, found: list[str]) -> None:
    if not path.is_file():
        found.append(f"{path}: missing (the resolved scenario)")
        return
    try:
        import tomllib
    except ImportError:        # Python before 3.11: presence is all that can be checked
        return
    try:
        tomllib.loads(path.read_text())
    except (OSError, ValueError) as exc:
        found.append(f"{path}: not valid TOML ({exc})")


def problems(run_dir: Path) -> list[str]:
    if not run_dir.is_dir():
        return [f"{run_dir}: no such run folder"]
    found: list[str] = []
    for marker in ("RUNNING", "FAILED"):
        if (run_dir / marker).exists():
            reason = (run_dir / marker).read_text().strip() if marker == "FAILED" else ""
            found.append(f"{run_dir / marker}: the run is not complete {reason}".rstrip())
    _check_toml(run_dir / "scenario.toml", found)
    manifest = _json(run_dir / "manifest.json", found)
    summary = _json(run_dir / "summary.json", found)

    designs: list[str] = []
    resumed = False
    if manifest is not None and not isinstance(manifest, dict):
        found.append(f"{run_dir / 'manifest.json'}: not a JSON object")
    elif isinstance(manifest, dict):
        if manifest.get("status") != "complete":
            found.append(f"{run_dir / 'manifest.json'}: status {manifest.get('status')!r}, "
                         "expected 'complete'")
        listed = manifest.get("designs")
        if isinstance(listed, list) and listed and all(isinstance(d, str) for d in listed):
            designs = listed
        else:
            found.append(f"{run_dir / 'manifest.json'}: 'designs' is {listed!r}, expected a "
                         "non-empty list of design names")
        # The nodes the run started itself are listed; a run that drove nodes started elsewhere
        # (`--connect`, as under compose) lists none.
        nodes = manifest.get("nodes")
        command = manifest.get("command")
        connected = isinstance(command, list) and "--connect" in command
        if nodes is None and not connected:
            found.append(f"{run_dir / 'manifest.json'}: no 'nodes', and the run did not --connect "
                         "to nodes started elsewhere")
        elif nodes is not None:
            missing_nodes = [n for n in NODES if not isinstance(nodes, dict) or n not in nodes]
            if missing_nodes:
                found.append(f"{run_dir / 'manifest.json'}: no entry for the node(s) "
                             f"{', '.join(missing_nodes)} under 'nodes'")
        resumed = bool(manifest.get("resumed_from"))

    if summary is not None:
        results = summary.get("designs") if isinstance(summary, dict) else None
        if not isinstance(results, dict) or not results:
            found.append(f"{run_dir / 'summary.json'}: no design results (expected a non-empty 'designs')")
        else:
            missing = [d for d in designs if d not in results]
            if missing:
                found.append(f"{run_dir / 'summary.json'}: no result for {', '.join(missing)}")
            for name, result in results.items():
                jam = result.get("jam") if isinstance(result, dict) else None
                if not isinstance(jam, dict) or jam.get("jammed") not in (True, False, None):
                    found.append(f"{run_dir / 'summary.json'}: design {name} has no jam verdict "
                                 "(expected 'jam': {'jammed': true|false|null, ...})")

    parts = ([] if resumed else ["spinup"]) + designs
    coupling = _csv(run_dir / "coupling.csv", found, rows_needed=True)
    if coupling and designs:
        if "part" not in coupling[0]:
            found.append(f"{run_dir / 'coupling.csv'}: no 'part' column")
        else:
            order: list[str] = []
            for row in coupling:
                if not order or order[-1] != row["part"]:
                    order.append(row["part"])
            if order != parts:
                found.append(f"{run_dir / 'coupling.csv'}: parts {order}, expected {parts}")
    for part in parts:
        _csv(run_dir / part / "sections.csv", found, rows_needed=True)
        _csv(run_dir / part / "dem_metrics.csv", found, rows_needed=True)
    for part in designs:
        _csv(run_dir / part / "pier_loads.csv", found, rows_needed=False)
    ckpt = run_dir / "checkpoint" / "spinup.ckpt"
    if not ckpt.is_file() or ckpt.stat().st_size == 0:
        found.append(f"{ckpt}: missing or empty (the spin-up checkpoint)")

    for path in sorted(run_dir.rglob("*")):
        if path.name.endswith(UNFINISHED_SUFFIXES):
            found.append(f"{path}: unfinished output left behind")
    return found


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: check_run_folder.py RUN_DIR", file=sys.stderr)
        return 2
    found = problems(Path(argv[0]))
    for line in found:
        print(f"check_run_folder: {line}", file=sys.stderr)
    if not found:
        print(f"check_run_folder: {argv[0]} is complete")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
