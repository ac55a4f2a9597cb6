"""The run folder: everything one run writes, none of it looking complete before it is.

Layout::

    RUNNING                  marker while the run is in progress (removed last)
    FAILED                   marker of a run that stopped: the reason, one line (no summary.json)
    scenario.toml            the resolved scenario (every default filled in)
    manifest.json            versions, build, seed, thread counts, timings, spin-up transitions
    <design>/pier_loads.csv  per-window pier loads of one design run
    <design>/pier_series.csv full-rate pier loads (every outputs.pier_series_interval_s)
    <design>/sections.csv    per-section ice statistics and flow state at the output interval
    spinup/sections.csv      the same during the spin-up
    <part>/particles.pvd     ParaView collection of the particle frames of the spin-up or a design
    <part>/particles/frame_<window>.vtp   every floe at each outputs.particles_interval_s
    summary.json             per design: peak and mean pier force, peak moment, ... (written last)

Every file is written under a temporary name and renamed into place: whole files with
``write_atomic``; time series stream into ``.NAME.partial`` and are renamed when closed. A run
that fails or is interrupted leaves a FAILED marker, its partial series under their partial
names, and no summary.json. ``status(folder)`` tells a complete run from any other.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import socket
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .checkpoint import scenario_fingerprint

MANIFEST_VERSION = 1
RUNNING, FAILED = "RUNNING", "FAILED"
SUMMARY = "summary.json"
MANIFEST = "manifest.json"
SCENARIO = "scenario.toml"


class RunFolderError(Exception):
    """A run folder that cannot be used, with the reason."""


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write to a temporary name in the same folder, flush to disk and rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _json(obj: Any) -> str:
    return json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n"


def status(folder: str | Path) -> str:
    """'complete', 'running', 'failed' or 'incomplete' (no marker and no summary)."""
    folder = Path(folder)
    if (folder / FAILED).exists():
        return "failed"
    if (folder / RUNNING).exists():
        return "running"
    if (folder / SUMMARY).exists():
        return "complete"
    return "incomplete"


def _build_info() -> dict[str, Any] | None:
    """The DEM engine's build description, where the engine is installed here."""
    try:
        from floejam import dem   # optional: the orchestrator may drive a DEM node elsewhere
    except ImportError:
        return None
    info = getattr(dem, "build_info", None)
    return dict(info()) if callable(info) else None


class SeriesWriter:
    """A CSV time series streamed to ``.NAME.partial`` and renamed to NAME by ``close()``."""

    def __init__(self, path: Path, columns: Sequence[str]):
        self.path = path
        self.columns = tuple(columns)
        self.partial = path.with_name(f".{path.name}.partial")
        path.parent.mkdir(parents=True, exist_ok=True)
        self._f: io.TextIOWrapper | None = open(self.partial, "w", encoding="utf-8", newline="")
        self._csv = csv.writer(self._f, lineterminator="\n")
        self._csv.writerow(self.columns)
        self.rows = 0

    def write(self, row: Sequence[Any]) -> None:
        if self._f is None:
            raise RuntimeError(f"{self.path.name} is closed")
        if len(row) != len(self.columns):
            raise ValueError(f"{self.path.name}: a row of {len(row)} values for "
                             f"{len(self.columns)} columns")
        # repr keeps every float64 bit, so the series can be compared bitwise between runs.
        self._csv.writerow([repr(v) if isinstance(v, float) else v for v in row])
        self.rows += 1

    def flush(self) -> None:
        if self._f is not None:
            self._f.flush()

    def close(self) -> None:
        if self._f is None:
            return
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()
        self._f = None
        os.replace(self.partial, self.path)

    def abandon(self) -> None:
        """Stop writing and leave the series under its partial name."""
        if self._f is not None:
            self._f.close()
            self._f = None


PIER_COLUMNS = ("window", "t_s", "pier", "mean_force_x_N", "mean_force_y_N", "mean_force_z_N",
                "mean_force_horizontal_N", "mean_force_direction_deg", "max_force_x_N",
                "max_force_y_N", "max_force_z_N", "max_force_N", "impulse_Ns",
                "max_overturning_moment_Nm")
_PIER_INPUT = ("mean_force_x_N", "mean_force_y_N", "mean_force_z_N", "max_force_x_N",
               "max_force_y_N", "max_force_z_N", "impulse_Ns", "max_overturning_moment_Nm")


class PierLoads:
    """Per-window pier loads of one design: the CSV series and the design's summary numbers."""

    def __init__(self, path: Path, pier_count: int):
        self.series = SeriesWriter(path, PIER_COLUMNS)
        self.pier_count = pier_count
        self.windows = 0
        self.peak_force_N = [0.0] * pier_count
        self.peak_force_t_s: list[float | None] = [None] * pier_count
        self.sum_mean_force_N = [0.0] * pier_count
        self.impulse_Ns = [0.0] * pier_count
        self.peak_moment_Nm = [0.0] * pier_count

    def write(self, window: int, t_s: float, loads: Mapping[str, Sequence[float]]) -> None:
        """One window's loads: each field of the protocol's pier_loads kind, one value per pier
        (``t_s`` is the window's end)."""
        missing = [k for k in _PIER_INPUT if k not in loads]
        if missing:
            raise ValueError(f"pier loads of window {window} lack {', '.join(missing)}")
        for k in _PIER_INPUT:
            if len(loads[k]) != self.pier_count:
                raise ValueError(f"pier loads of window {window}: {k} has {len(loads[k])} values "
                                 f"for {self.pier_count} piers")
        for i in range(self.pier_count):
            fx, fy, fz = (float(loads[f"mean_force_{c}_N"][i]) for c in "xyz")
            mx, my, mz = (float(loads[f"max_force_{c}_N"][i]) for c in "xyz")
            horizontal = math.hypot(fx, fy)
            # The direction the ice pushes the pier, anticlockwise from +x.
            direction = math.degrees(math.atan2(fy, fx)) if horizontal > 0 else 0.0
            peak = math.sqrt(mx * mx + my * my + mz * mz)
            moment = float(loads["max_overturning_moment_Nm"][i])
            impulse = float(loads["impulse_Ns"][i])
            self.series.write([window, t_s, i, fx, fy, fz, horizontal, direction, mx, my, mz,
                               peak, impulse, moment])
            if peak > self.peak_force_N[i]:
                self.peak_force_N[i], self.peak_force_t_s[i] = peak, t_s
            self.sum_mean_force_N[i] += math.sqrt(fx * fx + fy * fy + fz * fz)
            self.impulse_Ns[i] += impulse
            self.peak_moment_Nm[i] = max(self.peak_moment_Nm[i], moment)
        self.windows += 1

    def summary(self) -> dict[str, Any]:
        """Per pier: peak force magnitude (and when), time-mean force magnitude, impulse, peak
        overturning moment; for the design, the largest of each over its piers."""
        n = max(self.windows, 1)
        piers = [{"pier": i, "peak_force_N": self.peak_force_N[i],
                  "peak_force_t_s": self.peak_force_t_s[i],
                  "mean_force_N": self.sum_mean_force_N[i] / n,
                  "impulse_Ns": self.impulse_Ns[i],
                  "peak_overturning_moment_Nm": self.peak_moment_Nm[i]}
                 for i in range(self.pier_count)]
        return {"windows": self.windows,
                "peak_force_N": max(self.peak_force_N, default=0.0),
                "mean_force_N": (max((p["mean_force_N"] for p in piers), default=0.0)),
                "peak_overturning_moment_Nm": max(self.peak_moment_Nm, default=0.0),
                "piers": piers}


PIER_SERIES_COLUMNS = ("window", "t_s", "pier", "force_x_N", "force_y_N", "force_z_N", "force_N",
                       "force_horizontal_N", "force_direction_deg", "overturning_moment_Nm",
                       "moment_x_Nm", "moment_y_Nm", "moment_z_Nm")
_SERIES_INPUT = ("t_s", "pier", "force_x_N", "force_y_N", "force_z_N", "moment_x_Nm",
                 "moment_y_Nm", "moment_z_Nm")


class PierSeries:
    """The full-rate pier loads of one design (the DEM's pier_series, every
    ``outputs.pier_series_interval_s``): per sample and pier the force vector, its magnitude,
    its horizontal part and direction, and the moment about the pier's base with its overturning
    part (the magnitude of the horizontal components)."""

    def __init__(self, path: Path, pier_count: int):
        self.series = SeriesWriter(path, PIER_SERIES_COLUMNS)
        self.pier_count = pier_count
        self.samples = 0
        self.peak_force_N = 0.0
        self.peak_moment_Nm = 0.0

    def write(self, window: int, series: Mapping[str, Sequence[float]]) -> None:
        missing = [k for k in _SERIES_INPUT if k not in series]
        if missing:
            raise ValueError(f"pier series of window {window} lacks {', '.join(missing)}")
        n = len(series["t_s"])
        for k in _SERIES_INPUT:
            if len(series[k]) != n:
                raise ValueError(f"pier series of window {window}: {k} has {len(series[k])} "
                                 f"rows, t_s has {n}")
        for r in range(n):
            pier = int(series["pier"][r])
            if not 0 <= pier < self.pier_count:
                raise ValueError(f"pier series of window {window}, row {r}: pier {pier}, the "
                                 f"design has {self.pier_count} piers")
            fx, fy, fz = (float(series[f"force_{c}_N"][r]) for c in "xyz")
            mx, my, mz = (float(series[f"moment_{c}_Nm"][r]) for c in "xyz")
            horizontal = math.hypot(fx, fy)
            magnitude = math.sqrt(fx * fx + fy * fy + fz * fz)
            # As in pier_loads.csv: the direction the ice pushes the pier, anticlockwise from +x.
            direction = math.degrees(math.atan2(fy, fx)) if horizontal > 0 else 0.0
            overturning = math.hypot(mx, my)
            self.series.write([window, float(series["t_s"][r]), pier, fx, fy, fz, magnitude,
                               horizontal, direction, overturning, mx, my, mz])
            self.peak_force_N = max(self.peak_force_N, magnitude)
            self.peak_moment_Nm = max(self.peak_moment_Nm, overturning)
        self.samples += n

    def summary(self, interval_s: float) -> dict[str, Any]:
        return {"interval_s": interval_s, "rows": self.samples,
                "peak_force_N": self.peak_force_N,
                "peak_overturning_moment_Nm": self.peak_moment_Nm}


class SectionStats:
    """Per-section ice statistics and flow state, one row per section every ``every`` windows.

    The fields are whatever the caller hands over (the protocol's ice_statistics and flow_state
    columns); they are fixed by the first write so that every row has the same columns."""

    def __init__(self, path: Path, stations_m: Sequence[float], every_windows: int):
        if every_windows < 1:
            raise ValueError(f"every_windows = {every_windows}, expected an integer >= 1")
        self.path = path
        self.stations_m = [float(x) for x in stations_m]
        self.every = every_windows
        self.fields: tuple[str, ...] | None = None
        self.series: SeriesWriter | None = None

    def due(self, window: int) -> bool:
        """Whether the state at the end of ``window`` (counted from 0) is written."""
        return (window + 1) % self.every == 0

    def write(self, window: int, t_s: float, columns: Mapping[str, Sequence[float]]) -> bool:
        """Write the window's per-section values if it is due; returns whether it wrote."""
        if not self.due(window):
            return False
        names = tuple(columns)
        if self.series is None:
            self.fields = names
            self.series = SeriesWriter(self.path, ("window", "t_s", "section", "station_m")
                                       + names)
        elif names != self.fields:
            raise ValueError(f"{self.path.name}: window {window} has fields {list(names)}, the "
                             f"series has {list(self.fields)}")
        n = len(self.stations_m)
        for name in names:
            if len(columns[name]) != n:
                raise ValueError(f"{self.path.name}: {name} has {len(columns[name])} values for "
                                 f"{n} sections")
        for j in range(n):
            self.series.write([window, t_s, j, self.stations_m[j]]
                              + [float(columns[name][j]) for name in names])
        return True

    def close(self) -> None:
        if self.series is not None:
            self.series.close()

    def abandon(self) -> None:
        if self.series is not None:
            self.series.abandon()


class RunFolder:
    """One run's folder. Create it with :meth:`create`; end it with :meth:`finish` or
    :meth:`fail` (a ``with`` block fails it on any exception, Ctrl-C included)."""

    def __init__(self, path: Path):
        self.path = path
        self.manifest: dict[str, Any] = {}
        self._series: list[SeriesWriter | SectionStats] = []   # closed or abandoned with the run
        self._t0 = time.monotonic()
        self.closed = False

    @classmethod
    def create(cls, path: str | Path, scenario, run_id: str, argv: Sequence[str] = (),
               versions: Mapping[str, str | None] | None = None) -> "RunFolder":
        path = Path(path)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise RunFolderError(f"{path} exists and is not an empty folder; choose another "
                                 "--out or remove it (a run never writes over another)")
        path.mkdir(parents=True, exist_ok=True)
        rf = cls(path)
        write_atomic(path / RUNNING, f"pid {os.getpid()} on {socket.gethostname()}, started "
                                     f"{_utc()}\n")
        write_atomic(path / SCENARIO, scenario.to_toml())
        cpu = os.cpu_count()
        rf.manifest = {
            "manifest_version": MANIFEST_VERSION,
            "status": "running",
            "run_id": run_id,
            "scenario": {"name": scenario["scenario.name"], "source": scenario.source,
                         "fingerprint": scenario_fingerprint(scenario.data)},
            "seed": scenario["scenario.seed"],
            "command": list(argv),
            "started_utc": _utc(),
            "finished_utc": None,
            "versions": dict(versions) if versions is not None else None,
            "build": {"dem": _build_info()},
            "platform": {"python": platform.python_version(), "implementation":
                         sys.implementation.name, "system": platform.platform(),
                         "machine": platform.machine(), "host": socket.gethostname()},
            "threads": {"dem_openmp": scenario["run.dem_threads"], "cpu_count": cpu,
                        "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS")},
            "timings_s": {},
            "spinup_transitions": [],
            "designs": scenario.design_names(),
            "failure": None,
        }
        rf.write_manifest()
        return rf

    def write_manifest(self) -> None:
        write_atomic(self.path / MANIFEST, _json(self.manifest))

    def record_timing(self, name: str, wall_s: float) -> None:
        self.manifest["timings_s"][name] = wall_s
        self.write_manifest()

    def record_transitions(self, transitions: Iterable[Any]) -> None:
        """The spin-up machine's transitions (dataclasses or dicts) with their measured values."""
        out = []
        for t in transitions:
            out.append(dict(t) if isinstance(t, Mapping) else
                       {k: getattr(t, k) for k in t.__dataclass_fields__})
        self.manifest["spinup_transitions"] = out
        self.write_manifest()

    def series(self, relative: str, columns: Sequence[str]) -> SeriesWriter:
        w = SeriesWriter(self.path / relative, columns)
        self._series.append(w)
        return w

    def pier_loads(self, design: str, pier_count: int) -> PierLoads:
        p = PierLoads(self.path / design / "pier_loads.csv", pier_count)
        self._series.append(p.series)
        return p

    def pier_series(self, design: str, pier_count: int) -> PierSeries:
        p = PierSeries(self.path / design / "pier_series.csv", pier_count)
        self._series.append(p.series)
        return p

    def section_stats(self, part: str, stations_m: Sequence[float],
                      every_windows: int) -> SectionStats:
        """Per-section series of one part of the run (``spinup`` or a design name)."""
        stats = SectionStats(self.path / part / "sections.csv", stations_m, every_windows)
        self._series.append(stats)
        return stats

    def finish(self, summary: Mapping[str, Any]) -> None:
        """Close every series, then write the manifest, then summary.json, then drop RUNNING:
        until the last step the folder still says it is running."""
        self._check_open()
        for w in self._series:
            w.close()
        self.manifest["status"] = "complete"
        self.manifest["finished_utc"] = _utc()
        self.manifest["timings_s"]["total"] = time.monotonic() - self._t0
        self.write_manifest()
        write_atomic(self.path / SUMMARY, _json(dict(summary)))
        (self.path / RUNNING).unlink()
        self.closed = True

    def fail(self, reason: str) -> None:
        """Mark the run failed: FAILED marker with the reason, partial series left partial."""
        self._check_open()
        for w in self._series:
            w.abandon()
        write_atomic(self.path / FAILED, reason.rstrip("\n") + "\n")
        self.manifest["status"] = "failed"
        self.manifest["failure"] = reason
        self.manifest["finished_utc"] = _utc()
        self.manifest["timings_s"]["total"] = time.monotonic() - self._t0
        self.write_manifest()
        (self.path / RUNNING).unlink(missing_ok=True)
        self.closed = True

    def _check_open(self):
        if self.closed:
            raise RuntimeError(f"run folder {self.path} is already closed")

    def __enter__(self) -> "RunFolder":
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is not None and not self.closed:
            if issubclass(exc_type, KeyboardInterrupt):
                self.fail("interrupted (Ctrl-C)")
            else:
                self.fail(f"{exc_type.__name__}: {exc}")
        elif not self.closed:
            self.fail("the run ended without writing its summary")
        return False


def _utc() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
