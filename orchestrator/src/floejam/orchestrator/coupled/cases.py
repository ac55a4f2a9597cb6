"""The coupled cases of issue 9 that concern one floe's physics and the coupling itself.

Each case runs its scenario file (``scenarios/``) through :func:`.harness.run` and checks one bar
of issue 9 against a reference we did not make up; docs/notes/coupled.md describes each, with its
measured figures. Every case returns the suites' common result form.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import harness
from .harness import result

G_M_S2 = 9.81                 # the DEM's gravity (floejam.dem.scenario_model.GRAVITY_M_S2)


def _plot(figure_dir, name, draw, size=(7, 4)):
    if figure_dir is None:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=size)
    draw(ax)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    Path(figure_dir).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(figure_dir) / name, dpi=110)
    plt.close(fig)
    return name


def _flow_at(flow: harness.FlowSnapshot, stations_m: np.ndarray, s_m: np.ndarray):
    """Section velocity U and surface slope S at stations ``s_m``, formed as the DEM forms them
    (docs/fluid_forces.md, "In the engine"): linear in station between sections, the slope from
    central differences of the stage (one-sided at the ends)."""
    out = flow.outputs
    u = np.interp(s_m, stations_m, out["under_ice_velocity_ms"])
    slope = np.interp(s_m, stations_m, -np.gradient(flow.stage_m, stations_m))
    return u, slope


# ------------------------------------------------------------------------ coupled.terminal_drift
DRIFT_SOURCE = ("force balance of a level floe on the hydrostatic sloped surface: the horizontal "
                "buoyancy m g S (docs/fluid_forces.md, Hydrostatics) against the tangential drag "
                "0.5 rho_w C_t A (v - U)^2 (seed eq. 5, White 1979 coefficient), so "
                "v = U + sqrt(2 m g S / (rho_w C_t A)); U and S from the flow model at the floe")


def terminal_drift(figure_dir=None, full=False):
    """Floes released in open water on a sloping reach reach the speed at which the drag of the
    water balances the downslope component of their weight, within 2 %.

    The floes' own displaced water makes small waves in the flow as they cross the section bins,
    so U and S at a floe fluctuate from window to window; the balance is taken on averages over
    the last ``average_s`` of the drift: the floe's mean slip <v - U> against
    sqrt(2 m g <S> / (rho_w C_t A)), <S> the mean slope at the floe (the mean drag balances the
    mean downslope force once the floe no longer accelerates on average)."""
    work = harness.workdir_for("coupled.terminal_drift")
    duration, average_s = 300.0, 150.0
    res = harness.run("open_water_drift", {"run.duration_s": duration}, workdir=work,
                      probe=lambda state, w, t, design: design == "baseline")
    if res.status != "DONE":
        return harness.failed_run(res, DRIFT_SOURCE)
    fluid = res.scenario.get("fluid", {})
    rho_w = float(fluid.get("water_density_kg_m3", 1000.0))
    c_t = float(fluid.get("drag_tangential", 0.1))
    k = 0.5 if fluid.get("drag_convention", "standard") == "standard" else 1.0
    stations = res.sections["baseline"][min(res.sections["baseline"])]["station_m"]
    t0 = res.transition_time_s("CHECKPOINT")
    history = []
    for p in res.probes:
        f = p.floes
        order = np.argsort(f.ids)
        keep = order[[int(f.ids[i]) not in f.out for i in order]]
        s = f.positions_m[keep, 0]
        u, slope = _flow_at(p.flow, stations, s)
        # open water beside the floes: the section velocity of the nearest ice-free section
        open_u = p.flow.outputs["velocity_ms"]
        history.append({"t_s": p.t_s - t0, "ids": f.ids[keep], "v_ms": f.velocities_ms[keep, 0],
                        "u_ms": u, "slope": slope, "mass": f.masses_kg[keep],
                        "area": math.pi * f.radii_m[keep] ** 2,
                        "open_u_ms": float(np.max(open_u))})
    late = [h for h in history if h["t_s"] >= duration - average_s - 1e-9]
    if not late or any(len(h["ids"]) != len(late[0]["ids"]) for h in late):
        return result(None, None, None, 0.02, False, DRIFT_SOURCE,
                      {"failure": "floes left the reach during the averaging interval",
                       "run_folder": str(res.folder)})
    v = np.mean([h["v_ms"] for h in late], axis=0)
    u = np.mean([h["u_ms"] for h in late], axis=0)
    slope = np.mean([h["slope"] for h in late], axis=0)
    mass, area = late[0]["mass"], late[0]["area"]
    slip_ref = np.sqrt(mass * G_M_S2 * np.maximum(slope, 0.0) / (k * rho_w * c_t * area))
    v_ref = u + slip_ref
    rel = np.abs(v - v_ref) / v_ref
    worst = int(np.argmax(rel))
    faster = bool(np.all(v > u))
    open_u = float(np.mean([h["open_u_ms"] for h in late]))
    tol = 0.02
    details = {
        "floes": int(v.size), "drift_s": duration, "averaged_over_last_s": average_s,
        "mean_floe_speed_ms": v.tolist(), "terminal_speed_ms": v_ref.tolist(),
        "mean_water_speed_at_floe_ms": u.tolist(), "mean_surface_slope_at_floe": slope.tolist(),
        "slip_measured_ms": (v - u).tolist(), "slip_reference_ms": slip_ref.tolist(),
        "slope_fluctuation_at_floe_rms": float(np.std([h["slope"] for h in late])),
        "faster_than_the_water_they_see": faster,
        "open_water_section_velocity_ms": open_u,
        "faster_than_open_water": bool(np.all(v > open_u)),
        "run_folder": str(res.folder), "wall_s": round(res.wall_s, 1)}

    def draw(ax):
        t = [h["t_s"] for h in history]
        ax.plot(t, [h["v_ms"].mean() for h in history], "-", label="floes (mean speed)")
        ax.plot(t, [h["u_ms"].mean() for h in history], ":", label="water at the floes (U)")
        ax.axhline(float(v_ref.mean()), color="k", ls="--", lw=0.8,
                   label="terminal speed from <U>, <S>")
        ax.axhline(open_u, color="C2", ls="-.", lw=0.8, label="open-water section velocity")
        ax.set_xlabel("time since release (s)")
        ax.set_ylabel("streamwise speed (m/s)")
        ax.set_title("coupled.terminal_drift")
        ax.legend()

    return result(float(v[worst]), float(v_ref[worst]), float(rel[worst]), tol,
                  rel[worst] <= tol and faster, DRIFT_SOURCE, details,
                  _plot(figure_dir, "coupled_terminal_drift.png", draw))


# ------------------------------------------------------------------------ coupled.heave_tracks_stage
HEAVE_SOURCE = ("Archimedes: a level floe at rest floats at the draft d where rho_w V_sub(d) = m, "
                "V_sub the exact volume of its solid (a disk of radius R1 dilated by a sphere of "
                "radius R2) below the water plane, in closed form from its horizontal slices and "
                "solved here by bisection (not the engine's routine); the local stage is the one "
                "the DEM reaches at the end of the window, at the floe's station (seed section "
                "2.3, step 6: vertical drag from d(stage)/dt)")


def level_floe_volume_below_m3(draft_m: float, core_radius_m: float, dilation_m: float) -> float:
    """Volume of a level floe below a horizontal plane ``draft_m`` above its bottom. At height y
    from the mid-plane the floe's horizontal section is a disk of radius R1 + sqrt(R2^2 - y^2),
    so with u = draft - R2 (clipped to the solid)

        V = pi int_{-R2}^{u} (R1 + sqrt(R2^2 - y^2))^2 dy
          = pi [(R1^2 + R2^2)(u + R2) - (u^3 + R2^3) / 3
                + R1 (u sqrt(R2^2 - u^2) + R2^2 asin(u / R2) + pi R2^2 / 2)],

    whose value at u = R2 is Pappus's volume of the whole solid."""
    r1, r2 = float(core_radius_m), float(dilation_m)
    u = min(max(float(draft_m) - r2, -r2), r2)
    return math.pi * ((r1 ** 2 + r2 ** 2) * (u + r2) - (u ** 3 + r2 ** 3) / 3.0
                      + r1 * (u * math.sqrt(max(r2 ** 2 - u ** 2, 0.0))
                              + r2 ** 2 * math.asin(u / r2) + 0.5 * math.pi * r2 ** 2))


def level_floe_equilibrium_draft_m(mass_kg: float, core_radius_m: float, dilation_m: float,
                                   water_density_kg_m3: float) -> float:
    """Draft of a level floe at rest on still water: rho_w V_sub(d) = m, by bisection on
    [0, 2 R2] (V_sub increases with d); a floe too heavy to float is refused."""
    target = float(mass_kg) / float(water_density_kg_m3)
    lo, hi = 0.0, 2.0 * float(dilation_m)
    if level_floe_volume_below_m3(hi, core_radius_m, dilation_m) < target:
        raise ValueError(f"a floe of {mass_kg:g} kg (R1 {core_radius_m:g} m, R2 {dilation_m:g} m) "
                         f"does not float in water of {water_density_kg_m3:g} kg/m3")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if level_floe_volume_below_m3(mid, core_radius_m, dilation_m) < target:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * max(1.0, hi):
            break
    return 0.5 * (lo + hi)


def _bessel_j1(x: float) -> float:
    """J1(x) by its power series (x of a few units here: 40 terms are far beyond round-off)."""
    term, total = 0.5 * x, 0.0
    for m in range(40):
        total += term
        term *= -(0.5 * x) ** 2 / ((m + 1) * (m + 2))
    return total


def quasi_steady_lag_m(mass_kg: float, core_radius_m: float, dilation_m: float,
                       water_density_kg_m3: float, stage_rate_m_s: float) -> float:
    """How far a level floe lags a surface rising steadily at ``stage_rate_m_s`` when its heave
    is damped against still water (no vertical water velocity): the linear damping B_33 of
    docs/fluid_forces.md at the floe's heave frequency, B_33 = rho omega k A_wp^2 / 2
    [2 J1(k a_w) / (k a_w)]^2 with k = omega^2 / g, a_w = sqrt(A_wp / pi), omega^2 the
    waterplane stiffness rho g A_wp over the mass plus the deep-water heave added mass
    (4/3) rho a^3 (a the plan radius), balanced by the stiffness: lag = B_33 rate / (rho g A_wp).
    The quadratic drag on the slip is left out (of order 1e-5 of it here)."""
    rho, r1, r2 = float(water_density_kg_m3), float(core_radius_m), float(dilation_m)
    d = level_floe_equilibrium_draft_m(mass_kg, r1, r2, rho)
    u = d - r2
    r_w = r1 + math.sqrt(max(r2 ** 2 - u ** 2, 0.0))
    a_wp = math.pi * r_w ** 2
    stiffness = rho * G_M_S2 * a_wp
    omega = math.sqrt(stiffness / (mass_kg + 4.0 / 3.0 * rho * (r1 + r2) ** 3))
    k = omega ** 2 / G_M_S2
    x = k * r_w
    b33 = rho * omega * k * a_wp ** 2 / 2.0 * (2.0 * _bessel_j1(x) / x) ** 2
    return b33 * stage_rate_m_s / stiffness


def _heave_probe(flow_model, dem_model) -> dict:
    """What a heave probe needs from the restored DEM beyond the floe states: every floe's
    station (the engine's own channel map), its tilt, and the floe contacts."""
    eng = dem_model.engine
    station, _ = eng.floe_stations()
    q = np.array(eng.orientations, dtype=float)
    # the floe axis is body z; its vertical component is cos(tilt) = 1 - 2 (x^2 + y^2)
    cos_tilt = np.clip(1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1.0, 1.0)
    return {"station_m": np.array(station, dtype=float), "tilt_rad": np.arccos(np.abs(cos_tilt)),
            "contacts": int(len(eng.contacts()["id_a"]))}


def _rise_of(series) -> tuple[float, float, float]:
    """(start, end, height) of the rise in a downstream stage hydrograph [[t, stage], ...]: from
    the last point at the initial stage to the last point."""
    t = [float(p[0]) for p in series]
    z = [float(p[1]) for p in series]
    start = max(t[i] for i in range(len(t)) if z[i] == z[0])
    return start, t[-1], z[-1] - z[0]


def _draft_history(res: harness.CoupledResult, rho_w: float) -> list[dict]:
    """Per probe taken while the floes were held: each floe's draft (local stage the DEM used
    minus the height of the floe's bottom, centre minus R2) less its equilibrium draft."""
    eq: dict[int, float] = {}
    out = []
    for p in res.probes:
        f = p.floes
        if f is None or f.stage_used_m is None or p.extra is None or not len(f.ids):
            continue
        core = f.radii_m - f.dilations_m
        for i, fid in enumerate(f.ids.tolist()):
            if fid not in eq:
                eq[fid] = level_floe_equilibrium_draft_m(float(f.masses_kg[i]), float(core[i]),
                                                         float(f.dilations_m[i]), rho_w)
        stage = np.interp(p.extra["station_m"], p.flow.stations_m, f.stage_used_m)
        flow_stage = np.interp(p.extra["station_m"], p.flow.stations_m, p.flow.stage_m)
        error = stage - (f.positions_m[:, 2] - f.dilations_m) \
            - np.array([eq[i] for i in f.ids.tolist()])
        out.append({"t_s": p.t_s, "state": p.state, "ids": f.ids.copy(),
                    "diameter_m": 2.0 * f.radii_m, "stage_m": stage,
                    "mass_kg": f.masses_kg.copy(), "core_m": core, "dilation_m": f.dilations_m,
                    "error_m": error,
                    "vz_ms": f.velocities_ms[:, 2].copy(), "tilt_rad": p.extra["tilt_rad"],
                    "contacts": p.extra["contacts"],
                    "error_vs_flow_stage_m": error + flow_stage - stage,
                    "flow_stage_m": flow_stage})
    return out


def heave_tracks_stage(figure_dir=None, full=False):
    """Held horizontally while the downstream stage rises 0.5 m in 60 s, every floe's draft stays
    within 2 cm of its equilibrium draft under the local stage; without the vertical drag (the
    water's vertical velocity d(stage)/dt in the drag and the radiation damping) the largest
    floes lag by more, more than with it and more than the small floes."""
    work = harness.workdir_for("coupled.heave_tracks_stage")
    runs = {}
    for label, drag in (("with_vertical_drag", True), ("without_vertical_drag", False)):
        r = harness.run("held_heave", {"fluid.vertical_drag": drag}, workdir=work, label=label,
                        probe=lambda state, w, t, design: state == "VERTICAL",
                        probe_extra=_heave_probe)
        if r.status != "DONE":
            return harness.failed_run(r, HEAVE_SOURCE)
        runs[label] = r
    scen = runs["with_vertical_drag"].scenario
    rho_w = float(scen.get("fluid", {}).get("water_density_kg_m3", 1000.0))
    rise_from, rise_to, rise_m = _rise_of(scen["flow"]["downstream"]["stage_series"])
    tol = 0.02
    summary, series = {}, {}
    for label, r in runs.items():
        held_to = r.transition_time_s("VERTICAL")
        hist = _draft_history(r, rho_w)
        if held_to < rise_to or not hist:
            return result(None, 0.0, None, tol, False, HEAVE_SOURCE,
                          {"failure": f"{label}: the floes were held until {held_to:g} s, the "
                           f"rise ends at {rise_to:g} s; {len(hist)} probes while held",
                           "run_folder": str(r.folder)})
        checked = [h for h in hist if h["t_s"] >= rise_from - 1e-9]
        before = [h for h in hist if h["t_s"] < rise_from - 1e-9]
        d = checked[0]["diameter_m"]
        mass, core, r2 = checked[0]["mass_kg"], checked[0]["core_m"], checked[0]["dilation_m"]
        classes = sorted({round(float(x), 3) for x in d})
        per_class = {}
        for c in classes:
            sel = np.isclose(d, c)
            worst = [float(np.max(np.abs(h["error_m"][sel]))) for h in checked]
            k = int(np.argmax(worst))
            signed = checked[k]["error_m"][sel]
            per_class[f"{c:g}"] = {
                "floes": int(sel.sum()), "max_abs_draft_error_m": worst[k],
                "at_t_s": checked[k]["t_s"],
                "signed_error_there_m": float(signed[np.argmax(np.abs(signed))]),
                "max_abs_draft_error_in_rise_m": max(
                    (w for w, h in zip(worst, checked) if h["t_s"] <= rise_to + 1e-9),
                    default=None),
                "max_abs_draft_error_before_rise_m": max(
                    (float(np.max(np.abs(h["error_m"][sel]))) for h in before), default=None),
                # the same against the flow model's own stage at the end of the window, which the
                # DEM reaches only by extrapolation under the Jacobi coupling
                "max_abs_draft_error_vs_flow_stage_m": max(
                    float(np.max(np.abs(h["error_vs_flow_stage_m"][sel]))) for h in checked),
                # what a linear damping against still water gives at the nominal rise rate: the
                # size of the lag without the vertical water velocity
                "quasi_steady_lag_damped_against_still_water_m": quasi_steady_lag_m(
                    float(mass[sel][0]), float(core[sel][0]), float(r2[sel][0]), rho_w,
                    rise_m / (rise_to - rise_from))}
            series.setdefault(label, {})[c] = ([h["t_s"] for h in checked], worst)
        stage_change = [float(np.max(h["stage_m"]) - np.min(h["stage_m"])) for h in checked]
        rise_at_floes = checked[-1]["stage_m"] - checked[0]["stage_m"]
        summary[label] = {
            "per_diameter_m": per_class,
            "max_abs_draft_error_m": max(v["max_abs_draft_error_m"] for v in per_class.values()),
            "held_from_s": r.transition_time_s("ICE_PLACED"), "held_until_s": held_to,
            "probes_checked": len(checked), "probes_before_rise": len(before),
            "stage_rise_at_floes_m": [float(np.min(rise_at_floes)), float(np.max(rise_at_floes))],
            "stage_spread_over_floes_max_m": max(stage_change),
            "dem_stage_minus_flow_stage_at_floes_max_m": max(
                float(np.max(np.abs(h["stage_m"] - h["flow_stage_m"]))) for h in checked),
            "max_tilt_rad": max(float(np.max(h["tilt_rad"])) for h in checked),
            "max_floe_contacts": max(h["contacts"] for h in hist),
            "run_folder": str(r.folder), "wall_s": round(r.wall_s, 1)}
    w, wo = summary["with_vertical_drag"], summary["without_vertical_drag"]
    big = max(w["per_diameter_m"], key=float)
    small = min(w["per_diameter_m"], key=float)
    big_with = w["per_diameter_m"][big]["max_abs_draft_error_m"]
    big_without = wo["per_diameter_m"][big]["max_abs_draft_error_m"]
    small_without = wo["per_diameter_m"][small]["max_abs_draft_error_m"]
    lag_more = big_without > big_with and big_without > small_without
    passed = (w["max_abs_draft_error_m"] <= tol and len(w["per_diameter_m"]) >= 2
              and w["max_floe_contacts"] == 0 and wo["max_floe_contacts"] == 0 and lag_more)
    details = {"downstream_rise": {"from_s": rise_from, "to_s": rise_to, "height_m": rise_m},
               "checked_from_s": rise_from, **summary,
               "largest_diameter_m": float(big), "largest_floes_lag_more_without": lag_more,
               "wall_s": round(sum(r.wall_s for r in runs.values()), 1)}

    def draw(ax):
        for label, style in (("with_vertical_drag", "-"), ("without_vertical_drag", "--")):
            for j, (c, (t, worst)) in enumerate(sorted(series[label].items(), reverse=True)):
                ax.plot(t, worst, f"C{j}{style}",
                        label=f"{c:g} m floes, {label.replace('_', ' ')}")
        ax.axhline(tol, color="k", lw=0.8, ls=":", label="2 cm")
        ax.axvspan(rise_from, rise_to, color="0.9", zorder=0)
        ax.set_xlabel("model time (s); shaded: the downstream stage rises")
        ax.set_ylabel("max |draft - equilibrium draft| (m)")
        ax.set_title("coupled.heave_tracks_stage")
        ax.legend(fontsize=7)

    bound_without = max(big_with, small_without)
    return result({"max_abs_draft_error_m": w["max_abs_draft_error_m"],
                   "largest_floes_without_vertical_drag_m": big_without},
                  {"max_abs_draft_error_m": 0.0,
                   "largest_floes_without_vertical_drag_m": f"> {bound_without:.4g}"},
                  w["max_abs_draft_error_m"], tol, passed, HEAVE_SOURCE, details,
                  _plot(figure_dir, "coupled_heave_tracks_stage.png", draw))


# ------------------------------------------------------------------------ coupled.conservation
CONSERVATION_SOURCE = ("bookkeeping identity: floes in the reach + passed downstream + removed at "
                       "a bank or upstream = floes placed, and the engine holds exactly the floes "
                       "in the reach; water: continuity, V_w(t) - V_w(t0) = integral of "
                       "(Q_in - Q_out) dt (the flow model's own volume and boundary inflow)")


def conservation(figure_dir=None, full=False):
    """Through a run in which ice drifts out past the downstream end: floe counts add up exactly
    in every window, the engine holds only the floes in the reach, and the flow model's water
    volume changes by its net inflow to 1e-8 relative."""
    work = harness.workdir_for("coupled.conservation")
    res = harness.run("ice_leaving", workdir=work,
                      probe=lambda state, w, t, design: w == 0 or round(t) % 10 == 0)
    if res.status != "DONE":
        return harness.failed_run(res, CONSERVATION_SOURCE)
    rows = [r for part in res.metrics.values() for r in part]
    worst_count = max(abs(r["floes_placed"] - r["floes_in_reach"] - r["floes_passed_downstream"]
                          - r["floes_removed_bank"] - r["floes_removed_upstream"]) for r in rows)
    final = res.metrics["baseline"][-1]
    in_reach = {(part, int(r["window"])): int(r["floes_in_reach"])
                for part, rs in res.metrics.items() for r in rs}
    engine_extra = []
    for p in res.probes:
        # the engine holds exactly the floes the bookkeeping has in the reach at that window
        reach = in_reach[(p.design or "spinup", p.window)]
        engine_extra.append(abs(len(p.floes.ids) - reach)
                            + sum(1 for i in p.floes.ids if int(i) in p.floes.out))
    first = res.probes[0]
    volume_errors = []
    for p in res.probes[1:]:
        change = p.flow.water_volume_m3 - first.flow.water_volume_m3
        inflow = p.flow.net_inflow_m3 - first.flow.net_inflow_m3
        volume_errors.append(abs(change - inflow) / p.flow.water_volume_m3)
    worst_volume = max(volume_errors)
    passed_any = final["floes_passed_downstream"] > 0
    ok_counts = worst_count == 0 and passed_any
    ok_engine = max(engine_extra) == 0
    tol = 1e-8
    details = {
        "floes_placed": int(final["floes_placed"]),
        "floes_in_reach_at_end": int(final["floes_in_reach"]),
        "floes_passed_downstream": int(final["floes_passed_downstream"]),
        "floes_removed_bank": int(final["floes_removed_bank"]),
        "floes_removed_upstream": int(final["floes_removed_upstream"]),
        "windows_checked": len(rows), "worst_count_mismatch": worst_count,
        "floes_out_of_the_reach_still_in_the_engine_worst": int(max(engine_extra)),
        "volume_probes": len(volume_errors),
        "water_volume_m3": first.flow.water_volume_m3,
        "worst_relative_volume_error": worst_volume,
        "run_folder": str(res.folder), "wall_s": round(res.wall_s, 1)}
    return result({"count_mismatch": worst_count, "relative_volume_error": worst_volume,
                   "out_of_reach_floes_in_engine": int(max(engine_extra))},
                  {"count_mismatch": 0, "relative_volume_error": 0.0,
                   "out_of_reach_floes_in_engine": 0},
                  worst_volume, {"count_mismatch": 0, "relative_volume_error": tol},
                  ok_counts and ok_engine and worst_volume <= tol, CONSERVATION_SOURCE, details)


# ------------------------------------------------------------------------ coupled.spinup_quiet
QUIET_SOURCE = ("seed section 2.3 (Hopkins & Daly): the staged spin-up introduces the ice without "
                "a transient; reference stage: the flow model's direct steady solution for the ice "
                "state of the same window, the ice moving at its velocity and so carrying the water "
                "it displaces (continuity d(Q + A_d U_i)/dx = 0)")


def _steady_departure(flow_model, dem_model, memo):
    """At a probe: the largest |stage - steady stage| over the sections against two steady
    states for the ice the flow model holds in that window (Newton on the steady equations, from
    the previous probe's steady solution, else from the model's own first guess, else from the
    current state): "moving", the stage steady while the ice moves as the statistics say, so the
    ice carries the water it displaces (d(Q + f)/dx = 0, f = displaced area x ice velocity; the
    same as "still" while the ice is held); "still", the ice at rest (dQ/dx = 0). None for one
    whose solve converges from no start."""
    from floejam.hydraulics.solver import ConvergenceError

    m = flow_model
    q0 = np.full(m.n, float(m.q[0]))
    out = {}
    transport = m.scheme.displaced_transport(m.ice)
    if not transport.any():
        transport = None  # held ice: the two steady states are one, solved once below
    for key, flux in (("moving", transport), ("still", None)):
        if key == "still" and transport is None:
            memo["still"], out["still"] = memo.get("moving"), out["moving"]
            break
        starts = []
        if memo.get(key) is not None and memo[key].shape == m.z.shape:
            starts.append((memo[key], q0))
        starts += [None, (m.z.copy(), q0)]
        out[key] = None
        for start in starts:
            z_start, q_start = _first_guess(m) if start is None else (start[0].copy(), start[1].copy())
            try:
                z, _, _, _ = m.scheme.newton(z_start, q_start, m.ice, m.t, 1.0, 1.0, None, None, True,
                                             "in the steady solve of a probe", transport=flux)
            except ConvergenceError:
                continue
            memo[key] = z
            out[key] = float(np.max(np.abs(m.z - z)))
            break
    return out


def _first_guess(m):
    """The flow model's own first guess of its direct steady solve (HydraulicModel._steady)."""
    q0 = float(m.q[0])
    z_end = m._boundary_stage_guess(q0, m.ice)
    bed = m.tables.bed_m
    z = np.minimum(bed + max(z_end - bed[-1], 1e-3), m.tables.top_m - 1e-6)
    return z, np.full(m.n, q0)


def _stage_departure(res: harness.CoupledResult, t_from: float, t_to: float, key: str = "moving"):
    """(t, departure from the `key` steady state) of the probes in [t_from, t_to] whose steady
    solve converged, and how many did not converge."""
    series, failed = [], 0
    for p in res.probes:
        if not (t_from - 1e-9 <= p.t_s <= t_to + 1e-9):
            continue
        if p.extra is None or p.extra.get(key) is None:
            failed += 1
        else:
            series.append((p.t_s, p.extra[key]))
    return series, failed


def _layout_disturbance(res: harness.CoupledResult, t_place: float, t_end: float) -> float:
    """RMS change of the floes' positions relative to the patch centroid between the placement
    and ``t_end`` (metres): how much the layout itself changed, apart from the drift."""
    def rel(p):
        f = p.floes
        keep = np.array([int(i) not in f.out for i in f.ids], dtype=bool)
        xy = f.positions_m[keep, :2]
        return dict(zip(np.asarray(f.ids)[keep].tolist(), (xy - xy.mean(axis=0)).tolist()))

    first = min((p for p in res.probes if p.t_s >= t_place - 1e-9), key=lambda p: p.t_s)
    last = max((p for p in res.probes if p.t_s <= t_end + 1e-9), key=lambda p: p.t_s)
    a, b = rel(first), rel(last)
    common = sorted(set(a) & set(b))
    d = np.array([np.subtract(b[i], a[i]) for i in common])
    return float(np.sqrt(np.mean(np.sum(d ** 2, axis=1)))) if len(common) else float("nan")


def spinup_quiet(figure_dir=None, full=False):
    """The staged spin-up keeps the stage within 2 cm of the direct steady solution for the
    current ice through the ramp and the release; the same ice introduced abruptly makes a
    transient at least ten times larger and moves the floes' layout."""
    work = harness.workdir_for("coupled.spinup_quiet")
    # the staged run is probed every other window (its stage changes slowly), the abrupt run
    # every window; each probe solves the steady state for that window's ice
    staged = harness.run("staged_ramp", workdir=work, label="staged",
                         probe=lambda state, w, t, design: state != "HYDRO_STEADY" and w % 2 == 0,
                         probe_extra=lambda fm, dm, memo={}: _steady_departure(fm, dm, memo))
    abrupt = harness.run("staged_ramp", {"spinup.procedure": "abrupt"}, workdir=work,
                         label="abrupt", probe=lambda state, w, t, design: state != "HYDRO_STEADY",
                         probe_extra=lambda fm, dm, memo={}: _steady_departure(fm, dm, memo))
    for r in (staged, abrupt):
        if r.status != "DONE":
            return harness.failed_run(r, QUIET_SOURCE)
    after_release_s = 60.0
    # staged: from the start of the ramp to a minute after the release
    s_from = staged.transition_time_s("VERTICAL")
    s_release = staged.transition_time_s("RELEASED")
    s_series, s_failed = _stage_departure(staged, s_from, s_release + after_release_s)
    # abrupt: from the placement to a minute after the release (which follows the placement)
    a_from = abrupt.transition_time_s("HYDRO_STEADY")
    a_release = abrupt.transition_time_s("ICE_PLACED")
    a_series, a_failed = _stage_departure(abrupt, a_from, a_release + after_release_s)
    s_worst = max(v for _, v in s_series)
    a_worst = max(v for _, v in a_series)
    # the same against the steady state for ice at rest (the reference before the ice's transport
    # of its displaced water was counted), reported beside
    s_still, _ = _stage_departure(staged, s_from, s_release + after_release_s, "still")
    a_still, _ = _stage_departure(abrupt, a_from, a_release + after_release_s, "still")
    s_layout = _layout_disturbance(staged, s_release, s_release + after_release_s)
    a_layout = _layout_disturbance(abrupt, a_release, a_release + after_release_s)
    ratio = a_worst / s_worst if s_worst > 0 else float("inf")
    tol_m = 0.02
    passed = s_worst <= tol_m and ratio >= 10.0
    s_ramp_end = staged.transition_time_s("POROSITY_RAMP")

    def worst_in(series, lo, hi):
        vals = [v for t, v in series if lo - 1e-9 <= t <= hi + 1e-9]
        return max(vals) if vals else None

    details = {
        "staged_max_stage_departure_by_phase_m": {
            "porosity_ramp": worst_in(s_series, s_from, s_ramp_end),
            "settled": worst_in(s_series, s_ramp_end, s_release),
            "after_release": worst_in(s_series, s_release, s_release + after_release_s)},
        "staged_max_stage_departure_m": s_worst, "abrupt_max_stage_departure_m": a_worst,
        "against_ice_at_rest": {
            "staged_after_release_m": worst_in(s_still, s_release, s_release + after_release_s),
            "staged_max_m": max((v for _, v in s_still), default=None),
            "abrupt_max_m": max((v for _, v in a_still), default=None)},
        "ratio_abrupt_to_staged": ratio, "required_ratio": 10.0,
        "probes_compared_staged": len(s_series), "probes_compared_abrupt": len(a_series),
        "probes_whose_steady_solve_did_not_converge": {"staged": s_failed, "abrupt": a_failed},
        "porosity_ramp_s": float(staged.scenario["spinup"]["porosity_ramp_s"]),
        "staged_window_s": [s_from, s_release + after_release_s],
        "abrupt_window_s": [a_from, a_release + after_release_s],
        "layout_rms_displacement_staged_m": s_layout,
        "layout_rms_displacement_abrupt_m": a_layout,
        "floes": int(staged.metrics["spinup"][-1]["floes_placed"]),
        "run_folders": [str(staged.folder), str(abrupt.folder)],
        "wall_s": round(staged.wall_s + abrupt.wall_s, 1)}

    def draw(ax):
        ax.semilogy([t - s_from for t, _ in s_series], [max(v, 1e-6) for _, v in s_series],
                    label="staged (from the end of VERTICAL)")
        ax.semilogy([t - a_from for t, _ in a_series], [max(v, 1e-6) for _, v in a_series],
                    label="abrupt (from the placement)")
        ax.axhline(tol_m, color="k", ls="--", lw=0.8, label="2 cm")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("max |stage - steady stage| (m)")
        ax.set_title("coupled.spinup_quiet")
        ax.legend()

    return result(s_worst, 0.0, s_worst, tol_m, passed, QUIET_SOURCE, details,
                  _plot(figure_dir, "coupled_spinup_quiet.png", draw))


# ------------------------------------------------------------------------ coupled.window_convergence
WINDOW_SOURCE = ("Richardson's observed order from three coupling windows in ratio 2 (Roache, "
                 "Verification and Validation in Computational Science and Engineering, 1998): "
                 "p = log2(|u_h - u_h/2| / |u_h/2 - u_h/4|); an explicit (Jacobi) coupling is "
                 "first order in the window")
#: The coupling windows run (s), halving. The issue's 1, 0.5 and 0.25 s show that the runs
#: converge; the observed order is judged on the three finest, which are in the asymptotic range
#: (docs/notes/coupled.md: the two coarser triples are not).
WINDOWS_S = (1.0, 0.5, 0.25, 0.125, 0.0625)
#: The flow's time step in every run: the finest window, so that every window is a whole number
#: of flow steps and only the coupling window changes between runs.
WINDOW_FLOW_STEP_S = 0.0625


def window_convergence(figure_dir=None, full=False):
    """Stage and floe trajectories of a collision-free scene under a flood wave converge as the
    coupling window halves from 1 s to 0.0625 s; the observed order of each triple of windows is
    reported, and the finest triple's must be first order (an explicit coupling's) within 0.1."""
    work = harness.workdir_for("coupled.window_convergence")
    windows = WINDOWS_S
    runs = {}
    for h in windows:
        # The spin-up's states end on per-window criteria, so with the staged procedure the
        # release would come at a different model time for each window. The abrupt procedure
        # with HYDRO_STEADY confirmed over 4 s places the floes at t = 4 s in every run and lets
        # them go at once; from then on the runs differ only in the coupling window.
        r = harness.run("flood_wave_drift", {"coupling.window_s": h,
                                             "flow.time_step_s": WINDOW_FLOW_STEP_S,
                                             "spinup.procedure": "abrupt",
                                             "spinup.hydro_steady_confirm_windows": round(4 / h)},
                        workdir=work,
                        label=f"window_{h:g}".replace(".", "p"),
                        probe=lambda state, w, t, design: design == "baseline"
                        and abs(t / 10.0 - round(t / 10.0)) < 1e-9)
        if r.status != "DONE":
            return harness.failed_run(r, WINDOW_SOURCE)
        runs[h] = r

    def stage_at(r):
        t, z = r.section_series("baseline", "stage_m")
        return {round(float(a), 6): zz for a, zz in zip(t, z)}

    def floes_at(r):
        return {round(p.t_s, 6): dict(zip(np.asarray(p.floes.ids).tolist(),
                                          p.floes.positions_m.tolist())) for p in r.probes}

    st = {h: stage_at(runs[h]) for h in windows}
    fl = {h: floes_at(runs[h]) for h in windows}
    times = sorted(set.intersection(*(set(st[h]) for h in windows)))
    ptimes = sorted(set.intersection(*(set(fl[h]) for h in windows)))
    if not times or not ptimes:
        return result(None, 1.0, None, None, False, WINDOW_SOURCE,
                      {"failure": "the runs share no output time"})

    def stage_diff(a, b):
        return float(max(np.max(np.abs(st[a][t] - st[b][t])) for t in times))

    def floe_diff(a, b):
        worst = 0.0
        for t in ptimes:
            ids = set(fl[a][t]) & set(fl[b][t])
            for i in ids:
                worst = max(worst, float(np.linalg.norm(np.subtract(fl[a][t][i], fl[b][t][i]))))
        return worst

    pairs = list(zip(windows, windows[1:]))
    d_stage = [stage_diff(a, b) for a, b in pairs]
    d_floe = [floe_diff(a, b) for a, b in pairs]

    def order(d, k):
        return math.log2(d[k] / d[k + 1]) if d[k + 1] > 0 else float("inf")

    triples = [windows[k:k + 3] for k in range(len(windows) - 2)]
    p_stage = [order(d_stage, k) for k in range(len(triples))]
    p_floe = [order(d_floe, k) for k in range(len(triples))]
    # the differences shrink with every halving of the window (convergence), and on the finest
    # triple the order is an explicit coupling's first order; 0.1 allows for the scatter of an
    # order taken from max-norm differences of three runs, none of them exact
    expected, slack = 1.0, 0.1
    converges = all(x > y for x, y in zip(d_stage, d_stage[1:])) and \
        all(x > y for x, y in zip(d_floe, d_floe[1:]))
    passed = converges and min(p_stage[-1], p_floe[-1]) >= expected - slack
    details = {
        "windows_s": list(windows), "flow_time_step_s": WINDOW_FLOW_STEP_S,
        "stage_times_compared": len(times), "floe_times_compared": len(ptimes),
        "max_stage_difference_m": {f"{a:g} vs {b:g}": d for (a, b), d in zip(pairs, d_stage)},
        "max_floe_position_difference_m": {f"{a:g} vs {b:g}": d
                                           for (a, b), d in zip(pairs, d_floe)},
        "observed_order_stage": {", ".join(f"{w:g}" for w in tr): p
                                 for tr, p in zip(triples, p_stage)},
        "observed_order_floes": {", ".join(f"{w:g}" for w in tr): p
                                 for tr, p in zip(triples, p_floe)},
        "differences_shrink_with_every_halving": converges,
        "order_judged_on_windows_s": list(triples[-1]),
        "reference_solution": "none: Richardson from the runs' differences",
        "run_folders": [str(runs[h].folder) for h in windows],
        "wall_s": round(sum(r.wall_s for r in runs.values()), 1)}

    def draw(ax):
        ax.loglog([b for _, b in pairs], d_stage, "o-", label="max stage difference (m)")
        ax.loglog([b for _, b in pairs], d_floe, "s-", label="max floe position difference (m)")
        ref = np.array([b for _, b in pairs])
        ax.loglog(ref, d_floe[-1] * ref / ref[-1], "k--", lw=0.8, label="first order")
        ax.set_xlabel("finer coupling window of the pair (s)")
        ax.set_ylabel("difference between runs")
        ax.set_title("coupled.window_convergence")
        ax.legend()

    return result({"stage": p_stage[-1], "floes": p_floe[-1]},
                  {"stage": expected, "floes": expected},
                  max(expected - p_stage[-1], expected - p_floe[-1], 0.0), slack, passed,
                  WINDOW_SOURCE, details,
                  _plot(figure_dir, "coupled_window_convergence.png", draw))


CASES: dict[str, Callable[..., dict]] = {
    "coupled.spinup_quiet": spinup_quiet,
    "coupled.heave_tracks_stage": heave_tracks_stage,
    "coupled.terminal_drift": terminal_drift,
    "coupled.conservation": conservation,
    "coupled.window_convergence": window_convergence,
}
