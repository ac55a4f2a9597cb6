#include "engine/engine.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "bodies/mass_properties.hpp"
#include "contact/registry.hpp"
#include "contact/seed_law.hpp"
#include "integrators/rotation.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace floejam::dem {

namespace {

int thread_index() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

std::string fmt(double x) {
  std::ostringstream os;
  os.precision(6);
  os << x;
  return os.str();
}

// Stability limit of an explicitly integrated damped oscillator under velocity Verlet:
// omega dt < 2 (sqrt(1 + zeta^2) - zeta).
double oscillator_dt_limit(double omega, double zeta) {
  return 2.0 / omega * (std::sqrt(1.0 + zeta * zeta) - zeta);
}

}  // namespace

Engine::Engine(const EngineConfig& cfg) : cfg_(cfg) { init_from_config(); }

void Engine::init_from_config() {
  law_ = make_contact_law(cfg_.contact_law, cfg_.law_params);
  seed_law_ = dynamic_cast<const SeedLaw*>(law_.get()) != nullptr;
  const auto& names = integrator_names();
  if (cfg_.integrator == names[0]) kind_ = IntegratorKind::Splitting;
  else if (cfg_.integrator == names[1]) kind_ = IntegratorKind::LammpsVerlet;
  else
    throw std::invalid_argument("unknown integrator '" + cfg_.integrator + "'; known: 'splitting', 'lammps_verlet'");
  if (!(cfg_.skin_m > 0.0) || !std::isfinite(cfg_.skin_m))
    throw std::invalid_argument("skin_m = " + fmt(cfg_.skin_m) + " must be a positive number of metres");
  if (!(cfg_.dt_safety_factor > 0.0 && cfg_.dt_safety_factor <= 1.0))
    throw std::invalid_argument("dt_safety_factor = " + fmt(cfg_.dt_safety_factor) + " must be in (0, 1]");
  for (int d = 0; d < 3; ++d) {
    box_.periodic[d] = cfg_.periodic[d];
    if (cfg_.periodic[d]) {
      const double L = cfg_.box_hi[d] - cfg_.box_lo[d];
      if (!(L > 0.0) || !std::isfinite(L))
        throw std::invalid_argument(std::string("periodic axis ") + "xyz"[d] + ": box_hi must exceed box_lo");
      box_.lo[d] = cfg_.box_lo[d];
      box_.length[d] = L;
    }
  }
  if (cfg_.planar && cfg_.periodic[2])
    throw std::invalid_argument("planar mode holds motion in the x-y plane: z cannot be periodic");
  if (!(cfg_.dt_s > 0.0) || !std::isfinite(cfg_.dt_s))
    throw std::invalid_argument("dt_s = " + fmt(cfg_.dt_s) + " must be a positive number of seconds");
  dt_ = cfg_.dt_s;
}

int Engine::threads() const {
#ifdef _OPENMP
  return cfg_.threads > 0 ? cfg_.threads : omp_get_max_threads();
#else
  return 1;
#endif
}

bool Engine::isotropic(std::int64_t i) const {
  const double* I = bodies_.inertia.row(i);
  return I[0] == I[1] && I[1] == I[2];
}

void Engine::add_floes(std::int64_t n, const std::int64_t* ids, const double* pos, const double* core_radius,
                       const double* dilation, const double* density, const double* vel,
                       const double* omega, const double* quat, const std::uint8_t* fixed) {
  const std::int64_t n0 = bodies_.size();
  std::int64_t last = n0 > 0 ? bodies_.id[n0 - 1] : std::numeric_limits<std::int64_t>::min();
  for (std::int64_t k = 0; k < n; ++k) {
    const std::string who = "floe id " + std::to_string(ids[k]);
    if (ids[k] <= last)
      throw std::invalid_argument(who + ": ids must be added in strictly increasing order (previous id " +
                                  std::to_string(last) + ")");
    last = ids[k];
    if (!(core_radius[k] >= 0.0) || !std::isfinite(core_radius[k]))
      throw std::invalid_argument(who + ": core_radius_m = " + fmt(core_radius[k]) + " must be >= 0");
    if (!(dilation[k] > 0.0) || !std::isfinite(dilation[k]))
      throw std::invalid_argument(who + ": dilation_m = " + fmt(dilation[k]) + " must be > 0");
    if (!(density[k] > 0.0) || !std::isfinite(density[k]))
      throw std::invalid_argument(who + ": density_kg_m3 = " + fmt(density[k]) + " must be > 0");
    for (int d = 0; d < 3; ++d)
      if (!std::isfinite(pos[3 * k + d]) || (vel && !std::isfinite(vel[3 * k + d])) ||
          (omega && !std::isfinite(omega[3 * k + d])))
        throw std::invalid_argument(who + ": position and velocities must be finite");
  }
  bodies_.resize(n0 + n);
  for (std::int64_t k = 0; k < n; ++k) {
    const std::int64_t i = n0 + k;
    BodyStore& b = bodies_;
    b.id[i] = ids[k];
    b.core_radius[i] = core_radius[k];
    b.dilation[i] = dilation[k];
    b.radius[i] = core_radius[k] + dilation[k];
    b.density[i] = density[k];
    const MassProperties mp = floe_mass_properties({core_radius[k], dilation[k]}, density[k]);
    b.mass[i] = mp.mass_kg;
    b.fixed[i] = fixed ? fixed[k] : 0;
    b.inv_mass[i] = b.fixed[i] ? 0.0 : 1.0 / mp.mass_kg;
    for (int d = 0; d < 3; ++d) {
      b.inertia.row(i)[d] = mp.inertia_kg_m2[d];
      b.inv_inertia.row(i)[d] = b.fixed[i] ? 0.0 : 1.0 / mp.inertia_kg_m2[d];
      b.pos.row(i)[d] = pos[3 * k + d];
      b.vel.row(i)[d] = (vel && !b.fixed[i]) ? vel[3 * k + d] : 0.0;
    }
    Quat q;
    if (quat) {
      q = qnormalised(load4(quat + 4 * k));
      if (!std::isfinite(q.w))
        throw std::invalid_argument("floe id " + std::to_string(ids[k]) + ": orientation quaternion must be non-zero");
    }
    store4(b.quat.row(i), q);
    // L = R I R^T omega
    V3 w = (omega && !b.fixed[i]) ? load3(omega + 3 * k) : V3{};
    if (cfg_.planar) w = {0.0, 0.0, w.z};
    V3 wb = rotate_inv(q, w);
    wb = {wb.x * mp.inertia_kg_m2[0], wb.y * mp.inertia_kg_m2[1], wb.z * mp.inertia_kg_m2[2]};
    store3(b.ang_mom.row(i), rotate(q, wb));
    if (cfg_.planar) {
      b.vel.row(i)[2] = 0.0;
      b.ang_mom.row(i)[0] = b.ang_mom.row(i)[1] = 0.0;
    }
    refresh_omega(i, b.ang_mom.row(i), b.omega.row(i));
  }
  // Walls keep one history per body.
  std::vector<double> wh(walls_.size() * (n0 + n) * kHistoryWidth, 0.0);
  std::vector<std::uint8_t> wt(walls_.size() * (n0 + n), 0);
  for (std::size_t w = 0; w < walls_.size(); ++w) {
    std::copy(wall_history_.begin() + w * n0 * kHistoryWidth, wall_history_.begin() + (w + 1) * n0 * kHistoryWidth,
              wh.begin() + w * (n0 + n) * kHistoryWidth);
    std::copy(wall_touching_.begin() + w * n0, wall_touching_.begin() + (w + 1) * n0, wt.begin() + w * (n0 + n));
  }
  wall_history_.swap(wh);
  wall_touching_.swap(wt);
  // Size classes change with the set of radii; history of existing pairs is carried over.
  classes_ = make_size_classes(std::vector<double>(bodies_.radius.data(), bodies_.radius.data() + n0 + n));
  neighbours_valid_ = false;
  forces_valid_ = false;
  const StableStep st = stable_time_step();
  if (dt_ > st.dt_max_s)
    throw std::invalid_argument("time step dt_s = " + fmt(dt_) + " exceeds the stable step " + fmt(st.dt_max_s) +
                                " s (" + fmt(st.safety_factor) + " x critical " + fmt(st.dt_critical_s) +
                                " s, limited by the " + st.limiting_mode + "); use dt_s <= " + fmt(st.dt_max_s));
}

void Engine::add_plane_wall(const double point[3], const double normal[3]) {
  V3 nrm = load3(normal);
  const double len = norm(nrm);
  if (!(len > 0.0) || !std::isfinite(len)) throw std::invalid_argument("plane wall: normal must be a non-zero finite vector");
  PlaneWall w{load3(point), (1.0 / len) * nrm};
  walls_.push_back(w);
  const std::int64_t n = bodies_.size();
  wall_history_.resize(walls_.size() * n * kHistoryWidth, 0.0);
  wall_touching_.resize(walls_.size() * n, 0);
  forces_valid_ = false;
}

void Engine::refresh_omega(std::int64_t i, const double* L, double* out) const {
  const Quat q = load4(bodies_.quat.row(i));
  const double* invI = bodies_.inv_inertia.row(i);
  V3 w;
  if (cfg_.planar) {
    // rotation about z only: omega_z = L_z / I_zz(space)
    const double* I = bodies_.inertia.row(i);
    const V3 ez = rotate_inv(q, V3{0.0, 0.0, 1.0});
    const double izz = I[0] * ez.x * ez.x + I[1] * ez.y * ez.y + I[2] * ez.z * ez.z;
    w = {0.0, 0.0, bodies_.fixed[i] ? 0.0 : L[2] / izz};
  } else {
    w = angular_velocity(q, load3(L), invI, isotropic(i));
  }
  store3(out, w);
}

void Engine::set_velocities(const double* vel) {
  for (std::int64_t i = 0; i < bodies_.size(); ++i)
    for (int d = 0; d < 3; ++d) {
      if (!std::isfinite(vel[3 * i + d])) throw std::invalid_argument("velocities must be finite");
      bodies_.vel.row(i)[d] = (bodies_.fixed[i] || (cfg_.planar && d == 2)) ? 0.0 : vel[3 * i + d];
    }
  forces_valid_ = false;
}

void Engine::set_angular_velocities(const double* omega) {
  for (std::int64_t i = 0; i < bodies_.size(); ++i) {
    V3 w = load3(omega + 3 * i);
    if (!std::isfinite(w.x + w.y + w.z)) throw std::invalid_argument("angular velocities must be finite");
    if (bodies_.fixed[i]) w = V3{};
    if (cfg_.planar) w = {0.0, 0.0, w.z};
    const Quat q = load4(bodies_.quat.row(i));
    const double* I = bodies_.inertia.row(i);
    V3 wb = rotate_inv(q, w);
    wb = {wb.x * I[0], wb.y * I[1], wb.z * I[2]};
    store3(bodies_.ang_mom.row(i), rotate(q, wb));
    if (cfg_.planar) bodies_.ang_mom.row(i)[0] = bodies_.ang_mom.row(i)[1] = 0.0;
    refresh_omega(i, bodies_.ang_mom.row(i), bodies_.omega.row(i));
  }
  forces_valid_ = false;
}

StableStep Engine::stable_time_step() const {
  if (law_->pair_state_width() > 0) return seed_stable_time_step();
  StableStep best;
  best.safety_factor = cfg_.dt_safety_factor;
  best.dt_critical_s = std::numeric_limits<double>::infinity();
  const std::int64_t n = bodies_.size();
  // Representatives: per size class the body with the smallest translational and the smallest
  // rotational (rim) effective mass; pairs among them and against walls bound every contact.
  struct Rep {
    double m, m_rot, r;  // mass, effective mass at the rim along the tangent, radius
    double m_rot_n;      // effective mass along the normal at the rim (the disk's out-of-plane response)
  };
  std::vector<Rep> reps;
  for (std::int64_t i = 0; i < n; ++i) {
    if (bodies_.fixed[i]) continue;
    const double* I = bodies_.inertia.row(i);
    const double imin = std::min(I[0], std::min(I[1], I[2]));
    const double r = bodies_.radius[i], m = bodies_.mass[i];
    Rep rp{m, 1.0 / (1.0 / m + r * r / imin), r,
           bodies_.core_radius[i] == 0.0 ? m : 1.0 / (1.0 / m + r * r / imin)};
    bool merged = false;
    for (auto& e : reps)
      if (e.r == rp.r) {
        e.m = std::min(e.m, rp.m);
        e.m_rot = std::min(e.m_rot, rp.m_rot);
        e.m_rot_n = std::min(e.m_rot_n, rp.m_rot_n);
        merged = true;
        break;
      }
    if (!merged && reps.size() < 64) reps.push_back(rp);
  }
  const double kn = law_->max_stiffness();
  auto consider = [&](double meff_n, double meff_t, const std::string& what) {
    // normal mode: stiffest spring on the normal effective mass, damped as the law damps it
    const double c = law_->damping_coefficient(meff_n);
    const double w_n = std::sqrt(kn / meff_n);
    const double z_n = c / (2.0 * std::sqrt(kn * meff_n));
    double dt = oscillator_dt_limit(w_n, z_n);
    if (dt < best.dt_critical_s) {
      best = {dt, cfg_.dt_safety_factor, 0.0, w_n, z_n, "normal mode, " + what};
    }
    // tangential/rotational mode: contact point effective mass including rotation, damped at
    // half the normal rate at most (conservatively undamped here)
    const double w_t = std::sqrt(kn / meff_t);
    dt = oscillator_dt_limit(w_t, 0.0);
    if (dt < best.dt_critical_s) best = {dt, cfg_.dt_safety_factor, 0.0, w_t, 0.0, "tangential/rotational mode, " + what};
  };
  for (std::size_t a = 0; a < reps.size(); ++a) {
    for (std::size_t b = a; b < reps.size(); ++b) {
      const double mn = 1.0 / (1.0 / reps[a].m_rot_n + 1.0 / reps[b].m_rot_n);
      const double mt = 1.0 / (1.0 / reps[a].m_rot + 1.0 / reps[b].m_rot);
      consider(mn, mt, "bodies of radius " + fmt(reps[a].r) + " m and " + fmt(reps[b].r) + " m");
    }
    consider(reps[a].m_rot_n, reps[a].m_rot, "body of radius " + fmt(reps[a].r) + " m against a fixed body or wall");
  }
  fluid_.bound_step(bodies_, &best);
  best.safety_factor = cfg_.dt_safety_factor;
  best.dt_max_s = best.safety_factor * best.dt_critical_s;
  return best;
}

void Engine::set_time_step(double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::invalid_argument("dt_s = " + fmt(dt) + " must be > 0");
  const StableStep st = stable_time_step();
  if (dt > st.dt_max_s)
    throw std::invalid_argument("time step dt_s = " + fmt(dt) + " exceeds the stable step " + fmt(st.dt_max_s) +
                                " s (" + fmt(st.safety_factor) + " x critical " + fmt(st.dt_critical_s) +
                                " s, limited by the " + st.limiting_mode + ")");
  dt_ = dt;
}

void Engine::test_set_time_step_unchecked(double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::invalid_argument("dt_s must be > 0");
  dt_ = dt;
}

void Engine::test_set_inertia(std::int64_t i, const double inertia[3]) {
  if (i < 0 || i >= bodies_.size()) throw std::out_of_range("body index out of range");
  for (int d = 0; d < 3; ++d) {
    if (!(inertia[d] > 0.0)) throw std::invalid_argument("inertia override must be positive");
  }
  // Keep the angular velocity: recompute L = R I R^T omega with the new inertia.
  const V3 w = load3(bodies_.omega.row(i));
  for (int d = 0; d < 3; ++d) {
    bodies_.inertia.row(i)[d] = inertia[d];
    bodies_.inv_inertia.row(i)[d] = bodies_.fixed[i] ? 0.0 : 1.0 / inertia[d];
  }
  const Quat q = load4(bodies_.quat.row(i));
  V3 wb = rotate_inv(q, w);
  wb = {wb.x * inertia[0], wb.y * inertia[1], wb.z * inertia[2]};
  store3(bodies_.ang_mom.row(i), rotate(q, wb));
  refresh_omega(i, bodies_.ang_mom.row(i), bodies_.omega.row(i));
  forces_valid_ = false;
}

void Engine::wrap_into_box() {
  // Wrap positions into the periodic box, counting images.
  const std::int64_t n = bodies_.size();
  double* pos = bodies_.pos.data();
  if (box_.any()) {
    for (std::int64_t i = 0; i < n; ++i)
      for (int d = 0; d < 3; ++d)
        if (box_.periodic[d]) {
          const double s = std::floor((pos[3 * i + d] - box_.lo[d]) / box_.length[d]);
          if (s != 0.0) {
            pos[3 * i + d] -= s * box_.length[d];
            bodies_.image.row(i)[d] += static_cast<std::int32_t>(s);
          }
        }
  }
}

void Engine::rebuild_neighbours() {
  const double t_start = timing_active_ ? phase_clock_s() : 0.0;
  const std::int64_t n = bodies_.size();
  double* pos = bodies_.pos.data();
  wrap_into_box();
  PairList old;
  old.a.swap(pairs_.a);
  old.b.swap(pairs_.b);
  old.owner_start.swap(pairs_.owner_start);
  old.history.swap(pairs_.history);
  old.touching.swap(pairs_.touching);
  grid_.build(pos, bodies_.radius.data(), n, classes_, box_, cfg_.skin_m, &pairs_);
  carry_pair_state(old);
  // Carry contact history over: pair orientation (owner, partner) is stable, so a pair keeps
  // its history as is. Old owners beyond the old body count have no history.
  const std::int64_t n_old = old.owner_start.empty() ? 0 : static_cast<std::int64_t>(old.owner_start.size()) - 1;
  if (n_old > 0) {
#pragma omp parallel for schedule(dynamic, 512)
    for (std::int64_t i = 0; i < std::min(n, n_old); ++i) {
      const std::int64_t o0 = old.owner_start[i], o1 = old.owner_start[i + 1];
      if (o0 == o1) continue;
      for (std::int64_t k = pairs_.owner_start[i]; k < pairs_.owner_start[i + 1]; ++k) {
        const std::int32_t j = pairs_.b[k];
        for (std::int64_t q = o0; q < o1; ++q)
          if (old.b[q] == j) {
            for (int h = 0; h < kHistoryWidth; ++h) pairs_.history[kHistoryWidth * k + h] = old.history[kHistoryWidth * q + h];
            pairs_.touching[k] = old.touching[q];
            break;
          }
      }
    }
  }
  pos_at_build_.assign(pos, pos + 3 * n);
  neighbours_valid_ = true;
  ++builds_;
  if (timing_active_) {
    phase_.neighbour_s += phase_clock_s() - t_start;
    ++phase_.neighbour_builds;
  }
}

void Engine::compute_pair_forces(bool update_history) {
  if (!neighbours_valid_ || max_disp_sq_ > 0.25 * cfg_.skin_m * cfg_.skin_m) {
    rebuild_neighbours();
    max_disp_sq_ = 0.0;
  }
  const double t0 = timing_active_ ? phase_clock_s() : 0.0;
  const int team = threads();
  const bool sync = (kind_ == IntegratorKind::Splitting) && update_history;
  PairBatch bt;
  bt.n_pairs = pairs_.size();
  bt.a = pairs_.a.data();
  bt.b = pairs_.b.data();
  bt.pos = bodies_.pos.data();
  bt.vel = sync ? vel_eval_.data() : bodies_.vel.data();
  bt.omega = sync ? omega_eval_.data() : bodies_.omega.data();
  bt.radius = bodies_.radius.data();
  bt.inv_mass = bodies_.inv_mass.data();
  bt.box = box_;
  bt.dt = dt_;
  bt.update_history = update_history;
  bt.history = pairs_.history.data();
  bt.touching = pairs_.touching.data();
  bt.slot = pairs_.slot.data();
  bt.quat = bodies_.quat.data();
  bt.core_radius = bodies_.core_radius.data();
  bt.dilation = bodies_.dilation.data();
  bt.pair_state = pair_state_.data();
  bt.geometry_time = thread_lines(team);
  if (seed_law_ && floe_pass_scene()) {
    // the floe pass skips the gather of bodies with no touching pair; a flag left set by a
    // pass that did not read it only makes the next one gather (the sum is the same)
    if (contact_flag_.size() != static_cast<std::size_t>(bodies_.size())) contact_flag_.assign(bodies_.size(), 1);
    bt.in_contact = contact_flag_.data();
  }
  law_->compute_pairs(bt);
  compute_structure_forces(update_history);
  if (timing_active_) {
    phase_.contact_s += phase_clock_s() - t0;
    phase_.contact_geometry_s += thread_sum(1, team);
  }
}

double* Engine::thread_lines(int team) {
  if (!timing_active_) return nullptr;
  thread_acc_.assign(static_cast<std::size_t>(kPhaseLine) * std::max(team, 1), 0.0);
  return thread_acc_.data();
}

double Engine::thread_sum(int which, int team) const {
  if (thread_acc_.empty() || team < 1) return 0.0;
  double s = 0.0;
  for (std::size_t t = 0; t * kPhaseLine < thread_acc_.size(); ++t) s += thread_acc_[t * kPhaseLine + which];
  return s / team;
}

void Engine::timed_body_pass(bool gather, bool update_history, bool kick_end, bool kick_drift) {
  if (!timing_active_) {
    body_pass(gather, update_history, kick_end, kick_drift);
    return;
  }
  const double t0 = phase_clock_s();
  const int team = threads();
  thread_lines(team);
  body_pass(gather, update_history, kick_end, kick_drift);
  const double fluid = thread_sum(0, team);
  phase_.fluid_s += fluid;
  phase_.integration_s += (phase_clock_s() - t0) - fluid;
}

// One pass over the bodies, fusing what a step does per body:
//   gather   - sum the body's pair slots in list order, then its walls, then gravity;
//   kick_end - the second half kick of the step that computed those forces;
//   kick_drift - the first half kick and the drift of the next step, with the displacement
//                check of the Verlet skin.
// The operations on each body are the same whether or not they are fused, so results do not
// depend on how a run is split into calls.
void Engine::body_pass(bool gather, bool update_history, bool kick_end, bool kick_drift) {
  if (lean_path_applies()) {
    lean_body_pass(gather, kick_end, kick_drift);
    return;
  }
  if (floe_pass_applies(gather, update_history, kick_end, kick_drift)) {
    run_floe_pass();  // body_pass_floes.cpp: the same operations, specialised
    return;
  }
  const std::int64_t n = bodies_.size();
  const double dt = dt_, dtf = 0.5 * dt_;
  const bool planar = cfg_.planar;
  const bool sync = kind_ == IntegratorKind::Splitting;
  const bool lammps_rot = kind_ == IntegratorKind::LammpsVerlet;
  if (sync && kick_drift) {
    vel_eval_.resize(3 * n);
    omega_eval_.resize(3 * n);
  }
  const double* slot = pairs_.slot.data();
  const std::uint8_t* touch = pairs_.touching.data();
  const std::int64_t* ostart = pairs_.owner_start.data();
  const std::int64_t* pstart = pairs_.partner_start.data();
  const std::int64_t* ppair = pairs_.partner_pair.data();
  // the seed law's walls are structure contacts (compute_structure_forces); its compute_wall
  // never touches, so the wall loop below would only rewrite zeros
  const std::int64_t nw = seed_law_ ? 0 : static_cast<std::int64_t>(walls_.size());
  const V3 g = load3(cfg_.gravity);
  const bool structures = !structures_.force.empty();  // the seed law's structure contacts
  const double* s_force = structures_.force.data();
  const double* s_torque = structures_.torque.data();
  // velocities the wall forces are evaluated with: the same as the pairs used
  const bool sync_eval = sync && update_history;
  const double* vel_e = sync_eval ? vel_eval_.data() : bodies_.vel.data();
  const double* om_e = sync_eval ? omega_eval_.data() : bodies_.omega.data();
  double* pos = bodies_.pos.data();
  double* vel = bodies_.vel.data();
  double* angm = bodies_.ang_mom.data();
  double* omg = bodies_.omega.data();
  double* frc = bodies_.force.data();
  double* trq = bodies_.torque.data();
  double* quat = bodies_.quat.data();
  const double* inv_mass = bodies_.inv_mass.data();
  const std::uint8_t* fixed = bodies_.fixed.data();
  const std::uint8_t* iso = rot_iso_.data();
  const double* inv_inertia = bodies_.inv_inertia.data();
  const double* xb = pos_at_build_.data();
  double* ve_out = vel_eval_.data();
  double* oe_out = omega_eval_.data();
  double maxd = 0.0;
  const bool fluid_extras = fluid_.any(), fluid_on = fluid_.active();
  if (fluid_extras) fluid_.resize(n);
  const PairView pair_view{pairs_.a.data(), pairs_.b.data(), touch, ostart, pstart, ppair};
  const double t_eval = kick_end ? time_s_ + dt_ : time_s_;  // the time level of the forces gathered
  const bool fluid_refresh = fluid_refresh_;  // false: the fluid loads of the last evaluation held
  const double fluid_tau = fluid_tau_;
  if (gather && fluid_on && fluid_refresh) fluid_.prepare_shielding(bodies_, pair_view);
  double* acc = timing_active_ && !thread_acc_.empty() ? thread_acc_.data() : nullptr;  // phase timers
  // Under the splitting integrator a step's contacts, walls, structures and fluid loads read the
  // evaluation velocities (vel_eval_, omega_eval_), never the half-step omega; within a run a
  // pass that drifts on to a next step can leave omega for the pass that ends the run (which
  // always refreshes it), the same values as refreshing it every step.
  // Likewise the gathered force and torque: such a pass uses them itself and the next pass
  // gathers them again, so only the pass that ends the run stores them.
  // (the fluid reads the evaluation velocities too; its prediction over an update interval
  // reads the stored force and torque of the level before, so they are stored with the fluid on)
  const bool skip_omega = sync_eval && kick_drift && kick_end;
  const bool store_ft = !(skip_omega && gather) || fluid_extras;
  const bool g_zero = g.x == 0.0 && g.y == 0.0 && g.z == 0.0;  // m g is then +0, added without reading m
#pragma omp parallel for schedule(static) reduction(max : maxd)
  for (std::int64_t i = 0; i < n; ++i) {
    V3 F, T;
    if (!gather) {
      F = load3(frc + 3 * i);
      T = load3(trq + 3 * i);
    } else {
      F = {0.0, 0.0, 0.0};
      T = {0.0, 0.0, 0.0};
      for (std::int64_t k = ostart[i]; k < ostart[i + 1]; ++k) {
        if (!touch[k]) continue;
        const double* s = slot + kSlotWidth * k;
        F.x += s[0]; F.y += s[1]; F.z += s[2];
        T.x += s[3]; T.y += s[4]; T.z += s[5];
      }
      for (std::int64_t q = pstart[i]; q < pstart[i + 1]; ++q) {
        const std::int64_t k = ppair[q];
        if (!touch[k]) continue;
        const double* s = slot + kSlotWidth * k;
        F.x -= s[0]; F.y -= s[1]; F.z -= s[2];
        T.x += s[6]; T.y += s[7]; T.z += s[8];
      }
      for (std::int64_t w = 0; w < nw; ++w) {
        double* hist = wall_history_.data() + (w * n + i) * kHistoryWidth;
        WallContactInput in;
        if (!walls_[w].near(load3(pos + 3 * i), bodies_.radius[i], &in.del)) {
          wall_touching_[w * n + i] = 0;
          hist[0] = hist[1] = hist[2] = 0.0;
          continue;
        }
        in.radius = bodies_.radius[i];
        in.vel = load3(vel_e + 3 * i);
        in.omega = load3(om_e + 3 * i);
        in.inv_mass = inv_mass[i];
        in.dt = dt;
        in.update_history = update_history;
        V3 fw, tw;
        const bool t = law_->compute_wall(in, hist, &fw, &tw);
        wall_touching_[w * n + i] = t ? 1 : 0;
        if (t) {
          F = F + fw;
          T = T + tw;
        }
      }
      if (structures) {
        F = F + load3(s_force + 3 * i);
        T = T + load3(s_torque + 3 * i);
      }
      if (fluid_on) {
        const double tf = acc ? phase_clock_s() : 0.0;
        if (fluid_refresh)  // the last level's stored load gives the rates of the prediction (tau > 0)
          fluid_.add_floe_load(i, bodies_, vel_e, om_e, t_eval, &F, &T, fluid_tau, load3(frc + 3 * i),
                               load3(trq + 3 * i));
        else
          fluid_.add_held_load(i, &F, &T);
        if (acc) acc[kPhaseLine * thread_index()] += phase_clock_s() - tf;
      }
      if (!fixed[i]) F = F + (g_zero ? V3{} : bodies_.mass[i] * g);
      if (planar) {
        F.z = 0.0;
        T.x = T.y = 0.0;
      }
      if (store_ft) {
        store3(frc + 3 * i, F);
        store3(trq + 3 * i, T);
      }
    }
    if (fixed[i]) {
      if (sync && kick_drift) {
        store3(ve_out + 3 * i, V3{});
        store3(oe_out + 3 * i, V3{});
      }
      continue;
    }
    double* v = vel + 3 * i;
    double* L = angm + 3 * i;
    const double dtfm = dtf * inv_mass[i];
    V3 Fk = F, Tk = T;  // what the kick applies: the added mass and the hold act here
    if (fluid_extras) fluid_.kick_load(i, quat + 4 * i, &Fk, &Tk, v, L);
    const int nkick = (kick_end ? 1 : 0) + (kick_drift ? 1 : 0);
    for (int kk = 0; kk < nkick; ++kk) {
      v[0] += dtfm * Fk.x; v[1] += dtfm * Fk.y; v[2] += dtfm * Fk.z;
      L[0] += dtf * Tk.x; L[1] += dtf * Tk.y; L[2] += dtf * Tk.z;
      if (planar) {
        v[2] = 0.0;
        L[0] = L[1] = 0.0;
      }
    }
    double* w = omg + 3 * i;
    if (kick_drift) {
      double* x = pos + 3 * i;
      x[0] += dt * v[0]; x[1] += dt * v[1]; x[2] += dt * v[2];
      Quat q = load4(quat + 4 * i);
      if (planar) {
        // rotation about z by omega_z(n+1/2) dt: exact in planar mode
        if (iso[i]) {
          w[0] = 0.0; w[1] = 0.0; w[2] = inv_inertia[3 * i] * L[2];
        } else {
          refresh_omega(i, L, w);
        }
        q = qrenormalised(rotate_about_z(q, dt * w[2]));
      } else if (iso[i] || lammps_rot) {
        // rotation by omega(n+1/2) dt about a fixed axis: exact for isotropic bodies
        if (iso[i]) {
          const double ii = inv_inertia[3 * i];
          w[0] = ii * L[0]; w[1] = ii * L[1]; w[2] = ii * L[2];
        } else {
          refresh_omega(i, L, w);
        }
        q = qrenormalised(qmul(rotation_quat(dt * load3(w)), q));
      } else {
        const double* ii = inv_inertia + 3 * i;
        q = (axisym_exact_ && ii[0] == ii[1]) ? free_rotation_axisymmetric(q, load3(L), ii, dt)
                                              : free_rotation(q, load3(L), bodies_.inertia.row(i), false, dt);
      }
      store4(quat + 4 * i, q);
      if (sync) {
        double* ve = ve_out + 3 * i;
        double Le[3] = {L[0] + dtf * Tk.x, L[1] + dtf * Tk.y, L[2] + dtf * Tk.z};
        ve[0] = v[0] + dtfm * Fk.x; ve[1] = v[1] + dtfm * Fk.y; ve[2] = v[2] + dtfm * Fk.z;
        if (planar) {
          ve[2] = 0.0;
          Le[0] = Le[1] = 0.0;
        }
        if (iso[i]) {
          const double ii = inv_inertia[3 * i];
          double* oe = oe_out + 3 * i;
          oe[0] = ii * Le[0]; oe[1] = ii * Le[1]; oe[2] = ii * Le[2];
        } else if (!planar) {  // refresh_omega's arithmetic, inline
          store3(oe_out + 3 * i, angular_velocity(q, load3(Le), inv_inertia + 3 * i, false));
        } else {
          refresh_omega(i, Le, oe_out + 3 * i);
        }
      }
      const double dx = x[0] - xb[3 * i], dy = x[1] - xb[3 * i + 1], dz = x[2] - xb[3 * i + 2];
      maxd = std::max(maxd, dx * dx + dy * dy + dz * dz);
    }
    if (skip_omega) continue;
    if (iso[i]) {
      const double ii = inv_inertia[3 * i];
      w[0] = ii * L[0]; w[1] = ii * L[1]; w[2] = ii * L[2];
    } else if (!planar) {  // refresh_omega's arithmetic, inline
      store3(w, angular_velocity(load4(quat + 4 * i), load3(L), inv_inertia + 3 * i, false));
    } else {
      refresh_omega(i, L, w);
    }
  }
  if (kick_drift) max_disp_sq_ = maxd;
}

std::int64_t Engine::fluid_interval_for_run() {
  std::int64_t k = fluid_.active() ? fluid_.settings().update_interval : 1;
  if (k > 1) {
    // at most kFluidIntervalShare of the fastest fluid mode's stable step (heave, tilt): the
    // held loads then stay far inside the modes' own stability limit
    StableStep best;
    best.dt_critical_s = std::numeric_limits<double>::infinity();
    fluid_.bound_step(bodies_, &best);
    if (std::isfinite(best.dt_critical_s))
      k = std::min<std::int64_t>(k, std::max<std::int64_t>(1, static_cast<std::int64_t>(
                                            std::floor(kFluidIntervalShare * best.dt_critical_s / dt_))));
  }
  fluid_interval_used_ = k;
  return k;
}

void Engine::evaluate_forces(bool update_history) {
  fluid_refresh_ = true;
  fluid_tau_ = 0.0;
  compute_pair_forces(update_history);
  timed_body_pass(true, update_history, false, false);
  forces_valid_ = true;
}

void Engine::setup_forces() {
  refresh_rotation_kinds();
  evaluate_forces(false);
}

void Engine::refresh_rotation_kinds() {
  const std::int64_t n = bodies_.size();
  rot_iso_.resize(n);
  for (std::int64_t i = 0; i < n; ++i) {
    const double* I = bodies_.inertia.row(i);
    // planar bodies of equal inertia about every axis rotate like spheres
    rot_iso_[i] = (I[0] == I[1] && I[1] == I[2]) ? 1 : 0;
  }
  refresh_lean_applicability();
}

void Engine::run(std::int64_t nsteps) {
  if (nsteps < 0) throw std::invalid_argument("number of steps must be >= 0");
  fluid_.check_ready();
#ifdef _OPENMP
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads());
#endif
  // the timers count only inside run() (not a set-up evaluation called on its own)
  struct TimingScope {
    bool& flag;
    TimingScope(bool& f, bool on) : flag(f) { flag = on; }
    ~TimingScope() { flag = false; }
  } timing_scope(timing_active_, timing_);
  const double t_run = timing_active_ ? phase_clock_s() : 0.0;
  fluid_interval_used_ = 1;
  refresh_rotation_kinds();
  if (!forces_valid_) evaluate_forces(false);
  if (pos_at_build_.size() != 3 * static_cast<std::size_t>(bodies_.size())) rebuild_neighbours();
  if (nsteps > 0) timed_body_pass(false, true, false, true);  // first half kick and drift
  if (lean_steps_apply()) {
    // the same steps in one parallel region (body_pass_lean.cpp)
    const double t0 = timing_active_ ? phase_clock_s() : 0.0, nb0 = phase_.neighbour_s;
    lean_steps(nsteps);
    if (timing_active_) phase_.fused_s += (phase_clock_s() - t0) - (phase_.neighbour_s - nb0);
  } else {
    // the fluid's update interval k: force level m0 + s + 1 evaluates the fluid when s is a
    // multiple of k (predicted to the middle of the levels it serves, up to the run's last one
    // exclusive) and at the run's last level exactly; level m0 came exact from before the run
    const std::int64_t k_fluid = fluid_interval_for_run();
    for (std::int64_t s = 0; s < nsteps; ++s) {
      compute_pair_forces(true);
      const bool last = (s + 1 == nsteps);
      if (k_fluid > 1) {
        fluid_refresh_ = last || s % k_fluid == 0;
        const std::int64_t served = std::min(k_fluid, nsteps - s - 1);
        fluid_tau_ = (fluid_refresh_ && !last) ? 0.5 * static_cast<double>(served - 1) * dt_ : 0.0;
      }
      // gather, second half kick, and (unless last) the next step's first half kick and drift
      timed_body_pass(true, true, true, !last);
      ++step_;
      time_s_ += dt_;
    }
    fluid_refresh_ = true;
    fluid_tau_ = 0.0;
  }
  forces_valid_ = true;
  if (timing_active_) {
    phase_.total_s += phase_clock_s() - t_run;
    phase_.steps += nsteps;
  }
#ifdef _OPENMP
  omp_set_num_threads(saved);
#endif
}

NeighbourStats Engine::neighbour_stats() const {
  NeighbourStats s;
  s.builds = builds_;
  s.pairs = pairs_.size();
  s.size_classes = static_cast<std::int64_t>(classes_.upper_radius.size());
  s.cells = grid_.cells_total();
  s.spatial_layouts = order_layouts_;
  return s;
}

Energies Engine::energies() const {
  Energies e;
  const std::int64_t n = bodies_.size();
  const V3 g = load3(cfg_.gravity);
  for (std::int64_t i = 0; i < n; ++i) {
    if (bodies_.fixed[i]) continue;
    const V3 v = load3(bodies_.vel.row(i));
    e.translational_J += 0.5 * bodies_.mass[i] * dot(v, v);
    e.rotational_J += 0.5 * dot(load3(bodies_.omega.row(i)), load3(bodies_.ang_mom.row(i)));
    V3 x = load3(bodies_.pos.row(i));
    for (int d = 0; d < 3; ++d)
      if (box_.periodic[d]) (&x.x)[d] += bodies_.image.row(i)[d] * box_.length[d];
    e.gravity_potential_J -= bodies_.mass[i] * dot(g, x);
  }
  for (std::int64_t k = 0; k < pairs_.size(); ++k) {
    if (!pairs_.touching[k]) continue;
    const int i = pairs_.a[k], j = pairs_.b[k];
    V3 d = load3(bodies_.pos.row(i)) - load3(bodies_.pos.row(j));
    if (box_.any()) d = box_.minimum_image(d);
    const double overlap = bodies_.radius[i] + bodies_.radius[j] - norm(d);
    const int sw = law_->pair_state_width();
    const ContactEnergy ce = sw > 0 ? law_->pair_state_energy(pair_state_.data() + sw * k)
                                    : law_->stored_energy(overlap, pairs_.history.data() + kHistoryWidth * k);
    e.normal_spring_J += ce.normal_J;
    e.tangential_spring_J += ce.tangential_J;
  }
  for (std::size_t w = 0; w < walls_.size(); ++w)
    for (std::int64_t i = 0; i < n; ++i) {
      if (!wall_touching_[w * n + i]) continue;
      const double d = dot(load3(bodies_.pos.row(i)) - walls_[w].point, walls_[w].normal);
      const ContactEnergy ce = law_->stored_energy(bodies_.radius[i] - std::fabs(d),
                                                   wall_history_.data() + (w * n + i) * kHistoryWidth);
      e.normal_spring_J += ce.normal_J;
      e.tangential_spring_J += ce.tangential_J;
    }
  structure_energies(&e);
  return e;
}

void Engine::momentum(double p[3], double ang[3]) const {
  V3 P{}, A{};
  for (std::int64_t i = 0; i < bodies_.size(); ++i) {
    if (bodies_.fixed[i]) continue;
    const V3 mv = bodies_.mass[i] * load3(bodies_.vel.row(i));
    V3 x = load3(bodies_.pos.row(i));
    for (int d = 0; d < 3; ++d)
      if (box_.periodic[d]) (&x.x)[d] += bodies_.image.row(i)[d] * box_.length[d];
    P = P + mv;
    A = A + cross(x, mv) + load3(bodies_.ang_mom.row(i));
  }
  store3(p, P);
  store3(ang, A);
}

std::vector<ContactRecord> Engine::contacts() const {
  std::vector<ContactRecord> out;
  const std::int64_t n = bodies_.size();
  for (std::int64_t k = 0; k < pairs_.size(); ++k) {
    if (!pairs_.touching[k]) continue;
    const int i = pairs_.a[k], j = pairs_.b[k];
    V3 d = load3(bodies_.pos.row(i)) - load3(bodies_.pos.row(j));
    if (box_.any()) d = box_.minimum_image(d);
    ContactRecord c;
    c.id_a = bodies_.id[i];
    c.id_b = bodies_.id[j];
    c.overlap_m = bodies_.radius[i] + bodies_.radius[j] - norm(d);
    if (law_->pair_state_width() > 0)
      c.overlap_m = law_->pair_state_overlap(pair_state_.data() + law_->pair_state_width() * k);
    const double* s = pairs_.slot.data() + kSlotWidth * k;
    for (int q = 0; q < 3; ++q) {
      c.force_on_a[q] = s[q];
      c.torque_on_a[q] = s[3 + q];
    }
    out.push_back(c);
  }
  // Wall contacts: recompute the force from the stored state without touching the history.
  for (std::size_t w = 0; w < walls_.size(); ++w)
    for (std::int64_t i = 0; i < n; ++i) {
      if (!wall_touching_[w * n + i]) continue;
      WallContactInput in;
      if (!walls_[w].near(load3(bodies_.pos.row(i)), bodies_.radius[i], &in.del)) continue;
      in.radius = bodies_.radius[i];
      in.vel = load3(bodies_.vel.row(i));
      in.omega = load3(bodies_.omega.row(i));
      in.inv_mass = bodies_.inv_mass[i];
      in.dt = dt_;
      in.update_history = false;
      double hist[kHistoryWidth];
      std::copy(wall_history_.begin() + (w * n + i) * kHistoryWidth,
                wall_history_.begin() + (w * n + i + 1) * kHistoryWidth, hist);
      V3 fw, tw;
      if (!law_->compute_wall(in, hist, &fw, &tw)) continue;
      ContactRecord c;
      c.id_a = bodies_.id[i];
      c.id_b = -1 - static_cast<std::int64_t>(w);
      c.overlap_m = bodies_.radius[i] - norm(in.del);
      store3(c.force_on_a, fw);
      store3(c.torque_on_a, tw);
      out.push_back(c);
    }
  return out;
}

}  // namespace floejam::dem
