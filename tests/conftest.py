"""Support of the tests that run ``floejam run`` / ``floejam spinup`` as real processes.

The DEM node of those tests is a parameter: ``fake`` is the test double of
``floejam.orchestrator.testing`` (selected with $FLOEJAM_TEST_DEM_NODE_CMD), ``real`` is
``floejam node dem``, present only when an installed component registers the ``dem`` node. So
the same tests run with both once the DEM node is installed.

Everything here waits on conditions (a file's content, a process's exit) with a deadline, and
every process started is stopped at the end of its test, whatever happened.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

from floejam.orchestrator.cli import installed_nodes
from floejam.orchestrator.launch import TEST_DEM_ENV
from floejam.orchestrator.scenario import tomlwrite



@pytest.fixture(autouse=True)
def _ctrl_c_reaches_the_children():
    """A shell without job control starts a background command with Ctrl-C (SIGINT) ignored,
    and an ignored signal stays ignored through exec: the floejam commands these tests start
    would then never see the Ctrl-C the interrupt tests send. Catching it in this process (a
    caught signal is reset to the default in a child at exec) gives every child the disposition
    an interactive terminal gives, however the test run was started and whatever an earlier
    test left."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield

REPO = Path(__file__).resolve().parents[1]
FAKE_DEM_CMD = f"{sys.executable} -m floejam.orchestrator.testing dem"
DEM_NODES = ["fake"] + (["real"] if "dem" in installed_nodes() else [])
POLL_S = 0.05


def scenario_text(**overrides) -> str:
    """The default scenario cut down for tests (``table.key=value`` overrides on top): a 200 m
    reach with a 20 m x 20 m patch of floes (about 36) and the piers 150 m down, a short
    spin-up, so that a whole run with the real DEM takes a minute or two."""
    data = tomllib.loads((REPO / "scenarios" / "default.toml").read_text())
    data["geometry"]["channel"]["length_m"] = 200.0
    data["ice"]["rectangle"].update(length_m=20.0, width_m=20.0, center_station_m=60.0)
    for design in data["designs"].values():
        for pier in design.get("piers", []):
            pier["x_m"] = 150.0
    # The release 50 m above the piers (the default scenario's is 20 m, for its own layout).
    data["spinup"].update(porosity_ramp_s=5.0, vertical_min_time_s=2.0,
                          settled_max_dstage_dt_m_s=1e-3, release_distance_m=50.0)
    data["run"]["duration_s"] = 60.0
    data["outputs"].update(section_interval_s=5.0, particles_interval_s=0.0)
    data["coupling"]["startup_timeout_s"] = 90.0
    for dotted, value in overrides.items():
        table, key = dotted.rsplit(".", 1)
        node = data
        for part in table.split("."):
            node = node.setdefault(part, {})
        node[key] = value
    return tomlwrite.dumps(data)


class FloejamProcess:
    """``python -m floejam.orchestrator ARGS`` as a child process, output in files."""

    def __init__(self, args, workdir: Path, dem: str, name: str = "floejam"):
        env = dict(os.environ)
        env.pop("ZENOH_CONFIG", None)
        if dem == "fake":
            env[TEST_DEM_ENV] = FAKE_DEM_CMD
        elif dem == "real":
            env.pop(TEST_DEM_ENV, None)
        # otherwise ("env"): whatever the test put into the environment
        self.stdout_path = workdir / f"{name}.stdout"
        self.stderr_path = workdir / f"{name}.stderr"
        self._out = self.stdout_path.open("w")
        self._err = self.stderr_path.open("w")
        self.proc = subprocess.Popen([sys.executable, "-m", "floejam.orchestrator", *map(str, args)],
                                     cwd=workdir, env=env, stdin=subprocess.DEVNULL,
                                     stdout=self._out, stderr=self._err)

    def wait(self, timeout_s: float) -> int:
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.close()
            pytest.fail(f"floejam did not finish within {timeout_s} s:\n{self.stderr()}")

    def stdout(self) -> str:
        if not self._out.closed:
            self._out.flush()
        return self.stdout_path.read_text()

    def stderr(self) -> str:
        if not self._err.closed:
            self._err.flush()
        return self.stderr_path.read_text()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=20)
        self._out.close()
        self._err.close()


def wait_until(condition, timeout_s: float, what: str):
    """Poll ``condition`` until it returns something true; fail naming ``what`` at the deadline."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = condition()
        if got:
            return got
        time.sleep(POLL_S)
    pytest.fail(f"{what} within {timeout_s} s")


def windows_done(folder: Path) -> int:
    """Windows the run has logged so far (rows of coupling.csv, partial or finished)."""
    for name in (".coupling.csv.partial", "coupling.csv"):
        try:
            return max(0, len((folder / name).read_text().splitlines()) - 1)
        except OSError:
            continue
    return 0


def node_pids(folder: Path) -> dict[str, int] | None:
    try:
        nodes = json.loads((folder / "manifest.json").read_text()).get("nodes")
    except (OSError, ValueError):
        return None
    return {n: v["pid"] for n, v in nodes.items()} if nodes else None


def pid_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is a process that has ended and waits for its parent to collect it.
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def complete_looking(folder: Path) -> list[str]:
    """Files that would make an interrupted run look complete: a summary, or a series under its
    final name."""
    found = [p.relative_to(folder).as_posix() for p in folder.rglob("*.csv")
             if not p.name.startswith(".")]
    if (folder / "summary.json").exists():
        found.append("summary.json")
    return found


class Helpers:
    scenario_text = staticmethod(scenario_text)
    wait_until = staticmethod(wait_until)
    windows_done = staticmethod(windows_done)
    node_pids = staticmethod(node_pids)
    pid_exists = staticmethod(pid_exists)
    complete_looking = staticmethod(complete_looking)
    Process = FloejamProcess


@pytest.fixture(scope="session")
def run_support():
    return Helpers


@pytest.fixture(params=DEM_NODES, scope="module")
def dem_node(request):
    """Which DEM node the command starts: the test double, and the real one when installed."""
    return request.param
