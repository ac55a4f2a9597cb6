"""Did the ice jam at the bridge? One criterion, used in two places: ``floejam run`` applies it
window by window to each design and writes the verdict into ``summary.json``; the study report
(``report.detect_jam``) applies it to a finished folder's ``sections.csv`` when a summary has no
verdict of its own.

A jam is an interval of at least ``stopped_s`` in which

1. no floe crossed the bridge line,
2. the bins within ``BRIDGE_REACH_M`` above the structure station hold ice and its mean speed
   there (weighted by covered width) stays below ``speed_ms`` at every observation, and
3. the solid ice in the ``UPSTREAM_REACH_M`` above the bridge grew over the interval (ice
   accumulating behind the stop, not a patch that has merely come to rest).

The verdict is the first such interval; its start is the model time the stop began.
"""
from __future__ import annotations

from typing import Any, Sequence

STOPPED_S = 60.0          # ice at the bridge stopped at least this long
STOPPED_SPEED_MS = 0.05   # "stopped": the bins at the bridge move slower than this
BRIDGE_REACH_M = 30.0     # the bins within this distance above the structure station
UPSTREAM_REACH_M = 300.0  # accumulation is measured over this reach above the bridge


class JamWatch:
    """The jam criterion over a stream of observations (model time, per-section ice state, floes
    passed through the bridge line so far). ``verdict()`` can be asked at any time."""

    def __init__(self, structure_station_m: float | None, stopped_s: float = STOPPED_S,
                 speed_ms: float = STOPPED_SPEED_MS):
        if not stopped_s > 0 or not speed_ms > 0:
            raise ValueError(f"stopped_s = {stopped_s} and speed_ms = {speed_ms}, expected > 0")
        self.station = structure_station_m
        self.stopped_s = float(stopped_s)
        self.speed_ms = float(speed_ms)
        self.observations = 0
        self._start: tuple[float, float, float] | None = None   # (t, solid volume, passed)
        self._formed_t: float | None = None

    def observe(self, t_s: float, stations_m: Sequence[float], covered_width_m: Sequence[float],
                ice_velocity_ms: Sequence[float], solid_volume_m3pm: Sequence[float],
                passed_floes: float) -> None:
        if self.station is None or self._formed_t is not None:
            return
        self.observations += 1
        s0 = self.station
        width = speed = volume = 0.0
        for x, w, u, v in zip(stations_m, covered_width_m, ice_velocity_ms, solid_volume_m3pm):
            if s0 - BRIDGE_REACH_M <= x <= s0:
                width += w
                speed += abs(u) * w
            if s0 - UPSTREAM_REACH_M <= x <= s0:
                volume += v
        stopped = width > 0 and speed / width < self.speed_ms
        if not stopped:
            self._start = None
            return
        if self._start is None:
            self._start = (float(t_s), volume, float(passed_floes))
            return
        t0, vol0, n0 = self._start
        if passed_floes != n0:
            # a floe crossed the line: the stop, if there is one, starts again from here
            self._start = (float(t_s), volume, float(passed_floes))
            return
        if t_s - t0 >= self.stopped_s and volume > vol0:
            self._formed_t = t0

    def verdict(self) -> dict[str, Any]:
        """``jammed`` (None when the scene has no bridge station), ``formed_t_s`` (model time the
        stop began), and the criterion's parameters, so a reader knows what was asked."""
        if self.station is None:
            return {"jammed": None, "formed_t_s": None,
                    "why": "the scenario has no structure station (spinup.structure_station_m)"}
        return {"jammed": self._formed_t is not None, "formed_t_s": self._formed_t,
                "why": "" if self.observations else "no observations",
                "criterion": {"stopped_s": self.stopped_s, "speed_ms": self.speed_ms,
                              "bridge_reach_m": BRIDGE_REACH_M,
                              "upstream_reach_m": UPSTREAM_REACH_M}}

