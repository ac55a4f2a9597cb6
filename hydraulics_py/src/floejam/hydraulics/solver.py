"""Section hydraulics with ice, and the Preissmann box scheme solved by Newton on the banded system.

Unknowns: stage z_j and discharge Q_j at every section, ordered [z_0, Q_0, z_1, Q_1, ...]. Rows:
the upstream boundary, then continuity and momentum of every cell (sections j, j+1), then the
downstream boundary, so the Jacobian has two bands below and two above the diagonal.

Per cell, with f^theta = theta f^(n+1) + (1 - theta) f^n and A_w the water area:
  continuity  dx [dA_w,j + dA_w,j+1] / (2 dt) + (Q_j+1 - Q_j)^theta = 0
  momentum    sigma [dQ_j + dQ_j+1] / (2 dt) + M^theta = 0,
  M = sigma (Q^2/A_w |j+1 - Q^2/A_w |j) / dx + g Abar ((z_j+1 - z_j) / dx + Sbar) + Dbar / rho
with Abar, Sbar the two-section means, S_f = (Q - Q_c)|Q - Q_c| / K^2 at a section (Q_c the water
carried with the ice, K the sum of the conveyances), D the DEM's drag on the ice per length (used
only by the momentum-consistent option) and sigma the LPI factor (1 unless LPI is on).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import get_lapack_funcs

from .ice import COMPOSITE_ROUGHNESS, IceState, seepage_coefficient


class HydraulicsError(RuntimeError):
    """A run that cannot continue; the message names the section and the window."""


class ConvergenceError(HydraulicsError):
    """Newton did not converge."""


class FlowRegimeError(HydraulicsError):
    """The flow became critical where the scheme (LPI off) cannot carry it."""


@dataclass
class SectionState:
    area_w: np.ndarray        # water area A - (1 - p) E (m2)
    darea_w: np.ndarray       # d(area_w)/d(stage) (m)
    top: np.ndarray           # top width (m)
    k_total: np.ndarray       # sum of the conveyances (m3/s)
    dk_total: np.ndarray
    carried: np.ndarray       # discharge carried with the ice, p E U_i (m3/s)
    dcarried: np.ndarray
    chi: np.ndarray           # 1 / K^2, 0 where frictionless
    drag: np.ndarray          # effective DEM drag per length used in momentum (N/m)
    k_open: np.ndarray        # conveyance of the open-water part
    k_under: np.ndarray       # conveyance under the accumulation
    k_seep: np.ndarray        # seepage coefficient
    area_under: np.ndarray    # flow area below the envelope (m2)
    active: np.ndarray        # ice acts on this section


class SectionHydraulics:
    """Water area and conveyances of every section for a stage and an ice state."""

    def __init__(self, tables, gravity: float, ice_manning_n: float, composite: str,
                 ergun_b: float, ice_momentum: str, water_density: float = 1000.0,
                 ice_displacement: str = "weight"):
        self.tables = tables
        self.rho = water_density
        # "weight": floating ice displaces its weight (Archimedes), m' / rho_w per length, so the
        # displaced area does not follow the floes' heave; "submerged": the submerged solid area
        # the DEM measures, (1 - p) A_env, as it is at the window's end
        self.by_weight = ice_displacement == "weight"
        self.g = gravity
        self.n_ice = ice_manning_n
        self.law = composite
        self.ergun_b = ergun_b
        self.dem_drag = ice_momentum == "dem_drag"
        self._pre_for = None
        self._pre: dict = {}

    def __call__(self, z: np.ndarray, ice: IceState | None) -> SectionState:
        tb = self.tables
        i = tb.interval(z)
        area, top, per, k0, dk0, w = tb.evaluate(z, i)
        fr = tb.frictionless
        chi0 = np.divide(1.0, k0 * k0, out=np.full_like(k0, np.inf), where=k0 > 0.0)
        chi0[fr] = 0.0
        zero = np.zeros_like(z)
        if ice is None:
            return SectionState(area, top, top, k0, dk0, zero, zero, chi0, zero, k0, zero, zero,
                                zero, np.zeros(z.shape, bool))
        pre = self._prepare(ice)
        active = pre["active"]
        if not pre["any"]:
            return SectionState(area, top, top, k0, dk0, zero, zero, chi0, zero, k0, zero, zero,
                                zero, active)
        dtop, dper, dw = tb.dtop[i], tb.dper[i], tb.dw[i]
        # the covered strip's shares of the section (centred on the deepest part, set with the
        # ice state), held while the ice state holds
        fa, fp, fw, ft = ice.share_area, ice.share_perimeter, ice.share_w, ice.share_top
        env = pre["env"]
        solid_frac = pre["solid_frac"]
        cap = fa * area
        grounded = env >= cap
        e = np.where(grounded, cap, env)
        de = np.where(grounded, fa * top, 0.0)
        # the area the ice displaces: floating, as _prepare set it; grounded (the envelope
        # fills the covered strip), the solid part of the strip
        area_w = area - np.where(grounded, solid_frac * cap, pre["displaced"])
        darea_w = top - solid_frac * de
        a_u = np.maximum(cap - e, 0.0)
        da_u = np.where(a_u > 0.0, fa * top - de, 0.0)
        p_b, dp_b = fp * per, fp * dper
        w_b, dw_b = fw * w, fw * dw
        # ice underside's share of the wetted perimeter, weighted by the concentration
        p_i = pre["ice_perimeter_share"] * ft * top
        dp_i = pre["ice_perimeter_share"] * ft * dtop
        k_u, ka, kpb, kwb, kpi = _law_with_partials(self.law, a_u, p_b, w_b, p_i, self.n_ice)
        dk_u = ka * da_u + kpb * dp_b + kwb * dw_b + kpi * dp_i
        c_s = pre["seepage"]
        k_s, dk_s = e * c_s, de * c_s
        k_open = pre["open_factor"] * k0
        dk_open = pre["open_factor"] * dk0
        k_tot = k_open + k_u + k_s
        dk_tot = dk_open + dk_u + dk_s
        carried = pre["pu"] * e
        dcarried = pre["pu"] * de
        chi = 1.0 / np.where(k_tot > 0, k_tot, 1.0) ** 2
        drag = pre["drag"]
        if pre["all"]:
            # ice acts everywhere: nothing to select from the open-water values
            return SectionState(area_w, darea_w, top, k_tot, dk_tot, carried, dcarried, chi, drag,
                                k_open, k_u, k_s, a_u, active)
        w_ = np.where
        return SectionState(
            w_(active, area_w, area), w_(active, darea_w, top), top,
            w_(active, k_tot, k0), w_(active, dk_tot, dk0), w_(active, carried, 0.0),
            w_(active, dcarried, 0.0), w_(active, chi, chi0), w_(active, drag, 0.0),
            w_(active, k_open, k0), w_(active, k_u, 0.0), w_(active, k_s, 0.0),
            w_(active, a_u, 0.0), active)

    def _prepare(self, ice: IceState) -> dict:
        """The parts of the ice terms that do not depend on stage, once per ice state."""
        if self._pre_for is ice:
            return self._pre
        p = ice.porosity
        solid_frac = 1.0 - p
        # blend factor: 0 at reported porosity 1.0 (no effect), 1 at the measured porosity
        beta = np.where(solid_frac > 0.0,
                        np.clip((1.0 - ice.reported_porosity)
                                / np.where(solid_frac > 0, solid_frac, 1.0), 0.0, 1.0), 0.0)
        active = (beta > 0.0) & (ice.submerged_envelope_area_m2 > 0.0) & \
            (ice.covered_width_m > 0.0)
        ice_res = 0.0 if self.dem_drag else 1.0
        env = beta * ice.submerged_envelope_area_m2
        if self.by_weight and ice.ice_mass_per_length_kgpm is not None:
            # Archimedes: floating ice displaces its own weight, blended as the envelope is
            displaced = beta * ice.ice_mass_per_length_kgpm / self.rho
        else:
            displaced = solid_frac * env
        pre = {"active": active, "any": bool(active.any()), "all": bool(active.all()),
               "solid_frac": solid_frac,
               "env": env, "displaced": displaced,
               # the ice underside's share of the wetted perimeter, weighted by concentration
               "ice_perimeter_share": ice_res * beta * ice.ice_concentration,
               "seepage": seepage_coefficient(1.0, p, ice.mean_floe_size_m, self.g,
                                              self.ergun_b),
               "pu": p * ice.ice_velocity_ms,
               # conveyance of the uncovered part as a multiple of the section's:
               # ((1 - s_A) A)^(5/3) / ((1 - s_W) W)^(2/3) over A^(5/3) / W^(2/3)
               "open_factor": np.where((ice.share_area < 1.0) & (ice.share_w < 1.0),
                                       np.clip(1.0 - ice.share_area, 0, 1) ** (5 / 3)
                                       / np.where(ice.share_w < 1.0, 1.0 - ice.share_w, 1.0)
                                       ** (2 / 3), 0.0),
               "drag": beta * ice.water_drag_per_length_Npm if self.dem_drag
               else np.zeros_like(p)}
        self._pre_for, self._pre = ice, pre
        return pre


def _law_with_partials(law: str, a, p_b, w_b, p_i, n_i):
    """Conveyance under the accumulation and its partial derivatives in (A, P_b, W_b, P_i)."""
    safe_a = np.where(a > 0, a, 1.0)
    if law == "sabaneev":
        w = w_b + p_i * n_i ** 1.5
        ok = (a > 0) & (w > 0)
        ws = np.where(ok, w, 1.0)
        k = np.where(ok, safe_a ** (5 / 3) / ws ** (2 / 3), 0.0)
        return k, 5 / 3 * k / safe_a, 0.0 * k, -2 / 3 * k / ws, -2 / 3 * k / ws * n_i ** 1.5
    if law == "pavlovskii":
        # K = A^(5/3) P^(-1/6) V^(-1/2), V = W_b^(4/3) P_b^(-1/3) + P_i n_i^2, P = P_b + P_i
        pbs = np.where(p_b > 0, p_b, 1.0)
        vb = np.where(p_b > 0, w_b ** (4 / 3) * pbs ** (-1 / 3), 0.0)
        v = vb + p_i * n_i ** 2
        p = p_b + p_i
        ok = (a > 0) & (v > 0) & (p > 0)
        vs, ps = np.where(ok, v, 1.0), np.where(ok, p, 1.0)
        k = np.where(ok, safe_a ** (5 / 3) * ps ** (-1 / 6) * vs ** (-0.5), 0.0)
        kpb = k * (-1 / (6 * ps) + vb / (6 * pbs * vs))
        kwb = k * (-0.5 * (4 / 3) * vb / np.where(w_b > 0, w_b, 1.0) / vs)
        kpi = k * (-1 / (6 * ps) - 0.5 * n_i ** 2 / vs)
        return k, 5 / 3 * k / safe_a, kpb, kwb, kpi
    raise ValueError(f"composite roughness law {law!r}; expected one of "
                     f"{sorted(COMPOSITE_ROUGHNESS)}")


def _momentum(s: SectionState, z, q, sigma, dx, g, rho):
    """Cell momentum terms M and their derivatives in (z_j, Q_j, z_j+1, Q_j+1)."""
    aw, daw = s.area_w, s.darea_w
    f = q * q / aw
    df_dq = 2.0 * q / aw
    df_dz = -f * daw / aw
    u = q - s.carried
    au = np.abs(u)
    sf = u * au * s.chi
    dsf_dq = 2.0 * au * s.chi
    dsf_dz = -2.0 * u * au * s.dk_total * s.chi ** 1.5 - 2.0 * au * s.chi * s.dcarried
    abar = 0.5 * (aw[:-1] + aw[1:])
    slope = (z[1:] - z[:-1]) / dx
    sbar = 0.5 * (sf[:-1] + sf[1:])
    grav = slope + sbar
    m = sigma * (f[1:] - f[:-1]) / dx + g * abar * grav + 0.5 * (s.drag[:-1] + s.drag[1:]) / rho
    ga = 0.5 * g * abar
    dz0 = -sigma * df_dz[:-1] / dx + 0.5 * g * daw[:-1] * grav - g * abar / dx + ga * dsf_dz[:-1]
    dz1 = sigma * df_dz[1:] / dx + 0.5 * g * daw[1:] * grav + g * abar / dx + ga * dsf_dz[1:]
    dq0 = -sigma * df_dq[:-1] / dx + ga * dsf_dq[:-1]
    dq1 = sigma * df_dq[1:] / dx + ga * dsf_dq[1:]
    return m, dz0, dq0, dz1, dq1


def froude(s: SectionState, q: np.ndarray, g: float) -> np.ndarray:
    return np.abs(q) / s.area_w * np.sqrt(s.top / (g * s.area_w))


def water_volume(s: SectionState, dx: np.ndarray) -> float:
    """V_w: the trapezoidal sum of the water areas, the volume the scheme conserves."""
    return float(np.sum(0.5 * dx * (s.area_w[:-1] + s.area_w[1:])))


class Preissmann:
    """Newton on the banded Preissmann system for one time step, or on the steady equations."""

    def __init__(self, hyd: SectionHydraulics, stations: np.ndarray, upstream, downstream,
                 theta: float, gravity: float, density: float, tol_stage_m: float,
                 tol_discharge_m3s: float, max_iterations: int, names: list[str]):
        self.hyd = hyd
        self.dx = np.diff(stations)
        self.stations = stations
        self.up, self.down = upstream, downstream
        self.theta, self.g, self.rho = theta, gravity, density
        self.tol_z, self.tol_q, self.max_it = tol_stage_m, tol_discharge_m3s, max_iterations
        self.names = names
        self.n = stations.size
        self.bed = hyd.tables.bed_m
        self._gbsv = get_lapack_funcs("gbsv", (np.zeros(1),))

    def displaced_transport(self, ice: IceState) -> np.ndarray:
        """Volume flux of the water the moving ice displaces, per section (m3/s): the displaced
        area (of the ice that acts on the flow) times the ice's velocity."""
        pre = self.hyd._prepare(ice)
        return np.where(pre["active"], pre["displaced"], 0.0) * ice.ice_velocity_ms

    def _assemble(self, z, q, s, t_new, dt, theta, sigma, rest_c, rest_m, steady, transport=None):
        n, dx, g = self.n, self.dx, self.g
        m, mz0, mq0, mz1, mq1 = _momentum(s, z, q, sigma, dx, g, self.rho)
        # LAPACK gbsv storage: 2 rows of pivoting room above the 5 bands
        big = np.zeros((7, 2 * n), order="F")
        ab = big[2:]
        res = np.empty(2 * n)
        drag_slope = s.drag / (self.rho * g * s.area_w)
        r0 = self.up.residual(t_new, z[0], q[0], s.k_total[0], s.dk_total[0], s.carried[0],
                              drag_slope[0])
        r1 = self.down.residual(t_new, z[-1], q[-1], s.k_total[-1], s.dk_total[-1],
                                s.carried[-1], drag_slope[-1])
        res[0], ab[2, 0], ab[1, 1] = r0
        res[-1], ab[3, 2 * n - 2], ab[2, 2 * n - 1] = r1
        dqc = q[1:] - q[:-1]
        if steady:
            # with `transport` (the displaced water the ice carries, f): the stage steady while
            # the ice moves, d(Q + f)/dx = 0, since d(A_w)/dt = -d(displaced)/dt = df/dx
            res[1:-1:2] = dqc if transport is None else dqc + (transport[1:] - transport[:-1])
            res[2:-1:2] = m
            cz0 = cz1 = np.zeros(n - 1)
            cq0, cq1 = -np.ones(n - 1), np.ones(n - 1)
            tq = 0.0
            th = 1.0
        else:
            res[1:-1:2] = dx * (s.area_w[:-1] + s.area_w[1:]) / (2 * dt) + theta * dqc + rest_c
            res[2:-1:2] = sigma * (q[:-1] + q[1:]) / (2 * dt) + theta * m + rest_m
            cz0 = dx * s.darea_w[:-1] / (2 * dt)
            cz1 = dx * s.darea_w[1:] / (2 * dt)
            cq0, cq1 = -theta * np.ones(n - 1), theta * np.ones(n - 1)
            tq = sigma / (2 * dt)
            th = theta
        # continuity row 1+2j: columns 2j..2j+3 sit at band rows 3, 2, 1, 0
        ab[3, 0:-2:2], ab[2, 1:-2:2], ab[1, 2::2], ab[0, 3::2] = cz0, cq0, cz1, cq1
        # momentum row 2+2j: band rows 4, 3, 2, 1
        ab[4, 0:-2:2] = th * mz0
        ab[3, 1:-2:2] = th * mq0 + tq
        ab[2, 2::2] = th * mz1
        ab[1, 3::2] = th * mq1 + tq
        return res, big

    def newton(self, z, q, ice, t_new, dt, sigma, rest_c, rest_m, steady, where, transport=None):
        """Newton iterations from (z, q); returns (z, q, state, iterations). `transport`
        (steady only): the displaced-water flux of moving ice (displaced_transport)."""
        theta = self.theta
        last = (np.inf, 0, "stage")
        for it in range(1, self.max_it + 1):
            s = self.hyd(z, ice)
            res, big = self._assemble(z, q, s, t_new, dt, theta, sigma, rest_c, rest_m, steady,
                                      transport)
            if not np.isfinite(res).all():
                j = int(np.flatnonzero(~np.isfinite(res))[0]) // 2
                raise ConvergenceError(f"non-finite residual at section {self._name(j)} {where}")
            np.negative(res, out=res)
            _, _, delta, info = self._gbsv(2, 2, big, res, overwrite_ab=1, overwrite_b=1)
            if info != 0:
                j = (info - 1) // 2 if info > 0 else 0
                raise ConvergenceError(f"singular Newton system {where}, at the unknowns of "
                                       f"section {self._name(j)} (LAPACK gbsv info {info})")
            dz, dq = delta[0::2], delta[1::2]
            depth = z - self.bed
            # keep every stage above the bed: shorten the whole step if one would cross it
            lim = np.min(np.where(dz < 0, 0.5 * depth / np.maximum(-dz, 1e-300), np.inf))
            scale = min(1.0, float(lim))
            z = z + scale * dz
            q = q + scale * dq
            err_z, err_q = np.abs(dz), np.abs(dq)
            jz, jq = int(np.argmax(err_z)), int(np.argmax(err_q))
            last = (max(err_z[jz], err_q[jq]), jz if err_z[jz] / self.tol_z >= err_q[jq] /
                    self.tol_q else jq, f"{err_z[jz]:.3e} m in stage, {err_q[jq]:.3e} m3/s in "
                    "discharge")
            if scale == 1.0 and err_z[jz] <= self.tol_z and err_q[jq] <= self.tol_q:
                return z, q, self.hyd(z, ice), it
        raise ConvergenceError(
            f"Newton did not converge {where} in {self.max_it} iterations: the last update was "
            f"{last[2]} (tolerances {self.tol_z:g} m, {self.tol_q:g} m3/s), largest at section "
            f"{self._name(last[1])}; try a shorter time step or check the boundary conditions")

    def _name(self, j: int) -> str:
        return f"{self.names[j]!r} (index {j}, station {self.stations[j]:g} m)"

    def step(self, z, q, s_old, ice_new, t_new, dt, sigma, where, guess=None):
        theta = self.theta
        m_old = _momentum(s_old, z, q, sigma, self.dx, self.g, self.rho)[0]
        rest_c = (-self.dx * (s_old.area_w[:-1] + s_old.area_w[1:]) / (2 * dt)
                  + (1 - theta) * (q[1:] - q[:-1]))
        rest_m = -sigma * (q[:-1] + q[1:]) / (2 * dt) + (1 - theta) * m_old
        z0, q0 = (z.copy(), q.copy()) if guess is None else guess
        return self.newton(z0, q0, ice_new, t_new, dt, sigma, rest_c, rest_m, False, where)
