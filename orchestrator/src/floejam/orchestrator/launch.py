"""``floejam run`` and ``floejam spinup``: a coupled run from the command line.

The command validates everything it can before it starts anything (the scenario, the options, the
run folder, a checkpoint to start from, the nodes it is to start), then:

1. creates the run folder (``RUNNING``), opens the orchestrator's Zenoh session listening on a
   free loopback port and starts both nodes as child processes that connect to it
   (``python -m floejam.orchestrator node NAME --run-id ID --connect tcp/127.0.0.1:PORT``), each
   with its stderr in ``logs/NAME.log`` of the run folder. With ``--connect`` it starts no node and
   drives nodes that run elsewhere (they join with the run id it prints);
2. waits for both nodes' liveliness tokens (``coupling.startup_timeout_s``), naming a node that
   did not come up and showing the end of its log;
3. runs :class:`~floejam.orchestrator.runner.CoupledRun` with progress on stderr;
4. shuts the nodes down and prints where the results are and the summary's headline numbers.

Ctrl-C or SIGTERM stops the child processes (SIGTERM, then SIGKILL after a bound), marks the
folder FAILED (interrupted) and exits with 130. A node that dies is seen through its liveliness
token; the run stops naming the node and the window, the folder is marked FAILED and the exit
status is 1. See :data:`EXIT_CODES`.

The environment variable ``FLOEJAM_TEST_DEM_NODE_CMD`` replaces the DEM node's command by
another one (split like a shell line; ``--run-id`` and ``--connect`` are appended). It exists so
that the tests can drive the command with the test double of ``floejam.orchestrator.testing``
before a DEM node is installed; a run that uses it says so on stderr and in the manifest.
"""
from __future__ import annotations

import contextlib
import ctypes
import importlib
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import checkpoint as ckpt_io
from . import scenario as _scenario
from .lockstep import NODES
from .progress import Progress
from .runfolder import RunFolder, RunFolderError
from .scenario import BASELINE, Scenario, tomlwrite

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_REFUSED = 2
EXIT_NODES = 3
EXIT_INTERRUPTED = 130
EXIT_CODES = {
    EXIT_OK: "the run finished: every part ran and summary.json is written",
    EXIT_FAILED: "the run started and failed (a node died or reported an error, a message was "
                 "invalid, an ack timed out, a spin-up criterion timed out); the folder holds "
                 "FAILED with the reason",
    EXIT_REFUSED: "refused before anything started: bad scenario, bad option, the output folder "
                  "exists, an unusable checkpoint, a node that is not installed",
    EXIT_NODES: "a node did not come up (exited or no liveliness token within "
                "coupling.startup_timeout_s); the folder holds FAILED",
    EXIT_INTERRUPTED: "interrupted by Ctrl-C or SIGTERM; child processes stopped, the folder "
                      "holds FAILED (interrupted)",
}
TEST_DEM_ENV = "FLOEJAM_TEST_DEM_NODE_CMD"
STOP_GRACE_S = 5.0          # SIGTERM to SIGKILL for a child that does not stop
SHUTDOWN_WAIT_S = 10.0      # a node's exit after its shutdown reply
LOG_TAIL_LINES = 15


class Refused(Exception):
    """The command refuses to start; the message says why (exit status 2)."""


class NodesDidNotStart(Exception):
    """A node did not come up (exit status 3)."""


class Interrupted(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C."""


# ------------------------------------------------------------------------------ preparation
@dataclass
class Plan:
    scenario: Scenario
    designs: tuple[str, ...]
    out: Path
    run_id: str
    resume_from: Path | None
    connect: tuple[str, ...]
    threads: int


def _apply_overrides(scen: Scenario, designs: Sequence[str] | None,
                     threads: int | None) -> Scenario:
    """The scenario with ``--design`` and ``--threads`` put in, validated again, so a bad value
    is reported as the scenario key it sets."""
    if not designs and threads is None:
        return scen
    data = json.loads(json.dumps(scen.data))
    if designs:
        unknown = [d for d in designs if d != BASELINE and d not in data["designs"]]
        if unknown:
            known = ", ".join([BASELINE] + list(data["designs"]))
            raise Refused(f"--design {unknown[0]}: not a design of {scen.source} (its designs: "
                          f"{known})")
        named = [d for d in designs if d != BASELINE]
        data["run"]["include_baseline"] = BASELINE in designs
        if named:
            data["run"]["designs"] = named
        # With the baseline alone run.designs cannot say "none" (empty means every design), so
        # the runs are handed to the run loop explicitly in any case (Plan.designs).
    if threads is not None:
        data["run"]["dem_threads"] = threads
    return _scenario.loads(tomlwrite.dumps(data), scen.source, scen.base_dir)


def default_run_id(scen: Scenario) -> str:
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    return f"{scen['scenario.name'][:40]}-{stamp}-{os.getpid()}"


def prepare(args, spinup_only: bool) -> Plan:
    """Everything that can be checked before a process starts; raises :class:`Refused`."""
    from floejam.protocol import ProtocolError, validate_run_id

    try:
        scen = _scenario.load(args.scenario)
        scen = _apply_overrides(scen, getattr(args, "design", None), getattr(args, "threads", None))
    except _scenario.ScenarioError as exc:
        raise Refused(str(exc)) from None
    try:
        from .runner import reach_from_scenario
        reach_from_scenario(scen)
    except ValueError as exc:
        raise Refused(f"{args.scenario}: {exc}. `floejam run` can place a straight generated "
                      "channel (geometry.kind = \"generated\", bend_angle_deg = 0) or a channel "
                      "from files (geometry.kind = \"files\") so far; a generated bend is not "
                      "yet supported") from None
    resume = getattr(args, "from_checkpoint", None)
    if resume is not None:
        try:
            saved = ckpt_io.read(resume, expect_fingerprint=ckpt_io.scenario_fingerprint(scen.data),
                                 expect_models=NODES)
        except ckpt_io.CheckpointError as exc:
            raise Refused(str(exc)) from None
        if saved.orchestrator_state.get("spinup", {}).get("state") != "CHECKPOINT":
            raise Refused(f"{resume}: not the end of a spin-up (state "
                          f"{saved.orchestrator_state.get('spinup', {}).get('state')!r})")
    from .cli import RUN_ID_ENV

    given = getattr(args, "run_id", None)
    # $FLOEJAM_RUN_ID, as for `floejam node`: the compose files give every service the same one.
    run_id = given or os.environ.get(RUN_ID_ENV) or default_run_id(scen)
    try:
        validate_run_id(run_id)
    except ProtocolError as exc:
        source = "--run-id" if given else f"${RUN_ID_ENV}"
        raise Refused(f"{source}: {exc}") from None
    out = args.out
    if out is None:
        out = Path("runs") / f"{scen['scenario.name']}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}"
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise Refused(f"{out} exists and is not an empty folder; choose another --out or remove "
                      "it (a run never writes over another)")
    connect = tuple(getattr(args, "connect", None) or ())
    if not connect:
        _check_nodes_installed()
    designs: tuple[str, ...] = ()
    if not spinup_only:
        chosen = getattr(args, "design", None)
        designs = tuple(dict.fromkeys(chosen)) if chosen else tuple(scen.design_names())
    return Plan(scen, designs, out, run_id, Path(resume) if resume else None, connect,
                scen["run.dem_threads"])


def _check_nodes_installed() -> None:
    from .cli import installed_nodes

    nodes = installed_nodes()
    missing = [n for n in NODES if n not in nodes and not (n == "dem" and os.environ.get(TEST_DEM_ENV))]
    if missing:
        have = ", ".join(nodes) or "none"
        hints = {"dem": "floejam-dem", "hydraulics": "floejam-hydraulics"}
        raise Refused(f"no {' and no '.join(missing)} node is installed here (installed nodes: "
                      f"{have}); install {', '.join(hints[m] for m in missing)}, or start the "
                      "nodes elsewhere and pass --connect ENDPOINT")


def node_reads(name: str, local: bool) -> list[str]:
    """The fields a node reads ("kind.field"), for the interface check before window 0: the
    ``READS`` of the node's module when it runs here from its entry point; otherwise (a node
    elsewhere, or the test double) every field of the partner's interface kind, which is what
    the schema sends it."""
    from floejam.protocol import SCHEMA

    if local and not (name == "dem" and os.environ.get(TEST_DEM_ENV)):
        from .cli import installed_nodes

        ep = installed_nodes().get(name)
        if ep is not None:
            with contextlib.suppress(ImportError):
                reads = getattr(importlib.import_module(ep.module), "READS", None)
                if reads:
                    return list(reads)
    kind = "flow_state" if name == "dem" else "ice_statistics"
    return [f"{kind}.{f.name}" for f in SCHEMA.kind(kind).fields]


# ------------------------------------------------------------------------------ child processes
def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the orchestrator dies, so a killed orchestrator
    leaves no node behind (Linux; elsewhere the nodes end when their session is closed)."""
    with contextlib.suppress(Exception):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)     # PR_SET_PDEATHSIG


class NodeProcess:
    """One node as a child process, its stdout and stderr in a log file."""

    def __init__(self, name: str, command: list[str], log_path: Path, env: dict[str, str]):
        self.name = name
        self.command = command
        self.log_path = log_path
        log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = log_path.open("wb")
        # A session of its own: Ctrl-C on the terminal reaches the orchestrator only, which then
        # stops the nodes itself, in order.
        self.proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT, env=env, start_new_session=True,
                                     preexec_fn=_die_with_parent if sys.platform == "linux"
                                     else None)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def exited(self) -> int | None:
        return self.proc.poll()

    def tail(self, lines: int = LOG_TAIL_LINES) -> str:
        with contextlib.suppress(OSError):
            self._log.flush()
            text = self.log_path.read_text(errors="replace").rstrip("\n").splitlines()
            return "\n".join("    " + t for t in text[-lines:]) or "    (empty)"
        return "    (no log)"

    def describe_exit(self) -> str:
        rc = self.proc.poll()
        if rc is None:
            return "is still running"
        if rc < 0:
            with contextlib.suppress(ValueError):
                return f"was killed by {signal.Signals(-rc).name}"
        return f"exited with status {rc}"

    def terminate(self) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.terminate()

    def reap(self, deadline: float) -> None:
        """Wait for the process until ``deadline`` (monotonic), then SIGKILL it."""
        try:
            self.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                self.proc.kill()
            self.proc.wait(timeout=STOP_GRACE_S)
        self._log.close()


def node_command(name: str, run_id: str, endpoint: str) -> tuple[list[str], bool]:
    """The command of a node and whether it is the test double."""
    tail = ["--run-id", run_id, "--connect", endpoint]
    test_cmd = os.environ.get(TEST_DEM_ENV) if name == "dem" else None
    if test_cmd:
        return shlex.split(test_cmd) + tail, True
    return [sys.executable, "-m", "floejam.orchestrator", "node", name] + tail, False


def start_nodes(plan: Plan, folder: RunFolder, endpoint: str) -> dict[str, NodeProcess]:
    env = dict(os.environ)
    env.pop("ZENOH_CONFIG", None)     # the nodes meet the orchestrator on loopback endpoints
    env["FLOEJAM_RUN_ID"] = plan.run_id
    nodes: dict[str, NodeProcess] = {}
    info: dict[str, Any] = {}
    for name in ("hydraulics", "dem"):
        cmd, double = node_command(name, plan.run_id, endpoint)
        node_env = dict(env)
        # numpy's BLAS threads would only wait and spin beside the engine's OpenMP threads and
        # the other node: one each, unless the environment says otherwise
        node_env.setdefault("OPENBLAS_NUM_THREADS", "1")
        if name == "dem" and plan.threads > 0:  # 0: OpenMP's default (one per core)
            node_env["OMP_NUM_THREADS"] = str(plan.threads)
        if double:
            print(f"floejam: the DEM node is the test double given by ${TEST_DEM_ENV}: "
                  f"{' '.join(cmd)}", file=sys.stderr)
        nodes[name] = NodeProcess(name, cmd, folder.path / "logs" / f"{name}.log", node_env)
        info[name] = {"command": cmd, "pid": nodes[name].pid,
                      "log": f"logs/{name}.log", "test_double": double}
    folder.manifest["nodes"] = info
    folder.write_manifest()
    return nodes


def wait_for_nodes(link, nodes: dict[str, NodeProcess], timeout_s: float) -> None:
    """Until both tokens are up (and the step reaches a subscriber); a child that exits first
    or a token that does not come in time raises NodesDidNotStart naming the node."""
    from floejam.protocol.session import PeerTimeoutError

    deadline = time.monotonic() + timeout_s
    while True:
        for node in nodes.values():
            if node.exited() is not None:
                raise NodesDidNotStart(f"the {node.name} node {node.describe_exit()} before it "
                                       f"was ready; the end of {node.log_path}:\n{node.tail()}")
        remaining = deadline - time.monotonic()
        try:
            link.wait_ready(max(0.0, min(0.5, remaining)))
            return
        except PeerTimeoutError:
            if remaining > 0.5:
                continue
        missing = [n for n in NODES if n not in link.alive] or list(NODES)
        parts = [f"the {n} node did not come up within {timeout_s:g} s "
                 "(coupling.startup_timeout_s): no liveliness token" for n in missing]
        for n in missing:
            if n in nodes:
                parts.append(f"the end of {nodes[n].log_path}:\n{nodes[n].tail()}")
            else:
                parts.append(f"start it with: floejam node {n} --run-id {link.keys.run_id} "
                             "--connect <an endpoint of this orchestrator>")
        raise NodesDidNotStart("\n".join(parts))


# ------------------------------------------------------------------------------ the command
def _on_sigterm(signum, frame):
    raise Interrupted()


def _headline(folder: Path) -> list[str]:
    """The summary's headline numbers, one line per part."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return []
    lines = []
    sp = summary.get("spinup")
    if sp:
        if "from_checkpoint" in sp:
            lines.append(f"  spin-up: from {sp['from_checkpoint']} (t = {sp['simulated_s']:g} s)")
        else:
            lines.append(f"  spin-up: {sp['simulated_s']:g} s simulated in {sp['wall_s']:.1f} s, "
                         f"checkpoint {sp['checkpoint']}")
    for name, d in summary.get("designs", {}).items():
        text = (f"  {name}: {d['simulated_s']:g} s simulated in {d['wall_s']:.1f} s; "
                f"ice passed the bridge line: {d['ice_passed_floes']} floes")
        jam = d.get("jam") or {}
        if jam.get("jammed") is not None:
            text += (f"; jammed at t = {jam['formed_t_s']:g} s" if jam["jammed"]
                     else "; no jam")
        if d.get("piers"):
            text += (f"; peak force {d['peak_force_N']:.4g} N, mean force {d['mean_force_N']:.4g}"
                     f" N, peak overturning moment {d['peak_overturning_moment_Nm']:.4g} N m")
        lines.append(text)
    return lines


def run_command(args, spinup_only: bool = False) -> int:
    """``floejam run`` (``spinup_only``: ``floejam spinup``); returns the exit status."""
    name = "spinup" if spinup_only else "run"
    try:
        plan = prepare(args, spinup_only)
    except Refused as exc:
        print(f"floejam {name}: {exc}", file=sys.stderr)
        return EXIT_REFUSED

    from floejam.protocol import ProtocolError
    from floejam.protocol.session import SessionSettings, free_loopback_port, loopback_endpoint
    from floejam.protocol.session import open_session, zenoh_config

    from .lockstep import Lockstep
    from .runner import CoupledRun, reach_from_scenario
    from .zenoh_link import ZenohLink

    try:
        folder = RunFolder.create(plan.out, plan.scenario, plan.run_id, argv=sys.argv,
                                  versions=_versions())
    except (RunFolderError, OSError) as exc:
        print(f"floejam {name}: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    folder.manifest["designs"] = list(plan.designs)
    folder.write_manifest()
    print(f"floejam {name}: run {plan.run_id}, folder {plan.out}; runs after the spin-up: "
          f"{', '.join(plan.designs) or 'none'}", file=sys.stderr)

    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    nodes: dict[str, NodeProcess] = {}
    session = link = None
    status = EXIT_FAILED
    finished_nodes = False
    try:
        scen = plan.scenario
        if plan.connect:
            settings = SessionSettings(mode=scen["zenoh.mode"], listen=tuple(scen["zenoh.listen"]),
                                       connect=plan.connect + tuple(scen["zenoh.connect"]))
            print(f"floejam {name}: driving nodes elsewhere; start each with: floejam node "
                  f"dem|hydraulics --run-id {plan.run_id} --connect <this orchestrator's "
                  f"endpoint or {plan.connect[0]}>", file=sys.stderr)
        else:
            endpoint = loopback_endpoint(free_loopback_port())
            # The children are started before the session (no Zenoh threads in this process
            # when they fork); their sessions keep trying until the listener is up.
            nodes = start_nodes(plan, folder, endpoint)
            settings = SessionSettings(mode="peer", listen=(endpoint,),
                                       connect=tuple(scen["zenoh.connect"]))
        try:
            # The nodes started here meet the orchestrator on loopback with floejam's defaults,
            # so $ZENOH_CONFIG applies only to a session that meets nodes elsewhere.
            session = open_session(settings if plan.connect
                                   else zenoh_config(settings, environ={}))
        except ProtocolError as exc:     # a Zenoh setting or endpoint the session refuses
            folder.fail(str(exc))
            print(f"floejam {name}: {exc}", file=sys.stderr)
            return EXIT_FAILED
        link = ZenohLink(session, plan.run_id)
        try:
            wait_for_nodes(link, nodes, scen["coupling.startup_timeout_s"])
        except NodesDidNotStart as exc:
            folder.fail(str(exc).splitlines()[0])
            print(f"floejam {name}: {exc}", file=sys.stderr)
            status = EXIT_NODES
            return status
        reach = reach_from_scenario(scen)
        driver = Lockstep(link, plan.run_id, section_count=len(reach.stations_m),
                          ack_timeout_s=scen["coupling.ack_timeout_s"],
                          control_timeout_s=scen["coupling.control_timeout_s"],
                          scheme=scen["coupling.scheme"])
        reads = {n: node_reads(n, local=not plan.connect) for n in NODES}
        progress = Progress(stream=sys.stderr)
        run = CoupledRun(scen, driver, folder, reach, reads, progress=progress,
                         designs=plan.designs, resume_from=plan.resume_from)
        with _log_through(progress):
            machine = run.run()
        if machine.state.value == "DONE":
            for n in NODES:
                try:
                    driver.shutdown(n, machine.t_s)
                except Exception as exc:     # the results are written; say so and go on
                    print(f"floejam {name}: {n} did not shut down cleanly: {exc}",
                          file=sys.stderr)
            finished_nodes = True
            print(f"results: {plan.out} (complete)")
            for line in _headline(plan.out):
                print(line)
            status = EXIT_OK
        else:
            print(f"floejam {name}: FAILED: {machine.failure}", file=sys.stderr)
            for node in nodes.values():
                if node.exited() is not None:
                    print(f"the {node.name} node {node.describe_exit()}; the end of "
                          f"{node.log_path}:\n{node.tail()}", file=sys.stderr)
            print(f"floejam {name}: the folder {plan.out} is marked FAILED", file=sys.stderr)
            status = EXIT_FAILED
    except KeyboardInterrupt as exc:
        how = "SIGTERM" if isinstance(exc, Interrupted) else "Ctrl-C"
        signal.signal(signal.SIGINT, signal.SIG_IGN)     # cleanup is bounded; let it finish
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if not folder.closed:
            folder.fail(f"interrupted ({how})")
        print(f"\nfloejam {name}: interrupted ({how}); stopping the nodes; {plan.out} is marked "
              "FAILED", file=sys.stderr)
        status = EXIT_INTERRUPTED
    except BaseException as exc:
        if not folder.closed:
            folder.fail(f"{type(exc).__name__}: {exc}")
        raise
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            _stop_nodes(nodes, graceful=finished_nodes)
            if link is not None:
                link.close()
            if session is not None:
                session.close()
        finally:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, signal.default_int_handler)
        if not folder.closed:
            folder.fail("the run ended without writing its summary")
    return status


def _stop_nodes(nodes: dict[str, NodeProcess], graceful: bool) -> None:
    """After a shutdown reply the nodes exit by themselves; otherwise (or if one does not)
    SIGTERM, then SIGKILL."""
    if graceful:
        deadline = time.monotonic() + SHUTDOWN_WAIT_S
        for node in nodes.values():
            with contextlib.suppress(subprocess.TimeoutExpired):
                node.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
    for node in nodes.values():
        node.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for node in nodes.values():
        node.reap(deadline)


def _versions() -> dict[str, str | None]:
    from .cli import component_versions

    return component_versions()


@contextlib.contextmanager
def _log_through(progress: Progress):
    """The orchestrator's log lines (spin-up transitions) on stderr, above the progress line."""
    import logging

    class Handler(logging.Handler):
        def emit(self, record):
            progress.message(f"{record.levelname.lower()}: {self.format(record)}")

    logger = logging.getLogger("floejam.orchestrator")
    handler = Handler()
    handler.setFormatter(logging.Formatter("%(message)s"))
    old_level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(old_level)
