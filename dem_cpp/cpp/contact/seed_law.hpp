// The contact law of the seed paper (Hopkins & Daly 2003, section 3, eqs. 3-4), registered as
// `seed/hopkins_daly`, for the floe shapes (dilated disks, R1 >= 0) against floes, piers, bed
// and bank triangles and plane walls.
//
//   normal:     F_n = k_n delta - eta v_n (seed eq. 3), no tension: the contact is active only
//               while F_n > 0, so it ends when the force returns to zero, not the overlap;
//               k_n = E_contact h_min (the thinner floe's thickness; a floe's own against a
//               structure), eta = 2 zeta sqrt(k_n m_eff) (m_eff of the pair; the floe's mass
//               against a structure), so the damping ratio zeta does not depend on floe size.
//   tangential: F_t(m) = F_t(m-1) - k_t v_t dt (seed eq. 4), k_t = 0.6 k_n; the stored force is
//               turned with the contact frame each step (the turn of the normal, then the pair's
//               mean spin about it), scaled back to mu |F_n| when it exceeds it, and forgotten
//               when the contact ends.
//
// A face-to-face floe contact is a four-point manifold (geometry/face_manifold.hpp): each point
// carries k_n / 4 and eta / 4, so the stacked contact keeps k_n and the damping ratio set.
#pragma once
#include <cmath>
#include <string>

#include "contact/law.hpp"
#include "util/small_angle.hpp"

namespace floejam::dem {

struct SeedLawParams {
  double E_contact = 1e7;        // Pa: k_n = E_contact * h_min
  double damping_ratio = 0.9;    // zeta of the normal dashpot
  double kt_ratio = 0.6;         // k_t / k_n (seed: 60 %)
  double mu = 0.0;               // floe-floe friction
  double pier_friction = 0.0;    // floe-pier friction
  double bed_friction = 0.0;     // floe against bed/bank triangles and plane walls
  double manifold_tilt_rad = 0.05;     // below this relative tilt a face pair is a manifold
  double manifold_release_rad = 0.07;  // above it a single point; blended between
  bool fast_path = false;        // nearly-parallel closed form of the floe-floe distance
  bool face_manifold = true;     // false: every contact is a single point (for comparison)
  bool slab_test = true;         // skip untouching pairs in separate horizontal slabs (same results)
  bool warm_rims = true;         // a touching pair's rim-to-rim search starts from its last pair
  bool plane_cull = true;        // skip triangles whose plane the floe cannot reach (same results)
  bool structure_cache = true;   // a floe's structure query from its kept list (same results)
};

// Per-point state: the stored tangential force (space frame) and whether the point is active.
constexpr int kSeedPointWidth = 4;
// Per-pair state of the seed law (PairBatch::pair_state):
//   [0] share of the face manifold, [1..3] the manifold's normal at the last evaluation,
//   [4] normal spring energy, [5] tangential spring energy, [6] largest overlap, [7..9] the
//   single point's normal at the last evaluation, [10, 11] the rim angles of the last
//   rim-to-rim closest pair plus 8 (0: none; the warm start of the next step's search),
//   then 5 points x kSeedPointWidth: the four manifold points and the single point.
constexpr int kSeedPairHeader = 12;
constexpr int kSeedPairWidth = kSeedPairHeader + 5 * kSeedPointWidth;

// Turns v by the smallest rotation that takes the unit n0 to the unit n1 (Rodrigues' formula
// with k = n0 x n1, (1 - cos) / sin^2 = 1 / (1 + cos)).
inline V3 turn_with_normal(V3 v, V3 n0, V3 n1) {
  const double c = dot(n0, n1);
  if (!(1.0 + c > 1e-12)) return V3{};  // the normal flipped: the old frame says nothing
  const V3 k = cross(n0, n1);
  return c * v + cross(k, v) + (dot(k, v) / (1.0 + c)) * k;
}

struct SeedPointResult {
  bool active = false;
  V3 force;         // on a
  double fn = 0.0;  // normal force magnitude (>= 0)
};

// One contact point of the seed law (the pure kernel).
//   overlap: delta of the dilated shapes; n: unit normal from b to a; n_prev: the normal at the
//   last evaluation; twist_rad: the pair's mean spin about n times dt (the contact frame's turn
//   about its normal); v_rel: velocity of a's material point minus b's at the contact point;
//   kn, kt, eta: this point's share; ft: the stored tangential force (in/out, cleared when the
//   contact is not active); update: false on a set-up evaluation (the history is not advanced).
inline SeedPointResult seed_point(double overlap, V3 n, V3 n_prev, double twist_rad, V3 v_rel, double kn,
                                  double kt, double eta, double mu, double dt, bool update, double* ft) {
  SeedPointResult r;
  const double vn = dot(v_rel, n);
  const double fn = kn * overlap - eta * vn;
  if (!(overlap > 0.0) || !(fn > 0.0)) {
    ft[0] = ft[1] = ft[2] = 0.0;
    return r;
  }
  V3 t = load3(ft);
  if (update) {
    // keep the stored force in the tangent plane as the contact frame turns
    if (t.x != 0.0 || t.y != 0.0 || t.z != 0.0) {
      const double mag = norm(t);
      t = turn_with_normal(t, n_prev, n);
      if (twist_rad != 0.0) {
        double c, sn;
        cos_sin(twist_rad, &c, &sn);
        t = c * t + sn * cross(n, t);
      }
      t = t - dot(t, n) * n;
      const double m2 = norm(t);
      t = m2 > 0.0 ? (mag / m2) * t : V3{};
    }
    const V3 vt = v_rel - vn * n;
    t = t - (kt * dt) * vt;
    const double cap = mu * fn;
    const double tm = norm(t);
    if (tm > cap) t = tm > 0.0 ? (cap / tm) * t : V3{};
    store3(ft, t);
  } else {
    t = t - dot(t, n) * n;
  }
  r.active = true;
  r.fn = fn;
  r.force = fn * n + t;
  return r;
}

class SeedLaw final : public ContactLaw {
 public:
  explicit SeedLaw(const SeedLawParams& p) : p_(p) {}
  std::string name() const override { return "seed/hopkins_daly"; }
  std::map<std::string, double> parameters() const override;
  void compute_pairs(const PairBatch& batch) const override;
  // Plane walls, piers and triangles are handled by the engine's structure pass (the floe's
  // shape matters there): the sphere-only wall interface reports no contact.
  bool compute_wall(const WallContactInput&, double*, V3*, V3*) const override { return false; }
  ContactEnergy stored_energy(double overlap_m, const double* history) const override;
  double max_stiffness() const override { return 0.0; }
  double damping_coefficient(double) const override { return 0.0; }
  int pair_state_width() const override { return kSeedPairWidth; }
  ContactEnergy pair_state_energy(const double* state) const override {
    return {state[4], state[5]};
  }
  double pair_state_overlap(const double* state) const override { return state[6]; }

  double normal_stiffness(double h_min) const { return p_.E_contact * h_min; }
  double damping(double kn, double meff) const { return 2.0 * p_.damping_ratio * std::sqrt(kn * meff); }
  const SeedLawParams& params() const { return p_; }

 private:
  SeedLawParams p_;
};

}  // namespace floejam::dem
