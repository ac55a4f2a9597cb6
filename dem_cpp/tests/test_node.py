"""The DEM node's logic without Zenoh: payloads in, payloads out.

Most tests drive the node with the model double of ``dem_model_double.py`` (what the node hands
the model is recorded there); those marked "real model" configure the node with the engine-backed
model of ``floejam.dem.scenario_model``.
"""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from floejam.dem import node as N
from floejam.dem import scenario_model as sm
from floejam.protocol import SCHEMA, Keys, Message, decode, encode

sys.path.insert(0, str(Path(__file__).resolve().parent))
import channel_scene as scene  # noqa: E402
from dem_model_double import ModelDouble  # noqa: E402

RUN = "dem-node-test"
KEYS = Keys(RUN)
DT = 1.0
SECTIONS = scene.SECTIONS

SCENARIO = scene.scenario_text("small", 30.0, 20.0, """
[coupling]
ack_timeout_s = 5.0
[designs.two_piers]
description = "two piers"
[[designs.two_piers.piers]]
x_m = 150.0
y_m = -4.0
diameter_m = 1.0
[[designs.two_piers.piers]]
x_m = 150.0
y_m = 4.0
diameter_m = 1.0
""")


def step_values(scheme="JACOBI", phase="HYDRO_STEADY", hold=0, water=0, fraction=0.0,
                **flags):
    values = {f.name: 0 for f in SCHEMA.kind("step").fields}
    values.update(dt_s=DT, phase=SCHEMA.code("phase", phase),
                  coupling_scheme=SCHEMA.code("coupling_scheme", scheme),
                  hold_horizontal=hold, ice_velocity_is_water_velocity=water,
                  porosity_report_fraction=fraction, **flags)
    return values


def flow_fields(window, n=SECTIONS):
    """A flow state that changes from window to window (stage rising by 1 cm a window)."""
    return scene.flow_state(stage_offset_m=0.01 * window, velocity_ms=0.8 + 0.02 * window,
                            stage_rate_ms=0.01, n=n)


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class Harness:
    """A node, what it published, the replies to its queries, and its models."""

    def __init__(self, double=True, partner_seen=True):
        self.published = []
        self.clock = Clock()
        self.models = []

        def factory(data, design):
            m = ModelDouble(data, design) if double else sm.model_from_scenario(data, design)
            self.models.append(m)
            return m

        self.node = N.DemNode(RUN, lambda kind, payload: self.published.append(
            (kind, decode(payload, run_id=RUN))), clock=self.clock, model_factory=factory,
            partner_seen=partner_seen)
        self.replies = []

    @property
    def model(self):
        return self.models[-1]

    def query(self, kind, epoch=0, window=0, t=0.0, **values):
        msg = Message(kind, RUN, epoch=epoch, window=window, model_time_s=t, values=values)
        before = len(self.replies)
        self.node.on_query(KEYS.query(kind, "dem"), encode(msg),
                           lambda raw: self.replies.append(decode(raw, run_id=RUN)))
        return self.replies[-1] if len(self.replies) > before else None

    def configure(self, scenario=SCENARIO, design="", expect="READY"):
        r = self.query("configure", scenario_toml=scenario, design_name=design)
        assert r.enum_member("status") == expect, r["message_text"]
        return r

    def step(self, window, epoch=0, t=None, iteration=0, **kw):
        t = window * DT if t is None else t
        msg = Message("step", RUN, epoch=epoch, window=window, iteration=iteration,
                      model_time_s=t, values=step_values(**kw))
        self.node.on_sample(KEYS.publication("step", "orchestrator"), encode(msg))

    def flow(self, window, fields=None, epoch=0, raw=None):
        if raw is None:
            raw = encode(Message("flow_state", RUN, epoch=epoch, window=window,
                                 model_time_s=(window + 1) * DT,
                                 values=fields if fields is not None else flow_fields(window)))
        self.node.on_sample(KEYS.publication("flow_state", "hydraulics"), raw)

    def relaxed(self, window, fields, epoch=0, iteration=0):
        raw = encode(Message("relaxed_flow_state", RUN, epoch=epoch, window=window,
                             iteration=iteration, model_time_s=(window + 1) * DT, values=fields))
        self.node.on_sample(KEYS.publication("relaxed_flow_state", "orchestrator"), raw)

    def kinds(self):
        return [k for k, _ in self.published]

    def of(self, kind):
        return [m for k, m in self.published if k == kind]

    def errors(self):
        return [m["message_text"] for m in self.of("status")]

    def run(self, windows, epoch=0, start=0, **kw):
        """Jacobi windows as the driver releases them: the flow of window k-1 arrives before
        the step of window k (it is published before the hydraulics' ack of k-1)."""
        for k in range(start, start + windows):
            if k > 0:
                self.flow(k - 1, epoch=epoch)
            self.step(k, epoch=epoch, **kw)


def linear(a, b, w):
    return {k: np.asarray(b[k]) + w * (np.asarray(b[k]) - np.asarray(a[k])) for k in a}


# ---------------------------------------------------------------------------- windows
def test_every_window_publishes_the_five_kinds_then_the_ack_tagged_like_the_step():
    h = Harness()
    h.configure(design="two_piers")
    h.run(4)
    assert h.errors() == []
    assert h.kinds() == ["ice_statistics", "pier_loads", "pier_series", "floe_states",
                         "dem_metrics", "ack"] * 4
    for k in range(4):
        group = [m for _, m in h.published[6 * k:6 * k + 6]]
        assert {m.tag for m in group} == {(0, k, 0)}
        assert {m.model_time_s for m in group} == {(k + 1) * DT}
        assert group[0].rows("section") == SECTIONS
        assert group[1].rows("pier") == 2
        # the double's series: one sample per pier
        assert group[2].rows("sample") == 2 and list(group[2]["pier"]) == [0.0, 1.0]
        assert group[3].rows("floe") == 0            # the double has no particle frames
    ack = h.of("ack")[-1]
    assert ack.enum_member("node") == "dem" and ack["compute_wall_s"] >= 0.0
    assert ack["substeps"] == 100


def test_without_piers_pier_loads_have_zero_rows():
    h = Harness()
    h.configure()
    h.run(2)
    assert [m.rows("pier") for m in h.of("pier_loads")] == [0, 0]


def test_window_zero_waits_for_the_hydraulics_token():
    h = Harness(partner_seen=False)
    h.configure()
    h.step(0)
    assert h.published == []
    h.node.partner_token_seen()
    assert h.kinds() == ["ice_statistics", "pier_loads", "pier_series", "floe_states",
                         "dem_metrics", "ack"]


@pytest.mark.parametrize("scheme", ["JACOBI", "GAUSS_SEIDEL"])
def test_flow_inside_a_window_runs_from_the_last_used_to_the_extrapolated_newest(scheme):
    h = Harness()
    h.configure()
    h.step(0, scheme=scheme)
    h.step(1, scheme=scheme)               # waits: the flow of window 0 has not come
    assert len(h.of("ack")) == 1
    h.flow(0)
    assert len(h.of("ack")) == 2
    for k in range(2, 6):
        h.flow(k - 1)
        h.step(k, scheme=scheme)
    assert h.errors() == []
    calls = h.model.calls
    assert calls[0][0] is None and calls[0][1] is None      # window 0: no flow yet
    # window 1: one sample (window 0, at t = 1 s = the window's start): held
    for f in N.FLOW_FIELDS:
        assert np.array_equal(calls[1][0][f], flow_fields(0)[f])
        assert np.array_equal(calls[1][1][f], flow_fields(0)[f])
    for k in range(2, 6):
        # the line through the flows of windows k-2 and k-1 (at t = k-1 and k) carried to k+1
        want = linear(flow_fields(k - 2), flow_fields(k - 1), 1.0)
        start, end, dt, hold = calls[k]
        for f in N.FLOW_FIELDS:
            np.testing.assert_allclose(end[f], want[f], rtol=0, atol=1e-12)
            # continuous: the window starts where the previous one ended
            assert np.array_equal(start[f], calls[k - 1][1][f])
        assert dt == DT and hold is False


def test_implicit_step_waits_for_the_relaxed_flow_and_heads_for_it():
    h = Harness()
    h.configure()
    h.run(2)
    h.flow(1)
    h.step(2, **{"dem_reads_relaxed_flow_state": 1})
    assert len(h.of("ack")) == 2
    relaxed = flow_fields(7)
    h.relaxed(2, relaxed)
    assert len(h.of("ack")) == 3
    end = h.model.calls[-1][1]
    for f in N.FLOW_FIELDS:
        assert np.array_equal(end[f], relaxed[f])


def test_ice_placed_lays_out_once_at_the_start_stage_and_the_phase_fields_reach_the_model():
    h = Harness()
    h.configure()
    h.run(3)
    for k in (3, 4):
        h.flow(k - 1)
        h.step(k, phase="ICE_PLACED", hold=1, water=1, fraction=0.0)
    h.flow(4)
    h.step(5, phase="POROSITY_RAMP", hold=1, water=0, fraction=0.25)
    assert h.errors() == []
    m = h.model
    assert np.array_equal(m.placed_at, m.calls[3][0]["stage_m"])   # the flow at window 3's start
    assert m.floes == 40 and [c[3] for c in m.calls] == [False] * 3 + [True] * 3
    stats = h.of("ice_statistics")
    # ICE_PLACED: porosity 1.0 reported, ice velocity = the water velocity (the window's end)
    s3 = stats[3]
    assert np.all(s3["reported_porosity"] == 1.0)
    np.testing.assert_array_equal(s3["ice_velocity_ms"][2:6], m.calls[3][1]["under_ice_velocity_ms"][2:6])
    # the ramp: 1 - f (1 - p)
    s5 = stats[5]
    np.testing.assert_allclose(s5["reported_porosity"][2:6], 1 - 0.25 * (1 - 0.45), rtol=1e-15)
    assert h.of("dem_metrics")[3]["floes_in_reach"] == 40


def test_ice_placed_before_any_flow_is_an_error_naming_it():
    h = Harness()
    h.configure()
    h.step(0, phase="ICE_PLACED", hold=1, water=1)
    [text] = h.errors()
    assert text.startswith("window 0: NodeError: ICE_PLACED needs the stage")
    assert "ack" not in h.kinds()


# ---------------------------------------------------------------------------- state
def _values(msgs):
    return [(m.kind, m.tag, m.model_time_s,
             {f.name: np.array(m[f.name]) for f in m.spec.fields if f.name != "compute_wall_s"})
            for m in msgs]


def _same(a, b):
    assert len(a) == len(b)
    for (ka, ta, tma, va), (kb, tb, tmb, vb) in zip(a, b):
        assert (ka, ta[1:], tma) == (kb, tb[1:], tmb)
        for f in va:
            assert np.array_equal(va[f], vb[f]), (ka, ta, f)


def test_snapshot_and_restore_continue_bit_for_bit():
    h = Harness()
    h.configure(design="two_piers")
    h.run(3)
    h.flow(2)
    h.step(3, phase="ICE_PLACED", hold=1, water=1)
    # the snapshot of window 3 holds the flow of window 3, which window 4 extrapolates from
    h.flow(3)
    snap = h.query("snapshot_request", window=3, t=4.0)
    assert snap.kind == "snapshot", snap["message_text"]
    assert snap["state_format"] == N.STATE_FORMAT
    # the state blob is deterministic: unpacked and packed again gives the same bytes
    assert N.pack_state(N.unpack_state(bytes(snap["state"]))) == bytes(snap["state"])
    mark = len(h.published)
    for k in (4, 5, 6):
        if k > 4:
            h.flow(k - 1)
        h.step(k, phase="VERTICAL", hold=1, water=1)
    first = _values(m for _, m in h.published[mark:])
    # a fresh node, configured with the design, restored into epoch 1
    g = Harness()
    g.configure(design="two_piers")
    r = g.query("restore", epoch=1, window=3, t=4.0, state_format=snap["state_format"],
                state=bytes(snap["state"]))
    assert r.enum_member("status") == "OK", r["message_text"]
    for k in (4, 5, 6):
        if k > 4:
            g.flow(k - 1, epoch=1)
        g.step(k, epoch=1, phase="VERTICAL", hold=1, water=1)
    again = _values(m for _, m in g.published)
    assert {t[0] for _, t, _, _ in again} == {1}
    _same(first, again)
    assert g.model.floes == 40 and g.model.placed_at is None      # not laid out again


def test_snapshot_waits_for_the_flow_of_its_window():
    h = Harness()
    h.configure()
    h.run(2)
    assert h.query("snapshot_request", window=1, t=2.0) is None
    h.flow(1)
    assert h.replies[-1].kind == "snapshot"


def test_restore_refusals():
    h = Harness()
    r = h.query("restore", epoch=1, window=0, t=1.0, state_format=N.STATE_FORMAT, state=b"x")
    assert r["message_text"].startswith("restore before configure")
    h.configure()
    r = h.query("restore", epoch=1, window=0, t=1.0, state_format="other 1", state=b"x")
    assert r["message_text"].startswith("state format 'other 1'")
    r = h.query("restore", epoch=1, window=0, t=1.0, state_format=N.STATE_FORMAT, state=b"xy")
    assert "bad magic" in r["message_text"]


def test_pack_state_keeps_bytes_floats_and_arrays_exactly():
    state = {"b": b"\x00\x01abc", "f": 0.1 + 0.2, "a": np.array([[1.5, -0.0], [np.pi, 2]]),
             "l": [1, None, True, "x"], "e": b""}
    back = N.unpack_state(N.pack_state(state))
    assert back["b"] == state["b"] and back["e"] == b"" and back["f"] == state["f"]
    assert np.array_equal(back["a"], state["a"]) and np.signbit(back["a"][0, 1])
    assert back["l"] == state["l"]


# ---------------------------------------------------------------------------- errors
def _flow_raw(window, **change):
    f = flow_fields(window)
    f.update(change)
    return encode(Message("flow_state", RUN, epoch=0, window=window,
                          model_time_s=(window + 1) * DT, values=f))


def _nan_flow(window):
    raw = bytearray(_flow_raw(window, stage_m=np.full(SECTIONS, 1234.5)))
    import struct
    import zlib
    at = bytes(raw).index(struct.pack("<d", 1234.5))
    raw[at:at + 8] = struct.pack("<d", float("nan"))
    raw[-4:] = struct.pack("<I", zlib.crc32(bytes(raw[:-4])))
    return bytes(raw)


@pytest.mark.parametrize("case,expected", [
    ("nan", "invalid flow_state from hydraulics: "),
    ("other_run", "invalid flow_state from hydraulics: "),
    ("rows", "invalid flow_state from hydraulics: "),
    ("skip", "step for window 3, but the model has finished window 1, so the next is 2"),
    ("time", "step for window 2 starts at model time 5.0 s, but the model is at 2.0 s"),
    ("repeat", "step repeated or out of order: "),
    ("late", "no flow_state from hydraulics for window 1 (epoch 0) within 5 s, needed for "
             "the step of window 2"),
    ("fraction", "step for window 2 has porosity_report_fraction = 1.5"),
])
def test_bad_input_gives_one_error_naming_it(case, expected):
    h = Harness()
    h.configure()
    h.run(2)
    if case == "nan":
        h.flow(1, raw=_nan_flow(1))
    elif case == "other_run":
        h.flow(1, raw=encode(Message("flow_state", "another-run", epoch=0, window=1,
                                     model_time_s=2.0, values=flow_fields(1))))
    elif case == "rows":
        h.flow(1, raw=encode(Message("flow_state", RUN, epoch=0, window=1, model_time_s=2.0,
                                     values=flow_fields(1, n=SECTIONS + 1))))
    elif case == "skip":
        h.flow(1)
        h.step(3)
    elif case == "time":
        h.flow(1)
        h.step(2, t=5.0)
    elif case == "repeat":
        h.step(1)
    elif case == "late":
        h.step(2)
        h.clock.now = 10.0
        h.node.tick()
    elif case == "fraction":
        h.flow(1)
        h.step(2, fraction=1.5)
    errors = h.errors()
    assert len(errors) == 1, errors
    assert errors[0].startswith(expected), errors[0]
    # nothing more is advanced until configure or restore
    n = len(h.published)
    h.flow(2)
    h.step(3)
    assert len(h.published) == n


def test_a_model_failure_names_the_window_and_the_error():
    h = Harness()
    h.configure()
    h.run(1)
    h.model.fail_next = sm.MissingPhysicsError("this build has no Engine.set_flow_window")
    h.flow(0)
    h.step(1)
    assert h.errors() == ["window 1: MissingPhysicsError: this build has no "
                          "Engine.set_flow_window"]
    assert len(h.of("ack")) == 1


def test_configure_refusals():
    h = Harness()
    r = h.configure(scenario="not [toml", expect="ERROR")
    assert r["message_text"].startswith("configure failed: ScenarioInputError: the scenario is "
                                        "not valid TOML")
    r = h.configure(design="nope", expect="ERROR")
    assert "design 'nope' is not in the scenario" in r["message_text"]


def test_shutdown_replies_finished():
    h = Harness()
    h.configure()
    r = h.query("shutdown", t=0.0)
    assert r.enum_member("status") == "FINISHED" and h.node.finished


# ---------------------------------------------------------------------------- the real model
def test_real_model_hydro_steady_windows_report_no_ice():
    h = Harness(double=False)
    r = h.configure(design="two_piers")
    assert r["message_text"].startswith(f"{SECTIONS} sections, 2 piers")
    h.run(3)
    assert h.errors() == []
    stats = h.of("ice_statistics")
    assert len(stats) == 3
    for s in stats:
        assert np.all(s["porosity"] == 1.0) and np.all(s["reported_porosity"] == 1.0)
        assert np.all(s["submerged_envelope_area_m2"] == 0.0)
    m = h.of("dem_metrics")[-1]
    assert m["floes_in_reach"] == 0 and m["floes_placed"] == 0
    assert m["bridge_line_station_m"] == 149.5          # the piers' front: 150 m - 0.5 m
    assert m["engine_steps"] == 300
    assert [p.rows("pier") for p in h.of("pier_loads")] == [2, 2, 2]


def test_real_model_ice_placed_places_floes_or_names_the_missing_engine_methods():
    h = Harness(double=False)
    h.configure()
    h.run(2)
    h.flow(1)
    h.step(2, phase="ICE_PLACED", hold=1, water=1)
    missing = h.model.missing_physics()
    if missing:
        [text] = h.errors()
        assert text.startswith("window 2: MissingPhysicsError: floes cannot be placed: this "
                               "build of floejam.dem has no ")
        for name in missing:
            assert f"Engine.{name}" in text
    else:
        assert h.errors() == []
        m = h.of("dem_metrics")[-1]
        assert m["floes_placed"] > 0 and m["floes_in_reach"] == m["floes_placed"]


def test_real_model_names_a_law_its_engine_lacks_and_takes_the_lammps_law():
    from floejam.dem import _core

    real = _core.contact_laws

    def without_seed():
        return [law for law in real() if "seed" not in law["name"]]

    h = Harness(double=False)
    try:
        _core.contact_laws = without_seed
        r = h.configure(expect="ERROR")
    finally:
        _core.contact_laws = real
    assert ("contact.law = 'seed': the engine's registry has no such law (it lists "
            "lammps/gran_hooke_history)" in r["message_text"])
    h.configure(scenario=SCENARIO.replace('law = "seed"', 'law = "lammps_hooke_history"'))
    assert h.model.engine.contact_law()["name"] == "lammps/gran_hooke_history"


def test_the_model_imports_without_the_protocol_or_zenoh():
    code = ("import sys\n"
            "class Block:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name.split('.')[0] == 'zenoh' or name.startswith('floejam.protocol'):\n"
            "            raise ImportError('blocked: ' + name)\n"
            "sys.meta_path.insert(0, Block())\n"
            "import floejam.dem, floejam.dem.scenario_model\n"
            "assert 'floejam.protocol' not in sys.modules\n"
            "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_reads_are_fields_the_hydraulics_writes():
    SCHEMA.check_reads("dem", list(N.READS))


# ---------------------------------------------------------------------------- the fluid engine
needs_fluid = pytest.mark.skipif(not hasattr(__import__("floejam.dem", fromlist=["Engine"]).Engine,
                                             "set_flow_window"),
                                 reason="this build of the engine has no fluid forces")


@needs_fluid
def test_fluid_engine_floats_holds_and_reports_the_placed_floes():
    data = sm.parse_scenario(SCENARIO)
    m = sm.model_from_scenario(data, None)
    assert m.missing_physics() == []
    stage = flow_fields(0)["stage_m"]
    info = m.place_floes(stage)
    assert info["placed"] == m.engine.n_bodies > 0
    for k in range(2):
        m.advance(flow_fields(k), flow_fields(k + 1), DT, hold_horizontal=True)
    met = m.metrics()
    assert met["max_horizontal_floe_speed_ms"] == 0.0          # held
    assert met["max_vertical_floe_speed_ms"] < 0.05             # placed at their draft
    assert met["floes_in_reach"] == met["floes_placed"] == info["placed"]
    z = np.asarray(m.engine.positions)[:, 2]
    # a 1 m floe of density 917 floats with its centre about 0.42 m below the water
    assert np.all(np.abs(z - (stage.mean() - 0.42)) < 0.1)
    st = m.ice_statistics(flow_fields(2), 1.0, False)
    full = np.argmax(st["ice_concentration"])
    assert 0.3 < st["porosity"][full] < 0.6
    np.testing.assert_allclose(st["submerged_solid_ice_area_m2"],
                               (1 - st["porosity"]) * st["submerged_envelope_area_m2"],
                               rtol=1e-12, atol=1e-12)
    flagged = m.ice_statistics(flow_fields(2), 0.0, True)
    assert np.all(flagged["reported_porosity"] == 1.0)
    assert np.all(flagged["water_drag_per_length_Npm"] == 0.0)
    with pytest.raises(RuntimeError, match="placed already"):
        m.place_floes(stage)


@needs_fluid
def test_fluid_engine_through_the_node_restores_bit_for_bit():
    made = []

    def factory(data, design):
        made.append(sm.model_from_scenario(data, design))
        return made[-1]

    def harness():
        h = Harness()
        h.node.model_factory = factory
        h.configure()
        return h

    h = harness()
    h.run(2)
    h.flow(1)
    h.step(2, phase="ICE_PLACED", hold=1, water=1)
    h.flow(2)
    h.step(3, phase="RELEASED", fraction=1.0)
    h.flow(3)
    assert h.errors() == []
    snap = h.query("snapshot_request", window=3, t=4.0)
    assert snap.kind == "snapshot"
    mark = len(h.published)
    for k in (4, 5):
        if k > 4:
            h.flow(k - 1)
        h.step(k, phase="RELEASED", fraction=1.0)
    first = _values(m for _, m in h.published[mark:])
    g = harness()
    r = g.query("restore", epoch=1, window=3, t=4.0, state_format=N.STATE_FORMAT,
                state=bytes(snap["state"]))
    assert r.enum_member("status") == "OK", r["message_text"]
    for k in (4, 5):
        if k > 4:
            g.flow(k - 1, epoch=1)
        g.step(k, epoch=1, phase="RELEASED", fraction=1.0)
    assert g.errors() == []
    _same(first, _values(m for _, m in g.published))
    assert h.of("dem_metrics")[-1]["max_horizontal_floe_speed_ms"] > 0.0     # released


def test_the_engine_steps_without_holding_the_gil():
    """While the engine steps, the node's Zenoh callbacks (other threads) must be able to
    queue what arrives: Engine.run releases the GIL."""
    import threading

    import floejam.dem

    eng = floejam.dem.Engine(dt_s=1e-3, law_params={"kn": 1e5, "gamma_n": 5.0, "mu": 0.3},
                             gravity=(0.0, 0.0, -9.81))
    n = 400
    xy = np.stack(np.meshgrid(np.arange(20) * 2.5, np.arange(20) * 2.5), -1).reshape(-1, 2)
    eng.add_floes(np.arange(n), np.column_stack([xy, np.full(n, 5.0)]), 0.0, 1.0, 917.0)
    eng.add_plane_wall(point=(0, 0, 0), normal=(0, 0, 1))
    done = threading.Event()
    seen = []

    def other():
        clock = time.perf_counter
        while not done.is_set():
            seen.append(clock())
            for _ in range(1000):
                pass

    import time
    t = threading.Thread(target=other)
    t.start()
    try:
        t0 = time.perf_counter()
        eng.run(3000)
        t1 = time.perf_counter()
    finally:
        done.set()
        t.join(timeout=10)
    # the other thread ran in the middle of the call, not only at its ends (where a call that
    # held the GIL would let it run)
    mid = [x for x in seen if t0 + 0.25 * (t1 - t0) < x < t0 + 0.75 * (t1 - t0)]
    assert t1 - t0 > 0.05 and len(mid) > 10, (t1 - t0, len(mid))


PIER_SCENARIO = SCENARIO.replace("""x_m = 150.0
y_m = -4.0""", """x_m = 77.5
y_m = -1.5""").replace("""x_m = 150.0
y_m = 4.0""", """x_m = 77.5
y_m = 3.0""")


@needs_fluid
def test_floes_driven_onto_piers_load_them_and_the_window_figures_agree():
    data = sm.parse_scenario(PIER_SCENARIO)
    m = scene.driven_model(data, "two_piers", flow_fields(0)["stage_m"], speed_ms=1.5)
    assert m.engine.n_piers == 2 and m.engine.n_triangles > 0
    flow = {**flow_fields(0), "under_ice_velocity_ms": np.full(SECTIONS, 1.5)}
    windows = []
    for k in range(4):
        m.advance(flow, flow, DT, hold_horizontal=False)
        windows.append(m.pier_loads())
    peak = np.array([np.hypot(np.hypot(w["max_force_x_N"], w["max_force_y_N"]),
                              w["max_force_z_N"]) for w in windows])
    assert peak.max() > 0, "no floe reached a pier"
    for w in windows:
        mean = np.sqrt(w["mean_force_x_N"] ** 2 + w["mean_force_y_N"] ** 2
                       + w["mean_force_z_N"] ** 2)
        # the integral of |F| is at least |integral of F| (the mean vector times the window)
        assert np.all(w["impulse_Ns"] >= mean * DT * (1 - 1e-12))
        assert np.all(w["impulse_Ns"] <= np.hypot(np.hypot(w["max_force_x_N"], w["max_force_y_N"]),
                                                  w["max_force_z_N"]) * DT * (1 + 1e-12))
        assert np.all((w["max_overturning_moment_Nm"] > 0) == (w["impulse_Ns"] > 0))


def _pier_run(interval_s: float, windows: int = 3):
    data = sm.parse_scenario(PIER_SCENARIO)
    data.setdefault("outputs", {})["pier_series_interval_s"] = interval_s
    m = scene.driven_model(data, "two_piers", flow_fields(0)["stage_m"], speed_ms=1.5)
    flow = {**flow_fields(0), "under_ice_velocity_ms": np.full(SECTIONS, 1.5)}
    out = []
    for _ in range(windows):
        t0 = float(m.engine.time_s)
        m.advance(flow, flow, DT, hold_horizontal=False)
        out.append((t0, m.pier_loads(), m.pier_series()))
    return m, out


def test_the_pier_series_is_the_per_step_series_at_the_chosen_interval():
    """Against the full computation: the series at 0.01 s is exactly the rows of the every-step
    series (an interval below the step) at the step ending nearest each multiple of 0.01 s; its
    largest force is at most the window's peak; empty after a take."""
    every_model, every = _pier_run(1e-9)
    thin_model, thin = _pier_run(0.01)
    dt = every_model.engine.dt_s
    assert dt < 0.01 and thin_model.engine.dt_s == dt
    assert every_model.pier_series()["t_s"].size == 0           # taken with the window
    loaded = 0.0
    for (t0, loads, full), (_, _, got) in zip(every, thin):
        assert set(got) == set(sm.PIER_SERIES_FIELDS)
        steps = full["t_s"][::2]                                # two piers per sample
        assert steps.size == round(DT / dt)
        # the multiples of 0.01 s nearest to this window's step ends (within half a step of
        # one), each taken by the step ending nearest to it
        multiples = 0.01 * np.arange(np.floor((t0 + dt / 2) / 0.01) + 1,
                                     np.floor((steps[-1] + dt / 2) / 0.01) + 1)
        want = np.unique([int(np.argmin(np.abs(steps - m))) for m in multiples])
        rows = np.concatenate([2 * want, 2 * want + 1])
        rows.sort()
        for k in sm.PIER_SERIES_FIELDS:
            assert np.array_equal(got[k], full[k][rows]), k
        gaps = np.diff(got["t_s"][::2])
        assert np.all(gaps > 0.01 - dt * 1.000001) and np.all(gaps < 0.01 + dt * 1.000001)
        mag = np.sqrt(got["force_x_N"] ** 2 + got["force_y_N"] ** 2 + got["force_z_N"] ** 2)
        peak = np.sqrt(loads["max_force_x_N"] ** 2 + loads["max_force_y_N"] ** 2
                       + loads["max_force_z_N"] ** 2)
        assert np.all(mag.reshape(-1, 2) <= peak * (1 + 1e-12))
        loaded = max(loaded, float(mag.max()))
    assert loaded > 0, "no floe reached a pier"


@needs_fluid
def test_a_design_restored_from_the_spin_up_state_gets_its_piers():
    data = sm.parse_scenario(SCENARIO)
    spin, design = scene.design_from_spin_up(data, "two_piers", flow_fields(0), flow_fields(1), DT)
    assert design.engine.n_piers == 2
    assert design.engine.n_triangles == spin.engine.n_triangles
    design.advance(flow_fields(1), flow_fields(2), DT, hold_horizontal=True)
    assert [v.shape for v in design.pier_loads().values()] == [(2,)] * 8
    again = sm.model_from_scenario(data, "two_piers")
    again.restore(design.snapshot())      # a design state restores into its own design
    assert again.engine.n_piers == 2
    one_pier = SCENARIO.replace("[[designs.two_piers.piers]]\nx_m = 150.0\ny_m = 4.0\n"
                                "diameter_m = 1.0\n", "")
    assert one_pier != SCENARIO
    other = sm.model_from_scenario(sm.parse_scenario(one_pier), "two_piers")
    with pytest.raises(ValueError, match="restores only into its own design"):
        other.restore(design.snapshot())


def test_schema_and_model_agree_on_the_floe_state_fields():
    assert sm.FLOE_STATE_FIELDS == N.FLOE_FIELDS


@needs_fluid
def test_floe_states_at_the_particle_interval_and_the_loads_they_carry():
    """Frames only at the windows ending on a multiple of outputs.particles_interval_s; every
    floe of the engine in id order; the loads against what the engine says otherwise: the pier
    contacts' forces on the floes are the piers' loads reversed, contact forces between floes
    cancel in sum (Newton's third law), the drag is the engine's fluid drag."""
    data = sm.parse_scenario(PIER_SCENARIO)
    data.setdefault("outputs", {})["particles_interval_s"] = 3 * DT   # a floe is on a pier at 3 s
    m = scene.driven_model(data, "two_piers", flow_fields(0)["stage_m"], speed_ms=1.5)
    flow = {**flow_fields(0), "under_ice_velocity_ms": np.full(SECTIONS, 1.5)}
    rows, pier_touches, pressed = [], 0, 0
    for _ in range(4):
        m.advance(flow, flow, DT, hold_horizontal=False)
        t = float(m.engine.time_s)
        s = m.floe_states(t, DT)
        assert set(s) == set(sm.FLOE_STATE_FIELDS)
        rows.append(s["floe_id"].size)
        if s["floe_id"].size == 0:
            continue
        eng = m.engine
        assert np.array_equal(s["floe_id"], np.asarray(eng.ids, dtype=float))
        assert np.array_equal(np.c_[s["x_m"], s["y_m"], s["z_m"]], np.asarray(eng.positions))
        assert np.all(s["volume_m3"] > 0) and np.all(s["radius_m"] > s["thickness_m"] / 2)
        assert np.allclose(np.hypot(s["flow_direction_x"], s["flow_direction_y"]), 1.0,
                           rtol=0, atol=1e-12)
        f = {k: np.c_[[s[f"{k}_force_{c}_N"] for c in "xyz"]].T
             for k in ("floe_contact", "upstream_contact", "structure_contact", "drag")}
        scale = np.abs(f["floe_contact"]).max() + 1.0
        assert np.all(np.abs(f["floe_contact"].sum(axis=0)) <= 1e-9 * scale * len(f["drag"]))
        assert np.array_equal(f["drag"], np.asarray(eng.fluid_drag_forces))
        sc = eng.structure_contacts()
        on_pier = sc["kind"] == 1
        by_pier = np.zeros((2, 3))
        np.add.at(by_pier, sc["index"][on_pier], -sc["force_on_floe_N"][on_pier])
        pl = np.asarray(eng.pier_loads()["force_N"])
        assert np.allclose(by_pier, pl, rtol=1e-12, atol=1e-9 * (np.abs(pl).max() + 1.0))
        touching = set(sc["id"][on_pier].tolist())
        marked = set(s["floe_id"][s["pier_contact"] > 0].astype(int).tolist())
        assert marked == touching
        pier_touches += len(touching)
        pressed += int(np.sum(np.any(f["upstream_contact"] != 0, axis=1)))
    assert rows[0] == rows[1] == rows[3] == 0 and rows[2] == m.engine.n_bodies > 0
    assert pier_touches > 0 and pressed > 0, "no floe on a pier, or none pressed from upstream"
    assert m.floe_states(float(m.engine.time_s) + 0.5, DT)["floe_id"].size == 0
