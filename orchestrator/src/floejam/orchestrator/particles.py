"""ParaView particle files: one .vtp per frame and a .pvd collection that lists the frames.

Two sources. During a run the DEM node sends every floe's state and loads at the windows that end
on a multiple of ``outputs.particles_interval_s`` (protocol kind ``floe_states``), and
:class:`ParticleSeries` writes them into the part's folder as ``<part>/particles/frame_<window>.vtp``
with ``<part>/particles.pvd`` rewritten after each frame, so the collection is whole at any
moment. The report also writes the floes of each spin-up checkpoint (the state every design
starts from), which needs the DEM component here to rebuild the model and restore the snapshot.

Point data per floe: ``radius_m`` (outer radius, core plus rim), ``thickness_m`` (twice the
rim's radius), ``axis`` (the unit normal of the floe's disk, the body z axis turned by its
orientation), ``orientation`` (the unit quaternion w, x, y, z); from a run also the floe's id,
volume, velocity, station and offset, the flow direction, and the forces on it (from other floes,
the part of that from floes upstream, from structures, the water drag, every fluid force), and
``pier_contact`` (1 + the pier pressing hardest on it, 0 none). In ParaView a Glyph filter with a
cylinder source, oriented by ``axis`` and scaled by ``radius_m``, draws the floes as disks.

The arrays are stored as base64 binary (VTK's inline "binary" format, UInt64 size headers), which
ParaView reads and :func:`read_vtp` reads back: positions and ids in double precision, the rest
in single.
"""
from __future__ import annotations

import base64
import re
import struct
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from . import checkpoint as ckpt_io


class ParticlesError(Exception):
    """The floes cannot be written; the message says why."""


def floes_of_checkpoint(checkpoint: Path, scenario_toml: Path) -> dict[str, np.ndarray]:
    """The floes of the DEM snapshot in a spin-up checkpoint, and its model time."""
    try:
        from floejam.dem.node import unpack_state
        from floejam.dem.scenario_model import model_from_scenario
        from floejam.protocol import decode
    except ImportError as exc:
        raise ParticlesError(f"the DEM component is not installed here ({exc})") from None
    saved = ckpt_io.read(checkpoint)
    if "dem" not in saved.snapshots:
        raise ParticlesError(f"{checkpoint}: holds no DEM snapshot")
    data = tomllib.loads(scenario_toml.read_text())
    model = model_from_scenario(data, None, threads=1)
    state = unpack_state(bytes(decode(saved.snapshots["dem"])["state"]))
    model.restore(state["model"])
    eng = model.engine
    q = np.asarray(eng.orientations, dtype=float).reshape(-1, 4)
    axis = axis_of(q)
    return {"t_s": np.array([saved.model_time_s]),
            "position": np.asarray(eng.positions, dtype=float).reshape(-1, 3),
            "radius_m": np.asarray(eng.core_radii, float) + np.asarray(eng.dilations, float),
            "thickness_m": 2.0 * np.asarray(eng.dilations, float),
            "axis": axis, "orientation": q}


def axis_of(q: np.ndarray) -> np.ndarray:
    """The body z axis in the world frame for unit quaternions (w, x, y, z), one per row: the
    third column of the rotation matrix."""
    w, x, y, z = np.asarray(q, dtype=float).reshape(-1, 4).T
    return np.column_stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


_VECTORS = {"orientation": ("orientation_w", "orientation_x", "orientation_y", "orientation_z"),
            "velocity_ms": ("velocity_x_ms", "velocity_y_ms", "velocity_z_ms")}
_FORCES = ("floe_contact", "upstream_contact", "structure_contact", "drag", "fluid")
_SCALARS = ("floe_id", "radius_m", "thickness_m", "volume_m3", "station_m", "offset_m",
            "pier_contact")


def frame_of_floe_states(states: Mapping[str, Sequence[float]]) -> dict[str, np.ndarray]:
    """A particle frame (``position`` and point data) from the fields of one floe_states
    message."""
    col = {k: np.asarray(v, dtype=float) for k, v in states.items()}
    frame = {"position": np.column_stack([col["x_m"], col["y_m"], col["z_m"]])}
    for k in _SCALARS:
        frame[k] = col[k]
    for name, parts in _VECTORS.items():
        frame[name] = np.column_stack([col[c] for c in parts])
    frame["axis"] = axis_of(frame["orientation"])
    frame["flow_direction"] = np.column_stack([col["flow_direction_x"], col["flow_direction_y"],
                                               np.zeros_like(col["flow_direction_x"])])
    for f in _FORCES:
        frame[f"{f}_force_N"] = np.column_stack([col[f"{f}_force_{c}_N"] for c in "xyz"])
    return frame


def _binary(values: np.ndarray) -> str:
    """VTK's inline binary: base64 of a UInt64 byte count and the raw little-endian data."""
    raw = values.tobytes()
    return base64.b64encode(struct.pack("<Q", len(raw)) + raw).decode("ascii")


def _array(name: str, values: np.ndarray, kind: str = "Float64") -> str:
    values = np.ascontiguousarray(values, dtype="<f8" if kind == "Float64" else "<f4")
    comps = 1 if values.ndim == 1 else values.shape[1]
    return (f'<DataArray type="{kind}" Name="{name}" NumberOfComponents="{comps}" '
            f'format="binary">{_binary(values)}</DataArray>')


def _int_array(name: str, values: np.ndarray) -> str:
    return (f'<DataArray type="Int64" Name="{name}" format="binary">'
            f'{_binary(np.ascontiguousarray(values, dtype="<i8"))}</DataArray>')


def write_vtp(path: Path, frame: Mapping[str, np.ndarray]) -> None:
    """One frame as a VTK PolyData file of vertices: ``frame["position"]`` (n, 3) the points,
    every other array (n,) or (n, k) point data. Positions and ids are stored in double
    precision, the rest in single (seven digits: ample for pictures and the report's averages,
    and half the size)."""
    from .runfolder import write_atomic

    pts = np.asarray(frame["position"], dtype=float).reshape(-1, 3)
    n = len(pts)
    data = [k for k in frame if k != "position" and np.asarray(frame[k]).shape[:1] == (n,)]
    vectors = ' Vectors="axis"' if "axis" in data else ""
    text = ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" '
            'byte_order="LittleEndian" header_type="UInt64">\n<PolyData>\n'
            f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" '
            'NumberOfStrips="0" NumberOfPolys="0">\n'
            f'<Points>{_array("position", pts)}</Points>\n'
            f'<PointData Scalars="radius_m"{vectors}>\n'
            + "\n".join(_array(k, np.asarray(frame[k], dtype=float),
                               "Float64" if k in _DOUBLE else "Float32") for k in data)
            + '\n</PointData>\n<Verts>'
            + _int_array("connectivity", np.arange(n)) + _int_array("offsets", np.arange(1, n + 1))
            + '</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n')
    write_atomic(path, text)


_DOUBLE = ("floe_id",)
_DATA_ARRAY = re.compile(r'<DataArray type="(Float64|Float32|Int64)" Name="([^"]+)"'
                         r'(?: NumberOfComponents="(\d+)")? format="binary">([^<]*)</DataArray>')


def read_vtp(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a file :func:`write_vtp` wrote, by name (``position`` the points)."""
    out: dict[str, np.ndarray] = {}
    for kind, name, comps, body in _DATA_ARRAY.findall(Path(path).read_text()):
        raw = base64.b64decode(body)
        (size,) = struct.unpack("<Q", raw[:8])
        a = np.frombuffer(raw[8:8 + size], dtype={"Float64": "<f8", "Float32": "<f4",
                                                  "Int64": "<i8"}[kind]).astype(
            np.int64 if kind == "Int64" else float)
        c = int(comps or 1)
        out[name] = a.reshape(-1, c) if c > 1 else a.copy()
    return out


def write_pvd(path: Path, frames: Sequence[tuple[float, str]]) -> None:
    from .runfolder import write_atomic

    rows = "".join(f'<DataSet timestep="{t!r}" part="0" file="{f}"/>\n' for t, f in frames)
    write_atomic(path, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                       f"<Collection>\n{rows}</Collection>\n</VTKFile>\n")


def read_pvd(path: Path) -> list[tuple[float, Path]]:
    """The (time, file) rows of a collection, files resolved beside it."""
    path = Path(path)
    rows = re.findall(r'<DataSet timestep="([^"]+)" part="0" file="([^"]+)"/>', path.read_text())
    return [(float(t), path.parent / f) for t, f in rows]


class ParticleSeries:
    """The particle frames of one part of a run (the spin-up or a design): each floe_states
    message with rows becomes ``particles/frame_<window>.vtp`` under ``part_dir``, and
    ``particles.pvd`` beside it lists every frame written so far."""

    def __init__(self, part_dir: Path):
        self.part_dir = Path(part_dir)
        self.frames: list[tuple[float, str]] = []

    def write(self, window: int, t_s: float, states: Mapping[str, Sequence[float]]) -> bool:
        if len(states["floe_id"]) == 0:
            return False
        name = f"particles/frame_{window:06d}.vtp"
        write_vtp(self.part_dir / name, frame_of_floe_states(states))
        self.frames.append((float(t_s), name))
        write_pvd(self.part_dir / "particles.pvd", self.frames)
        return True
