from __future__ import annotations

import pytest

from floejam.protocol import Keys, RunIdError, SchemaMismatchError, validate_run_id
from floejam.protocol.keys import KeyInfo

BAD_RUN_IDS = [
    ("", "empty"),
    ("a" * 65, "65 characters"),
    ("run/1", r"\['/'\]"),
    ("run*", r"\['\*'\]"),
    ("run$x", r"\['\$'\]"),
    ("run?", r"\['\?'\]"),
    ("run#1", r"\['#'\]"),
    ("two words", r"\[' '\]"),
    ("@admin", r"\['@'\]"),
    ("-leading", "start with a letter or digit"),
    (".hidden", "start with a letter or digit"),
    ("rivière", r"\['è'\]"),
    (42, "must be a string"),
]


@pytest.mark.parametrize("run_id, words", BAD_RUN_IDS)
def test_bad_run_ids_are_refused_with_the_reason(run_id, words):
    with pytest.raises(RunIdError, match=words):
        validate_run_id(run_id)


@pytest.mark.parametrize("run_id", ["a", "demo", "buckland_2026-03-01.design-2", "A" * 64, "7"])
def test_good_run_ids(run_id):
    assert validate_run_id(run_id) == run_id


def test_keys_of_a_run():
    keys = Keys("demo")
    assert keys.publication("step", "orchestrator") == "floejam/demo/orchestrator/step"
    assert keys.publication("ice_statistics", "dem") == "floejam/demo/dem/ice_statistics"
    assert keys.publication("flow_state", "hydraulics") == "floejam/demo/hydraulics/flow_state"
    assert keys.subscription("ack") == "floejam/demo/*/ack"
    assert keys.query("snapshot_request", "dem") == "floejam/demo/dem/ctl/snapshot"
    assert keys.query("configure", "hydraulics") == "floejam/demo/hydraulics/ctl/configure"
    assert keys.queryables("dem") == "floejam/demo/dem/ctl/*"
    assert keys.liveliness("dem") == "floejam/demo/alive/dem"
    assert keys.liveliness_all() == "floejam/demo/alive/*"
    assert keys.everything() == "floejam/demo/**"
    assert keys.parse("floejam/demo/hydraulics/ack") == KeyInfo("demo", "hydraulics", "ack")
    assert keys.parse("floejam/demo/dem/ctl/restore") == KeyInfo("demo", "dem", "ctl/restore")
    assert keys.parse("floejam/demo/alive/dem") == KeyInfo("demo", "dem", "alive")


KEY_MISUSE = [
    (lambda k: k.publication("ice_statistics", "hydraulics"), "does not send"),
    (lambda k: k.publication("configure", "orchestrator"), "not published"),
    (lambda k: k.query("step", "dem"), "not a query"),
    (lambda k: k.query("configure", "orchestrator"), "does not answer"),
    (lambda k: k.liveliness("gpu"), "unknown node 'gpu'"),
    (lambda k: k.parse("floejam/other/dem/ack"), "not a floejam key of run 'demo'"),
    (lambda k: k.parse("floejam/demo/dem/bogus"), "not a floejam key"),
]


@pytest.mark.parametrize("use, words", KEY_MISUSE)
def test_key_misuse_is_refused(use, words):
    with pytest.raises(SchemaMismatchError, match=words):
        use(Keys("demo"))


def test_every_published_kind_has_a_key_per_sender():
    from floejam.protocol import SCHEMA

    keys = Keys("r")
    seen = set()
    for kind in SCHEMA.kinds.values():
        for sender in kind.senders:
            if kind.transport == "publish":
                seen.add(keys.publication(kind.name, sender))
        if kind.transport == "query":
            for node in kind.receivers:
                seen.add(keys.query(kind.name, node))
    assert all(k.startswith("floejam/r/") for k in seen)
    # step 1, ack 2, ice_statistics 1, flow_state 1, pier_loads 1, status 2, dem_metrics 1,
    # pier_series 1, floe_states 1, relaxed_flow_state 1, relaxed_ice_statistics 1; 4 queries x
    # 2 nodes
    assert len(seen) == 13 + 8
