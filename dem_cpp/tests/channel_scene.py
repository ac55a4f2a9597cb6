"""The coupled scene several DEM model tests share: a generated straight channel 200 m long
(11 sections, 20 m apart) with a hexagonal patch of 3 m, 1 m thick floes at 62 % centred at
station 60 m, the seed contact law, and the flow states the tests drive it with.

Imported by path (the tests run with ``--import-mode=importlib``, where a conftest cannot be
imported): ``sys.path.insert(0, <this folder>)`` then ``import channel_scene``.
"""
import numpy as np

from floejam.dem import scenario_model as sm

SECTIONS = 11
LENGTH_M = 200.0


def scenario_text(name: str, patch_length_m: float, patch_width_m: float, tables: str) -> str:
    """The scenario: the channel, a patch of the given size, the contact law, then ``tables``
    (the TOML of the designs and whatever else a test adds)."""
    return f"""
[scenario]
name = "{name}"
seed = 3
[geometry]
kind = "generated"
[geometry.channel]
length_m = {LENGTH_M!r}
section_spacing_m = 20.0
bed_width_m = 20.0
bank_slope = 2.0
bankfull_depth_m = 3.0
bed_elevation_m = 10.0
bed_slope = 0.0003
floodplain_width_m = 10.0
floodplain_rise_m = 4.0
manning_n_channel = 0.03
manning_n_floodplain = 0.05
bend_angle_deg = 0.0
[ice]
layout = "hexagonal"
concentration = 0.62
layers = 1
density_kg_m3 = 917.0
[ice.rectangle]
length_m = {float(patch_length_m)!r}
width_m = {float(patch_width_m)!r}
center_station_m = 60.0
[[ice.populations]]
name = "small"
role = "array"
diameter_m = 3.0
thickness_m = 1.0
[contact]
law = "seed"
stiffness_modulus_pa = 1e7
damping_ratio = 0.9
friction_floe = 0.5
""" + tables.lstrip("\n")


def flow_state(stage_offset_m: float = 0.0, velocity_ms: float = 0.8, stage_rate_ms: float = 0.0,
               n: int = SECTIONS) -> dict:
    """A flow state on the channel's ``n`` sections: the stage 12 m (plus the offset) at the
    top falling at the surface slope 1e-4, a uniform under-ice velocity and stage rate, 30 m3/s."""
    s = np.linspace(0.0, LENGTH_M, n)
    return {"stage_m": 12.0 + stage_offset_m - 1e-4 * s,
            "under_ice_velocity_ms": np.full(n, velocity_ms),
            "stage_rate_ms": np.full(n, stage_rate_ms),
            "surface_slope": np.full(n, 1e-4),
            "discharge_m3s": np.full(n, 30.0)}


def driven_model(data: dict, design, stage_m, speed_ms: float = 1.5):
    """The scenario's DEM model for ``design`` with its floes placed at the stage ``stage_m`` and
    all set moving downstream (+x) at ``speed_ms``."""
    m = sm.model_from_scenario(data, design)
    m.place_floes(stage_m)
    v = np.zeros((m.engine.n_bodies, 3))
    v[:, 0] = speed_ms
    m.engine.set_velocities(v)
    return m


def design_from_spin_up(data: dict, design, first: dict, second: dict, dt_s: float):
    """A spin-up model (no design) with its floes placed at ``first``'s stage and advanced one
    held window from ``first`` to ``second``, and the model of ``design`` restored from its
    state; returns both."""
    spin = sm.model_from_scenario(data, None)
    spin.place_floes(first["stage_m"])
    spin.advance(first, second, dt_s, hold_horizontal=True)
    model = sm.model_from_scenario(data, design)
    model.restore(spin.snapshot())
    return spin, model
