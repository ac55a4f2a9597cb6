"""Zenoh settings (built, not guessed: read back from the zenoh.Config) and the waiting helpers,
on loopback sessions inside this process."""

from __future__ import annotations

import argparse
import json

import pytest
import zenoh

from floejam.protocol import Keys, decode, encode
from floejam.protocol.session import (
    LivelinessMonitor,
    PeerTimeoutError,
    QueueQueryable,
    QueueSubscriber,
    Requester,
    SessionSettings,
    ZenohSettingsError,
    add_zenoh_arguments,
    declare_coupling_publisher,
    free_loopback_port,
    loopback_endpoint,
    open_session,
    request,
    settings_from_args,
    wait_for_match,
    zenoh_config,
)
from floejam.protocol.testing import sample_message

TIMEOUT_S = 10.0


def get(conf: zenoh.Config, key: str):
    return json.loads(conf.get_json(key))


def parse(*argv: str) -> SessionSettings:
    parser = argparse.ArgumentParser()
    add_zenoh_arguments(parser)
    return settings_from_args(parser.parse_args(list(argv)))


def test_defaults_are_peer_loopback_without_multicast():
    conf = zenoh_config(SessionSettings(), environ={})
    assert get(conf, "mode") == "peer"
    assert get(conf, "scouting/multicast/enabled") is False
    assert get(conf, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert get(conf, "connect/endpoints") == []


def test_command_line_options_override_the_defaults():
    settings = parse("--mode", "client", "--connect", "tcp/127.0.0.1:7447", "--connect", "tcp/[::1]:7448",
                     "--listen", "tcp/127.0.0.1:7500", "--cfg", "transport/unicast/max_links:2",
                     "--cfg", 'connect/endpoints:["tcp/127.0.0.1:9"]')
    conf = zenoh_config(settings, environ={})
    assert get(conf, "mode") == "client"
    assert get(conf, "listen/endpoints") == ["tcp/127.0.0.1:7500"]
    assert get(conf, "transport/unicast/max_links") == 2
    # --cfg comes last, and a value may itself hold ':'
    assert get(conf, "connect/endpoints") == ["tcp/127.0.0.1:9"]


def test_config_file_and_environment(tmp_path):
    path = tmp_path / "zenoh.json5"
    path.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7999"] } }')
    from_env = zenoh_config(SessionSettings(), environ={"ZENOH_CONFIG": str(path)})
    assert get(from_env, "mode") == "client"
    assert get(from_env, "connect/endpoints") == ["tcp/127.0.0.1:7999"]
    other = tmp_path / "other.json5"
    other.write_text('{ mode: "peer" }')
    # --config wins over ZENOH_CONFIG, and --connect over the file
    conf = zenoh_config(parse("--config", str(other), "--connect", "tcp/127.0.0.1:1"),
                        environ={"ZENOH_CONFIG": str(path)})
    assert get(conf, "mode") == "peer"
    assert get(conf, "connect/endpoints") == ["tcp/127.0.0.1:1"]


BAD_SETTINGS = [
    (SessionSettings(cfg=("no-colon",)), "expected KEY:VALUE"),
    (SessionSettings(cfg=("mode:",)), "expected KEY:VALUE"),
    (SessionSettings(cfg=("transport/unicast/max_links:many",)), "max_links"),
    (SessionSettings(mode="router"), "expected one of peer, client"),
    (SessionSettings(config_file="/nonexistent/zenoh.json5"), "--config '/nonexistent/zenoh.json5'"),
]


@pytest.mark.parametrize("settings, words", BAD_SETTINGS)
def test_bad_settings_name_the_option(settings, words):
    with pytest.raises(ZenohSettingsError, match=words):
        zenoh_config(settings, environ={})


def test_argparse_rejects_unknown_mode():
    parser = argparse.ArgumentParser()
    add_zenoh_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(["--mode", "router"])


@pytest.fixture
def pair():
    """Two loopback sessions: a hub listening on a free port, a peer connecting to it."""
    endpoint = loopback_endpoint(free_loopback_port())
    hub = open_session(SessionSettings(listen=(endpoint,)))
    peer = open_session(SessionSettings(connect=(endpoint,)))
    yield hub, peer
    peer.close()
    hub.close()


def test_coupling_publisher_qos_and_delivery(pair):
    hub, peer = pair
    keys = Keys("session-test")
    pub = declare_coupling_publisher(hub, keys.publication("step", "orchestrator"))
    assert pub.congestion_control == zenoh.CongestionControl.BLOCK
    assert pub.reliability == zenoh.Reliability.RELIABLE
    with pytest.raises(PeerTimeoutError, match="after 0.05 s waiting for a subscriber matching"):
        wait_for_match(pub, timeout_s=0.05)
    with QueueSubscriber(peer, keys.subscription("step")) as sub:
        wait_for_match(pub, timeout_s=TIMEOUT_S)
        msg = sample_message("step", run_id="session-test")
        pub.put(encode(msg))
        sample = sub.recv(TIMEOUT_S)
        assert sample.express is True
        assert decode(sample.payload, run_id="session-test") == msg
        assert sub.try_recv() is None
        with pytest.raises(PeerTimeoutError, match="a sample on"):
            sub.recv(0.05)


def test_liveliness_monitor_sees_tokens_come_and_go(pair):
    hub, peer = pair
    keys = Keys("session-test")
    monitor = LivelinessMonitor(hub, keys.liveliness_all())
    token = peer.liveliness().declare_token(keys.liveliness("dem"))
    monitor.wait_for([keys.liveliness("dem")], TIMEOUT_S)
    with pytest.raises(PeerTimeoutError, match="liveliness of floejam/session-test/alive/hydraulics"):
        monitor.wait_for([keys.liveliness("hydraulics")], 0.05)
    token.undeclare()
    assert monitor.wait_change(TIMEOUT_S) == (keys.liveliness("dem"), False)
    assert monitor.alive == set() and monitor.poll() == []
    monitor.undeclare()


def test_query_and_reply(pair):
    hub, peer = pair
    keys = Keys("session-test")
    key = keys.query("shutdown", "dem")
    queryable = QueueQueryable(peer, keys.queryables("dem"))
    # The request blocks until the reply, so the node side answers from a second thread here.
    import threading

    def answer():
        query = queryable.recv(TIMEOUT_S)
        assert decode(query.payload).kind == "shutdown"
        query.reply(query.key_expr, encode(sample_message("status", run_id="session-test")))
        query.drop()

    # The queryable's declaration reaches the hub's routing asynchronously; a query sent before
    # it arrives finds no queryable and ends without a reply (the nodes announce themselves by a
    # liveliness token only after declaring theirs). Wait until a querier on the key matches.
    probe = Requester(hub, key, TIMEOUT_S)
    probe.wait_ready(TIMEOUT_S)
    probe.undeclare()
    t = threading.Thread(target=answer)
    t.start()
    reply = request(hub, key, encode(sample_message("shutdown", run_id="session-test")), TIMEOUT_S)
    t.join(TIMEOUT_S)
    assert decode(reply).kind == "status"
    requester = Requester(hub, key, TIMEOUT_S)
    requester.wait_ready(TIMEOUT_S)
    t = threading.Thread(target=answer)
    t.start()
    assert decode(requester.request(encode(sample_message("shutdown", run_id="session-test")))).kind == "status"
    t.join(TIMEOUT_S)
    requester.undeclare()
    queryable.undeclare()
    lonely = Requester(hub, keys.query("restore", "hydraulics"), 0.2)
    with pytest.raises(PeerTimeoutError, match="queryable matching"):
        lonely.wait_ready(0.05)
    lonely.undeclare()
    with pytest.raises(PeerTimeoutError, match="no reply"):
        request(hub, keys.query("configure", "hydraulics"), b"", 0.2)


def test_two_peers_connected_to_one_hub_reach_each_other():
    """The layout of a run: the orchestrator listens, both nodes connect to it, and the DEM's ice
    statistics still reach the hydraulics (multicast scouting is off; gossip does the rest)."""
    endpoint = loopback_endpoint(free_loopback_port())
    keys = Keys("session-test")
    with open_session(SessionSettings(listen=(endpoint,))), \
            open_session(SessionSettings(connect=(endpoint,))) as dem, \
            open_session(SessionSettings(connect=(endpoint,))) as hydraulics:
        with QueueSubscriber(hydraulics, keys.subscription("ice_statistics", "dem")) as sub:
            pub = declare_coupling_publisher(dem, keys.publication("ice_statistics", "dem"))
            wait_for_match(pub, TIMEOUT_S)
            msg = sample_message("ice_statistics", run_id="session-test")
            pub.put(encode(msg))
            assert decode(sub.recv(TIMEOUT_S).payload) == msg
            pub.undeclare()


def test_client_mode_session_reaches_a_peer_hub():
    endpoint = loopback_endpoint(free_loopback_port())
    with open_session(SessionSettings(listen=(endpoint,))) as hub, \
            open_session(parse("--mode", "client", "--connect", endpoint)) as client:
        key = Keys("session-test").publication("status", "dem")
        with QueueSubscriber(client, key) as sub:
            pub = declare_coupling_publisher(hub, key)
            wait_for_match(pub, TIMEOUT_S)
            pub.put(b"payload")
            assert sub.recv(TIMEOUT_S).payload.to_bytes() == b"payload"
            pub.undeclare()
