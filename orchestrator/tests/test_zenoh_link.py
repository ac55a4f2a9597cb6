"""The lockstep driver over real Zenoh on loopback, against fake nodes in threads of this process.

Each fake node has its own session connected to the orchestrator's listener, answers steps with
its per-window outputs and an ack, answers control queries, and holds a liveliness token declared
after its subscribers and queryables. Every wait has a timeout; nothing sleeps.
"""
import threading
import time

import numpy as np
import pytest

from floejam.orchestrator import lockstep as L
from floejam.orchestrator import zenoh_link as zl
from floejam.protocol import SCHEMA, Keys, Message, decode, encode
from floejam.protocol.session import (LivelinessMonitor, PeerTimeoutError, QueueQueryable,
                                      QueueSubscriber,
                                      SessionSettings, declare_coupling_publisher,
                                      free_loopback_port, loopback_endpoint, open_session)


RUN = "zenoh-link-test"
SECTIONS = 3
READY_S = 30.0


class ThreadNode:
    def __init__(self, name, endpoint):
        self.name = name
        self.endpoint = endpoint
        self.stop = threading.Event()
        self.ready = threading.Event()
        self.kill = threading.Event()
        self.windows = []
        self.relaxed_tags = []        # (epoch, window, iteration) of the relaxed values used
        self.error = None
        self.thread = threading.Thread(target=self._main, name=f"fake-{name}", daemon=True)
        self.thread.start()

    def _outputs(self, step):
        if self.name == "dem":
            return {"ice_statistics": {f.name: np.full(SECTIONS, 0.5)
                                       for f in SCHEMA.kind("ice_statistics").fields},
                    "pier_loads": {f.name: np.zeros(0) for f in SCHEMA.kind("pier_loads").fields},
                    "pier_series": {f.name: np.zeros(0) for f in SCHEMA.kind("pier_series").fields},
                    "floe_states": {f.name: np.zeros(0) for f in SCHEMA.kind("floe_states").fields},
                    "dem_metrics": {f.name: 1.0 for f in SCHEMA.kind("dem_metrics").fields}}
        return {"flow_state": {f.name: np.full(SECTIONS, 1e-4 * (step.window + 1))
                               for f in SCHEMA.kind("flow_state").fields}}

    def _main(self):
        keys = Keys(RUN)
        try:
            # The default listener (loopback, ephemeral port) lets the partner link up directly.
            with open_session(SessionSettings(connect=(self.endpoint,))) as s:
                steps = QueueSubscriber(s, keys.subscription("step", "orchestrator"))
                dem_stats = (QueueSubscriber(s, keys.subscription("ice_statistics", "dem"))
                             if self.name == "hydraulics" else None)
                relaxed_kind = ("relaxed_flow_state" if self.name == "dem"
                                else "relaxed_ice_statistics")
                relaxed = QueueSubscriber(s, keys.subscription(relaxed_kind, "orchestrator"))
                queries = QueueQueryable(s, keys.queryables(self.name))
                pubs = {k: declare_coupling_publisher(s, keys.publication(k, self.name))
                        for k in L.window_outputs(self.name) + ("ack",)}
                if self.name == "dem":
                    # Seeing the hydraulics' token means a direct link to it, on which its
                    # subscription to the DEM's ice statistics came first (Gauss-Seidel needs it).
                    partner = LivelinessMonitor(s, keys.liveliness("hydraulics"))
                    partner.wait_for([keys.liveliness("hydraulics")], READY_S)
                    partner.undeclare()
                token = s.liveliness().declare_token(keys.liveliness(self.name))
                self.ready.set()
                try:
                    while not self.stop.is_set():
                        if self.kill.is_set():
                            token.undeclare()     # what a dying node's session does
                            self.kill.clear()
                            token = None
                        q = queries.try_recv()
                        if q is not None:
                            self._answer(q)
                        try:
                            sample = steps.recv(0.05)
                        except PeerTimeoutError:
                            continue
                        step = decode(sample.payload.to_bytes(), run_id=RUN)
                        if token is None:
                            continue              # dead: no answers
                        if (self.name == "hydraulics"
                                and step.enum_member("coupling_scheme") == "GAUSS_SEIDEL"):
                            got = decode(dem_stats.recv(10.0).payload.to_bytes(), run_id=RUN)
                            if got.tag != step.tag:
                                raise AssertionError(f"DEM stats {got.tag} for step {step.tag}")
                        flag = ("dem_reads_relaxed_flow_state" if self.name == "dem"
                                else "hydraulics_reads_relaxed_ice_statistics")
                        if step[flag] == 1.0:
                            got = decode(relaxed.recv(10.0).payload.to_bytes(), run_id=RUN)
                            if got.tag != step.tag or got.kind != relaxed_kind:
                                raise AssertionError(f"{got.kind} {got.tag} for step {step.tag}")
                            self.relaxed_tags.append(got.tag)
                        self.windows.append(step.window)
                        t_end = step.model_time_s + float(step["dt_s"])
                        for kind, values in self._outputs(step).items():
                            pubs[kind].put(encode(Message(kind, RUN, epoch=step.epoch,
                                                          window=step.window,
                                                          iteration=step.iteration,
                                                          model_time_s=t_end, values=values)))
                        pubs["ack"].put(encode(Message(
                            "ack", RUN, epoch=step.epoch, window=step.window,
                            iteration=step.iteration, model_time_s=t_end,
                            values={"node": SCHEMA.code("node", self.name),
                                    "compute_wall_s": 0.001, "substeps": 1.0})))
                finally:
                    if token is not None:
                        token.undeclare()
                    for p in pubs.values():
                        p.undeclare()
                    steps.undeclare()
                    relaxed.undeclare()
                    queries.undeclare()
                    if dem_stats is not None:
                        dem_stats.undeclare()
        except Exception as exc:   # reported to the test thread, which fails with it
            self.error = exc
            self.ready.set()

    def _answer(self, q):
        msg = decode(q.payload.to_bytes(), run_id=RUN)
        if msg.kind == "snapshot_request":
            snap = Message("snapshot", RUN, epoch=msg.epoch, window=msg.window,
                           model_time_s=msg.model_time_s,
                           values={"state_format": f"thread-{self.name} 1", "state": b"s"})
            q.reply(q.key_expr, encode(snap))
            q.drop()
            return
        status = {"configure": "READY", "shutdown": "FINISHED", "restore": "OK"}[msg.kind]
        reply = Message("status", RUN, epoch=msg.epoch, window=msg.window,
                        model_time_s=msg.model_time_s,
                        values={"node": SCHEMA.code("node", self.name),
                                "status": SCHEMA.code("status", status), "message_text": ""})
        q.reply(q.key_expr, encode(reply))
        q.drop()

    def close(self):
        self.stop.set()
        self.thread.join(timeout=20)


@pytest.fixture
def world():
    endpoint = loopback_endpoint(free_loopback_port())
    with open_session(SessionSettings(listen=(endpoint,))) as session:
        link = zl.ZenohLink(session, RUN)
        nodes = {n: ThreadNode(n, endpoint) for n in ("hydraulics", "dem")}
        try:
            for node in nodes.values():
                assert node.ready.wait(READY_S), f"{node.name} did not start"
                assert node.error is None, node.error
            link.wait_ready(READY_S)
            yield link, nodes
        finally:
            for node in nodes.values():
                node.close()
            link.close()


def _driver(link, scheme, ack_timeout_s=10.0):
    return L.Lockstep(link, RUN, section_count=SECTIONS, ack_timeout_s=ack_timeout_s,
                      control_timeout_s=10.0, scheme=scheme)


FIELDS = {"dt_s": 1.0, "phase": "RUN", "hold_horizontal": 0,
          "ice_velocity_is_water_velocity": 0, "porosity_report_fraction": 1.0}


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["jacobi", "gauss_seidel"])
def test_windows_over_zenoh_in_lockstep(world, scheme):
    link, nodes = world
    driver = _driver(link, scheme)
    for node in L.NODES:
        driver.configure(node, "[scenario]\n", None, 0.0)
    results = [driver.run_window(k, float(k), FIELDS) for k in range(20)]
    assert [r.window for r in results] == list(range(20))
    assert nodes["dem"].windows == nodes["hydraulics"].windows == list(range(20))
    assert results[-1].max_abs_stage_rate_m_s() == pytest.approx(2e-3)
    for node in L.NODES:
        driver.shutdown(node, 20.0)


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["jacobi", "gauss_seidel"])
def test_an_implicit_window_hands_the_nodes_relaxed_values_over_zenoh(world, scheme):
    """Iteration 0 extrapolates, iteration 1 (a new epoch after the rollback) reads the relaxed
    values published before its step. The fake outputs do not depend on their inputs (the flow
    state grows with the window), so without relaxation iteration 1 is accepted; the next window
    starts from the previous one's outputs, which its own differ from, and repeats once."""
    link, nodes = world
    link.wait_ready(READY_S, implicit=True)     # both nodes subscribe to their relaxed kind
    driver = _driver(link, scheme)
    settings = L.ImplicitSettings(max_iterations=3, relaxation=1.0, residual_tolerance=1e-6)
    done = driver.run_implicit_window(0, 0.0, FIELDS, settings)
    assert [(it.iteration, it.epoch) for it in done.iterations] == [(0, 0), (1, 1)]
    assert done.iterations[1].max_residual()[1] == 0.0
    second = driver.run_implicit_window(1, 1.0, FIELDS, settings, predictor=done.interface)
    assert [(it.iteration, it.epoch) for it in second.iterations] == [(0, 1), (1, 2)]
    assert second.iterations[0].max_residual() == pytest.approx(("flow_state.stage_m", 0.5))
    tags = [(1, 0, 1), (1, 1, 0), (2, 1, 1)]
    assert nodes["dem"].relaxed_tags == tags
    assert nodes["hydraulics"].relaxed_tags == (tags if scheme == "jacobi" else [])


@pytest.mark.slow
def test_a_node_that_dies_is_noticed_within_three_seconds(world):
    link, nodes = world
    driver = _driver(link, "jacobi", ack_timeout_s=60.0)
    driver.run_window(0, 0.0, FIELDS)
    nodes["dem"].kill.set()
    t0 = time.monotonic()
    with pytest.raises(L.LockstepError, match="dem died"):
        for k in range(1, 1000):
            driver.run_window(k, float(k), FIELDS)
    assert time.monotonic() - t0 < 3.0
