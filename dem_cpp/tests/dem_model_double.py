"""A small stand-in for ``floejam.dem.scenario_model.DemModel`` in the node's tests.

It has the model's interface and no physics: it records what the node hands it (the flow at
each window's start and end, the hold flag, the stage the floes are placed at) and answers with
statistics, loads and metrics that follow from its own simple state, so a test can tell whether
a restored node continues exactly as the uninterrupted one. It is a test helper: the node ships
with the real model, which builds the engine.
"""
from __future__ import annotations

import math
import struct

import numpy as np

from floejam.dem import scenario_model as sm

ICE = slice(2, 6)      # the bins the floes of the double cover


class ModelDouble:
    def __init__(self, data, design=None, sections=None):
        c = data["geometry"]["channel"]
        self.n_sections = sections or (round(c["length_m"] / c["section_spacing_m"]) + 1)
        self.stations_m = np.linspace(0.0, c["length_m"], self.n_sections)
        designs = data.get("designs", {})
        if design and design not in designs:
            raise ValueError(f"design {design!r} is not in the scenario")
        self.n_piers = len(designs[design].get("piers", [])) if design else 0
        self.design = design
        self.laid_out = False
        self.floes = 0
        self.level = 0.0          # a state that depends on every flow the model has seen
        self.steps = 0
        self.calls = []           # (start, end, dt, hold) of every advance
        self.placed_at = None
        self.fail_next = None     # an exception to raise in the next advance

    @property
    def has_floes(self):
        return self.floes > 0

    def place_floes(self, stage_m):
        self.placed_at = np.array(stage_m)
        self.floes = 40
        self.laid_out = True
        return {"placed": 40, "outside": 3, "cutting_banks": 2}

    def advance(self, flow_start, flow_end, dt_s, hold_horizontal):
        if self.fail_next is not None:
            exc, self.fail_next = self.fail_next, None
            raise exc
        self.calls.append((None if flow_start is None else {k: np.array(v) for k, v in
                                                            flow_start.items()},
                           None if flow_end is None else {k: np.array(v) for k, v in
                                                          flow_end.items()},
                           dt_s, bool(hold_horizontal)))
        if self.has_floes:
            # The mean of the window's linear flow, as an engine integrating it would feel.
            mean = 0.5 * (np.asarray(flow_start["stage_m"]) + np.asarray(flow_end["stage_m"]))
            self.level = 0.9 * self.level + 0.1 * float(mean.sum()) * dt_s
        n = max(1, math.ceil(dt_s / 0.01))
        self.steps += n
        return n

    def ice_statistics(self, flow, porosity_report_fraction, ice_velocity_is_water_velocity):
        J = self.n_sections
        env = np.zeros(J)
        if self.has_floes:
            env[ICE] = 0.5 + 1e-3 * self.level
        has = env > 0
        p = np.where(has, 0.45, 1.0)
        u = np.asarray(flow["under_ice_velocity_ms"]) if flow is not None else np.zeros(J)
        return {
            "covered_width_m": np.where(has, 30.0, 0.0),
            "ice_concentration": np.where(has, 0.62, 0.0),
            "submerged_envelope_area_m2": env,
            "submerged_solid_ice_area_m2": (1.0 - p) * env,
            "porosity": p,
            "solid_ice_volume_per_length_m3pm": 1.1 * (1.0 - p) * env,
            "ice_mass_per_length_kgpm": 917.0 * 1.1 * (1.0 - p) * env,
            "ice_velocity_ms": np.where(has, u if ice_velocity_is_water_velocity else 0.2, 0.0),
            "mean_floe_size_m": np.where(has, 3.0, 0.0),
            "water_drag_per_length_Npm": np.where(
                has, 0.0 if ice_velocity_is_water_velocity else 12.0, 0.0),
            "reported_porosity": 1.0 - porosity_report_fraction * (1.0 - p),
        }

    def pier_loads(self):
        P = self.n_piers
        v = np.full(P, self.level)
        return {"mean_force_x_N": v, "mean_force_y_N": 0 * v, "mean_force_z_N": 0 * v,
                "max_force_x_N": 2 * v, "max_force_y_N": 0 * v, "max_force_z_N": 0 * v,
                "impulse_Ns": v, "max_overturning_moment_Nm": 3 * v}

    def pier_series(self):
        # one sample per pier at the last step (0.01 s each): the mean force 2 m above the base
        P = self.n_piers
        v = np.full(P, self.level)
        return {"t_s": np.full(P, 0.01 * self.steps), "pier": np.arange(P, dtype=float),
                "force_x_N": v, "force_y_N": 0 * v, "force_z_N": 0 * v, "moment_x_Nm": 0 * v,
                "moment_y_Nm": 2 * v, "moment_z_Nm": 0 * v}

    def floe_states(self, t_end_s, window_s):
        # no particle frames: the double has no floe state to show
        return {k: np.zeros(0) for k in sm.FLOE_STATE_FIELDS}

    def metrics(self):
        return {"floes_in_reach": float(self.floes), "floes_placed": float(self.floes),
                "floes_passed_downstream": 0.0, "floes_removed_bank": 0.0,
                "floes_removed_upstream": 0.0, "max_vertical_floe_speed_ms": 1e-3 * self.level,
                "max_horizontal_floe_speed_ms": 0.0,
                "leading_edge_station_m": 60.0 if self.floes else 0.0,
                "bridge_line_station_m": 150.0, "bridge_passed_floes": 0.0,
                "bridge_passed_solid_ice_volume_m3": 0.0, "engine_steps": float(self.steps),
                "time_step_s": 0.01, "stable_time_step_s": 0.0125}

    def snapshot(self):
        return {"blob": struct.pack("<dqq", self.level, self.steps, self.floes),
                "laid_out": self.laid_out}

    def restore(self, state):
        self.level, self.steps, self.floes = struct.unpack("<dqq", bytes(state["blob"]))
        self.laid_out = bool(state["laid_out"])

