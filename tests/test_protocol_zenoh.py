"""The protocol over real Zenoh between two processes on loopback.

This process plays the orchestrator and the DEM's partner: it publishes 10,000 messages of each
published kind and sends 10,000 queries of each control kind to a spawned peer
(tests/protocol_peers/receiver.py), which checks that every message arrives complete, in order,
exactly once. Readiness is the peer's liveliness token plus the publishers' and queriers' matching
status; every wait has a timeout.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from floejam.protocol import Keys, ProtocolError, SequenceTracker, decode, encode
from floejam.protocol.session import (
    LivelinessMonitor,
    Requester,
    SessionSettings,
    declare_coupling_publisher,
    free_loopback_port,
    loopback_endpoint,
    open_session,
    wait_for_match,
)

PEERS = Path(__file__).resolve().parent / "protocol_peers"
COUNT = 10_000
READY_TIMEOUT_S = 30.0
RUN_TIMEOUT_S = 200.0


def _traffic():
    spec = importlib.util.spec_from_file_location("protocol_traffic", PEERS / "traffic.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_ten_thousand_messages_of_each_kind_between_two_processes():
    traffic = _traffic()
    keys = Keys(traffic.RUN)
    endpoint = loopback_endpoint(free_loopback_port())
    with open_session(SessionSettings(listen=(endpoint,))) as session:
        monitor = LivelinessMonitor(session, keys.liveliness_all())
        peer = subprocess.Popen(
            [sys.executable, str(PEERS / "receiver.py"), "--count", str(COUNT),
             "--timeout-s", str(RUN_TIMEOUT_S), "--connect", endpoint],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            publishers = {kind: declare_coupling_publisher(session, keys.publication(kind, sender))
                          for kind, sender in traffic.PUBLISHED}
            # The peer answers queries only once it has taken in every publication, so the first
            # reply may take as long as the whole stream.
            requesters = {kind: Requester(session, keys.query(kind, traffic.NODE), RUN_TIMEOUT_S)
                          for kind in traffic.QUERIES}
            monitor.wait_for([keys.liveliness(traffic.NODE)], READY_TIMEOUT_S)
            for pub in publishers.values():
                wait_for_match(pub, READY_TIMEOUT_S)
            for req in requesters.values():
                req.wait_ready(READY_TIMEOUT_S)

            for i in range(COUNT):
                for kind, pub in publishers.items():
                    pub.put(encode(traffic.make(kind, i)))

            reply_trackers = {kind: SequenceTracker(f"replies to {kind}") for kind in traffic.QUERIES}
            for i in range(COUNT):
                for kind, req in requesters.items():
                    request = traffic.make(kind, i)
                    reply = decode(req.request(encode(request)), run_id=traffic.RUN,
                                   tracker=reply_trackers[kind])
                    assert reply == traffic.reply_for(request), (kind, i)

            out, err = peer.communicate(timeout=RUN_TIMEOUT_S)
        except (ProtocolError, AssertionError, subprocess.TimeoutExpired) as exc:
            if peer.poll() is None:
                peer.kill()
            out, err = peer.communicate()
            pytest.fail(f"{type(exc).__name__}: {exc}\npeer stdout: {out[-2000:]}\npeer stderr: {err[-2000:]}")
        finally:
            if peer.poll() is None:  # anything else went wrong: leave no process behind
                peer.kill()
                peer.communicate()
        for req in requesters.values():
            req.undeclare()
        monitor.undeclare()
    assert peer.returncode == 0, f"peer failed: {out}\n{err[-2000:]}"
    report = json.loads(out)
    assert report["errors"] == [] and report["extra"] == {}
    assert report["received"] == {kind: COUNT for kind, _ in traffic.PUBLISHED}
    assert report["answered"] == {kind: COUNT for kind in traffic.QUERIES}
    assert len(report["received"]) == 11 and len(report["answered"]) == 4


@pytest.mark.parametrize("how", ["killed", "closed"])
def test_a_node_that_dies_loses_its_liveliness_token_within_3_s(how):
    """What the orchestrator relies on to notice a dead node (issue 7 asks for 3 s): the token of
    a peer killed with SIGKILL, or one that exits cleanly, vanishes from the monitor."""
    keys = Keys("liveliness-test")
    endpoint = loopback_endpoint(free_loopback_port())
    with open_session(SessionSettings(listen=(endpoint,))) as session:
        monitor = LivelinessMonitor(session, keys.liveliness_all())
        peer = subprocess.Popen(
            [sys.executable, str(PEERS / "token_holder.py"), "--run", "liveliness-test",
             "--node", "hydraulics", "--connect", endpoint],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            monitor.wait_for([keys.liveliness("hydraulics")], READY_TIMEOUT_S)
            start = time.monotonic()
            if how == "killed":
                peer.kill()
            else:
                peer.stdin.close()
            change = monitor.wait_change(3.0)
            detected_s = time.monotonic() - start
            assert change == (keys.liveliness("hydraulics"), False)
            assert monitor.alive == set()
            print(f"token of the {how} peer vanished after {detected_s * 1e3:.0f} ms")
            peer.wait(timeout=READY_TIMEOUT_S)
            if how == "closed":
                assert peer.returncode == 0, peer.stderr.read()[-2000:]
        finally:
            if peer.poll() is None:
                peer.kill()
                peer.wait()
            for stream in (peer.stdin, peer.stdout, peer.stderr):
                stream.close()
        monitor.undeclare()
