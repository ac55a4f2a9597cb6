"""An in-process stand-in for Zenoh and fake nodes, for tests of code that drives the nodes.

:class:`Bus` is a discrete-event bus on a fake clock that implements the lockstep driver's
``Link``: a publication reaches the fake nodes and the driver when its time comes, a node's
answer comes after its compute time, and waiting for nothing moves the clock to the timeout at
once, so timeouts are tested without sleeping. :class:`FakeNode` answers steps with its
per-window outputs and an ack, answers control queries, and can be told to misbehave in a given
window (``faults``). Nothing here simulates physics: where a test needs a coupled response, the
node's ``response`` gives its outputs as a function of the partner values it used (the
orchestrator's relaxed ones when the step's flag says so, else the partner's last output).

The same fake DEM also runs as a real process over Zenoh (``python -m
floejam.orchestrator.testing dem --run-id ID --connect ENDPOINT``, :func:`serve_fake_dem`), a
test double for the tests of ``floejam run``, which use it through $FLOEJAM_TEST_DEM_NODE_CMD
until a DEM node is installed. Everything here is for tests; none of it is a model.
"""
from __future__ import annotations

import heapq
import struct
import zlib
from collections import deque
from collections.abc import Mapping

import numpy as np

from floejam.protocol import SCHEMA, Keys, Message, ProtocolError, decode, encode

SECTIONS = 4



def pier_series_at_end(t_end_s: float, loads: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A test DEM's full-rate pier series: one sample per pier at the window's end, the mean
    force of its pier loads and a moment of that force at 2 m above the base."""
    fx = np.asarray(loads["mean_force_x_N"], dtype=float)
    fy = np.asarray(loads["mean_force_y_N"], dtype=float)
    n = fx.size
    zero = np.zeros(n)
    return {"t_s": np.full(n, float(t_end_s)), "pier": np.arange(n, dtype=float),
            "force_x_N": fx, "force_y_N": fy,
            "force_z_N": np.asarray(loads["mean_force_z_N"], dtype=float),
            "moment_x_Nm": -2.0 * fy, "moment_y_Nm": 2.0 * fx, "moment_z_Nm": zero}

def no_floe_states() -> dict[str, np.ndarray]:
    """A test DEM's floe_states: it has no floes, so every window's frame is empty."""
    return {f.name: np.zeros(0) for f in SCHEMA.kind("floe_states").fields}


class Bus:
    """The driver's Link on a fake clock (``clock()``); nodes register themselves in ``nodes``."""

    def __init__(self):
        self.now = 0.0
        self._heap = []
        self._seq = 0
        self.inbox = deque()
        self.nodes = {}
        self.dead_at = {}
        self.published = []          # (time, key) of every publication, for the tests

    def clock(self):
        return self.now

    def schedule(self, delay, key, payload):
        self._seq += 1
        heapq.heappush(self._heap, (self.now + delay, self._seq, key, payload))

    # -- the Link the driver uses
    def publish(self, key, payload):
        self.schedule(0.0, key, payload)

    def receive(self, timeout_s):
        limit = self.now + timeout_s
        deaths = [t for t in self.dead_at.values() if t > self.now]
        if deaths:
            limit = min(limit, min(deaths))   # a liveliness change wakes the receiver
        while not self.inbox and self._heap and self._heap[0][0] <= limit:
            t, _, key, payload = heapq.heappop(self._heap)
            self.now = max(self.now, t)
            self.published.append((self.now, key))
            sender = key.split("/")[2]
            for name, node in list(self.nodes.items()):
                if name != sender and name not in self.dead():
                    node.deliver(key, payload)
            if sender != "orchestrator":
                self.inbox.append((key, payload))
        if self.inbox:
            return self.inbox.popleft()
        self.now = max(self.now, limit)
        return None

    def request(self, key, payload, timeout_s):
        node = self.nodes[key.split("/")[2]]
        reply = node.answer(key, payload)
        if reply is None:
            self.now += timeout_s
            raise TimeoutError(f"no reply on {key}")
        return reply

    def dead(self):
        return {n for n, t in self.dead_at.items() if t <= self.now}


def _nan_patch(payload: bytes, marker: float) -> bytes:
    """Replace one float64 by NaN and re-seal the CRC: a faulty sender, not a damaged link."""
    raw = struct.pack("<d", marker)
    at = payload.index(raw)
    body = payload[:at] + struct.pack("<d", float("nan")) + payload[at + 8:-4]
    return body + struct.pack("<I", zlib.crc32(body))


class FakeNode:
    """A node that answers steps with outputs and an ack after ``compute_s`` of fake time."""

    def __init__(self, name, bus, compute_s=1.0, faults=None, stage_rates=None, run_id="test-run",
                 sections=SECTIONS, ice=None, design_piers=None, metrics=None, response=None):
        self.name, self.bus, self.compute_s = name, bus, compute_s
        self.faults = faults or {}
        self.run_id = run_id
        self.sections = sections
        self.keys = Keys(run_id)
        # step message -> ice_statistics fields that replace the defaults (0.5 everywhere)
        self.ice = ice or (lambda step: {})
        self.design_piers = dict(design_piers or {})   # design name -> piers it adds
        # (step, node) -> dem_metrics fields that replace the defaults (the DEM)
        self.metrics = metrics or (lambda step, node: {})
        # (step, partner values or None) -> output fields that replace the others: a coupled
        # response. The partner values are a dict of field -> array of the partner's kind.
        self.response = response
        self.partner_kind = "flow_state" if name == "dem" else "ice_statistics"
        self.partner_last = None      # the partner's newest output values (explicit coupling)
        self.relaxed = {}             # tag -> the orchestrator's relaxed partner values
        self.used_inputs = []         # (tag, partner values or None) of every window advanced
        self.advanced = 0             # windows advanced in the current history (restored)
        self.restores = 0
        self.epoch = 0
        self.pier_count = 0
        self.steps = []               # (epoch, window, iteration, scheme, fields, start time)
        self.started = {}             # window -> fake time the model began advancing
        self.dem_stats = set()        # tags of DEM ice statistics seen (the hydraulics)
        self.waiting = None           # a Gauss-Seidel step waiting for the DEM
        self.stage_rates = stage_rates or (lambda window: 1e-3)
        self.state_counter = 0
        self.configured = None
        bus.nodes[name] = self

    # -- publications
    def deliver(self, key, payload):
        info = self.keys.parse(key)
        if info.node == "orchestrator" and info.channel == f"relaxed_{self.partner_kind}":
            msg = decode(payload, run_id=self.run_id)
            self.relaxed[msg.tag] = {f.name: np.array(msg[f.name]) for f in msg.spec.fields}
            return
        if info.node != "orchestrator" and info.channel == self.partner_kind:
            try:
                msg = decode(payload, run_id=self.run_id)
            except ProtocolError:
                msg = None
            if msg is not None and msg.epoch >= self.epoch:
                self.partner_last = {f.name: np.array(msg[f.name]) for f in msg.spec.fields}
        if info.node == "orchestrator" and info.channel == "step":
            msg = decode(payload, run_id=self.run_id)
            scheme = msg.enum_member("coupling_scheme")
            self.steps.append((msg.epoch, msg.window, msg.iteration, scheme,
                               {f.name: msg[f.name] for f in msg.spec.fields}, self.bus.now))
            if self.name == "hydraulics" and scheme == "GAUSS_SEIDEL" and \
                    msg.tag not in self.dem_stats:
                self.waiting = msg
                return
            self._advance(msg)
        elif info.node == "dem" and info.channel == "ice_statistics" and self.name == "hydraulics":
            try:
                msg = decode(payload, run_id=self.run_id)
            except ProtocolError:
                return        # the driver reports the faulty DEM; this fake just waits
            self.dem_stats.add(msg.tag)
            if self.waiting is not None and self.waiting.tag == msg.tag:
                step, self.waiting = self.waiting, None
                self._advance(step)

    def _publish(self, kind, step, values, delay, model_time=None, **header):
        head = dict(epoch=step.epoch, window=step.window, iteration=step.iteration,
                    model_time_s=step.model_time_s + float(step["dt_s"])
                    if model_time is None else model_time)
        head.update(header)
        payload = encode(Message(kind, self.run_id, values=values, **head))
        if self.faults.get(step.window) == f"nan_{kind}":
            payload = _nan_patch(payload, 1234.5)
        if self.faults.get(step.window) == f"bitflip_{kind}":
            payload = payload[:50] + bytes([payload[50] ^ 1]) + payload[51:]
        self.bus.schedule(delay, self.keys.publication(kind, self.name), payload)

    def _inputs(self, step):
        """The partner values the node heads for: the orchestrator's relaxed ones when the
        step's flag says so, else the partner's newest output (None before the first)."""
        flag = ("dem_reads_relaxed_flow_state" if self.name == "dem"
                else "hydraulics_reads_relaxed_ice_statistics")
        if step[flag] == 1.0:
            if step.tag not in self.relaxed:
                raise ValueError(f"{self.name}: step {step.tag} asks for relaxed values that "
                                 "did not come before it")
            return self.relaxed[step.tag]
        return self.partner_last

    def _metrics(self, step):
        placed = 300.0 if step.enum_member("phase") != "HYDRO_STEADY" else 0.0
        values = {f.name: 0.0 for f in SCHEMA.kind("dem_metrics").fields}
        values.update(floes_in_reach=placed, floes_placed=placed, bridge_line_station_m=450.0,
                      engine_steps=10.0 * self.advanced, time_step_s=0.1 * float(step["dt_s"]),
                      stable_time_step_s=0.125 * float(step["dt_s"]))
        values.update({k: float(v) for k, v in self.metrics(step, self).items()})
        return values

    def _outputs(self, step, inputs):
        w = step.window
        coupled = self.response(step, inputs) if self.response is not None else {}
        if self.name == "dem":
            stats = {f.name: np.full(self.sections, 0.5)
                     for f in SCHEMA.kind("ice_statistics").fields}
            if self.sections == SECTIONS:
                stats["porosity"] = np.array([1.0, 0.45, 1234.5, 1.0])   # the NaN fault's marker
            stats.update({k: np.asarray(v, dtype=float) for k, v in self.ice(step).items()})
            stats.update({k: np.asarray(v, dtype=float) for k, v in coupled.items()})
            loads = {f.name: np.full(self.pier_count, 10.0 * w)
                     for f in SCHEMA.kind("pier_loads").fields}
            t_end = step.model_time_s + float(step["dt_s"])
            return {"ice_statistics": stats, "pier_loads": loads,
                    "pier_series": pier_series_at_end(t_end, loads),
                    "floe_states": no_floe_states(), "dem_metrics": self._metrics(step)}
        rate = self.stage_rates(w)
        flow = {"stage_m": np.full(self.sections, 22.5),
                "under_ice_velocity_ms": np.full(self.sections, 1.0),
                "stage_rate_ms": np.resize(np.array([rate, -2 * rate, 0.0, rate]), self.sections),
                "surface_slope": np.full(self.sections, 3e-4),
                "discharge_m3s": np.full(self.sections, 100.0)}
        flow.update({k: np.asarray(v, dtype=float) for k, v in coupled.items()})
        return {"flow_state": flow}

    def _advance(self, step):
        w, fault = step.window, self.faults.get(step.window)
        self.started[w] = self.bus.now
        if fault == "die":
            self.bus.dead_at[self.name] = self.bus.now + 0.5 * self.compute_s
            return
        delay = self.compute_s * (100 if fault == "late" else 1)
        inputs = self._inputs(step)
        self.used_inputs.append((step.tag, inputs))
        self.advanced += 1
        for kind, values in self._outputs(step, inputs).items():
            if fault == f"skip_{kind}":
                continue
            extra = {"window": w + 1} if fault == "wrong_window" else {}
            mt = step.model_time_s if fault == "wrong_time" else None
            self._publish(kind, step, values, delay, model_time=mt, **extra)
        if fault == "error_status":
            self._publish("status", step, {"node": SCHEMA.code("node", self.name),
                                           "status": SCHEMA.code("status", "ERROR"),
                                           "message_text": "Newton did not converge in 25 "
                                                           "iterations at section 17"}, delay)
            return
        if fault == "old_epoch_echo":
            self._publish("ack", step, self._ack_values(), 0.1 * delay, epoch=step.epoch - 1)
        if fault != "no_ack":
            self._publish("ack", step, self._ack_values(), delay)
        if fault == "duplicate_ack":
            self._publish("ack", step, self._ack_values(), delay)

    def _ack_values(self):
        return {"node": SCHEMA.code("node", self.name), "compute_wall_s": self.compute_s,
                "substeps": 10.0}

    # -- queries
    def _status(self, q, status, text=""):
        return encode(Message("status", self.run_id, epoch=q.epoch, window=q.window,
                              model_time_s=q.model_time_s,
                              values={"node": SCHEMA.code("node", self.name),
                                      "status": SCHEMA.code("status", status),
                                      "message_text": text}))

    def answer(self, key, payload):
        q = decode(payload, run_id=self.run_id)
        if self.faults.get("silent") == q.kind:
            return None
        if q.kind == "configure":
            if self.faults.get("refuse_configure"):
                return self._status(q, "ERROR", "unknown design 'x'")
            self.configured = (q["scenario_toml"], q["design_name"])
            self.pier_count = self.design_piers.get(q["design_name"], 0)
            return self._status(q, "READY")
        if q.kind == "snapshot_request":
            return encode(Message("snapshot", self.run_id, epoch=q.epoch, window=q.window,
                                  model_time_s=q.model_time_s,
                                  values={"state_format": f"fake-{self.name} 1",
                                          "state": struct.pack("<qq", len(self.steps),
                                                               self.advanced)}))
        if q.kind == "restore":
            self.epoch = q.epoch
            self.state_counter, self.advanced = struct.unpack("<qq", bytes(q["state"]))
            self.restores += 1
            return self._status(q, "OK")
        if q.kind == "shutdown":
            return self._status(q, "FINISHED")
        raise ValueError(f"a fake node does not answer {q.kind}")




# ------------------------------------------------------------------------------ a process double
# ``python -m floejam.orchestrator.testing dem --run-id ID --connect ENDPOINT`` runs a fake DEM as
# a real process over Zenoh: a TEST DOUBLE, not a model. It keeps the node contract of
# docs/nodes.md (keys, token after the subscribers and after the hydraulics' token, one queue
# fed by the callbacks, every per-window kind then the ack, snapshots that restore bit for bit)
# and answers with synthetic ice: a patch of floes over the scenario's ice rectangle that is
# held until RELEASED and then drifts downstream at a fixed speed. It computes nothing physical.
# ``floejam run`` uses it only when $FLOEJAM_TEST_DEM_NODE_CMD names it (the tests do that).

READS = tuple(f"flow_state.{f.name}" for f in SCHEMA.kind("flow_state").fields)


class SyntheticIce:
    """The fake DEM's ice, a deterministic function of the step and of its own state (when the
    floes were placed and released), which the snapshot carries.

    Inside the rectangle's bins: covered width 20 m, concentration 0.62, envelope area 8 m2 per
    metre, porosity 0.45 (solid = (1 - p) A_env); the reported porosity is 1 - f (1 - p) with the
    step's fraction f. After the release the patch moves downstream at ``drift_m_s``. The largest
    vertical floe speed decays as 0.05 exp(-t / 2 s) from the placement, so the spin-up's bounds
    are met after a few seconds. Each pier carries 5 kN (plus 10% per pier index) while the
    patch covers its station."""

    WIDTH_M, CONC, ENV_M2, POROSITY, FLOE_M, DRAG_NPM = 20.0, 0.62, 8.0, 0.45, 3.0, 20.0

    def __init__(self, drift_m_s: float = 1.0):
        self.drift_m_s = drift_m_s
        self.stations = None
        self.rear_m = self.front_m = 0.0
        self.end_m = 0.0
        self.floes = 0
        self.floe_volume_m3 = 0.0
        self.piers: list[float] = []
        self.bridge_m = 0.0
        self.placed_t_s: float | None = None
        self.released_t_s: float | None = None

    def configure(self, scenario_toml: str, design: str) -> int:
        from . import scenario as _scenario
        from .runner import reach_from_scenario

        scen = _scenario.loads(scenario_toml, "<configure>")
        reach = reach_from_scenario(scen)
        self.stations = np.array(reach.stations_m)
        self.end_m = float(self.stations[-1])
        rect = scen["ice.rectangle"]
        self.rear_m = rect["center_station_m"] - rect["length_m"] / 2
        self.front_m = rect["center_station_m"] + rect["length_m"] / 2
        pop = scen["ice.populations"][0]
        area = np.pi * (pop["diameter_m"] / 2) ** 2
        self.floes = int(rect["length_m"] * rect["width_m"] * scen["ice.concentration"] / area)
        self.floe_volume_m3 = area * pop["thickness_m"]
        self.piers = ([p["x_m"] for p in scen["designs"][design]["piers"]] if design else [])
        self.bridge_m = (reach.structure_station_m if reach.structure_station_m is not None
                         else self.end_m / 2)
        self.placed_t_s = self.released_t_s = None
        return len(self.piers)

    def observe_step(self, phase: str, t_s: float) -> None:
        if phase != "HYDRO_STEADY" and self.placed_t_s is None:
            self.placed_t_s = t_s
        if phase in ("RELEASED", "RUN") and self.released_t_s is None:
            self.released_t_s = t_s

    def shift_m(self, t_end_s: float) -> float:
        return 0.0 if self.released_t_s is None else self.drift_m_s * (t_end_s - self.released_t_s)

    def statistics(self, step, partner) -> dict[str, np.ndarray]:
        n = len(self.stations)
        t_end = step.model_time_s + float(step["dt_s"])
        if self.placed_t_s is None:
            has = np.zeros(n, dtype=bool)
        else:
            d = self.shift_m(t_end)
            has = (self.stations >= self.rear_m + d) & (self.stations <= self.front_m + d)
        p = np.where(has, self.POROSITY, 1.0)
        env = np.where(has, self.ENV_M2, 0.0)
        f = float(step["porosity_report_fraction"])
        if step["ice_velocity_is_water_velocity"] == 1.0 and partner is not None:
            velocity = np.where(has, partner["under_ice_velocity_ms"], 0.0)
        elif step["hold_horizontal"] == 1.0 or self.released_t_s is None:
            velocity = np.zeros(n)
        else:
            velocity = np.where(has, self.drift_m_s, 0.0)
        return {"covered_width_m": np.where(has, self.WIDTH_M, 0.0),
                "ice_concentration": np.where(has, self.CONC, 0.0),
                "submerged_envelope_area_m2": env,
                "submerged_solid_ice_area_m2": (1.0 - p) * env,
                "porosity": p,
                "solid_ice_volume_per_length_m3pm": (1.0 - p) * env,
                "ice_mass_per_length_kgpm": 917.0 * (1.0 - p) * env,
                "ice_velocity_ms": velocity,
                "mean_floe_size_m": np.where(has, self.FLOE_M, 0.0),
                "water_drag_per_length_Npm": np.where(has, self.DRAG_NPM, 0.0),
                "reported_porosity": np.where(has, 1.0 - f * (1.0 - p), 1.0)}

    def _fraction_past(self, station_m: float, t_end_s: float) -> float:
        d = self.shift_m(t_end_s)
        rear, front = self.rear_m + d, self.front_m + d
        return min(1.0, max(0.0, (front - station_m) / (front - rear)))

    def metrics(self, step, engine_steps: int) -> dict[str, float]:
        t_end = step.model_time_s + float(step["dt_s"])
        values = {f.name: 0.0 for f in SCHEMA.kind("dem_metrics").fields}
        values.update(bridge_line_station_m=self.bridge_m, engine_steps=float(engine_steps),
                      time_step_s=0.01, stable_time_step_s=0.0125,
                      leading_edge_station_m=float(self.stations[0]))
        if self.placed_t_s is None:
            return values
        gone = int(self.floes * self._fraction_past(self.end_m, t_end))
        passed = int(self.floes * self._fraction_past(self.bridge_m, t_end))
        values.update(floes_placed=float(self.floes), floes_in_reach=float(self.floes - gone),
                      floes_passed_downstream=float(gone),
                      bridge_passed_floes=float(passed),
                      bridge_passed_solid_ice_volume_m3=passed * self.floe_volume_m3,
                      leading_edge_station_m=min(self.end_m, self.front_m + self.shift_m(t_end)),
                      max_vertical_floe_speed_ms=0.05 * float(np.exp(-(t_end - self.placed_t_s)
                                                                      / 2.0)))
        return values

    def pier_loads(self, t_end_s: float) -> dict[str, np.ndarray]:
        d = self.shift_m(t_end_s)
        on = np.array([1.0 if self.rear_m + d <= x <= self.front_m + d else 0.0
                       for x in self.piers])
        force = on * 5e3 * (1.0 + 0.1 * np.arange(len(self.piers)))
        zero = np.zeros(len(self.piers))
        return {"mean_force_x_N": force, "mean_force_y_N": zero, "mean_force_z_N": zero,
                "max_force_x_N": 1.5 * force, "max_force_y_N": zero, "max_force_z_N": zero,
                "impulse_Ns": force, "max_overturning_moment_Nm": 2.0 * force}

    def state(self) -> dict:
        return {"placed_t_s": self.placed_t_s, "released_t_s": self.released_t_s}

    def restore(self, state: dict) -> None:
        self.placed_t_s, self.released_t_s = state["placed_t_s"], state["released_t_s"]


class _PublishAtOnce:
    """What a FakeNode needs of the bus, over a Zenoh session: its publications go out at once
    (the fake compute time of the in-process bus is not played out)."""

    def __init__(self, session, keys: Keys, kinds):
        from floejam.protocol.session import declare_coupling_publisher

        self.now = 0.0
        self.nodes: dict = {}
        self.dead_at: dict = {}
        self.publishers = {keys.publication(k, "dem"): declare_coupling_publisher(
            session, keys.publication(k, "dem")) for k in kinds}

    def schedule(self, delay, key, payload):
        self.publishers[key].put(payload)

    def close(self):
        for p in self.publishers.values():
            p.undeclare()


class ProcessDem(FakeNode):
    """The fake DEM of a test-double process: FakeNode's protocol handling with the synthetic
    ice, the partner's newest flow state and the ice's timing in the snapshot, and a measured
    compute time: from taking the step to the ack, including the outputs (``compute_s`` of real
    time per window, spent sleeping, stands in for the engine's work)."""

    STATE_FORMAT = "floejam-test-dem 1"

    def __init__(self, bus, run_id, ice: SyntheticIce, compute_s: float = 0.0, log=None):
        super().__init__("dem", bus, compute_s=compute_s, run_id=run_id, sections=0)
        self.synthetic = ice
        self.ice = lambda step: self.synthetic.statistics(step, self.partner_last)
        self.metrics = lambda step, node: self.synthetic.metrics(step, self.advanced)
        self.compute_used_s = 0.0
        self._t0 = 0.0
        # Flow states by window, and steps held until the flow state of the window before is
        # in. Under Jacobi window k extrapolates from the hydraulics' window k-1; its window k
        # may already be here (it comes straight from the hydraulics, the step from the
        # orchestrator), so "the newest" would depend on a race and a restart would not repeat
        # the run bit for bit. The hydraulics node keys the DEM's samples by window likewise.
        self.flow_by_window: dict[int, dict[str, np.ndarray]] = {}
        self.needs_partner = False
        self.held: list[tuple[str, bytes]] = []
        self.log = log or (lambda text: None)

    def partner_ready(self, window: int) -> bool:
        """Whether the flow state that window ``window`` starts from has arrived."""
        return not self.needs_partner or (window - 1) in self.flow_by_window

    def deliver(self, key, payload):
        info = self.keys.parse(key)
        if info.node == "orchestrator" and info.channel == "step":
            step = decode(payload, run_id=self.run_id)
            if not self.partner_ready(step.window):
                self.held.append((key, payload))
                return
            self.partner_last = self.flow_by_window.get(step.window - 1)
            self.flow_by_window = {w: v for w, v in self.flow_by_window.items()
                                   if w >= step.window - 1}
            self.needs_partner = True
            super().deliver(key, payload)
            return
        if info.node == "hydraulics" and info.channel == "flow_state":
            msg = decode(payload, run_id=self.run_id)
            if msg.epoch >= self.epoch:
                self.flow_by_window[msg.window] = {f.name: np.array(msg[f.name])
                                                   for f in msg.spec.fields}
            held, self.held = self.held, []
            for k, p in held:
                self.deliver(k, p)
            return
        super().deliver(key, payload)

    def _outputs(self, step, inputs):
        out = super()._outputs(step, inputs)
        t_end = step.model_time_s + float(step["dt_s"])
        out["pier_loads"] = self.synthetic.pier_loads(t_end)
        out["pier_series"] = pier_series_at_end(t_end, out["pier_loads"])
        return out

    def _advance(self, step):
        import time as _time

        self._t0 = t0 = _time.perf_counter()
        self.log(f"step {step.tag}: from the flow state of window "
                 f"{step.window - 1 if self.partner_last is not None else None}")
        self.synthetic.observe_step(step.enum_member("phase"), step.model_time_s)
        if self.compute_s > 0:
            _time.sleep(self.compute_s)
        super()._advance(step)

    def _ack_values(self):
        import time as _time

        # Everything from taking the step to the ack: the stand-in work and the outputs.
        self.compute_used_s = _time.perf_counter() - self._t0
        return {"node": SCHEMA.code("node", "dem"), "compute_wall_s": self.compute_used_s,
                "substeps": 1.0}

    def answer(self, key, payload):
        import json as _json

        q = decode(payload, run_id=self.run_id)
        if q.kind == "configure":
            try:
                self.pier_count = self.synthetic.configure(q["scenario_toml"], q["design_name"])
            except Exception as exc:     # reported to the orchestrator, as a node must
                return self._status(q, "ERROR", f"configure failed: {type(exc).__name__}: {exc}")
            self.sections = len(self.synthetic.stations)
            self.partner_last, self.advanced, self.epoch = None, 0, q.epoch
            self.flow_by_window, self.needs_partner, self.held = {}, False, []
            self.configured = (q["scenario_toml"], q["design_name"])
            return self._status(q, "READY")
        if q.kind == "snapshot_request":
            flow = self.flow_by_window.get(q.window)      # what window w+1 starts from
            partner = ({k: [float(x).hex() for x in v] for k, v in flow.items()}
                       if flow is not None else None)
            state = _json.dumps({"ice": self.synthetic.state(), "advanced": self.advanced,
                                 "window": q.window, "partner": partner,
                                 "needs_partner": self.needs_partner}).encode()
            return encode(Message("snapshot", self.run_id, epoch=q.epoch, window=q.window,
                                  model_time_s=q.model_time_s,
                                  values={"state_format": self.STATE_FORMAT, "state": state}))
        if q.kind == "restore":
            if q["state_format"] != self.STATE_FORMAT:
                return self._status(q, "ERROR", f"state format {q['state_format']!r}, this node "
                                                f"reads {self.STATE_FORMAT!r}")
            state = _json.loads(bytes(q["state"]))
            self.synthetic.restore(state["ice"])
            self.advanced = state["advanced"]
            self.flow_by_window = ({} if state["partner"] is None else
                                   {state["window"]: {k: np.array([float.fromhex(x) for x in v])
                                                      for k, v in state["partner"].items()}})
            self.needs_partner = state["needs_partner"]
            self.held = []
            self.epoch = q.epoch
            self.restores += 1
            return self._status(q, "OK")
        return super().answer(key, payload)


def serve_fake_dem(settings, run_id: str, drift_m_s: float = 1.0, compute_s: float = 0.0,
                   configure_s: float = 0.0, ready_timeout_s: float = 120.0) -> int:
    """Run the fake DEM on a Zenoh session until a shutdown query, SIGTERM or Ctrl-C."""
    import queue
    import signal
    import sys
    import time

    import zenoh

    from floejam.protocol.session import LivelinessMonitor, PeerTimeoutError, open_session

    def log(text):
        print(f"floejam test DEM [{run_id}]: {text}", file=sys.stderr, flush=True)

    keys = Keys(run_id)
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    stopped = []

    def on_signal(signum, frame):
        stopped.append(signum)
        inbox.put(None)

    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, on_signal)
    session = open_session(settings)
    try:
        from .lockstep import window_outputs

        bus = _PublishAtOnce(session, keys, window_outputs("dem") + ("ack", "status"))
        fake = ProcessDem(bus, run_id, SyntheticIce(drift_m_s), compute_s, log)
        subs = [session.declare_subscriber(keys.publication("step", "orchestrator"),
                                           (inbox.put, inbox)),
                session.declare_subscriber(keys.publication("flow_state", "hydraulics"),
                                           (inbox.put, inbox))]
        queryable = session.declare_queryable(keys.queryables("dem"), (inbox.put, inbox))
        # The hydraulics' token comes after its subscribers: once it is seen here, the
        # statistics of window 0 reach it (docs/nodes.md, partner reachability).
        partner = LivelinessMonitor(session, keys.liveliness("hydraulics"))
        try:
            partner.wait_for([keys.liveliness("hydraulics")], ready_timeout_s)
        except PeerTimeoutError as exc:
            log(f"no hydraulics node: {exc}")
            return 1
        finally:
            partner.undeclare()
        token = session.liveliness().declare_token(keys.liveliness("dem"))
        log("ready")
        status = 0
        deferred = []      # snapshot requests of window w wait for the flow state of window w

        def answer(query, key, payload) -> str:
            reply = fake.answer(key, payload)
            query.reply(query.key_expr, reply)
            query.drop()
            return decode(payload, run_id=run_id).kind

        try:
            while True:
                item = inbox.get()
                if item is None:
                    log(f"stopped by signal {stopped[-1]}")
                    status = 128 + stopped[-1]
                    break
                key = str(item.key_expr)
                payload = item.payload.to_bytes() if item.payload is not None else b""
                if isinstance(item, zenoh.Query):
                    q = decode(payload, run_id=run_id)
                    if q.kind == "configure" and configure_s > 0:
                        # stands in for laying out a large model (the reply comes this late)
                        log(f"configure received; replying in {configure_s:g} s")
                        time.sleep(configure_s)
                    if q.kind == "snapshot_request" and not fake.partner_ready(q.window + 1):
                        deferred.append((item, key, payload))
                        continue
                    kind = answer(item, key, payload)
                    log(f"{kind} answered")
                    if kind == "shutdown":
                        break
                else:
                    fake.deliver(key, payload)
                    waiting, deferred = deferred, []
                    for query, k, p in waiting:
                        if fake.partner_ready(decode(p, run_id=run_id).window + 1):
                            log(f"{answer(query, k, p)} answered")
                        else:
                            deferred.append((query, k, p))
        finally:
            token.undeclare()
            queryable.undeclare()
            for sub in subs:
                sub.undeclare()
            bus.close()
        log("shut down")
        return status
    finally:
        session.close()


def main(argv=None) -> int:
    import argparse
    import sys

    from floejam.protocol import ProtocolError, validate_run_id
    from floejam.protocol.session import add_zenoh_arguments, settings_from_args

    p = argparse.ArgumentParser(
        prog="python -m floejam.orchestrator.testing",
        description="A test double of the DEM node (synthetic ice, no physics) for the tests of "
                    "floejam run; select it with $FLOEJAM_TEST_DEM_NODE_CMD.")
    p.add_argument("name", choices=["dem"])
    p.add_argument("--run-id", required=True)
    p.add_argument("--drift-m-s", type=float, default=1.0,
                   help="speed of the ice patch after the release (m/s)")
    p.add_argument("--compute-s", type=float, default=0.0,
                   help="wall time per window spent standing in for work (s)")
    p.add_argument("--configure-s", type=float, default=0.0,
                   help="wall time before each reply to configure (s)")
    add_zenoh_arguments(p)
    args = p.parse_args(argv)
    try:
        validate_run_id(args.run_id)
        settings = settings_from_args(args)
    except ProtocolError as exc:
        print(f"floejam test DEM: {exc}", file=sys.stderr)
        return 2
    return serve_fake_dem(settings, args.run_id, args.drift_m_s, args.compute_s,
                          args.configure_s)


if __name__ == "__main__":
    import sys as _sys
    _sys.exit(main())
