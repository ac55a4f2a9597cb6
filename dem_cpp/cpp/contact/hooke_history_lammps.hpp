// LAMMPS pair_style gran/hooke/history, reproduced operation by operation (LAMMPS source
// src/GRANULAR/pair_gran_hooke_history.cpp and fix_wall_gran.cpp, hooke_history):
//   normal:      F_n = (kn (R_i + R_j - r) / r - meff gamma_n v_n / r^2) del   (tension allowed)
//   tangential:  shear += v_t,rel dt; shear projected onto the tangent plane;
//                F_t = -(kt shear + meff gamma_t v_t,rel), capped at mu |F_n| (spring plus damping),
//                with the shear reset to the capped value; gamma_t = gamma_n / 2 by default.
//   torque:      T_i = -R_i (del x F_t) / r,  T_j = -R_j (del x F_t) / r.
// meff = m_i m_j / (m_i + m_j), or the moving body's mass against a fixed one.
#pragma once
#include <cmath>
#include <cstdint>

#include "contact/law.hpp"

namespace floejam::dem {

struct HookeHistoryParams {
  double kn = 0.0;               // N/m
  double kt = 0.0;               // N/m
  double gamma_n = 0.0;          // 1/s, damping force = meff gamma_n v_n
  double gamma_t = 0.0;          // 1/s
  double mu = 0.0;               // Coulomb friction coefficient
  bool damp_tangential = true;   // LAMMPS dampflag
  bool limit_damping = false;    // LAMMPS limit_damping: no tensile normal force
};

struct HookeHistoryResult {
  V3 force_i;   // on body i
  V3 tor;       // (del x F_t) / r; torque on i is -R_i tor, on j is -R_j tor
};

// The pure pair kernel. `shear` is the pair's history (in/out). Returns false (and clears the
// history) when the spheres do not overlap.
inline bool hooke_history_pair(const HookeHistoryParams& p, V3 del, double radi, double radj,
                               V3 vi, V3 vj, V3 wi, V3 wj, double meff, double dt,
                               bool shearupdate, double* shear, HookeHistoryResult* out) {
  const double rsq = del.x * del.x + del.y * del.y + del.z * del.z;
  const double radsum = radi + radj;
  if (rsq >= radsum * radsum) {
    shear[0] = shear[1] = shear[2] = 0.0;
    return false;
  }
  const double r = std::sqrt(rsq);
  const double rinv = 1.0 / r;
  const double rsqinv = 1.0 / rsq;

  // relative translational velocity, split into normal and tangential parts
  const double vr1 = vi.x - vj.x, vr2 = vi.y - vj.y, vr3 = vi.z - vj.z;
  const double vnnr = vr1 * del.x + vr2 * del.y + vr3 * del.z;
  const double vn1 = del.x * vnnr * rsqinv, vn2 = del.y * vnnr * rsqinv, vn3 = del.z * vnnr * rsqinv;
  const double vt1 = vr1 - vn1, vt2 = vr2 - vn2, vt3 = vr3 - vn3;

  // relative rotational velocity
  const double wr1 = (radi * wi.x + radj * wj.x) * rinv;
  const double wr2 = (radi * wi.y + radj * wj.y) * rinv;
  const double wr3 = (radi * wi.z + radj * wj.z) * rinv;

  // normal force: Hookean contact plus normal velocity damping
  const double damp = meff * p.gamma_n * vnnr * rsqinv;
  double ccel = p.kn * (radsum - r) * rinv - damp;
  if (p.limit_damping && ccel < 0.0) ccel = 0.0;

  // relative velocity at the contact point
  const double vtr1 = vt1 - (del.z * wr2 - del.y * wr3);
  const double vtr2 = vt2 - (del.x * wr3 - del.z * wr1);
  const double vtr3 = vt3 - (del.y * wr1 - del.x * wr2);

  // shear history: accumulate, then project onto the tangent plane
  if (shearupdate) {
    shear[0] += vtr1 * dt;
    shear[1] += vtr2 * dt;
    shear[2] += vtr3 * dt;
  }
  const double shrmag = std::sqrt(shear[0] * shear[0] + shear[1] * shear[1] + shear[2] * shear[2]);
  const double rsht = (shear[0] * del.x + shear[1] * del.y + shear[2] * del.z) * rsqinv;
  if (shearupdate) {
    shear[0] -= rsht * del.x;
    shear[1] -= rsht * del.y;
    shear[2] -= rsht * del.z;
  }

  // tangential force: shear spring plus tangential velocity damping
  const double gt = p.damp_tangential ? p.gamma_t : 0.0;
  double fs1 = -(p.kt * shear[0] + meff * gt * vtr1);
  double fs2 = -(p.kt * shear[1] + meff * gt * vtr2);
  double fs3 = -(p.kt * shear[2] + meff * gt * vtr3);

  // Coulomb limit on spring plus damping; the shear is reset to the capped force
  const double fs = std::sqrt(fs1 * fs1 + fs2 * fs2 + fs3 * fs3);
  const double fn = p.mu * std::fabs(ccel * r);
  if (fs > fn) {
    if (shrmag != 0.0) {
      const double s = fn / fs;
      const double c = meff * gt / p.kt;
      shear[0] = s * (shear[0] + c * vtr1) - c * vtr1;
      shear[1] = s * (shear[1] + c * vtr2) - c * vtr2;
      shear[2] = s * (shear[2] + c * vtr3) - c * vtr3;
      fs1 *= s;
      fs2 *= s;
      fs3 *= s;
    } else {
      fs1 = fs2 = fs3 = 0.0;
    }
  }

  out->force_i = {del.x * ccel + fs1, del.y * ccel + fs2, del.z * ccel + fs3};
  out->tor = {rinv * (del.y * fs3 - del.z * fs2), rinv * (del.z * fs1 - del.x * fs3),
              rinv * (del.x * fs2 - del.y * fs1)};
  return true;
}

// The angular velocity of body i as the batch holds it.
struct SpinFromBatch {
  const double* omega;
  V3 operator()(std::int32_t i) const { return load3(omega + 3 * i); }
};

// One listed pair k of a batch: the pair kernel around hooke_history_pair, writing the pair's
// slot, touching flag and history. compute_pairs runs it over every pair; the engine's lean step
// (engine/body_pass_lean.cpp) runs it inside its own parallel region. `mass`, when given, holds
// 1 / inv_mass of every body computed beforehand (the same values, fewer divisions per pair).
// `spin(i)` gives the angular velocity of body i (the lean step derives it from the angular
// momentum instead of storing it every step).
template <class Spin>
inline void hooke_history_list_pair(const HookeHistoryParams& p, const PairBatch& bt, bool periodic,
                                    std::int64_t k, const double* mass, const Spin& spin) {
  const int i = bt.a[k], j = bt.b[k];
  V3 del = load3(bt.pos + 3 * i) - load3(bt.pos + 3 * j);
  if (periodic) del = bt.box.minimum_image(del);
  double* shear = bt.history + kHistoryWidth * k;
  const double radi = bt.radius[i], radj = bt.radius[j];
  const double radsum = radi + radj;
  // Cheap rejection first: most listed pairs are within the skin but not touching.
  if (del.x * del.x + del.y * del.y + del.z * del.z >= radsum * radsum) {
    // clear the history only when the contact has just ended: no stores for pairs that
    // stay apart (most of the list)
    if (bt.touching[k]) {
      bt.touching[k] = 0;
      shear[0] = shear[1] = shear[2] = 0.0;
    }
    return;
  }
  // meff = m_i m_j / (m_i + m_j); against a fixed body (inverse mass 0) the moving body's mass
  const double imi = bt.inv_mass[i], imj = bt.inv_mass[j];
  double meff;
  if (mass) {
    if (imi == 0.0) meff = mass[j];
    else if (imj == 0.0) meff = mass[i];
    else meff = mass[i] * mass[j] / (mass[i] + mass[j]);
  } else if (imi == 0.0) meff = 1.0 / imj;
  else if (imj == 0.0) meff = 1.0 / imi;
  else {
    const double mi = 1.0 / imi, mj = 1.0 / imj;
    meff = mi * mj / (mi + mj);
  }
  HookeHistoryResult res;
  hooke_history_pair(p, del, radi, radj, load3(bt.vel + 3 * i), load3(bt.vel + 3 * j), spin(i), spin(j), meff,
                     bt.dt, bt.update_history, shear, &res);
  bt.touching[k] = 1;
  double* s = bt.slot + kSlotWidth * k;
  s[0] = res.force_i.x;
  s[1] = res.force_i.y;
  s[2] = res.force_i.z;
  s[3] = -radi * res.tor.x;
  s[4] = -radi * res.tor.y;
  s[5] = -radi * res.tor.z;
  s[6] = -radj * res.tor.x;
  s[7] = -radj * res.tor.y;
  s[8] = -radj * res.tor.z;
}

inline void hooke_history_list_pair(const HookeHistoryParams& p, const PairBatch& bt, bool periodic,
                                    std::int64_t k, const double* mass = nullptr) {
  hooke_history_list_pair(p, bt, periodic, k, mass, SpinFromBatch{bt.omega});
}

class HookeHistoryLammps final : public ContactLaw {
 public:
  explicit HookeHistoryLammps(const HookeHistoryParams& p) : p_(p) {}
  std::string name() const override { return "lammps/gran_hooke_history"; }
  std::map<std::string, double> parameters() const override;
  void compute_pairs(const PairBatch& batch) const override;
  bool compute_wall(const WallContactInput& in, double* history, V3* force, V3* torque) const override;
  ContactEnergy stored_energy(double overlap_m, const double* history) const override;
  double max_stiffness() const override { return p_.kn > p_.kt ? p_.kn : p_.kt; }
  double damping_coefficient(double meff) const override { return meff * p_.gamma_n; }
  const HookeHistoryParams& params() const { return p_; }

 private:
  HookeHistoryParams p_;
};

}  // namespace floejam::dem
