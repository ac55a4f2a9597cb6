#include "engine/fluid_step.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "bodies/mass_properties.hpp"
#include "engine/engine.hpp"
#include "integrators/rotation.hpp"

namespace floejam::dem {

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string num(double x) {
  std::ostringstream os;
  os.precision(6);
  os << x;
  return os.str();
}

// Area of the intersection of two disks of radii r1, r2 whose centres are d apart.
double disk_overlap_area(double r1, double r2, double d) {
  if (d >= r1 + r2) return 0.0;
  const double rmin = std::min(r1, r2);
  if (d <= std::fabs(r1 - r2)) return kPi * rmin * rmin;
  const double c1 = std::min(1.0, std::max(-1.0, (d * d + r1 * r1 - r2 * r2) / (2.0 * d * r1)));
  const double c2 = std::min(1.0, std::max(-1.0, (d * d + r2 * r2 - r1 * r1) / (2.0 * d * r2)));
  const double k = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2);
  return r1 * r1 * std::acos(c1) + r2 * r2 * std::acos(c2) - 0.5 * std::sqrt(std::max(0.0, k));
}

// Stability limit of an explicitly integrated damped oscillator under velocity Verlet (as for
// the contact modes): omega dt < 2 (sqrt(1 + zeta^2) - zeta).
double damped_dt_limit(double omega, double zeta) { return 2.0 / omega * (std::sqrt(1.0 + zeta * zeta) - zeta); }

}  // namespace

void FluidStep::set_settings(const FluidSettings& s, double gravity_z) {
  const fluid::FluidConfig& k = s.kernel;
  if (!(k.water_density_kg_m3 > 0.0) || !std::isfinite(k.water_density_kg_m3))
    throw std::invalid_argument("set_fluid: water_density_kg_m3 must be > 0");
  if (!(k.drag_coefficients.normal >= 0.0) || !(k.drag_coefficients.tangential >= 0.0) ||
      !std::isfinite(k.drag_coefficients.normal) || !std::isfinite(k.drag_coefficients.tangential))
    throw std::invalid_argument("set_fluid: drag coefficients must be finite and >= 0");
  if (!(k.radiation_damping_scale >= 0.0) || !std::isfinite(k.radiation_damping_scale))
    throw std::invalid_argument("set_fluid: radiation_damping_scale must be finite and >= 0");
  if (s.update_interval < 1 || s.update_interval > 10000)
    throw std::invalid_argument("set_fluid: update_interval must be a whole number of steps from 1 to 10000, got " +
                                std::to_string(s.update_interval));
  if (s.enabled && !(gravity_z < 0.0))
    throw std::invalid_argument("set_fluid: fluid forces need the engine's gravity to point down z (gravity z < 0), got " +
                                num(gravity_z));
  settings_ = s;
  settings_.kernel.gravity_m_s2 = -gravity_z;
}

void FluidStep::check_ready() const {
  if (!settings_.enabled) return;
  if (!flow_.has_centerline()) throw std::invalid_argument("fluid forces are on but no centerline is set (set_centerline)");
  if (!flow_.has_window()) throw std::invalid_argument("fluid forces are on but no flow window is set (set_flow_window)");
}

void FluidStep::resize(std::int64_t n) {
  const std::int64_t n0 = static_cast<std::int64_t>(segment_hint.size());
  if (n0 == n && force.rows() == static_cast<std::size_t>(n)) return;
  for (auto* c : {&force, &torque, &drag_force, &station, &offset}) c->resize_rows(n);
  kick_factor.resize(6 * n, 1.0);
  segment_hint.resize(n, -1);
  for (std::int64_t i = n0; i < n; ++i) {
    for (int d = 0; d < 6; ++d) kick_factor[6 * i + d] = 1.0;
    station[i] = offset[i] = std::nan("");
  }
}

double FluidStep::shielded_fraction(std::int64_t i, const BodyStore& b, const PairView& p) const {
  const double* x = b.pos.data();
  const double ai = b.radius[i];
  double covered = 0.0;
  auto beneath = [&](std::int64_t j) {
    const double dz = x[3 * i + 2] - x[3 * j + 2];
    if (!(dz > std::min(b.dilation[i], b.dilation[j]))) return;
    const double dx = x[3 * i] - x[3 * j], dy = x[3 * i + 1] - x[3 * j + 1];
    covered += disk_overlap_area(ai, b.radius[j], std::sqrt(dx * dx + dy * dy));
  };
  for (std::int64_t k = p.owner_start[i]; k < p.owner_start[i + 1]; ++k)
    if (p.touching[k]) beneath(p.b[k]);
  for (std::int64_t q = p.partner_start[i]; q < p.partner_start[i + 1]; ++q) {
    const std::int64_t k = p.partner_pair[q];
    if (p.touching[k]) beneath(p.a[k]);
  }
  return std::min(1.0, covered / (kPi * ai * ai));
}

bool FluidStep::shielding_on() const {
  const fluid::FluidConfig& kc = settings_.kernel;
  return settings_.shielding && (kc.drag || kc.rotational_drag);
}

void FluidStep::prepare_shielding(const BodyStore& b, const PairView& pairs) {
  const std::int64_t n = b.size();
  shield.assign(n, 0.0);
  if (!shielding_on()) return;
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) shield[i] = shielded_fraction(i, b, pairs);
}

void FluidStep::add_floe_load(std::int64_t i, const BodyStore& b, const double* vel, const double* omega, double t,
                              V3* F, V3* T, double tau, V3 prev_force, V3 prev_torque) {
  double* kf = kick_factor.data() + 6 * i;
  if (b.fixed[i]) {
    store3(force.row(i), V3{});
    store3(torque.row(i), V3{});
    store3(drag_force.row(i), V3{});
    return;
  }
  fluid::FloeState st;
  st.centre = load3(b.pos.row(i));
  st.velocity = load3(vel + 3 * i);
  st.omega = load3(omega + 3 * i);
  for (int d = 0; d < 4; ++d) st.quat[d] = b.quat.row(i)[d];
  if (tau != 0.0) {  // the state in the middle of the steps this evaluation serves
    const Quat q0{st.quat[0], st.quat[1], st.quat[2], st.quat[3]};
    kick_scaled(i, st.quat, &prev_force, &prev_torque);
    const V3 acc = b.inv_mass[i] * prev_force;
    const V3 alpha = angular_velocity(q0, prev_torque, b.inv_inertia.row(i), false);  // I^-1 T, space frame
    st.centre = st.centre + tau * st.velocity + (0.5 * tau * tau) * acc;
    const Quat q = qmul(rotation_quat(tau * st.omega + (0.5 * tau * tau) * alpha), q0);
    st.quat[0] = q.w; st.quat[1] = q.x; st.quat[2] = q.y; st.quat[3] = q.z;
    st.velocity = st.velocity + tau * acc;
    st.omega = st.omega + tau * alpha;
    t += tau;
  }
  const FlowSample fs = flow_.sample(st.centre.x, st.centre.y, t, &segment_hint[i]);
  station[i] = fs.station_m;
  offset[i] = fs.offset_m;
  const V3 tangent{fs.tx, fs.ty, 0.0};
  fluid::FlowAtFloe flow;
  flow.stage_m = fs.stage_m;
  flow.surface_slope = fs.surface_slope;
  flow.tangent = tangent;
  flow.water_velocity = fs.velocity_m_s * tangent;
  if (settings_.vertical_water_velocity) flow.water_velocity.z = fs.stage_rate_m_s;
  flow.water_acceleration = fs.velocity_rate_m_s2 * tangent;
  const fluid::FluidConfig& kc = settings_.kernel;
  flow.shielded_fraction = shield[i];  // prepare_shielding, before the pass
  fluid::FluidConfig cfg = kc;
  cfg.ice_density_kg_m3 = b.density[i];
  const FloeShape shape{b.core_radius[i], b.dilation[i]};
  const fluid::FluidLoad ld = fluid::fluid_load(shape, st, flow, cfg);
  store3(force.row(i), ld.force);
  store3(torque.row(i), ld.moment);
  store3(drag_force.row(i), ld.drag_force);
  const double* am = ld.added_mass.body_diagonal;
  const double m = b.mass[i];
  const double* I = b.inertia.row(i);
  for (int d = 0; d < 3; ++d) {
    kf[d] = cfg.added_mass ? m / (m + am[d]) : 1.0;
    kf[3 + d] = cfg.added_mass ? I[d] / (I[d] + am[3 + d]) : 1.0;
  }
  *F = *F + ld.force;
  *T = *T + ld.moment;
}

namespace {

// R diag(k) R^T applied to f and t, R the body axes of quat: with equal factors on the two disk
// axes (every floe: the added mass and inertia are axisymmetric) only the symmetry axis is
// needed, k0 f + (k2 - k0) (f . a) a; otherwise the three axes.
void scale_on_body_axes(const double* kf, const double* quat, V3* F, V3* T) {
  const V3 f = *F, tq = *T;
  if (kf[0] == kf[1] && kf[3] == kf[4]) {
    const V3 a = body_z_axis(Quat{quat[0], quat[1], quat[2], quat[3]});
    *F = kf[0] * f + ((kf[2] - kf[0]) * dot(f, a)) * a;
    *T = kf[3] * tq + ((kf[5] - kf[3]) * dot(tq, a)) * a;
    return;
  }
  const fluid::BodyAxes ax = fluid::body_axes(quat);
  *F = (kf[0] * dot(f, ax.ex)) * ax.ex + (kf[1] * dot(f, ax.ey)) * ax.ey + (kf[2] * dot(f, ax.ez)) * ax.ez;
  *T = (kf[3] * dot(tq, ax.ex)) * ax.ex + (kf[4] * dot(tq, ax.ey)) * ax.ey + (kf[5] * dot(tq, ax.ez)) * ax.ez;
}

}  // namespace

void FluidStep::kick_scaled(std::int64_t i, const double* quat, V3* F, V3* T) const {
  if (settings_.enabled && settings_.kernel.added_mass) {
    const double* kf = kick_factor.data() + 6 * i;
    bool unit = true;
    for (int d = 0; d < 6; ++d) unit = unit && kf[d] == 1.0;
    // (m + m_a) is diagonal on the body axes: scale each body component of F (and of T)
    if (!unit) scale_on_body_axes(kf, quat, F, T);
  }
  if (hold_) {
    // vertical motion only, and no turning about the floe's own axis
    F->x = F->y = 0.0;
    const V3 ez = fluid::body_axes(quat).ez;
    *T = *T - dot(*T, ez) * ez;
  }
}

void FluidStep::kick_load(std::int64_t i, const double* quat, V3* F, V3* T, double* v, double* L) const {
  kick_scaled(i, quat, F, T);
  if (hold_) {
    v[0] = v[1] = 0.0;
    const V3 ez = fluid::body_axes(quat).ez;
    const V3 l = load3(L) - dot(load3(L), ez) * ez;
    store3(L, l);
  }
}

void FluidStep::bound_step(const BodyStore& b, StableStep* best) const {
  if (!settings_.enabled || !settings_.kernel.buoyancy) return;
  const fluid::FluidConfig& k = settings_.kernel;
  const double rho = k.water_density_kg_m3, g = k.gravity_m_s2;
  std::vector<double> seen;  // (R1, R2, density) triples already bounded
  for (std::int64_t i = 0; i < b.size(); ++i) {
    if (b.fixed[i]) continue;
    const double r1 = b.core_radius[i], r2 = b.dilation[i], den = b.density[i];
    bool done = false;
    for (std::size_t q = 0; q < seen.size(); q += 3)
      if (seen[q] == r1 && seen[q + 1] == r2 && seen[q + 2] == den) { done = true; break; }
    if (done) continue;
    if (seen.size() < 3 * 256) seen.insert(seen.end(), {r1, r2, den});
    const double m = b.mass[i];
    const double* I = b.inertia.row(i);
    const double a = r1 + r2;
    // The waterplane of a tilted floe is at most its level area over cos(tilt); the factor 2
    // covers tilts up to 60 degrees (area) and more for the second moment's 1 / cos^3 growth
    // below 37 degrees. Level waterplane at most pi a^2 (the mid-plane), second moment pi a^4 / 4.
    const double margin = 2.0;
    const double area = margin * kPi * a * a, i_wp = margin * kPi * a * a * a * a / 4.0;
    const double k_h = rho * g * area, k_t = rho * g * i_wp;
    const double m_a = k.added_mass ? 4.0 / 3.0 * rho * a * a * a : 0.0;
    const double i_a = k.added_mass ? 8.0 / 45.0 * rho * a * a * a * a * a : 0.0;
    double b_h = 0.0, b_t = 0.0;
    if (k.radiation_damping) {
      const double ip[2] = {i_wp, i_wp}, kp[2] = {k_t, k_t}, in[2] = {I[0] + i_a, I[1] + i_a};
      const fluid::RadiationDamping rd =
          fluid::radiation_damping(rho, g, area, k_h, m + m_a, ip, kp, in, k.radiation_damping_scale);
      b_h = rd.body_diagonal[2];
      b_t = std::max(rd.body_diagonal[3], rd.body_diagonal[4]);
    }
    // on the structural mass (the kick divides by m + m_a, which only slows these modes)
    const double w_h = std::sqrt(k_h / m), z_h = b_h / (2.0 * std::sqrt(k_h * m));
    const double itilt = std::min(I[0], I[1]);
    const double w_t = std::sqrt(k_t / itilt), z_t = b_t / (2.0 * std::sqrt(k_t * itilt));
    const double dt_h = damped_dt_limit(w_h, z_h), dt_t = damped_dt_limit(w_t, z_t);
    if (dt_h < best->dt_critical_s) {
      best->dt_critical_s = dt_h;
      best->omega_rad_s = w_h;
      best->damping_ratio = z_h;
      best->limiting_mode = "fluid heave mode (waterplane and radiation damping), floe of radius " + num(a) + " m";
    }
    if (dt_t < best->dt_critical_s) {
      best->dt_critical_s = dt_t;
      best->omega_rad_s = w_t;
      best->damping_ratio = z_t;
      best->limiting_mode = "fluid tilt mode (waterplane and radiation damping), floe of radius " + num(a) + " m";
    }
  }
}

double FluidStep::draft_height(std::int64_t i, const BodyStore& b, double t) {
  const double* x = b.pos.row(i);
  const FlowSample fs = flow_.sample(x[0], x[1], t, &segment_hint[i]);
  const FloeShape shape{b.core_radius[i], b.dilation[i]};
  const double draft = fluid::equilibrium_draft_m(shape, b.density[i], settings_.kernel.water_density_kg_m3);
  return fs.stage_m - draft + shape.dilation_m;
}

}  // namespace floejam::dem
