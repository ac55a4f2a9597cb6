"""The DEM node: the floe model in its own process, speaking only the protocol.

``floejam node dem`` (entry point group ``floejam.nodes``) or ``python -m floejam.dem.node``
runs :func:`serve`. The node

- answers the control queries on ``floejam/<run>/dem/ctl/*``: configure (builds the model from
  the resolved scenario and the design, without floes), snapshot, restore, shutdown;
- subscribes to the orchestrator's step commands, to the hydraulics' flow state and to the
  orchestrator's relaxed flow state (implicit coupling);
- for each step lays out the floes when the step first carries phase ICE_PLACED, then advances
  the model from t_k to t_k + dt with the flow continuous and piecewise linear in time within the
  window (DESIGN section 5): from the flow used at the end of the previous window towards the
  hydraulics' newest, extrapolated to t_k + dt (the DEM advances the window before or while the
  flow model does, under both schemes), or towards the relaxed flow state when the step says so;
- publishes its ice statistics, pier loads, full-rate pier series, floe states (at the particle
  frames; empty between them) and metrics and then its ack,
  all tagged with the step's (epoch, window, iteration);
- reports what goes wrong as an ERROR status naming the reason;
- holds a liveliness token, declared after its subscribers and queryable; window 0 waits until
  its session has seen the hydraulics' token.

Zenoh callbacks only put what arrives on one queue; the main loop does the work.
:class:`DemNode` is that work without any transport, so it is tested on its own with any model
that has the interface of :class:`floejam.dem.scenario_model.DemModel`. The protocol is imported
here and nowhere else in ``floejam.dem``; Zenoh only by :func:`serve`.
"""
from __future__ import annotations

import argparse
import json
import queue
import signal
import sys
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, TextIO

import numpy as np

from floejam.protocol import (SCHEMA, Keys, Message, ProtocolError, SequenceTracker, decode,
                              encode)

from . import scenario_model
from .channel import ChannelError
from .layout import LayoutError

NODE = "dem"
PARTNER = "hydraulics"
STATE_FORMAT = "floejam-dem-node 1"
FLOW_FIELDS = tuple(f.name for f in SCHEMA.kind("flow_state").fields)
OUTPUT_KINDS = ("ice_statistics", "pier_loads", "pier_series", "floe_states", "dem_metrics")
ICE_FIELDS = tuple(f.name for f in SCHEMA.kind("ice_statistics").fields)
PIER_FIELDS = tuple(f.name for f in SCHEMA.kind("pier_loads").fields)
SERIES_FIELDS = tuple(f.name for f in SCHEMA.kind("pier_series").fields)
FLOE_FIELDS = tuple(f.name for f in SCHEMA.kind("floe_states").fields)
METRIC_FIELDS = tuple(f.name for f in SCHEMA.kind("dem_metrics").fields)
DEFAULT_INPUT_TIMEOUT_S = 60.0
TIME_TOL_S = 1e-6
CONTROL_KINDS = ("configure", "snapshot_request", "restore", "shutdown")
# The fields of the flow state the DEM reads, for the orchestrator's check before window 0.
READS = ("flow_state.stage_m", "flow_state.under_ice_velocity_ms")
RELAXED_KIND = "relaxed_flow_state"
RELAXED_FLAG = "dem_reads_relaxed_flow_state"
HAS_RELAXED = RELAXED_KIND in SCHEMA.kinds
# What the model may raise for input or physics it cannot handle; reported, never fatal.
MODEL_ERRORS = (scenario_model.ScenarioInputError, scenario_model.MissingPhysicsError,
                ChannelError, LayoutError, ValueError, RuntimeError, TypeError, KeyError)


class NodeError(Exception):
    """Something the node cannot carry on from; the text goes out in an ERROR status."""


# ------------------------------------------------------------------ flow input between windows
@dataclass(frozen=True)
class FlowSample:
    """The hydraulics' flow state of one window: it describes model time ``t_s`` (its end)."""
    epoch: int
    window: int
    t_s: float
    fields: Mapping[str, np.ndarray]


def extrapolate_flow(prev: FlowSample | None, last: FlowSample, t_target_s: float
                     ) -> dict[str, np.ndarray]:
    """The flow to reach at ``t_target_s``: the straight line through ``prev`` and ``last``
    carried on to it (first order), or ``last`` itself without an earlier sample. Every field is
    extrapolated: none of them has a range the DEM would have to restore."""
    new = {k: np.array(last.fields[k], dtype=float) for k in FLOW_FIELDS}
    if prev is None or t_target_s == last.t_s:
        return new
    span = last.t_s - prev.t_s
    if not span > 0:
        raise NodeError(f"flow states of windows {prev.window} and {last.window} are at model "
                        f"times {prev.t_s!r} s and {last.t_s!r} s, which do not increase")
    w = (t_target_s - last.t_s) / span
    for k in FLOW_FIELDS:
        old = np.asarray(prev.fields[k], dtype=float)
        new[k] = new[k] + w * (new[k] - old)
    return new


# ------------------------------------------------------------------ snapshot blobs
_BLOB_MAGIC = b"FJDN"


def pack_state(state: Any) -> bytes:
    """A nested structure (dicts, lists, None, bool, int, float, str, bytes, float64 arrays) as
    bytes: a JSON header (floats as exact hex) and the arrays' and byte strings' raw contents,
    each padded to 8 bytes. Deterministic, so equal states give equal blobs."""
    parts: list[bytes] = []

    def enc(v: Any) -> Any:
        if isinstance(v, np.ndarray):
            parts.append(np.ascontiguousarray(v, dtype="<f8").tobytes())
            return {"array": len(parts) - 1, "shape": list(v.shape)}
        if isinstance(v, (bytes, bytearray, memoryview)):
            parts.append(bytes(v))
            return {"bytes": len(parts) - 1, "size": len(parts[-1])}
        if isinstance(v, Mapping):
            return {"dict": {str(k): enc(v[k]) for k in sorted(v, key=str)}}
        if isinstance(v, (list, tuple)):
            return {"list": [enc(x) for x in v]}
        if isinstance(v, bool) or v is None or isinstance(v, str):
            return {"value": v}
        if isinstance(v, (int, np.integer)):
            return {"int": int(v)}
        if isinstance(v, (float, np.floating)):
            return {"float": float(v).hex()}
        raise TypeError(f"cannot store a {type(v).__name__} in a snapshot")

    header = json.dumps(enc(state), sort_keys=True, separators=(",", ":")).encode()
    out = [_BLOB_MAGIC, len(header).to_bytes(8, "little"), header,
           b"\0" * (-(12 + len(header)) % 8)]
    for p in parts:
        out += [p, b"\0" * (-len(p) % 8)]
    return b"".join(out)


def unpack_state(blob: bytes) -> Any:
    if len(blob) < 12 or blob[:4] != _BLOB_MAGIC:
        raise NodeError("the snapshot's state is not a DEM node state (bad magic)")
    n = int.from_bytes(blob[4:12], "little")
    try:
        tree = json.loads(blob[12:12 + n])
    except ValueError as exc:
        raise NodeError(f"the snapshot's state header is damaged: {exc}") from None
    refs: list[tuple[int, str, Any]] = []

    def collect(node: Any) -> None:
        if "array" in node:
            refs.append((node["array"], "array", node["shape"]))
        elif "bytes" in node:
            refs.append((node["bytes"], "bytes", node["size"]))
        for child in node.get("dict", {}).values():
            collect(child)
        for child in node.get("list", []):
            collect(child)

    collect(tree)
    offset = 12 + n + (-(12 + n) % 8)
    parts: dict[int, Any] = {}
    for index, what, shape in sorted(refs):
        size = 8 * (int(np.prod(shape)) if shape else 1) if what == "array" else int(shape)
        if offset + size > len(blob):
            raise NodeError("the snapshot's state is truncated")
        raw = blob[offset:offset + size]
        parts[index] = (np.frombuffer(raw, "<f8").reshape(shape).copy() if what == "array"
                        else bytes(raw))
        offset += size + (-size % 8)
    if offset != len(blob):
        raise NodeError(f"the snapshot's state has {len(blob) - offset} bytes left over")

    def dec(node: Any) -> Any:
        if "array" in node:
            return parts[node["array"]]
        if "bytes" in node:
            return parts[node["bytes"]]
        if "dict" in node:
            return {k: dec(x) for k, x in node["dict"].items()}
        if "list" in node:
            return [dec(x) for x in node["list"]]
        if "int" in node:
            return node["int"]
        if "float" in node:
            return float.fromhex(node["float"])
        return node["value"]

    return dec(tree)


# ------------------------------------------------------------------ the node's logic
@dataclass
class _Waiting:
    """A step or snapshot that cannot go on before some input has arrived."""
    what: str                        # "step" or "snapshot"
    message: Message
    deadline: float
    reply: Callable[[bytes], None] | None = None


ModelFactory = Callable[[Mapping, "str | None"], Any]


def _default_factory(data: Mapping, design: str | None) -> Any:
    return scenario_model.model_from_scenario(data, design)


class DemNode:
    """The node's work, given payloads one at a time by its transport.

    ``publish(kind, payload)`` sends a publication of this node (its per-window kinds, ack,
    status). :meth:`on_sample` takes a publication that arrived (a step, the hydraulics' flow
    state, the relaxed flow state), :meth:`on_query` a control query with the function that
    answers it, :meth:`tick` lets deadlines pass; :meth:`next_deadline` says when the next falls.
    ``model_factory(scenario_dict, design)`` builds the model on configure.
    """

    def __init__(self, run_id: str, publish: Callable[[str, bytes], None], *,
                 clock: Callable[[], float] = time.monotonic,
                 log: Callable[[str], None] | None = None, partner_seen: bool = True,
                 model_factory: ModelFactory = _default_factory):
        self.keys = Keys(run_id)
        self.run_id = run_id
        self.publish = publish
        self.clock = clock
        self.log = log or (lambda text: None)
        # Whether this node's session has seen the hydraulics' liveliness token (declared after
        # its subscribers): until then window 0's outputs could be lost, so window 0 waits.
        self.partner_seen = partner_seen
        self.model_factory = model_factory
        self.finished = False
        self.model: Any = None
        self.input_timeout_s = DEFAULT_INPUT_TIMEOUT_S
        self.failed: str | None = None
        self._last_status: tuple[int, int, int] | None = None
        self._waiting: _Waiting | None = None
        self._held_queries: deque[tuple[str, bytes, Callable[[bytes], None]]] = deque()
        self._step_key = self.keys.publication("step", "orchestrator")
        self._flow_key = self.keys.publication("flow_state", PARTNER)
        self._relaxed_key = (self.keys.publication(RELAXED_KIND, "orchestrator")
                             if HAS_RELAXED else None)
        self._reset(epoch=0)

    def _reset(self, epoch: int) -> None:
        self.epoch = epoch
        self.last_window: int | None = None
        self.t_s = 0.0
        self.history: list[FlowSample] = []      # flow samples used, newest last (at most 2)
        self.flow_used: dict[str, np.ndarray] | None = None   # the flow at the end of the last window
        self._received: dict[tuple[int, int], FlowSample] = {}
        self._relaxed: dict[tuple[int, int, int], dict[str, np.ndarray]] = {}
        self._relaxed_tracker = SequenceTracker(f"orchestrator/{RELAXED_KIND}")
        self._step_tracker = SequenceTracker("orchestrator/step")
        self._flow_tracker = SequenceTracker(f"{PARTNER}/flow_state")
        self._waiting = None

    def partner_token_seen(self) -> None:
        self.partner_seen = True
        self._resume()

    # ---------------------------------------------------------------- errors
    def _abandon(self, why: str) -> None:
        w, self._waiting = self._waiting, None
        if w is None:
            return
        self.log(f"the {w.what} of window {w.message.window} is {why}")
        if w.reply is not None:
            w.reply(self._status_reply(w.message, "ERROR",
                                       f"snapshot of window {w.message.window} {why}"))

    def _fail(self, text: str, tag: tuple[int, int, int] | None = None) -> None:
        """One ERROR status (the first reason counts); no advancing until configure or restore."""
        self.log(f"error: {text}")
        if self.failed is not None:
            return
        self.failed = text
        self._abandon(f"abandoned: {text}")
        if tag is None:
            tag = (self.epoch, 0 if self.last_window is None else self.last_window + 1, 0)
        if self._last_status is not None and tag <= self._last_status:
            return
        self._last_status = tag
        self.publish("status", encode(Message(
            "status", self.run_id, epoch=tag[0], window=tag[1], iteration=tag[2],
            model_time_s=self.t_s, values=self._status_values("ERROR", text))))

    def _status_values(self, status: str, text: str) -> dict:
        return {"node": SCHEMA.code("node", NODE), "status": SCHEMA.code("status", status),
                "message_text": text[:2000]}

    def _n(self) -> int:
        return 0 if self.model is None else int(self.model.n_sections)

    # ---------------------------------------------------------------- publications
    def on_sample(self, key: str, payload: bytes) -> None:
        if key == self._step_key:
            self._on_step(payload)
        elif key == self._flow_key:
            self._on_flow(payload)
        elif key == self._relaxed_key:
            self._on_relaxed(payload)
        self._resume()

    def _decode(self, payload: bytes, what: str) -> Message:
        try:
            return decode(payload, run_id=self.run_id, expected_rows={"section": self._n()})
        except ProtocolError as exc:
            raise NodeError(f"invalid {what}: {exc}") from None

    def _on_flow(self, payload: bytes) -> None:
        if self.model is None:
            return        # not configured: no section count to check against
        try:
            got = self._decode(payload, f"flow_state from {PARTNER}")
            if got.kind != "flow_state":
                raise NodeError(f"a {got.kind} message on the hydraulics' flow_state key")
            if got.epoch < self.epoch:
                return    # from before a restore
            try:
                self._flow_tracker.accept(got)
            except ProtocolError as exc:
                raise NodeError(f"invalid flow_state from {PARTNER}: {exc}") from None
        except NodeError as exc:
            self._fail(str(exc))
            return
        self._received[(got.epoch, got.window)] = FlowSample(
            got.epoch, got.window, got.model_time_s, {k: np.array(got[k]) for k in FLOW_FIELDS})

    def _on_relaxed(self, payload: bytes) -> None:
        if self.model is None:
            return
        try:
            got = self._decode(payload, f"{RELAXED_KIND} from the orchestrator")
            if got.kind != RELAXED_KIND:
                raise NodeError(f"a {got.kind} message on the orchestrator's {RELAXED_KIND} key")
            if got.epoch < self.epoch:
                return
            try:
                self._relaxed_tracker.accept(got)
            except ProtocolError as exc:
                raise NodeError(f"invalid {RELAXED_KIND}: {exc}") from None
        except NodeError as exc:
            self._fail(str(exc))
            return
        self._relaxed[got.tag] = {k: np.array(got[k]) for k in FLOW_FIELDS}

    def _on_step(self, payload: bytes) -> None:
        try:
            step = self._decode(payload, "step from the orchestrator")
            if step.kind != "step":
                raise NodeError(f"a {step.kind} message on the step key")
        except NodeError as exc:
            self._fail(str(exc))
            return
        if step.epoch < self.epoch:
            return
        tag = step.tag
        try:
            self._step_tracker.accept(step)
        except ProtocolError as exc:
            self._fail(f"step repeated or out of order: {exc}", tag)
            return
        if self.failed is not None:
            return
        try:
            self._check_step(step)
        except NodeError as exc:
            self._fail(str(exc), tag)
            return
        if self._waiting is not None:
            self._fail(f"step for window {step.window} while the {self._waiting.what} for "
                       f"window {self._waiting.message.window} still waits for "
                       f"{self._missing(self._waiting)}", tag)
            return
        w = _Waiting("step", step, self.clock() + self.input_timeout_s)
        if self._missing(w):
            self._waiting = w
        else:
            self._advance(step)

    def _reads_relaxed(self, step: Message) -> bool:
        return HAS_RELAXED and step[RELAXED_FLAG] == 1

    def _missing(self, w: _Waiting) -> str:
        """What ``w`` still waits for, in words ("" when nothing). The DEM's window k heads for
        the hydraulics' flow extrapolated from its window k-1 under both schemes (the flow
        model is busy with window k, or waits for the DEM's); a snapshot of window w needs the
        flow of window w, which the next window extrapolates from."""
        msg = w.message
        need, epoch = self.last_window, (self.epoch if w.what == "snapshot" else msg.epoch)
        missing = []
        if need is not None and not self._have(need, epoch):
            missing.append(f"flow_state from {PARTNER} for window {need} (epoch {epoch})")
        if w.what == "step" and not self.partner_seen:
            missing.append("the hydraulics' liveliness token (so that its subscription to the "
                           "ice statistics is known)")
        if w.what == "step" and self._reads_relaxed(msg) and msg.tag not in self._relaxed:
            missing.append(f"{RELAXED_KIND} from the orchestrator for (epoch, window, "
                           f"iteration) = {msg.tag}")
        return " and ".join(missing)

    def _check_step(self, step: Message) -> None:
        if self.model is None:
            raise NodeError(f"step for window {step.window} before configure")
        expected = 0 if self.last_window is None else self.last_window + 1
        if step.window != expected:
            raise NodeError(f"step for window {step.window}, but the model has finished "
                            + ("no window yet, so the next is window 0" if self.last_window is None
                               else f"window {self.last_window}, so the next is {expected}"))
        if abs(step.model_time_s - self.t_s) > TIME_TOL_S:
            raise NodeError(f"step for window {step.window} starts at model time "
                            f"{step.model_time_s!r} s, but the model is at {self.t_s!r} s")
        dt = float(step["dt_s"])
        if not dt > 0:
            raise NodeError(f"step for window {step.window} has dt_s = {dt!r}, expected > 0")
        f = float(step["porosity_report_fraction"])
        if not 0.0 <= f <= 1.0:
            raise NodeError(f"step for window {step.window} has porosity_report_fraction = "
                            f"{f!r}, expected a number in [0, 1]")

    def _have(self, window: int, epoch: int) -> bool:
        if self.history and self.history[-1].window == window:
            return True
        sample = self._received.pop((epoch, window), None)
        if sample is None:
            return False
        self.history = (self.history + [sample])[-2:]
        self._received = {k: v for k, v in self._received.items() if k[1] > window}
        return True

    def flow_for(self, step: Message) -> tuple[dict | None, dict | None]:
        """The flow at the window's start and the flow to head for at its end (None before
        any flow state has come)."""
        t_end = step.model_time_s + float(step["dt_s"])
        if self._reads_relaxed(step):
            target = {k: np.array(v, dtype=float) for k, v in self._relaxed.pop(step.tag).items()}
        elif self.history:
            target = extrapolate_flow(self.history[-2] if len(self.history) > 1 else None,
                                      self.history[-1], t_end)
        else:
            target = None
        start = self.flow_used
        if start is None and self.history:
            # The first window with a flow: it starts from the newest sample, which under both
            # schemes describes the window's start.
            start = {k: np.array(self.history[-1].fields[k], dtype=float) for k in FLOW_FIELDS}
        if start is None:
            start = target
        return start, target

    def _advance(self, step: Message) -> None:
        dt = float(step["dt_s"])
        t_end = step.model_time_s + dt
        model = self.model
        phase = step.enum_member("phase")
        t0 = time.perf_counter()
        try:
            start, target = self.flow_for(step)
            if phase == "ICE_PLACED" and not model.laid_out:
                if start is None:
                    raise NodeError("ICE_PLACED needs the stage to place the floes, and no "
                                    f"flow_state has come from {PARTNER}")
                info = model.place_floes(np.asarray(start["stage_m"], dtype=float))
                self.log(f"window {step.window}: floes placed: {info}")
            if model.has_floes and target is None:
                raise NodeError(f"the model has floes and no flow_state has come from {PARTNER}")
            substeps = model.advance(start, target, dt, bool(step["hold_horizontal"]))
            stats = model.ice_statistics(target, float(step["porosity_report_fraction"]),
                                         bool(step["ice_velocity_is_water_velocity"]))
            loads = model.pier_loads()
            series = model.pier_series()
            floes = model.floe_states(t_end, dt)
            metrics = model.metrics()
            compute = time.perf_counter() - t0
            msgs = [Message.tagged(step, "ice_statistics", model_time_s=t_end,
                                   values={k: stats[k] for k in ICE_FIELDS}),
                    Message.tagged(step, "pier_loads", model_time_s=t_end,
                                   values={k: loads[k] for k in PIER_FIELDS}),
                    Message.tagged(step, "pier_series", model_time_s=t_end,
                                   values={k: series[k] for k in SERIES_FIELDS}),
                    Message.tagged(step, "floe_states", model_time_s=t_end,
                                   values={k: floes[k] for k in FLOE_FIELDS}),
                    Message.tagged(step, "dem_metrics", model_time_s=t_end,
                                   values={k: metrics[k] for k in METRIC_FIELDS}),
                    Message.tagged(step, "ack", model_time_s=t_end, values={
                        "node": SCHEMA.code("node", NODE), "compute_wall_s": compute,
                        "substeps": float(substeps)})]
            payloads = [(m.kind, encode(m)) for m in msgs]
        except (NodeError, ProtocolError) + MODEL_ERRORS as exc:
            self._fail(f"window {step.window}: {type(exc).__name__}: {exc}", step.tag)
            return
        for kind, payload in payloads:     # the ack last: it says the outputs are out
            self.publish(kind, payload)
        self.last_window, self.t_s, self.epoch = step.window, t_end, step.epoch
        self.flow_used = target

    # ---------------------------------------------------------------- waiting for the flow
    def next_deadline(self) -> float | None:
        return None if self._waiting is None else self._waiting.deadline

    def tick(self) -> None:
        self._resume()
        w = self._waiting
        if w is not None and self.clock() >= w.deadline:
            self._waiting = None
            text = (f"no {self._missing(w)} within {self.input_timeout_s:g} s, needed for the "
                    f"{w.what} of window {w.message.window}")
            if w.what == "snapshot" and w.reply is not None:
                self.log(f"error: {text}")
                w.reply(self._status_reply(w.message, "ERROR", text))
            else:
                self._fail(text, w.message.tag)
        self._answer_held()

    def _resume(self) -> None:
        w = self._waiting
        if w is None or self._missing(w):
            return
        self._waiting = None
        if w.what == "step":
            self._advance(w.message)
        else:
            w.reply(self._snapshot_reply(w.message))
        self._answer_held()

    def _answer_held(self) -> None:
        while self._waiting is None and self._held_queries:
            self.on_query(*self._held_queries.popleft())

    # ---------------------------------------------------------------- control queries
    def _status_reply(self, q: Message | None, status: str, text: str = "") -> bytes:
        epoch, window = (q.epoch, q.window) if q is not None else (self.epoch, 0)
        return encode(Message("status", self.run_id, epoch=epoch, window=window,
                              model_time_s=self.t_s if q is None else q.model_time_s,
                              values=self._status_values(status, text)))

    def on_query(self, key: str, payload: bytes, reply: Callable[[bytes], None]) -> None:
        try:
            q = decode(payload, run_id=self.run_id)
        except ProtocolError as exc:
            self.log(f"error: invalid query on {key}: {exc}")
            reply(self._status_reply(None, "ERROR", f"invalid query on {key}: {exc}"))
            return
        if self._waiting is not None:
            if q.kind == "snapshot_request":
                self._held_queries.append((key, payload, reply))
                return
            self._abandon(f"abandoned for a {q.kind} query")
        verb = q.kind.removesuffix("_request")
        if q.kind not in CONTROL_KINDS or key != self.keys.query(q.kind, NODE):
            reply(self._status_reply(q, "ERROR", f"a {q.kind} message on {key}"))
            return
        try:
            if q.kind == "configure":
                reply(self._configure(q))
            elif q.kind == "snapshot_request":
                self._snapshot(q, reply)
            elif q.kind == "restore":
                reply(self._restore(q))
            else:
                reply(self._status_reply(q, "FINISHED"))
                self.finished = True
                self.log("shut down")
        except NodeError as exc:
            self.log(f"error: {verb} refused: {exc}")
            reply(self._status_reply(q, "ERROR", str(exc)))

    def _configure(self, q: Message) -> bytes:
        self.model = None
        self.failed = None
        self._reset(epoch=q.epoch)
        self.t_s = q.model_time_s
        design = q["design_name"] or None
        try:
            data = scenario_model.parse_scenario(q["scenario_toml"])
            timeout = data.get("coupling", {}).get("ack_timeout_s", DEFAULT_INPUT_TIMEOUT_S)
            model = self.model_factory(data, design)
        except MODEL_ERRORS as exc:
            raise NodeError(f"configure failed: {type(exc).__name__}: {exc}") from None
        self.model = model
        self.input_timeout_s = float(timeout)
        plates = int(getattr(model, "n_plates", 0))
        text = (f"{model.n_sections} sections, {model.n_piers} piers"
                f"{f', {plates} plates' if plates else ''}"
                f"{' (design ' + design + ')' if design else ''}; no floes until ICE_PLACED")
        self.log(f"configured: {text}")
        return self._status_reply(q, "READY", text)

    def _snapshot(self, q: Message, reply: Callable[[bytes], None]) -> None:
        if self.model is None:
            raise NodeError("snapshot before configure")
        if self.last_window is not None and q.window != self.last_window:
            raise NodeError(f"snapshot of window {q.window} asked, but the model has finished "
                            f"window {self.last_window}")
        if abs(q.model_time_s - self.t_s) > TIME_TOL_S:
            raise NodeError(f"snapshot at model time {q.model_time_s!r} s asked, but the model "
                            f"is at {self.t_s!r} s")
        w = _Waiting("snapshot", q, self.clock() + self.input_timeout_s, reply)
        if self._missing(w):
            self._waiting = w
        else:
            reply(self._snapshot_reply(q))

    def _snapshot_reply(self, q: Message) -> bytes:
        try:
            model_state = self.model.snapshot()
        except MODEL_ERRORS as exc:
            return self._status_reply(q, "ERROR", f"snapshot failed: {type(exc).__name__}: "
                                      f"{exc}")
        state = {"model": model_state, "last_window": self.last_window, "t_s": self.t_s,
                 "flow_used": self.flow_used,
                 "history": [{"epoch": s.epoch, "window": s.window, "t_s": s.t_s,
                              "fields": {k: np.asarray(v) for k, v in s.fields.items()}}
                             for s in self.history]}
        return encode(Message("snapshot", self.run_id, epoch=q.epoch, window=q.window,
                              model_time_s=self.t_s,
                              values={"state_format": STATE_FORMAT, "state": pack_state(state)}))

    def _restore(self, q: Message) -> bytes:
        if self.model is None:
            raise NodeError("restore before configure (configure builds the model whose state "
                            "is restored)")
        if q["state_format"] != STATE_FORMAT:
            raise NodeError(f"state format {q['state_format']!r}, this node reads "
                            f"{STATE_FORMAT!r}")
        try:
            state = unpack_state(bytes(q["state"]))
            model_state = state["model"]
            t_s = float(state["t_s"])
            last = state["last_window"]
            used = state["flow_used"]
            history = [FlowSample(int(s["epoch"]), int(s["window"]), float(s["t_s"]),
                                  dict(s["fields"])) for s in state["history"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise NodeError(f"the snapshot's state is not complete: {exc!r}") from None
        if abs(q.model_time_s - t_s) > TIME_TOL_S:
            raise NodeError(f"restore at model time {q.model_time_s!r} s, but the state is at "
                            f"{t_s!r} s")
        if q.epoch < self.epoch:
            raise NodeError(f"restore into epoch {q.epoch}, older than the current {self.epoch}")
        try:
            self.model.restore(model_state)
        except MODEL_ERRORS as exc:
            raise NodeError(f"restore failed: {type(exc).__name__}: {exc}") from None
        self._reset(epoch=q.epoch)
        self.failed = None
        self.last_window, self.t_s, self.history = last, t_s, history
        self.flow_used = None if used is None else {k: np.asarray(v) for k, v in used.items()}
        self.log(f"restored window {last} at t = {t_s:g} s into epoch {q.epoch}")
        return self._status_reply(q, "OK")


# ------------------------------------------------------------------ the process
_STOP = object()


def serve(settings: Any, run_id: str, *, stream: TextIO | None = None,
          model_factory: ModelFactory = _default_factory) -> int:
    """Run the node on a Zenoh session opened with ``settings``
    (``floejam.protocol.session.SessionSettings``) until a shutdown query, SIGTERM or Ctrl-C.
    Returns the exit status: 0 after shutdown, 128 + the signal number otherwise."""
    import zenoh

    from floejam.protocol.session import declare_coupling_publisher, open_session

    out = stream if stream is not None else sys.stderr

    def log(text: str) -> None:
        print(f"floejam node {NODE} [{run_id}]: {text}", file=out, flush=True)

    keys = Keys(run_id)
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    stopped_by: list[int] = []

    def on_signal(signum, frame):   # only queues, like the Zenoh callbacks
        stopped_by.append(signum)
        inbox.put(_STOP)

    partner_key = keys.liveliness(PARTNER)
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        with open_session(settings) as session:
            pubs = {kind: declare_coupling_publisher(session, keys.publication(kind, NODE))
                    for kind in OUTPUT_KINDS + ("ack", "status")}
            inputs = [("step", "orchestrator"), ("flow_state", PARTNER)]
            if HAS_RELAXED:
                inputs.append((RELAXED_KIND, "orchestrator"))
            subs = [session.declare_subscriber(keys.publication(kind, sender),
                                               (inbox.put, inbox))
                    for kind, sender in inputs]
            queryable = session.declare_queryable(keys.queryables(NODE), (inbox.put, inbox))
            partner = session.liveliness().declare_subscriber(partner_key, (inbox.put, inbox),
                                                              history=True)
            node = DemNode(run_id, lambda kind, payload: pubs[kind].put(payload), log=log,
                           partner_seen=False, model_factory=model_factory)
            # Declared last: a partner that sees the token finds the subscribers in place. It is
            # declared whether or not the hydraulics is there; window 0 waits for its token.
            token = session.liveliness().declare_token(keys.liveliness(NODE))
            log("ready")
            try:
                while not node.finished:
                    deadline = node.next_deadline()
                    wait = 1.0 if deadline is None else max(0.0, deadline - time.monotonic())
                    try:
                        item = inbox.get(timeout=wait)
                    except queue.Empty:
                        item = None
                    if item is _STOP:
                        log(f"stopped by signal {stopped_by[-1]}")
                        break
                    if isinstance(item, zenoh.Query):
                        payload = item.payload.to_bytes() if item.payload is not None else b""

                        def reply(data: bytes, query=item) -> None:
                            query.reply(query.key_expr, data)
                            query.drop()

                        node.on_query(str(item.key_expr), payload, reply)
                    elif item is not None and str(item.key_expr) == partner_key:
                        if item.kind == zenoh.SampleKind.PUT and not node.partner_seen:
                            log("the hydraulics' token is seen")
                            node.partner_token_seen()
                    elif item is not None:
                        node.on_sample(str(item.key_expr), item.payload.to_bytes())
                    node.tick()
            finally:
                token.undeclare()
                partner.undeclare()
                queryable.undeclare()
                for sub in subs:
                    sub.undeclare()
                for pub in pubs.values():
                    pub.undeclare()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0 if node.finished else 128 + stopped_by[-1]


def build_parser() -> argparse.ArgumentParser:
    from floejam.protocol.session import add_zenoh_arguments

    p = argparse.ArgumentParser(
        prog="python -m floejam.dem.node",
        description="The DEM node: hosts the floe model and speaks the floejam protocol over "
                    "Zenoh until the orchestrator shuts it down (same as `floejam node dem`).")
    p.add_argument("--run-id", required=True, metavar="ID",
                   help="the run to join: its key expressions are floejam/ID/...")
    add_zenoh_arguments(p)
    return p


def main(argv: list[str] | None = None) -> int:
    return main_with_factory(argv, _default_factory)


def main_with_factory(argv: list[str] | None, model_factory: ModelFactory) -> int:
    """:func:`main` with another model behind the node (tests run the node on a model double)."""
    from floejam.protocol.session import settings_from_args

    args = build_parser().parse_args(argv)
    try:
        return serve(settings_from_args(args), args.run_id, model_factory=model_factory)
    except ProtocolError as exc:
        print(f"floejam node {NODE}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
