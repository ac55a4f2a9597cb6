// The floe pass: Engine::body_pass for the pass every step of a run makes under the splitting
// integrator (gather, the second half kick, the next step's first half kick and drift), in
// three dimensions, without plane walls and without the fluid (whose loads and kick terms stay
// with the general pass). The
// per-body operations are those of the general pass, in the same order and with the same
// arithmetic, so the results are bitwise the same (dem_cpp/tests/test_floe_pass.py); what
// differs is that everything the general pass decides per body and per call (planar mode,
// integrator kind, the wall loop, whether to store the gathered force) is decided once here, the
// body's state is held in locals through the pass, and the inner loop is one instance with and one without structure contacts (a template), so it is
// short and branch-light.
//
// It leaves the gathered force and torque and the half-step angular velocity unstored, as the
// general pass does for such a pass (nothing in a step reads them; the pass that ends the run
// stores both).
#include <algorithm>

#include "engine/engine.hpp"
#include "integrators/rotation.hpp"

namespace floejam::dem {

bool Engine::floe_pass_scene() const {
  return floe_pass_enabled_ && kind_ == IntegratorKind::Splitting && !cfg_.planar && walls_.empty() && !fluid_.any();
}

bool Engine::floe_pass_applies(bool gather, bool update_history, bool kick_end, bool kick_drift) const {
  return gather && update_history && kick_end && kick_drift && floe_pass_scene();
}

template <bool kStructures>
double Engine::floe_pass_loop() {
  const std::int64_t n = bodies_.size();
  const double dt = dt_, dtf = 0.5 * dt_;
  const double* slot = pairs_.slot.data();
  const std::uint8_t* touch = pairs_.touching.data();
  const std::int64_t* ostart = pairs_.owner_start.data();
  const std::int64_t* pstart = pairs_.partner_start.data();
  const std::int64_t* ppair = pairs_.partner_pair.data();
  const V3 g = load3(cfg_.gravity);
  const bool g_zero = g.x == 0.0 && g.y == 0.0 && g.z == 0.0;
  const double* s_force = structures_.force.data();
  const double* s_torque = structures_.torque.data();
  double* pos = bodies_.pos.data();
  double* vel = bodies_.vel.data();
  double* angm = bodies_.ang_mom.data();
  double* quat = bodies_.quat.data();
  const double* mass = bodies_.mass.data();
  const double* inv_mass = bodies_.inv_mass.data();
  const std::uint8_t* fixed = bodies_.fixed.data();
  const std::uint8_t* iso = rot_iso_.data();
  const double* inv_inertia = bodies_.inv_inertia.data();
  const double* xb = pos_at_build_.data();
  double* ve_out = vel_eval_.data();
  double* oe_out = omega_eval_.data();
  const bool axisym_exact = axisym_exact_;
  // the seed law's pair loop, just before, flagged the bodies of its touching pairs
  std::uint8_t* flag = seed_law_ ? contact_flag_.data() : nullptr;
  double maxd = 0.0;
#pragma omp parallel for schedule(static) reduction(max : maxd)
  for (std::int64_t i = 0; i < n; ++i) {
    V3 F{0.0, 0.0, 0.0}, T{0.0, 0.0, 0.0};
    // a body no pair of which touched sums nothing: its sums stay the zero they start from
    const bool sum = flag == nullptr || flag[i];
    if (flag != nullptr && sum) flag[i] = 0;
    for (std::int64_t k = ostart[i]; sum && k < ostart[i + 1]; ++k) {
      if (!touch[k]) continue;
      const double* s = slot + kSlotWidth * k;
      F.x += s[0]; F.y += s[1]; F.z += s[2];
      T.x += s[3]; T.y += s[4]; T.z += s[5];
    }
    for (std::int64_t q = pstart[i]; sum && q < pstart[i + 1]; ++q) {
      const std::int64_t k = ppair[q];
      if (!touch[k]) continue;
      const double* s = slot + kSlotWidth * k;
      F.x -= s[0]; F.y -= s[1]; F.z -= s[2];
      T.x += s[6]; T.y += s[7]; T.z += s[8];
    }
    if (kStructures) {
      F = F + load3(s_force + 3 * i);
      T = T + load3(s_torque + 3 * i);
    }
    if (fixed[i]) {
      store3(ve_out + 3 * i, V3{});
      store3(oe_out + 3 * i, V3{});
      continue;
    }
    F = F + (g_zero ? V3{} : mass[i] * g);
    const double dtfm = dtf * inv_mass[i];
    // the second half kick of this step, then the first of the next: two kicks, as the general
    // pass makes them (a run split between calls makes them in two passes)
    V3 v = load3(vel + 3 * i), L = load3(angm + 3 * i);
    v.x += dtfm * F.x; v.y += dtfm * F.y; v.z += dtfm * F.z;
    L.x += dtf * T.x; L.y += dtf * T.y; L.z += dtf * T.z;
    v.x += dtfm * F.x; v.y += dtfm * F.y; v.z += dtfm * F.z;
    L.x += dtf * T.x; L.y += dtf * T.y; L.z += dtf * T.z;
    V3 x = load3(pos + 3 * i);
    x.x += dt * v.x; x.y += dt * v.y; x.z += dt * v.z;
    Quat q = load4(quat + 4 * i);
    const double* ii = inv_inertia + 3 * i;
    if (iso[i]) {
      const V3 w{ii[0] * L.x, ii[0] * L.y, ii[0] * L.z};
      q = qrenormalised(qmul(rotation_quat(dt * w), q));
    } else if (axisym_exact && ii[0] == ii[1]) {
      q = free_rotation_axisymmetric(q, L, ii, dt);
    } else {
      q = free_rotation(q, L, bodies_.inertia.row(i), false, dt);
    }
    store3(pos + 3 * i, x);
    store3(vel + 3 * i, v);
    store3(angm + 3 * i, L);
    store4(quat + 4 * i, q);
    // the velocities the next step's forces are evaluated with
    const V3 Le{L.x + dtf * T.x, L.y + dtf * T.y, L.z + dtf * T.z};
    store3(ve_out + 3 * i, V3{v.x + dtfm * F.x, v.y + dtfm * F.y, v.z + dtfm * F.z});
    store3(oe_out + 3 * i, iso[i] ? V3{ii[0] * Le.x, ii[0] * Le.y, ii[0] * Le.z} : angular_velocity(q, Le, ii, false));
    const double dx = x.x - xb[3 * i], dy = x.y - xb[3 * i + 1], dz = x.z - xb[3 * i + 2];
    maxd = std::max(maxd, dx * dx + dy * dy + dz * dz);
  }
  return maxd;
}

void Engine::run_floe_pass() {
  const std::int64_t n = bodies_.size();
  vel_eval_.resize(3 * n);
  omega_eval_.resize(3 * n);
  max_disp_sq_ = structures_.force.empty() ? floe_pass_loop<false>() : floe_pass_loop<true>();
}

}  // namespace floejam::dem
