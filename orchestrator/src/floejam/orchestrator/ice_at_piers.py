"""What the particle frames of a design run say about the ice at its piers (issue 10's load
sources and thickening), computed from ``<design>/particles.pvd``.

**Solid ice per area.** A floe of outer radius R, solid volume V and unit axis a covers the plan
points d (from its centre) with |d|^2 + ((a_xy . d) / a_z)^2 <= R^2, the plan of its tilted
disk: an ellipse of area pi R^2 |a_z|. Over that ellipse it contributes V / (pi R^2 |a_z|), so
its plan integral is V. Floes tilted beyond 87 degrees (|a_z| < 0.05, on edge) are taken as at
87 degrees, so that a floe on edge does not put its volume on a line.

**Thickening before a pier.** Near field: the mean solid ice per area over the half disk within
two pier diameters of the pier's face on its upstream side (radius D/2 + 2 D about its axis,
the pier itself excluded), sampled on a 0.1 m grid. "Upstream" is against the centerline
tangent carried by the floe nearest the pier (its station is within a few metres of the pier's,
where the tangent turns by under a degree in the Buckland bend). Far field: the ice arriving,
the solid ice of the floes whose centres lie 20 m to 100 m upstream of the pier's station,
divided by the plan area they cover (overlaps counted once, on a 0.25 m grid). Both are averaged
over the (pier, frame) pairs whose far-field band holds ice; their ratio is above 1 where ice
piles up in front of the pier, below 1 where the ice before the pier is open.

**Load sources of a lodged large floe** (the seed's explanation of why the mixture loads piers
harder): a floe at least :data:`LARGE_DIAMETER_M` across, touching a pier and moving slower than
:data:`LODGED_SPEED_MS`. Along the local flow direction: the contact force from the floes whose
centres lie upstream of its own (the ice pressing on its upstream side), the water drag on it,
and the reaction of the structures (piers, bed, banks) holding it. The frames hold the forces of
the last step before each frame, so the figures are samples at the particle interval, not time
means.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from . import particles

LARGE_DIAMETER_M = 10.0        # the mixture's 15, 30 and 60 m floes, not the 3 m fill
LODGED_SPEED_MS = 0.05         # as the jam criterion's "stopped"
NEAR_DIAMETERS = 2.0           # the thickening window: two pier diameters upstream
FAR_FIELD_M = (20.0, 100.0)    # upstream of the pier's station
MIN_AXIS_Z = 0.05              # floes tilted beyond 87 degrees count as at 87 degrees


def _plan_terms(frame: dict[str, np.ndarray]):
    axis = np.asarray(frame["axis"], dtype=float)
    az = np.where(np.abs(axis[:, 2]) < MIN_AXIS_Z, np.copysign(MIN_AXIS_Z, axis[:, 2] + 0.0),
                  axis[:, 2])
    r = np.asarray(frame["radius_m"], dtype=float)
    density = np.asarray(frame["volume_m3"], dtype=float) / (math.pi * r * r * np.abs(az))
    return axis[:, :2], az, r, density


def _covered(points: np.ndarray, centre: np.ndarray, axy: np.ndarray, az: float, r: float):
    d = points - centre
    lift = (d @ axy) / az
    return np.einsum("ij,ij->i", d, d) + lift * lift <= r * r


def solid_per_area(frame: dict[str, np.ndarray], points: np.ndarray) -> np.ndarray:
    """Solid ice per plan area (m3/m2, an equivalent thickness) at each plan point (k, 2)."""
    from scipy.spatial import cKDTree

    xy = np.asarray(frame["position"], dtype=float)[:, :2]
    out = np.zeros(len(points))
    if len(xy) == 0 or len(points) == 0:
        return out
    axy, az, r, density = _plan_terms(frame)
    # only the floes whose disks can reach the points' bounding box (a pier's half disk is a few
    # metres across, the frame thousands of floes)
    lo, hi = points.min(axis=0), points.max(axis=0)
    near = np.flatnonzero(np.all((xy + r[:, None] >= lo) & (xy - r[:, None] <= hi), axis=1))
    tree = cKDTree(points)
    for i in near:
        near = tree.query_ball_point(xy[i], r[i])
        if not near:
            continue
        near = np.asarray(near)
        hit = _covered(points[near], xy[i], axy[i], az[i], r[i])
        out[near[hit]] += density[i]
    return out


def _near_points(pier_xy: np.ndarray, diameter: float, upstream: np.ndarray,
                 spacing: float = 0.1) -> np.ndarray:
    R = diameter / 2 + NEAR_DIAMETERS * diameter
    g = np.arange(-R, R + spacing / 2, spacing)
    gx, gy = np.meshgrid(g, g)
    d = np.c_[gx.ravel(), gy.ravel()]
    rr = np.einsum("ij,ij->i", d, d)
    keep = (rr <= R * R) & (rr >= (diameter / 2) ** 2) & (d @ upstream > 0)
    return pier_xy + d[keep]


def _far_field(frame: dict[str, np.ndarray], station: float, spacing: float = 0.25) -> float:
    """Solid ice per covered area of the floes 20 m to 100 m upstream of ``station``."""
    s = np.asarray(frame["station_m"], dtype=float)
    band = (s <= station - FAR_FIELD_M[0]) & (s >= station - FAR_FIELD_M[1])
    if not band.any():
        return math.nan
    xy = np.asarray(frame["position"], dtype=float)[band, :2]
    axy, az, r, _ = _plan_terms({k: np.asarray(v)[band] for k, v in frame.items()})
    cells = []
    for i in range(len(xy)):
        lo = np.floor((xy[i] - r[i]) / spacing).astype(int)
        hi = np.ceil((xy[i] + r[i]) / spacing).astype(int)
        gx, gy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
        idx = np.c_[gx.ravel(), gy.ravel()]
        hit = _covered((idx + 0.5) * spacing, xy[i], axy[i], az[i], r[i])
        cells.append(idx[hit])
    covered = np.unique(np.vstack(cells), axis=0).shape[0] * spacing * spacing
    volume = float(np.sum(np.asarray(frame["volume_m3"], dtype=float)[band]))
    return volume / covered if covered > 0 else math.nan


def _pier_frame(frame: dict[str, np.ndarray], pier_xy: np.ndarray):
    """The flow direction at a pier and its station, from the floe nearest to it."""
    xy = np.asarray(frame["position"], dtype=float)[:, :2]
    k = int(np.argmin(np.linalg.norm(xy - pier_xy, axis=1)))
    t = np.asarray(frame["flow_direction"], dtype=float)[k, :2]
    t = t / np.linalg.norm(t)
    station = float(frame["station_m"][k] + t @ (pier_xy - xy[k]))
    return t, station


def frame_at_piers(frame: dict[str, np.ndarray], piers: list[dict[str, Any]]) -> dict[str, Any]:
    """Near and far solid ice per area at each pier, and the lodged large floes, of one frame."""
    out = {"near_m": [], "far_m": [], "lodged": []}
    if len(frame.get("position", ())) == 0:
        return out
    for p in piers:
        pxy = np.array([p["x_m"], p["y_m"]], dtype=float)
        t, station = _pier_frame(frame, pxy)
        pts = _near_points(pxy, float(p["diameter_m"]), -t)
        out["near_m"].append(float(np.mean(solid_per_area(frame, pts))))
        out["far_m"].append(_far_field(frame, station))
    v = np.asarray(frame["velocity_ms"], dtype=float)
    speed = np.hypot(v[:, 0], v[:, 1])
    lodged = ((np.asarray(frame["pier_contact"]) > 0)
              & (2 * np.asarray(frame["radius_m"]) >= LARGE_DIAMETER_M)
              & (speed < LODGED_SPEED_MS))
    t = np.asarray(frame["flow_direction"], dtype=float)[:, :2]
    t = t / np.linalg.norm(t, axis=1)[:, None]

    def along(name):
        return np.einsum("ij,ij->i", np.asarray(frame[name], dtype=float)[:, :2], t)

    up, drag, held = along("upstream_contact_force_N"), along("drag_force_N"), \
        along("structure_contact_force_N")
    for i in np.flatnonzero(lodged):
        out["lodged"].append({"floe_id": int(frame["floe_id"][i]),
                              "diameter_m": float(2 * frame["radius_m"][i]),
                              "pier": int(frame["pier_contact"][i]) - 1,
                              "upstream_push_N": float(up[i]), "drag_N": float(drag[i]),
                              "structure_N": float(held[i])})
    return out


def design_at_piers(part_dir: Path, piers: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Over every particle frame of a design run: the thickening before its piers and the load
    sources of its lodged large floes; None when the run wrote no frames."""
    pvd = Path(part_dir) / "particles.pvd"
    if not pvd.is_file() or not piers:
        return None
    near, far, every, lodged, frames = [], [], [], [], 0
    for t_s, path in particles.read_pvd(pvd):
        f = frame_at_piers(particles.read_vtp(path), piers)
        frames += 1
        every += f["near_m"]
        # near and far from the piers where ice is arriving (the far-field band holds floes),
        # so that the frames before the ice comes, or after it has gone, do not dilute them
        for n, x in zip(f["near_m"], f["far_m"]):
            if math.isfinite(x):
                near.append(n)
                far.append(x)
        lodged += [dict(r, t_s=t_s) for r in f["lodged"]]
    mean = lambda v: float(np.mean(v)) if v else math.nan      # noqa: E731
    out = {"frames": frames, "pier_frames_with_ice": len(near), "near_solid_m": mean(near),
           "near_solid_max_m": max(every, default=math.nan),
           "far_solid_m": mean(far), "lodged_samples": len(lodged),
           "lodged_floes": len({r["floe_id"] for r in lodged}),
           "lodged_largest_m": max((r["diameter_m"] for r in lodged), default=math.nan),
           "upstream_push_N": mean([r["upstream_push_N"] for r in lodged]),
           "drag_N": mean([r["drag_N"] for r in lodged]),
           "structure_N": mean([r["structure_N"] for r in lodged])}
    out["thickening_ratio"] = (out["near_solid_m"] / out["far_solid_m"]
                               if out["far_solid_m"] > 0 else math.nan)
    out["push_to_drag"] = (out["upstream_push_N"] / out["drag_N"]
                           if lodged and out["drag_N"] != 0 else math.nan)
    return out
