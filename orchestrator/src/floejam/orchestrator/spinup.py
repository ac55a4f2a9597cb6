"""The spin-up state machine of DESIGN section 6 (seed section 2.3), as a pure object.

It neither sends nor receives anything. Before each coupling window the driver asks it for a
:class:`Directive` (which state, which nodes step, the phase fields of the step command, and what
to do first on entering a state); after the window it hands over the :class:`Measurement` taken
from the nodes' outputs, and the machine decides the transition on those measured values. Each
state has a timeout in simulated seconds spent in it; a state that times out, a measurement that is
missing, non-finite or at the wrong time, or a failure the driver reports moves to FAILED with the
reason. Every transition is kept (and logged) with the values it was decided on.

States and what ends them:

==============  ===========================================================================
HYDRO_STEADY    (direct steady solve first) max |d stage/dt| below a bound for N windows
ICE_PLACED      (floes placed first) at least one floe in the channel, vertical speed below a bound
VERTICAL        a least time, then max vertical floe speed below a bound
POROSITY_RAMP   the ramp time has passed (the reported fraction rises 0 -> 1, linearly or as a cosine)
SETTLED         max |d stage/dt| and max vertical floe speed below their bounds for N windows
RELEASED        leading edge of the ice within the release distance of the structure line
CHECKPOINT      the driver has written the checkpoint
RUN             one per design (baseline first when asked): the run duration has passed
DONE / FAILED   final
==============  ===========================================================================

With ``procedure = "abrupt"`` (for comparison only) ICE_PLACED reports the actual porosity and
velocities without holding the floes, and goes straight to RELEASED.
"""
from __future__ import annotations

import enum
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

log = logging.getLogger("floejam.orchestrator.spinup")

# Model times of two windows agree to this (they are sums of window lengths in float64).
_TIME_TOL_S = 1e-6


class State(enum.Enum):
    HYDRO_STEADY = "HYDRO_STEADY"
    ICE_PLACED = "ICE_PLACED"
    VERTICAL = "VERTICAL"
    POROSITY_RAMP = "POROSITY_RAMP"
    SETTLED = "SETTLED"
    RELEASED = "RELEASED"
    CHECKPOINT = "CHECKPOINT"
    RUN = "RUN"
    DONE = "DONE"
    FAILED = "FAILED"


# States in which windows are stepped; their names are the protocol's `phase` enum.
STEPPING = (State.HYDRO_STEADY, State.ICE_PLACED, State.VERTICAL, State.POROSITY_RAMP,
            State.SETTLED, State.RELEASED, State.RUN)
SPINUP_ORDER = (State.HYDRO_STEADY, State.ICE_PLACED, State.VERTICAL, State.POROSITY_RAMP,
                State.SETTLED, State.RELEASED, State.CHECKPOINT)

# Entry actions the driver carries out before the first window of a state.
STEADY_SOLVE = "hydraulics_steady_solve"
PLACE_FLOES = "dem_place_floes"
WRITE_CHECKPOINT = "write_checkpoint"
RESTORE_CHECKPOINT = "restore_checkpoint"
ADD_DESIGN = "add_design"



RAMP_SHAPES = ("linear", "cosine")


def ramp_fraction(x: float, shape: str = "linear") -> float:
    """The reported-porosity fraction at the fraction ``x`` of the ramp's time: ``linear``
    rises at a constant rate; ``cosine`` (0.5 - 0.5 cos(pi x)) starts and ends with no rate, so
    the flow is not struck at the ramp's ends and the reach is left with less of the long-wave
    oscillation that SETTLED waits out (docs/buckland.md measures both on its reach)."""
    if shape == "linear":
        return x
    if shape == "cosine":
        return 0.5 - 0.5 * math.cos(math.pi * x)
    raise ValueError(f"porosity ramp shape {shape!r}: expected one of {', '.join(RAMP_SHAPES)}")

@dataclass(frozen=True)
class SpinupSettings:
    """The numbers the machine decides on (see docs/scenarios.md, [spinup])."""
    window_s: float
    hydro_steady_max_dstage_dt_m_s: float
    hydro_steady_confirm_windows: int
    hydro_steady_timeout_s: float
    ice_placed_max_vertical_speed_m_s: float
    ice_placed_timeout_s: float
    vertical_min_time_s: float
    vertical_max_vertical_speed_m_s: float
    vertical_timeout_s: float
    porosity_ramp_s: float
    settled_max_dstage_dt_m_s: float
    settled_max_vertical_speed_m_s: float
    settled_confirm_windows: int
    settled_timeout_s: float
    release_distance_m: float
    released_timeout_s: float
    run_duration_s: float
    designs: tuple[str, ...]
    procedure: str = "staged"     # or "abrupt": ICE_PLACED goes straight to RELEASED
    porosity_ramp_shape: str = "linear"   # or "cosine": no rate at the ramp's two ends

    @classmethod
    def from_scenario(cls, scenario) -> "SpinupSettings":
        sp = scenario["spinup"]
        names = [f for f in cls.__dataclass_fields__ if f not in ("window_s", "run_duration_s",
                                                                   "designs")]
        return cls(window_s=scenario["coupling.window_s"],
                   run_duration_s=scenario["run.duration_s"],
                   designs=tuple(scenario.design_names()),
                   **{n: sp[n] for n in names})


@dataclass(frozen=True)
class Measurement:
    """What the driver measured over the window that just ended (from the nodes' outputs).

    A state reads only the values it decides on; the others may be None."""
    window: int
    t_s: float                                       # model time at the end of the window
    max_abs_stage_rate_m_s: float | None = None      # max over sections of |d stage/dt|
    max_vertical_floe_speed_m_s: float | None = None
    floe_count: int | None = None                    # floes in the channel
    leading_edge_distance_m: float | None = None     # along the centerline to the structure line


_NEEDS: dict[State, tuple[str, ...]] = {
    State.HYDRO_STEADY: ("max_abs_stage_rate_m_s",),
    State.ICE_PLACED: ("floe_count", "max_vertical_floe_speed_m_s"),
    State.VERTICAL: ("max_vertical_floe_speed_m_s",),
    State.POROSITY_RAMP: (),
    State.SETTLED: ("max_abs_stage_rate_m_s", "max_vertical_floe_speed_m_s"),
    State.RELEASED: ("leading_edge_distance_m",),
    State.RUN: (),
}


@dataclass(frozen=True)
class Directive:
    """What the nodes do in the next window."""
    state: State
    window_start_s: float
    window_end_s: float
    participants: tuple[str, ...]          # nodes that step this window (and must ack it)
    hold_horizontal: bool
    ice_velocity_is_water_velocity: bool
    porosity_report_fraction: float        # reported p = 1 - f (1 - measured p)
    design: str | None                     # the design whose structures are in the model
    entry_actions: tuple[str, ...] = ()    # to do before this window (first window of a state)

    @property
    def steps(self) -> bool:
        return self.state in STEPPING

    def step_fields(self) -> dict[str, Any]:
        """The phase fields of the protocol's step command."""
        if not self.steps:
            raise ValueError(f"no window is stepped in state {self.state.value}")
        return {"dt_s": self.window_end_s - self.window_start_s, "phase": self.state.value,
                "hold_horizontal": int(self.hold_horizontal),
                "ice_velocity_is_water_velocity": int(self.ice_velocity_is_water_velocity),
                "porosity_report_fraction": self.porosity_report_fraction}


@dataclass(frozen=True)
class Transition:
    from_state: str
    to_state: str
    window: int | None
    t_s: float
    reason: str
    measured: dict[str, Any] = field(default_factory=dict)
    design: str | None = None


class SpinUp:
    """The state machine. ``directive()`` before a window, ``observe()`` after it."""

    def __init__(self, settings: SpinupSettings, start_t_s: float = 0.0):
        self.s = settings
        self.state = State.HYDRO_STEADY
        self.t_s = start_t_s                 # model time reached
        self.entered_t_s = start_t_s         # when the current state began
        self.run_start_t_s: float | None = None   # checkpoint time: each design starts there
        self.streak = 0                      # consecutive windows meeting the bounds
        self.design_index = -1
        self.fresh = True                    # no window stepped yet in this state
        self.failure: str | None = None
        self.transitions: list[Transition] = []

    # ---------------------------------------------------------------------------- queries
    @property
    def design(self) -> str | None:
        if self.state is State.RUN or (self.state in (State.DONE, State.FAILED)
                                       and self.design_index >= 0):
            return self.s.designs[self.design_index]
        return None

    def elapsed_s(self) -> float:
        return self.t_s - self.entered_t_s

    @property
    def abrupt(self) -> bool:
        return self.s.procedure == "abrupt"

    def remaining_run_s(self) -> float | None:
        """Simulated time left in the design runs, once they have begun (for the ETA); before
        that the spin-up's length depends on when its criteria are met, so it is unknown."""
        if self.state is not State.RUN:
            return 0.0 if self.state is State.DONE else None
        left = len(self.s.designs) - self.design_index - 1
        return max(0.0, self.s.run_duration_s - self.elapsed_s()) + left * self.s.run_duration_s

    def porosity_fraction(self, t_s: float) -> float:
        """The reported-porosity fraction at model time ``t_s`` (0: porosity 1.0 reported)."""
        if self.state is State.ICE_PLACED and self.abrupt:
            return 1.0
        if self.state in (State.HYDRO_STEADY, State.ICE_PLACED, State.VERTICAL):
            return 0.0
        if self.state is State.POROSITY_RAMP:
            x = min(1.0, max(0.0, (t_s - self.entered_t_s) / self.s.porosity_ramp_s))
            return ramp_fraction(x, self.s.porosity_ramp_shape)
        return 1.0

    def directive(self) -> Directive:
        st = self.state
        end = self.t_s + self.s.window_s
        actions: tuple[str, ...] = ()
        if self.fresh:
            actions = {State.HYDRO_STEADY: (STEADY_SOLVE,), State.ICE_PLACED: (PLACE_FLOES,),
                       State.CHECKPOINT: (WRITE_CHECKPOINT,),
                       State.RUN: (RESTORE_CHECKPOINT, ADD_DESIGN)}.get(st, ())
        return Directive(
            state=st, window_start_s=self.t_s, window_end_s=end,
            # Both nodes step every window, HYDRO_STEADY included: the DEM holds no floes until
            # ICE_PLACED, so it reports no ice, and the lockstep stays the same in every state.
            participants=("dem", "hydraulics") if st in STEPPING else (),
            hold_horizontal=(st in (State.VERTICAL, State.POROSITY_RAMP, State.SETTLED)
                             or (st is State.ICE_PLACED and not self.abrupt)),
            ice_velocity_is_water_velocity=(st is State.VERTICAL
                                            or (st is State.ICE_PLACED and not self.abrupt)),
            # The value the DEM reports at the window's end, where the partner reads it.
            porosity_report_fraction=self.porosity_fraction(end),
            design=self.design, entry_actions=actions)

    # ---------------------------------------------------------------------------- changes
    def _go(self, to: State, reason: str, m: Measurement | None, t_s: float,
            design: str | None = None) -> Transition:
        """Enter ``to`` at model time ``t_s``; the transition records the design of the state
        entered (the failing design for FAILED)."""
        if design is None and to is State.FAILED:
            design = self.design
        measured = {}
        if m is not None:
            measured = {k: v for k, v in asdict(m).items() if v is not None and k != "window"}
            measured["time_in_state_s"] = m.t_s - self.entered_t_s
        tr = Transition(self.state.value, to.value, m.window if m else None, t_s, reason,
                        measured, design)
        self.transitions.append(tr)
        log.info("%s -> %s at t = %.6g s (window %s): %s; measured %s", tr.from_state,
                 tr.to_state, t_s, tr.window, reason, measured)
        self.state = to
        self.entered_t_s = t_s
        self.streak = 0
        self.fresh = True
        if to is State.FAILED:
            self.failure = f"{tr.from_state}: {reason}"
        return tr

    def fail(self, reason: str, m: Measurement | None = None) -> Transition:
        """A failure the driver found (a missing ack, a dead node, an invalid message)."""
        if self.state in (State.DONE, State.FAILED):
            raise RuntimeError(f"the spin-up is already {self.state.value}")
        return self._go(State.FAILED, reason, m, self.t_s if m is None else m.t_s)

    def observe(self, m: Measurement) -> Transition | None:
        """Take the measurement of the window just stepped; return the transition, if any."""
        if self.state not in STEPPING:
            raise RuntimeError(f"no window is stepped in state {self.state.value}")
        expected = self.t_s + self.s.window_s
        if not (isinstance(m.t_s, (int, float)) and abs(m.t_s - expected) <= _TIME_TOL_S):
            return self._go(State.FAILED, f"measurement of window {m.window} is at model time "
                            f"{m.t_s!r} s, expected {expected:.9g} s", None, self.t_s)
        for name in _NEEDS[self.state]:
            value = getattr(m, name)
            if value is None:
                return self._go(State.FAILED, f"the measurement lacks {name}, which "
                                f"{self.state.value} decides on", m, m.t_s)
            if not math.isfinite(value) or (name != "leading_edge_distance_m" and value < 0):
                return self._go(State.FAILED, f"invalid measured {name} = {value!r}", m, m.t_s)
        self.t_s = m.t_s
        self.fresh = False
        return getattr(self, f"_in_{self.state.value.lower()}")(m)

    def _timeout(self, m: Measurement, limit_s: float, key: str, what: str) -> Transition | None:
        if m.t_s - self.entered_t_s >= limit_s - _TIME_TOL_S:
            return self._go(State.FAILED, f"{what} within {limit_s:g} s (spinup.{key})", m, m.t_s)
        return None

    def _in_hydro_steady(self, m: Measurement):
        bound = self.s.hydro_steady_max_dstage_dt_m_s
        self.streak = self.streak + 1 if m.max_abs_stage_rate_m_s < bound else 0
        if self.streak >= self.s.hydro_steady_confirm_windows:
            return self._go(State.ICE_PLACED, f"max |d stage/dt| below {bound:g} m/s for "
                            f"{self.streak} windows", m, m.t_s)
        return self._timeout(m, self.s.hydro_steady_timeout_s, "hydro_steady_timeout_s",
                             f"max |d stage/dt| = {m.max_abs_stage_rate_m_s:g} m/s did not stay "
                             f"below {bound:g} m/s for {self.s.hydro_steady_confirm_windows} "
                             "windows")

    def _in_ice_placed(self, m: Measurement):
        if m.floe_count < 1:
            return self._go(State.FAILED, "no floe is in the channel after the layout (is the "
                            "ice rectangle on the channel?)", m, m.t_s)
        bound = self.s.ice_placed_max_vertical_speed_m_s
        if m.max_vertical_floe_speed_m_s < bound:
            to = State.RELEASED if self.abrupt else State.VERTICAL
            return self._go(to, f"{m.floe_count} floes placed, max vertical speed below "
                            f"{bound:g} m/s" + (" (abrupt: released at once)" if self.abrupt
                                                else ""), m, m.t_s)
        return self._timeout(m, self.s.ice_placed_timeout_s, "ice_placed_timeout_s",
                             f"the placed floes (max vertical speed "
                             f"{m.max_vertical_floe_speed_m_s:g} m/s) did not settle below "
                             f"{bound:g} m/s")

    def _in_vertical(self, m: Measurement):
        bound = self.s.vertical_max_vertical_speed_m_s
        if (self.elapsed_s() >= self.s.vertical_min_time_s - _TIME_TOL_S
                and m.max_vertical_floe_speed_m_s < bound):
            return self._go(State.POROSITY_RAMP, f"max vertical floe speed below {bound:g} m/s "
                            f"after at least {self.s.vertical_min_time_s:g} s", m, m.t_s)
        return self._timeout(m, self.s.vertical_timeout_s, "vertical_timeout_s",
                             f"max vertical floe speed = {m.max_vertical_floe_speed_m_s:g} m/s "
                             f"did not fall below {bound:g} m/s")

    def _in_porosity_ramp(self, m: Measurement):
        # The ramp has a set length, so it ends by construction and needs no timeout.
        if self.elapsed_s() >= self.s.porosity_ramp_s - _TIME_TOL_S:
            return self._go(State.SETTLED, f"the reported porosity reached the measured one "
                            f"after {self.s.porosity_ramp_s:g} s", m, m.t_s)
        return None

    def _in_settled(self, m: Measurement):
        sb, vb = self.s.settled_max_dstage_dt_m_s, self.s.settled_max_vertical_speed_m_s
        ok = m.max_abs_stage_rate_m_s < sb and m.max_vertical_floe_speed_m_s < vb
        self.streak = self.streak + 1 if ok else 0
        if self.streak >= self.s.settled_confirm_windows:
            return self._go(State.RELEASED, f"max |d stage/dt| below {sb:g} m/s and max "
                            f"vertical floe speed below {vb:g} m/s for {self.streak} windows",
                            m, m.t_s)
        return self._timeout(m, self.s.settled_timeout_s, "settled_timeout_s",
                             f"the flow and ice did not settle (max |d stage/dt| = "
                             f"{m.max_abs_stage_rate_m_s:g} m/s against {sb:g}, max vertical "
                             f"speed = {m.max_vertical_floe_speed_m_s:g} m/s against {vb:g}) "
                             f"for {self.s.settled_confirm_windows} windows")

    def _in_released(self, m: Measurement):
        bound = self.s.release_distance_m
        if m.leading_edge_distance_m <= bound:
            return self._go(State.CHECKPOINT, f"leading edge {m.leading_edge_distance_m:g} m "
                            f"from the structure, within {bound:g} m", m, m.t_s)
        return self._timeout(m, self.s.released_timeout_s, "released_timeout_s",
                             f"the leading edge ({m.leading_edge_distance_m:g} m away) did not "
                             f"come within {bound:g} m of the structure")

    def _in_run(self, m: Measurement):
        if self.elapsed_s() >= self.s.run_duration_s - _TIME_TOL_S:
            return self._next_design(f"design {self.design} ran {self.s.run_duration_s:g} s", m)
        return None

    def _next_design(self, reason: str, m: Measurement | None) -> Transition:
        if self.design_index + 1 >= len(self.s.designs):
            return self._go(State.DONE, reason, m, self.t_s)
        name = self.s.designs[self.design_index + 1]
        # Every design starts from the checkpoint, so model time goes back to it.
        tr = self._go(State.RUN, f"{reason}; starting design {name} from the checkpoint", m,
                      self.run_start_t_s, design=name)
        self.design_index += 1
        self.t_s = self.run_start_t_s
        return tr

    def checkpoint_written(self) -> Transition:
        """The driver has written the checkpoint: on to the first design (or DONE if none)."""
        if self.state is not State.CHECKPOINT:
            raise RuntimeError(f"no checkpoint is due in state {self.state.value}")
        self.run_start_t_s = self.t_s
        return self._next_design("checkpoint written", None)

    # ---------------------------------------------------------------------------- persistence
    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable state, stored with the checkpoint."""
        return {"state": self.state.value, "t_s": self.t_s, "entered_t_s": self.entered_t_s,
                "run_start_t_s": self.run_start_t_s, "streak": self.streak,
                "design_index": self.design_index, "fresh": self.fresh, "failure": self.failure,
                "transitions": [asdict(t) for t in self.transitions]}

    @classmethod
    def from_dict(cls, settings: SpinupSettings, d: Mapping[str, Any]) -> "SpinUp":
        m = cls(settings, d["t_s"])
        m.state = State(d["state"])
        m.entered_t_s = d["entered_t_s"]
        m.run_start_t_s = d["run_start_t_s"]
        m.streak = d["streak"]
        m.design_index = d["design_index"]
        m.fresh = d["fresh"]
        m.failure = d["failure"]
        m.transitions = [Transition(**t) for t in d["transitions"]]
        return m

    @classmethod
    def resume_designs(cls, settings: SpinupSettings, checkpoint_state: Mapping[str, Any],
                       designs: Sequence[str]) -> "SpinUp":
        """A machine that starts the given designs from a spin-up checkpoint (``floejam run
        --from CHECKPOINT``), with the spin-up's transitions kept for the manifest."""
        m = cls.from_dict(replace(settings, designs=tuple(designs)), checkpoint_state)
        if m.state is not State.CHECKPOINT:
            raise ValueError(f"the checkpoint holds state {m.state.value}, not CHECKPOINT: it is "
                             "not the end of a spin-up")
        m.checkpoint_written()
        return m
