"""Write the protocol's byte-exact test vectors: for each case a ``.bin`` (the wire bytes) and a
``.json`` sidecar (the documented header and field values, the size and the CRC32).

    python protocol/vectors/make_vectors.py           # rewrite the files next to this script
    python protocol/vectors/make_vectors.py --check   # exit 1 if any committed file would change

The output depends only on the values below, so a rerun gives identical files. The tests compare
the committed files, not a fresh run: a change to the encoder that alters the bytes fails them.
"""

from __future__ import annotations

import argparse
import json
import sys
import zlib
from pathlib import Path

from floejam.protocol import SCHEMA, Message, encode

HERE = Path(__file__).resolve().parent
RUN = "vectors-1"
code = SCHEMA.code

# name -> (kind, header, values). Values are plain Python: floats, lists of floats, str, bytes.
CASES: dict[str, tuple[str, dict, dict]] = {
    "step": ("step", dict(epoch=0, window=7, iteration=0, model_time_s=7.0), dict(
        dt_s=1.0, phase=code("phase", "POROSITY_RAMP"), coupling_scheme=code("coupling_scheme", "JACOBI"),
        hold_horizontal=1.0, ice_velocity_is_water_velocity=0.0, porosity_report_fraction=0.25,
        dem_reads_relaxed_flow_state=0.0, hydraulics_reads_relaxed_ice_statistics=0.0,
    )),
    "step_implicit": ("step", dict(epoch=5, window=7, iteration=2, model_time_s=7.0), dict(
        dt_s=1.0, phase=code("phase", "RUN"), coupling_scheme=code("coupling_scheme", "JACOBI"),
        hold_horizontal=0.0, ice_velocity_is_water_velocity=0.0, porosity_report_fraction=1.0,
        dem_reads_relaxed_flow_state=1.0, hydraulics_reads_relaxed_ice_statistics=1.0,
    )),
    "ack": ("ack", dict(epoch=0, window=7, iteration=0, model_time_s=8.0), dict(
        node=code("node", "dem"), compute_wall_s=0.4375, substeps=200.0,
    )),
    "ice_statistics": ("ice_statistics", dict(epoch=1, window=42, iteration=2, model_time_s=43.0), dict(
        covered_width_m=[0.0, 60.0, 98.5],
        ice_concentration=[0.0, 0.62, 0.9],
        submerged_envelope_area_m2=[0.0, 55.2, 180.25],
        submerged_solid_ice_area_m2=[0.0, 30.36, 91.5],
        porosity=[1.0, 0.45, 0.4923717059639389],
        solid_ice_volume_per_length_m3pm=[0.0, 33.48, 100.0],
        ice_mass_per_length_kgpm=[0.0, 30700.0, 91700.0],
        ice_velocity_ms=[0.0, 0.8125, -0.0],
        mean_floe_size_m=[0.0, 3.0, 17.5],
        water_drag_per_length_Npm=[0.0, 12.5, 310.0],
        reported_porosity=[1.0, 0.8625, 0.4923717059639389],
    )),
    "flow_state": ("flow_state", dict(epoch=1, window=42, iteration=2, model_time_s=43.0), dict(
        stage_m=[27.1, 26.95, 26.7],
        under_ice_velocity_ms=[0.9, 1.05, 1.2],
        stage_rate_ms=[1.5e-4, -2.5e-5, 0.0],
        surface_slope=[1.875e-4, 2.0e-4, 2.5e-4],
        discharge_m3s=[169.0, 168.75, 169.0],
    )),
    "pier_loads": ("pier_loads", dict(epoch=2, window=300, iteration=0, model_time_s=301.0), dict(
        mean_force_x_N=[1.25e5, 0.0],
        mean_force_y_N=[-3.0e3, 0.0],
        mean_force_z_N=[0.0, 0.0],
        max_force_x_N=[9.5e5, 0.0],
        max_force_y_N=[-4.1e4, 0.0],
        max_force_z_N=[2.0e2, 0.0],
        impulse_Ns=[1.3e5, 0.0],
        max_overturning_moment_Nm=[6.65e6, 0.0],
    )),
    "pier_loads_no_piers": ("pier_loads", dict(epoch=2, window=300, iteration=0, model_time_s=301.0), dict(
        mean_force_x_N=[], mean_force_y_N=[], mean_force_z_N=[], max_force_x_N=[], max_force_y_N=[],
        max_force_z_N=[], impulse_Ns=[], max_overturning_moment_Nm=[],
    )),
    "pier_series": ("pier_series", dict(epoch=2, window=300, iteration=0, model_time_s=301.0), dict(
        t_s=[300.5, 300.5, 301.0, 301.0], pier=[0.0, 1.0, 0.0, 1.0],
        force_x_N=[125000.0, 0.0, 250000.5, 1.5], force_y_N=[-2500.25, 0.0, 4000.0, -0.5],
        force_z_N=[0.0, 0.0, -12.5, 0.0], moment_x_Nm=[5001.0, 0.0, -8000.0, 0.75],
        moment_y_Nm=[250000.0, 0.0, 500001.0, 3.0], moment_z_Nm=[0.0, 0.0, 0.125, 0.0],
    )),
    "pier_series_no_piers": ("pier_series", dict(epoch=2, window=300, iteration=0, model_time_s=301.0), dict(
        t_s=[], pier=[], force_x_N=[], force_y_N=[], force_z_N=[], moment_x_Nm=[], moment_y_Nm=[],
        moment_z_Nm=[],
    )),
    # Two floes: the upstream one (id 4) presses on the other (id 9), which leans on pier 1.
    "floe_states": ("floe_states", dict(epoch=2, window=309, iteration=0, model_time_s=310.0), dict(
        floe_id=[4.0, 9.0], x_m=[1398.5, 1410.25], y_m=[-12.0, 3.5], z_m=[26.25, 26.3125],
        orientation_w=[1.0, 0.5], orientation_x=[0.0, 0.5], orientation_y=[0.0, 0.5],
        orientation_z=[0.0, 0.5], radius_m=[1.5, 7.5], thickness_m=[1.0, 1.0],
        volume_m3=[6.25, 175.5], velocity_x_ms=[0.25, 0.0], velocity_y_ms=[-0.125, 0.0],
        velocity_z_ms=[0.0, 0.001953125], station_m=[1398.5, 1410.25], offset_m=[12.0, -3.5],
        flow_direction_x=[1.0, 1.0], flow_direction_y=[0.0, 0.0],
        floe_contact_force_x_N=[-2000.0, 2000.0], floe_contact_force_y_N=[500.0, -500.0],
        floe_contact_force_z_N=[0.0, 0.0], upstream_contact_force_x_N=[0.0, 2000.0],
        upstream_contact_force_y_N=[0.0, -500.0], upstream_contact_force_z_N=[0.0, 0.0],
        structure_contact_force_x_N=[0.0, -4500.0], structure_contact_force_y_N=[0.0, 250.0],
        structure_contact_force_z_N=[0.0, 0.0], pier_contact=[0.0, 2.0],
        drag_force_x_N=[75.0, 2500.0], drag_force_y_N=[0.0, 0.0], drag_force_z_N=[0.0, 0.0],
        fluid_force_x_N=[80.5, 2510.0], fluid_force_y_N=[0.0, 0.0],
        fluid_force_z_N=[57250.0, 1578000.0],
    )),
    "floe_states_between_frames": ("floe_states", dict(epoch=2, window=300, iteration=0,
                                                      model_time_s=301.0),
                                   {f.name: [] for f in SCHEMA.kind("floe_states").fields}),
    "dem_metrics": ("dem_metrics", dict(epoch=2, window=300, iteration=0, model_time_s=301.0), dict(
        floes_in_reach=7101.0, floes_placed=7224.0, floes_passed_downstream=96.0,
        floes_removed_bank=25.0, floes_removed_upstream=2.0,
        max_vertical_floe_speed_ms=3.125e-3, max_horizontal_floe_speed_ms=1.40625,
        leading_edge_station_m=812.75, bridge_line_station_m=800.0, bridge_passed_floes=131.0,
        bridge_passed_solid_ice_volume_m3=926.25, engine_steps=1505000.0, time_step_s=2.0e-3,
        stable_time_step_s=2.5e-3,
    )),
    "dem_metrics_no_floes": ("dem_metrics", dict(epoch=0, window=3, iteration=0, model_time_s=4.0), dict(
        floes_in_reach=0.0, floes_placed=0.0, floes_passed_downstream=0.0, floes_removed_bank=0.0,
        floes_removed_upstream=0.0, max_vertical_floe_speed_ms=0.0, max_horizontal_floe_speed_ms=0.0,
        leading_edge_station_m=0.0, bridge_line_station_m=450.0, bridge_passed_floes=0.0,
        bridge_passed_solid_ice_volume_m3=0.0, engine_steps=0.0, time_step_s=1.0e-2,
        stable_time_step_s=1.25e-2,
    )),
    # Iteration 2 of window 42 in the epoch of its second rollback: the orchestrator's relaxed
    # copies of the flow_state and ice_statistics vectors' values.
    "relaxed_flow_state": ("relaxed_flow_state", dict(epoch=3, window=42, iteration=2, model_time_s=43.0), dict(
        stage_m=[27.125, 26.9375, 26.7],
        under_ice_velocity_ms=[0.875, 1.0625, 1.1875],
        stage_rate_ms=[1.25e-4, -2.5e-5, 0.0],
        surface_slope=[1.875e-4, 2.0e-4, 2.5e-4],
        discharge_m3s=[169.0, 168.875, 169.0],
    )),
    "relaxed_ice_statistics": ("relaxed_ice_statistics", dict(epoch=3, window=42, iteration=2, model_time_s=43.0), dict(
        covered_width_m=[0.0, 60.0, 98.5],
        ice_concentration=[0.0, 0.62, 0.9],
        submerged_envelope_area_m2=[0.0, 55.2, 180.25],
        submerged_solid_ice_area_m2=[0.0, 30.36, 91.5],
        porosity=[1.0, 0.45, 0.4923717059639389],
        solid_ice_volume_per_length_m3pm=[0.0, 33.48, 100.0],
        ice_mass_per_length_kgpm=[0.0, 30700.0, 91700.0],
        ice_velocity_ms=[0.0, 0.78125, 0.0],
        mean_floe_size_m=[0.0, 3.0, 17.5],
        water_drag_per_length_Npm=[0.0, 12.5, 310.0],
        reported_porosity=[1.0, 0.8625, 0.4923717059639389],
    )),
    "status": ("status", dict(epoch=0, window=12, iteration=0, model_time_s=12.0), dict(
        node=code("node", "hydraulics"), status=code("status", "ERROR"),
        message_text="hydraulics: Newton did not converge at section 17 in window 12 (residual 3.2e-2 m)",
    )),
    "configure": ("configure", dict(epoch=0, window=0, iteration=0, model_time_s=0.0), dict(
        scenario_toml='[run]\nend_time_s = 600.0\nname = "straight channel, two piers"\n',
        design_name="two_piers",
    )),
    "snapshot_request": ("snapshot_request", dict(epoch=0, window=99, iteration=0, model_time_s=100.0), {}),
    "snapshot": ("snapshot", dict(epoch=0, window=99, iteration=0, model_time_s=100.0), dict(
        state_format="floejam-dem-state 1", state=bytes(range(256)) + b"\x00\xff" * 5,
    )),
    "restore": ("restore", dict(epoch=3, window=99, iteration=0, model_time_s=100.0), dict(
        state_format="floejam-hydraulics-state 1", state=b"\x89state\r\n\x1a\n",
    )),
    "shutdown": ("shutdown", dict(epoch=3, window=600, iteration=0, model_time_s=600.0), {}),
}


def build(name: str) -> Message:
    kind, header, values = CASES[name]
    return Message(kind, RUN, values=values, **header)


def sidecar(name: str, data: bytes) -> dict:
    kind, header, values = CASES[name]
    shown = {k: (v.hex() if isinstance(v, bytes) else v) for k, v in values.items()}
    blobs = [k for k, v in values.items() if isinstance(v, bytes)]
    return {
        "kind": kind, "run_id": RUN, **header, "values": shown, "hex_encoded": blobs,
        "size_bytes": len(data), "crc32": f"{zlib.crc32(data[:-4]):08x}",
    }


def files() -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    for name in CASES:
        data = encode(build(name))
        out[f"{name}.bin"] = data
        out[f"{name}.json"] = (json.dumps(sidecar(name, data), indent=2, ensure_ascii=False) + "\n").encode()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with the committed files, write nothing")
    args = parser.parse_args(argv)
    changed = []
    for fname, data in files().items():
        path = HERE / fname
        if not path.exists() or path.read_bytes() != data:
            changed.append(fname)
            if not args.check:
                path.write_bytes(data)
    if args.check and changed:
        print(f"vectors differ from the committed files: {', '.join(changed)}", file=sys.stderr)
        return 1
    print(f"{len(CASES)} vectors {'checked' if args.check else 'written'}; changed: {changed or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
