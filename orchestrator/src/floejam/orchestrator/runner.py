"""One coupled run: the spin-up, its checkpoint, then each design from that checkpoint.

The spin-up machine decides, the lockstep driver steps the nodes, the run folder records. This
module knows no transport (the driver's link does) and starts no process.

What it assumes of the nodes, beyond the protocol:

- ``configure`` with the resolved scenario sets up a model from scratch; the hydraulics starts
  from its direct steady solve (HYDRO_STEADY's entry action), the DEM without floes.
- The DEM lays out its floes when a step first carries phase ICE_PLACED (that state's entry
  action); the phase fields say everything else a node must do.
- A design run configures each node with the design (its structures are configuration) and then
  restores the checkpoint's snapshot (the state), in a new epoch.
- The DEM's ``dem_metrics`` counts (floes, passage at the bridge line) are cumulative since it was
  configured and restored with its state, so a design's ice passage is its last value minus the
  value at the checkpoint, which the checkpoint keeps.

Per part of the run (``spinup`` or a design) the folder gets ``dem_metrics.csv``: every window's
DEM metrics and ``floes_unaccounted`` (placed minus in the reach, passed and removed: 0 when the
DEM's bookkeeping is exact); with implicit coupling also ``coupling_iterations.csv``, one row per
iteration with its epoch and residuals.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from floejam.protocol import SCHEMA

from . import checkpoint as ckpt_io
from . import measure
from .jam import JamWatch
from .lockstep import (NODES, RELAXED_BY_SCHEME, ImplicitSettings, Lockstep, LockstepError,
                       WindowResult, check_interfaces)
from .particles import ParticleSeries
from .progress import Progress
from .runfolder import PierLoads, PierSeries, RunFolder, SectionStats, SeriesWriter, write_atomic
from .scenario import BASELINE, Scenario
from .spinup import RESTORE_CHECKPOINT, SpinUp, SpinupSettings, State


@dataclass(frozen=True)
class Reach:
    """What the run needs to know of the channel and the designs, from the geometry."""
    stations_m: tuple[float, ...]
    structure_station_m: float | None
    # design -> rows of its pier_loads: its piers, then its plates (booms, gates)
    design_piers: Mapping[str, int] = field(default_factory=dict)


def reach_from_scenario(scenario: Scenario) -> Reach:
    """The reach of a straight generated channel, from the scenario alone: equally spaced
    sections (``geometry.channel.section_spacing_m``), x as the station, the structure station
    given or the most upstream pier or plate. A channel from files: the sections file's
    stations and ``spinup.structure_station_m``. A generated bend needs its geometry."""
    g = scenario["geometry"]
    designs = scenario["designs"]
    station = scenario["spinup"].get("structure_station_m")
    if g["kind"] == "files":
        return _reach_from_files(scenario, station)
    if g["channel"]["bend_angle_deg"] != 0.0:
        raise ValueError("the reach of a bent or surveyed channel comes from its geometry "
                         "(projection onto the centerline), not from the scenario alone")
    c = g["channel"]
    n = round(c["length_m"] / c["section_spacing_m"]) + 1
    stations = tuple(c["length_m"] * j / (n - 1) for j in range(n))
    if station is None:
        fronts = [p["x_m"] - p["diameter_m"] / 2 for d in designs.values() for p in d["piers"]]
        for d in designs.values():
            for q in d["plates"]:
                fronts += ([min(q["x1_m"], q["x2_m"])] if q["kind"] == "points"
                           else [q["station_m"]])
        station = min(fronts) if fronts else None
    return Reach(stations, station, {name: len(d["piers"]) + len(d["plates"])
                                     for name, d in designs.items()})


def _reach_from_files(scenario: Scenario, station: float | None) -> Reach:
    """The reach of a channel given as CSV files: the stations are those of the sections file
    (the points of one section share a station), in the order the file gives them. Without
    ``spinup.structure_station_m`` the structure station would need each pier projected onto
    the centerline, which is the DEM's work, so it is then required."""
    import csv

    if station is None:
        raise ValueError("a channel from files needs spinup.structure_station_m (the station of "
                         "the most upstream structure line)")
    path = Path(scenario["geometry.sections_file"])
    if not path.is_absolute():
        path = scenario.base_dir / path
    stations: list[float] = []
    try:
        with path.open(newline="") as fh:
            for line, row in enumerate(csv.DictReader(fh), start=2):
                try:
                    s = float(row["station_m"])
                except (KeyError, TypeError, ValueError):
                    raise ValueError(f"{path} line {line}: expected a number in station_m") \
                        from None
                if not stations or stations[-1] != s:
                    stations.append(s)
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror or exc}") from None
    if len(stations) < 2 or any(b <= a for a, b in zip(stations, stations[1:])):
        raise ValueError(f"{path}: the sections' stations must be at least two and increase "
                         "down the file")
    designs = scenario["designs"]
    return Reach(tuple(stations), float(station),
                 {name: len(d["piers"]) for name, d in designs.items()})


METRIC_FIELDS = tuple(f.name for f in SCHEMA.kind("dem_metrics").fields)
# coupling.csv: one row per completed window (the accepted iteration under implicit coupling),
# with the tag of each node's ack as it arrived, wall and compute times and the overhead.
COUPLING_COLUMNS = ("part", "epoch", "window", "iteration", "t_start_s", "t_end_s",
                    "dem_ack_epoch", "dem_ack_window", "dem_ack_iteration",
                    "hydraulics_ack_epoch", "hydraulics_ack_window", "hydraulics_ack_iteration",
                    "wall_s", "dem_compute_wall_s", "hydraulics_compute_wall_s", "overhead",
                    "stale_dropped", "released_s")


def coupling_row(part: str, result: WindowResult, origin: float = 0.0) -> list[Any]:
    """A coupling.csv row; ``released_s`` is when the step went out, on the driver's clock from
    ``origin``, so consecutive rows give the whole period of a window, bookkeeping included."""
    row: list[Any] = [part, result.epoch, result.window, result.iteration, result.t_start_s,
                      result.t_end_s]
    for node in NODES:
        row += list(result.acks.get(node, ("", "", "")))
    row += [result.wall_s, result.compute_wall_s.get("dem", ""),
            result.compute_wall_s.get("hydraulics", ""), result.overhead(), result.stale_dropped,
            result.released_at - origin]
    return row
_PASSAGE = ("bridge_passed_floes", "bridge_passed_solid_ice_volume_m3")


def floes_unaccounted(metrics: Mapping[str, float]) -> float:
    """Floes placed that are neither in the reach nor passed nor removed (issue 9: exactly 0)."""
    return (metrics["floes_placed"] - metrics["floes_in_reach"]
            - metrics["floes_passed_downstream"] - metrics["floes_removed_bank"]
            - metrics["floes_removed_upstream"])


class IcePassage:
    """One part's DEM metrics: the per-window series and the part's summary (ice passed through
    the bridge line since the part began, the floe bookkeeping at its end)."""

    COLUMNS = ("window", "t_s") + METRIC_FIELDS + ("floes_unaccounted",)

    def __init__(self, series: SeriesWriter, start: Mapping[str, float] | None = None):
        self.series = series
        self.start = {k: float((start or {}).get(k, 0.0)) for k in _PASSAGE}
        self.last: dict[str, float] | None = None
        self.worst_unaccounted = 0.0

    def write(self, window: int, t_s: float, metrics: Mapping[str, float]) -> None:
        values = {k: float(metrics[k]) for k in METRIC_FIELDS}
        missing = floes_unaccounted(values)
        if abs(missing) > abs(self.worst_unaccounted):
            self.worst_unaccounted = missing
        self.series.write([window, t_s] + [values[k] for k in METRIC_FIELDS] + [missing])
        self.last = values

    def summary(self) -> dict[str, Any]:
        last = self.last or {k: 0.0 for k in METRIC_FIELDS}
        return {"ice_passed_floes": int(last["bridge_passed_floes"]
                                        - self.start["bridge_passed_floes"]),
                "ice_passed_solid_volume_m3": (last["bridge_passed_solid_ice_volume_m3"]
                                               - self.start["bridge_passed_solid_ice_volume_m3"]),
                "bridge_line_station_m": last["bridge_line_station_m"],
                "floes_in_reach_at_end": int(last["floes_in_reach"]),
                "floes_placed": int(last["floes_placed"]),
                "floes_passed_downstream": int(last["floes_passed_downstream"]),
                "floes_removed_bank": int(last["floes_removed_bank"]),
                "floes_removed_upstream": int(last["floes_removed_upstream"]),
                "floes_unaccounted_worst": self.worst_unaccounted}


class IterationLog:
    """Implicit coupling of one part: a row per iteration (epoch, residual of every field that
    decides convergence) and the part's totals for the summary."""

    def __init__(self, series: SeriesWriter, fields: tuple[str, ...]):
        self.series = series
        self.fields = fields
        self.windows = 0
        self.iterations = 0
        self.most_iterations = 0
        self.worst_accepted = 0.0

    def write(self, window: int, t_s: float, iterations) -> None:
        for it in iterations:
            worst = it.max_residual()
            converged = it is iterations[-1]
            self.series.write([window, t_s, it.iteration, it.epoch, int(converged),
                               worst[1] if worst else "", worst[0] if worst else ""]
                              + [it.residuals.get(f, "") for f in self.fields])
        final = iterations[-1].max_residual()
        self.windows += 1
        self.iterations += len(iterations)
        self.most_iterations = max(self.most_iterations, len(iterations))
        if final is not None:
            self.worst_accepted = max(self.worst_accepted, final[1])

    def summary(self) -> dict[str, Any]:
        return {"windows": self.windows, "iterations": self.iterations,
                "most_iterations_in_a_window": self.most_iterations,
                "largest_accepted_residual": self.worst_accepted}


def implicit_settings(scenario: Scenario, reads: Mapping[str, Iterable[str]]) -> ImplicitSettings:
    """The implicit-coupling settings of a scenario; convergence is judged on the interface
    fields the partner declares it reads (all of the kind's fields when it declares none)."""
    residual_fields: dict[str, list[str]] = {}
    for node, items in reads.items():
        for item in items:
            kind, _, name = str(item).partition(".")
            if kind in ("flow_state", "ice_statistics") and node != SCHEMA.kind(kind).senders[0]:
                residual_fields.setdefault(kind, []).append(name)
    return ImplicitSettings(max_iterations=scenario["coupling.max_iterations"],
                            relaxation=scenario["coupling.relaxation"],
                            residual_tolerance=scenario["coupling.residual_tolerance"],
                            residual_fields={k: tuple(v) for k, v in residual_fields.items()})


class CoupledRun:
    """Runs a scenario's spin-up and designs through ``driver``, writing into ``folder``."""

    def __init__(self, scenario: Scenario, driver: Lockstep, folder: RunFolder, reach: Reach,
                 reads: Mapping[str, Iterable[str]], *,
                 progress: Progress | None = None,
                 wall_clock: Callable[[], float] = time.monotonic,
                 designs: Sequence[str] | None = None,
                 resume_from: str | Path | None = None):
        self.scenario = scenario
        self.driver = driver
        self.folder = folder
        self.reach = reach
        self.reads = {k: list(v) for k, v in reads.items()}
        self.progress = progress
        self.wall = wall_clock
        self.settings = SpinupSettings.from_scenario(scenario)
        if designs is not None:
            # `floejam spinup` runs none; otherwise the scenario's (run.designs, the baseline).
            self.settings = replace(self.settings, designs=tuple(designs))
        self.machine = SpinUp(self.settings)
        self.checkpoint_path = folder.path / "checkpoint" / "spinup.ckpt"
        self.resume_from = Path(resume_from) if resume_from is not None else None
        self.coupling_log = folder.series("coupling.csv", COUPLING_COLUMNS)
        self._clock_origin = driver.clock()
        window_s = scenario["coupling.window_s"]
        self.every = max(1, round(scenario["outputs.section_interval_s"] / window_s))
        self.summary: dict[str, Any] = {"designs": {}}
        self._window = 0
        self.implicit = (implicit_settings(scenario, self.reads)
                         if scenario["coupling.implicit"] else None)
        self._predictor: dict | None = None        # accepted interface outputs of the last window
        self._last_metrics: dict[str, float] | None = None
        self._checkpoint_metrics: dict[str, float] | None = None

    # ---------------------------------------------------------------------------- steps
    def _configure(self, design: str | None) -> None:
        toml = self.scenario.to_toml()
        for node in NODES:
            self.driver.configure(node, toml, design, self.machine.t_s)

    def _write_checkpoint(self) -> None:
        last = self._window - 1
        t = self.machine.t_s
        snaps = {node: self.driver.snapshot(node, last, t) for node in NODES}
        # Saved in state CHECKPOINT, which is what SpinUp.resume_designs starts designs from.
        state = {"spinup": self.machine.to_dict(),
                 "structure_station_m": self.reach.structure_station_m,
                 "dem_metrics": self._last_metrics}
        ckpt_io.write(self.checkpoint_path, ckpt_io.Checkpoint(
            run_id=self.driver.run_id, epoch=self.driver.epoch, window=last, model_time_s=t,
            scenario_fingerprint=ckpt_io.scenario_fingerprint(self.scenario.data),
            snapshots=snaps, orchestrator_state=state))
        self.machine.checkpoint_written()

    def _start_design(self, design: str) -> None:
        saved = ckpt_io.read(self.checkpoint_path,
                             expect_fingerprint=ckpt_io.scenario_fingerprint(self.scenario.data),
                             expect_models=NODES)
        self._configure(None if design == BASELINE else design)
        epoch = ckpt_io.restore_epoch(saved, self.driver.epoch)
        for node in NODES:
            self.driver.restore(node, saved.snapshots[node], epoch, saved.window)
        self.driver.start_epoch(epoch)
        self.driver.set_pier_count(self.reach.design_piers.get(design, 0))
        self._window = saved.window + 1
        self._predictor = None      # the restored nodes extrapolate their first window again
        self._checkpoint_metrics = saved.orchestrator_state.get("dem_metrics")

    def _resume(self) -> None:
        """Start from a spin-up checkpoint instead of spinning up (``floejam run --from``): the
        machine goes on from the checkpoint's state with this run's designs, and the checkpoint
        is copied into the folder, so the folder holds everything its designs started from."""
        data = self.resume_from.read_bytes()
        saved = ckpt_io.decode(data, str(self.resume_from))
        fingerprint = ckpt_io.scenario_fingerprint(self.scenario.data)
        if saved.scenario_fingerprint != fingerprint:
            raise ckpt_io.CheckpointError(
                f"{self.resume_from}: the checkpoint comes from the spin-up of another scenario "
                "(only [run], [outputs], [zenoh], [designs] and the description may differ)")
        write_atomic(self.checkpoint_path, data)
        state = saved.orchestrator_state.get("spinup")
        if not isinstance(state, Mapping):
            raise ckpt_io.CheckpointError(f"{self.resume_from}: holds no spin-up state")
        try:
            self.machine = SpinUp.resume_designs(self.settings, state, self.settings.designs)
        except ValueError as exc:
            raise ckpt_io.CheckpointError(f"{self.resume_from}: {exc}") from exc
        self.folder.manifest["resumed_from"] = {
            "checkpoint": str(self.resume_from), "run_id": saved.run_id, "window": saved.window,
            "model_time_s": saved.model_time_s}
        self.summary["spinup"] = {"from_checkpoint": str(self.resume_from),
                                  "simulated_s": self.machine.run_start_t_s}

    def _part_series(self, part: str) -> tuple[IcePassage, IterationLog | None]:
        start = self._checkpoint_metrics if part != "spinup" else None
        passage = IcePassage(self.folder.series(f"{part}/dem_metrics.csv", IcePassage.COLUMNS),
                             start)
        log = None
        if self.implicit is not None:
            fields = tuple(f"{k}.{name}" for k in RELAXED_BY_SCHEME[self.driver.scheme]
                           for name in self.implicit.fields_of(k))
            log = IterationLog(self.folder.series(
                f"{part}/coupling_iterations.csv",
                ("window", "t_s", "iteration", "epoch", "converged", "max_residual",
                 "max_residual_field") + fields), fields)
        return passage, log

    def _window_result(self, window: int, t_start_s: float, fields: Mapping[str, object],
                       log: IterationLog | None) -> WindowResult:
        if self.implicit is None:
            return self.driver.run_window(window, t_start_s, fields)
        done = self.driver.run_implicit_window(window, t_start_s, fields, self.implicit,
                                               self._predictor)
        self._predictor = done.interface
        log.write(window, done.result.t_end_s, done.iterations)
        return done.result

    # ---------------------------------------------------------------------------- the loop
    def run(self) -> SpinUp:
        """Run to DONE or FAILED; the folder is finished or failed accordingly. A Ctrl-C goes
        through: run inside ``with folder:``, which marks the folder failed."""
        m = self.machine
        part_started = self.wall()
        sections: SectionStats = self.folder.section_stats("spinup", self.reach.stations_m,
                                                           self.every)
        loads: PierLoads | None = None
        series: PierSeries | None = None
        passage: IcePassage | None = None
        iterations: IterationLog | None = None
        jam: JamWatch | None = None
        frames = ParticleSeries(self.folder.path / "spinup")
        try:
            check_interfaces(self.reads)
            if self.resume_from is None:
                passage, iterations = self._part_series("spinup")
                self._configure(None)
            else:
                self._resume()
                m = self.machine
            while m.state not in (State.DONE, State.FAILED):
                d = m.directive()
                if d.state is State.CHECKPOINT:
                    self._write_checkpoint()
                    self.folder.record_timing("spinup", self.wall() - part_started)
                    self.summary["spinup"] = {"wall_s": self.wall() - part_started,
                                              "simulated_s": m.run_start_t_s,
                                              "checkpoint": str(self.checkpoint_path.relative_to(
                                                  self.folder.path)),
                                              **passage.summary()}
                    if iterations is not None:
                        self.summary["spinup"]["implicit"] = iterations.summary()
                    continue
                if RESTORE_CHECKPOINT in d.entry_actions:
                    self._start_design(d.design)
                    part_started = self.wall()
                    loads = self.folder.pier_loads(d.design,
                                                   self.reach.design_piers.get(d.design, 0))
                    series = self.folder.pier_series(d.design,
                                                     self.reach.design_piers.get(d.design, 0))
                    sections = self.folder.section_stats(d.design, self.reach.stations_m,
                                                         self.every)
                    passage, iterations = self._part_series(d.design)
                    jam = JamWatch(self.reach.structure_station_m)
                    frames = ParticleSeries(self.folder.path / d.design)
                result = self._window_result(self._window, d.window_start_s, d.step_fields(),
                                             iterations)
                fields = {}
                for kind in ("ice_statistics", "flow_state"):
                    msg = result.outputs[kind]
                    fields.update({f.name: msg[f.name] for f in msg.spec.fields})
                self.coupling_log.write(coupling_row(d.design or "spinup", result,
                                                     self._clock_origin))
                sections.write(self._window, result.t_end_s, fields)
                if loads is not None:
                    pl = result.outputs["pier_loads"]
                    loads.write(self._window, result.t_end_s,
                                {f.name: pl[f.name] for f in pl.spec.fields})
                    ps = result.outputs["pier_series"]
                    series.write(self._window, {f.name: ps[f.name] for f in ps.spec.fields})
                fs = result.outputs["floe_states"]
                frames.write(self._window, result.t_end_s,
                             {f.name: fs[f.name] for f in fs.spec.fields})
                dm = result.outputs["dem_metrics"]
                self._last_metrics = {k: float(dm[k]) for k in METRIC_FIELDS}
                passage.write(self._window, result.t_end_s, self._last_metrics)
                if loads is not None:
                    jam.observe(result.t_end_s, self.reach.stations_m, fields["covered_width_m"],
                                fields["ice_velocity_ms"],
                                fields["solid_ice_volume_per_length_m3pm"],
                                self._last_metrics["bridge_passed_floes"])
                tr = m.observe(measure.measurement(self._window, result, self.reach.stations_m,
                                                   self.reach.structure_station_m))
                if self.progress is not None:
                    self.progress.update(d.state.value, self._window, result.t_end_s, d.design,
                                         m.remaining_run_s())
                self._window += 1
                design_ended = (tr is not None and tr.from_state == State.RUN.value
                                and tr.to_state in (State.RUN.value, State.DONE.value))
                if design_ended and loads is not None:
                    wall = self.wall() - part_started
                    self.summary["designs"][d.design] = {
                        **loads.summary(), **passage.summary(), "jam": jam.verdict(),
                        "wall_s": wall, "simulated_s": self.settings.run_duration_s}
                    self.summary["designs"][d.design]["pier_series"] = series.summary(
                        self.scenario["outputs.pier_series_interval_s"])
                    if iterations is not None:
                        self.summary["designs"][d.design]["implicit"] = iterations.summary()
                    self.folder.record_timing(d.design, wall)
                    loads = None
        except LockstepError as exc:
            m.fail(str(exc))
        except ckpt_io.CheckpointError as exc:
            m.fail(str(exc))
        finally:
            self.folder.record_transitions(m.transitions)
        if self.progress is not None:
            self.progress.close()
        if m.state is State.DONE:
            self.folder.finish(self.summary)
        else:
            self.folder.fail(m.failure or "the run stopped")
        return m
