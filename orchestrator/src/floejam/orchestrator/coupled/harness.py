"""The shared helper of the coupled cases: run a small scenario with the real nodes and read it back.

A case names a scenario file shipped in ``coupled/scenarios/`` and the keys it changes; the
harness writes the resolved scenario into a fresh folder and runs it the way ``floejam run``
does (``launch.prepare``, ``launch.start_nodes``, ``runner.CoupledRun`` over loopback Zenoh),
with one addition: at chosen windows it asks both nodes for their snapshot (the request the
spin-up checkpoint uses) and rebuilds each model's state here, so a case can read floe
positions and velocities and the flow model's water volume at those windows. What the run
wrote (coupling.csv, the per-part sections.csv and dem_metrics.csv, the manifest) comes back
parsed in :class:`CoupledResult`.

The nodes' own packages (floejam-dem, floejam-hydraulics) are imported only when a probe is
decoded, so the orchestrator does not depend on them; the coupled suite needs both installed.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import signal
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .. import launch
from ..progress import Progress
from ..runfolder import RunFolder
from ..scenario import tomlwrite

SCENARIO_PACKAGE = "floejam.orchestrator.coupled.scenarios"
#: A probe decides from (state, window, end time of the window, design or None) whether to take
#: both nodes' snapshots at the end of that window.
ProbeRule = Callable[[str, int, float, "str | None"], bool]


class HarnessError(Exception):
    """A coupled scenario could not be run or read back; the message says why."""


# ------------------------------------------------------------------------------ scenarios
def scenario_names() -> list[str]:
    """The scenario files shipped with the suite, by name (without ``.toml``)."""
    root = resources.files(SCENARIO_PACKAGE)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def scenario_data(name: str, overrides: Mapping[str, Any] | None = None) -> dict:
    """The shipped scenario ``name`` as a dict, with ``{"table.key": value}`` overrides put in
    (a table that does not exist is created)."""
    path = resources.files(SCENARIO_PACKAGE) / f"{name}.toml"
    if not path.is_file():
        raise HarnessError(f"no coupled scenario {name!r}; shipped: {', '.join(scenario_names())}")
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    for dotted, value in (overrides or {}).items():
        table, _, key = dotted.rpartition(".")
        node = data
        for part in filter(None, table.split(".")):
            node = node.setdefault(part, {})
        node[key] = value
    return data


# ------------------------------------------------------------------------------ what comes back
@dataclass
class FloeStates:
    """The DEM's floes at the end of a window, rebuilt from the node's snapshot."""
    ids: np.ndarray              # (N,) floe ids
    positions_m: np.ndarray      # (N, 3)
    velocities_ms: np.ndarray    # (N, 3)
    orientations: np.ndarray     # (N, 4) quaternion w, x, y, z
    radii_m: np.ndarray          # (N,) core + dilation
    dilations_m: np.ndarray      # (N,) half thickness
    masses_kg: np.ndarray        # (N,)
    out: dict[int, str]          # floes taken out of the reach, with the reason
    counts: dict[str, int]       # placed, passed_downstream, removed_bank, removed_upstream
    # the stage per section the DEM headed for at the end of the window (its flow input there,
    # which it reached at that time); None before any flow state came
    stage_used_m: np.ndarray | None = None


@dataclass
class FlowSnapshot:
    """The flow model at the end of a window, rebuilt from the node's snapshot."""
    stage_m: np.ndarray
    discharge_m3s: np.ndarray
    water_volume_m3: float
    net_inflow_m3: float
    stations_m: np.ndarray
    outputs: dict[str, np.ndarray]   # HydraulicModel.outputs() at that window


@dataclass
class Probe:
    state: str
    window: int
    t_s: float
    design: str | None
    floes: FloeStates | None
    flow: FlowSnapshot | None
    extra: Any = None            # what the run's ``probe_extra`` computed from the two models


@dataclass
class CoupledResult:
    folder: Path
    status: str                  # "DONE" or "FAILED"
    failure: str | None
    manifest: dict
    scenario: dict               # the resolved scenario the run wrote
    coupling: list[dict[str, str]]
    sections: dict[str, dict[int, dict[str, Any]]]   # part -> window -> {"t_s", field arrays}
    metrics: dict[str, list[dict[str, float]]]       # part -> rows of dem_metrics.csv
    probes: list[Probe] = field(default_factory=list)
    wall_s: float = 0.0

    def transitions(self) -> list[dict]:
        return list(self.manifest.get("spinup_transitions", []))

    def transition_time_s(self, from_state: str) -> float:
        """Model time at which the spin-up left ``from_state``."""
        for t in self.transitions():
            if t["from_state"] == from_state:
                return float(t["t_s"])
        raise HarnessError(f"the run never left {from_state}; transitions: "
                           f"{[(t['from_state'], t['to_state']) for t in self.transitions()]}")

    def section_series(self, part: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(times (W,), values (W, sections)) of one section field of one part."""
        rows = self.sections.get(part)
        if not rows:
            raise HarnessError(f"no sections.csv rows for part {part!r} in {self.folder}")
        windows = sorted(rows)
        return (np.array([rows[w]["t_s"] for w in windows]),
                np.array([rows[w][name] for w in windows]))


# ------------------------------------------------------------------------------ reading back
def _csv_rows(path: Path) -> list[dict[str, str]]:
    for candidate in (path, path.with_name(f".{path.name}.partial")):
        if candidate.exists():
            with candidate.open(newline="") as f:
                return list(csv.DictReader(f))
    return []


def read_sections(path: Path) -> dict[int, dict[str, Any]]:
    """sections.csv grouped by window: per window its end time and each field as an array."""
    out: dict[int, dict[str, Any]] = {}
    rows = _csv_rows(path)
    if not rows:
        return out
    names = [k for k in rows[0] if k not in ("window", "t_s", "section", "station_m")]
    grouped: dict[int, list[dict[str, str]]] = {}
    for r in rows:
        grouped.setdefault(int(r["window"]), []).append(r)
    for w, rs in grouped.items():
        rs.sort(key=lambda r: int(r["section"]))
        entry: dict[str, Any] = {"t_s": float(rs[0]["t_s"]),
                                 "station_m": np.array([float(r["station_m"]) for r in rs])}
        for n in names:
            entry[n] = np.array([float(r[n]) for r in rs])
        out[w] = entry
    return out


def read_back(folder: Path, status: str = "DONE", failure: str | None = None,
              probes: list[Probe] | None = None, wall_s: float = 0.0) -> CoupledResult:
    manifest = json.loads((folder / "manifest.json").read_text())
    scen = tomllib.loads((folder / "scenario.toml").read_text())
    coupling = _csv_rows(folder / "coupling.csv")
    parts = list(dict.fromkeys(r["part"] for r in coupling)) or ["spinup"]
    sections = {p: read_sections(folder / p / "sections.csv") for p in parts}
    metrics = {p: [{k: float(v) for k, v in r.items()}
                   for r in _csv_rows(folder / p / "dem_metrics.csv")] for p in parts}
    return CoupledResult(folder, status, failure, manifest, scen, coupling, sections, metrics,
                         probes or [], wall_s)


# ------------------------------------------------------------------------------ probes
def _decode_dem(snapshot: bytes, data: Mapping, design: str | None,
                models: dict | None = None) -> FloeStates:
    """The floes of a DEM snapshot, restored into a model of the scenario (kept in ``models``
    per design and restored again for the next probe: building one lays out the floes)."""
    from floejam.dem import node as dem_node
    from floejam.dem.scenario_model import model_from_scenario
    from floejam.protocol import decode

    state = dem_node.unpack_state(bytes(decode(snapshot)["state"]))
    models = {} if models is None else models
    if design not in models:
        models[design] = model_from_scenario(data, design)
    model = models[design]
    model.restore(state["model"])
    eng = model.engine
    b = model.book
    used = state.get("flow_used")
    return FloeStates(ids=np.array(eng.ids), positions_m=np.array(eng.positions),
                      velocities_ms=np.array(eng.velocities),
                      orientations=np.array(eng.orientations), radii_m=np.array(eng.radii),
                      dilations_m=np.array(eng.dilations), masses_kg=np.array(eng.masses),
                      out=dict(b.out),
                      counts={"placed": b.placed, "passed_downstream": b.passed_downstream,
                              "removed_bank": b.removed_bank,
                              "removed_upstream": b.removed_upstream},
                      stage_used_m=None if used is None
                      else np.array(used["stage_m"], dtype=float))


def _decode_flow(snapshot: bytes, data: Mapping, models: dict | None = None):
    """The flow state of a hydraulics snapshot, restored into a model of the scenario (kept in
    ``models`` and restored again for the next probe); returns (FlowSnapshot, the model)."""
    from floejam.hydraulics import node as hyd_node
    from floejam.hydraulics import scenario_adapter
    from floejam.protocol import decode

    state = hyd_node._unpack_state(bytes(decode(snapshot)["state"]))
    models = {} if models is None else models
    if "flow" not in models:
        models["flow"] = scenario_adapter.model_from_scenario(data)
    model = models["flow"]
    model.restore(state["model"])
    out = {k: np.array(v, dtype=float) for k, v in model.outputs().items()}
    return FlowSnapshot(stage_m=model.z.copy(), discharge_m3s=model.q.copy(),
                        water_volume_m3=float(model.water_volume_m3()),
                        net_inflow_m3=float(model.net_inflow_m3),
                        stations_m=np.array(model.stations, dtype=float), outputs=out), model


class _ProbingProgress(Progress):
    """The run's progress line, and the probes: after a window the rule picks, both nodes'
    snapshots (asked outside any subscriber callback, as the checkpoint does)."""

    def __init__(self, rule: ProbeRule | None, data: Mapping, stream, extra=None):
        super().__init__(stream=stream)
        self.rule = rule
        self.extra = extra
        self.data = data
        self.driver = None
        self.probes: list[Probe] = []
        self._dem_models: dict = {}
        self._flow_models: dict = {}

    def update(self, state, window, t_s, design=None, remaining_sim_s=None):
        super().update(state, window, t_s, design, remaining_sim_s)
        if self.rule is None or self.driver is None or not self.rule(state, window, t_s, design):
            return
        floes = _decode_dem(self.driver.snapshot("dem", window, t_s), self.data,
                            None if design in (None, "baseline") else design,
                            self._dem_models)
        flow, model = _decode_flow(self.driver.snapshot("hydraulics", window, t_s), self.data,
                                   self._flow_models)
        extra = None
        if self.extra is not None:
            extra = self.extra(model, self._dem_models[None if design in (None, "baseline")
                                                        else design])
        self.probes.append(Probe(state, window, t_s, design, floes, flow, extra))


# ------------------------------------------------------------------------------ the run
def run(name: str, overrides: Mapping[str, Any] | None = None, *, workdir: Path | None = None,
        probe: ProbeRule | None = None, label: str | None = None,
        probe_extra: Callable[[Any, Any], Any] | None = None, log=sys.stderr) -> CoupledResult:
    """Run the shipped scenario ``name`` (with ``overrides``) through its spin-up and designs
    with the real nodes over loopback Zenoh; the folder is ``workdir/<label>`` (a temporary
    folder when ``workdir`` is None, left in place for inspection). At the windows ``probe``
    picks, both models are rebuilt here from their snapshots and ``probe_extra(flow_model,
    dem_model)``, when given, computes what else the case needs from them (the models are
    reused for the next probe, so keep only what it returns). A run that fails comes back
    with status FAILED and the reason rather than raising, so a case can report it."""
    data = scenario_data(name, overrides)
    base = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="floejam-coupled-"))
    base.mkdir(parents=True, exist_ok=True)
    label = label or name
    scen_path = base / f"{label}.toml"
    scen_path.write_text(tomlwrite.dumps(data), encoding="utf-8")
    out = base / label
    args = argparse.Namespace(scenario=scen_path, out=out, design=None, threads=None,
                              from_checkpoint=None, run_id=None, connect=None)
    try:
        plan = launch.prepare(args, spinup_only=False)
    except launch.Refused as exc:
        raise HarnessError(f"coupled scenario {name}: {exc}") from None
    print(f"coupled: running {name} ({label}) in {out}", file=log, flush=True)
    return _drive(plan, probe, probe_extra, log)


def _drive(plan: launch.Plan, rule: ProbeRule | None, extra, log) -> CoupledResult:
    from floejam.protocol.session import (SessionSettings, free_loopback_port, loopback_endpoint,
                                          open_session, zenoh_config)

    from ..lockstep import NODES, Lockstep
    from ..runner import CoupledRun, reach_from_scenario
    from ..zenoh_link import ZenohLink

    t0 = time.monotonic()
    folder = RunFolder.create(plan.out, plan.scenario, plan.run_id, argv=["coupled-harness"],
                              versions=launch._versions())
    folder.manifest["designs"] = list(plan.designs)
    folder.write_manifest()
    scen = plan.scenario
    nodes: dict[str, launch.NodeProcess] = {}
    session = link = None
    status, failure = "FAILED", None
    progress = _ProbingProgress(rule, json.loads(json.dumps(scen.data)), log, extra)
    graceful = False
    try:
        endpoint = loopback_endpoint(free_loopback_port())
        nodes = launch.start_nodes(plan, folder, endpoint)
        settings = SessionSettings(mode="peer", listen=(endpoint,), connect=())
        session = open_session(zenoh_config(settings, environ={}))
        link = ZenohLink(session, plan.run_id)
        launch.wait_for_nodes(link, nodes, scen["coupling.startup_timeout_s"])
        reach = reach_from_scenario(scen)
        driver = Lockstep(link, plan.run_id, section_count=len(reach.stations_m),
                          ack_timeout_s=scen["coupling.ack_timeout_s"],
                          control_timeout_s=scen["coupling.control_timeout_s"],
                          scheme=scen["coupling.scheme"])
        progress.driver = driver
        reads = {n: launch.node_reads(n, local=True) for n in NODES}
        coupled = CoupledRun(scen, driver, folder, reach, reads, progress=progress,
                             designs=plan.designs)
        machine = coupled.run()
        status = machine.state.value
        failure = machine.failure
        if status == "DONE":
            for n in NODES:
                with contextlib.suppress(Exception):
                    driver.shutdown(n, machine.t_s)
            graceful = True
    except launch.NodesDidNotStart as exc:
        failure = str(exc)
        folder.fail(failure.splitlines()[0])
    except BaseException as exc:
        if not folder.closed:
            folder.fail(f"{type(exc).__name__}: {exc}")
        raise
    finally:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            launch._stop_nodes(nodes, graceful=graceful)
            if link is not None:
                link.close()
            if session is not None:
                session.close()
        finally:
            signal.signal(signal.SIGINT, previous)
        if not folder.closed:
            folder.fail("the run ended without writing its summary")
    if status != "DONE":
        tails = "; ".join(f"{n.name}: {n.tail(5)}" for n in nodes.values())
        failure = f"{failure} ({tails})" if tails.strip() else failure
    return read_back(plan.out, status, failure, progress.probes, time.monotonic() - t0)


def workdir_for(case_id: str) -> Path:
    """Where a case keeps its run folders: ``$FLOEJAM_COUPLED_WORKDIR/<case>`` (emptied first)
    when that is set, else a fresh temporary folder; left in place for inspection."""
    root = os.environ.get("FLOEJAM_COUPLED_WORKDIR")
    if not root:
        return Path(tempfile.mkdtemp(prefix=f"floejam-{case_id.replace('.', '-')}-"))
    path = Path(root) / case_id.replace(".", "_")
    if path.exists():
        import shutil
        shutil.rmtree(path)
    path.mkdir(parents=True)
    return path


def result(measured, reference, error, tolerance, passed, source, details=None,
           figure=None) -> dict:
    """A case's result in the form every suite returns."""
    out = {"measured": measured, "reference": reference, "error": error, "tolerance": tolerance,
           "passed": bool(passed), "reference_source": source}
    if details is not None:
        out["details"] = details
    if figure is not None:
        out["figure"] = figure
    return out


def failed_run(res: CoupledResult, source: str) -> dict:
    """The result of a case whose run did not complete: failed, saying why."""
    return result(None, None, None, None, False, source,
                  {"run_status": res.status, "failure": res.failure, "folder": str(res.folder)})
