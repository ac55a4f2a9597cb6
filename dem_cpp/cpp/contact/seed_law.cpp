// The seed law's pair loop over floe pairs: contact geometry of the dilated disks (spheres in
// closed form, disks by the certified kernels of geometry/), the face manifold for floes lying
// face to face, then the per-point kernel seed_point. Each pair writes only its own slot and
// state, so the result does not depend on the thread count.
#include "contact/seed_law.hpp"

#include <algorithm>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "engine/phase_times.hpp"
#include "geometry/face_manifold.hpp"
#include "geometry/floe_floe.hpp"
#include "integrators/rotation.hpp"

namespace floejam::dem {

std::map<std::string, double> SeedLaw::parameters() const {
  return {{"E_contact", p_.E_contact},
          {"damping_ratio", p_.damping_ratio},
          {"kt_ratio", p_.kt_ratio},
          {"mu", p_.mu},
          {"pier_friction", p_.pier_friction},
          {"bed_friction", p_.bed_friction},
          {"manifold_tilt_rad", p_.manifold_tilt_rad},
          {"manifold_release_rad", p_.manifold_release_rad},
          {"fast_path", p_.fast_path ? 1.0 : 0.0},
          {"face_manifold", p_.face_manifold ? 1.0 : 0.0},
          {"slab_test", p_.slab_test ? 1.0 : 0.0},
          {"warm_rims", p_.warm_rims ? 1.0 : 0.0},
          {"plane_cull", p_.plane_cull ? 1.0 : 0.0},
          {"structure_cache", p_.structure_cache ? 1.0 : 0.0}};
}

ContactEnergy SeedLaw::stored_energy(double, const double*) const { return {}; }

namespace {

int thread_index() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

struct PairPoints {
  int count = 0;
  bool manifold = false;
  V3 normal;
  V3 point[geometry::kManifoldPoints];
  double overlap[geometry::kManifoldPoints] = {0, 0, 0, 0};
  double weight[geometry::kManifoldPoints] = {0, 0, 0, 0};
};

// Share of the face manifold at relative tilt beta: 1 up to the manifold tilt, 0 from the
// release tilt on, a smoothstep between (and its derivative in beta).
inline double manifold_share(double beta, double b1, double b2, double* dshare) {
  *dshare = 0.0;
  if (beta <= b1) return 1.0;
  if (beta >= b2) return 0.0;
  const double x = (b2 - beta) / (b2 - b1);
  *dshare = -6.0 * x * (1.0 - x) / (b2 - b1);
  return x * x * (3.0 - 2.0 * x);
}

// A face manifold whose lens is the whole smaller disk (a floe lying on a larger one): the
// smaller floe's face rests on the larger one's face, so the contact normal is the larger
// floe's axis and each point's gap is the height of the smaller core above the larger core's
// plane (the face_manifold kernel uses the mean of the two axes, which tilts the normal, and so
// the friction, by half the floes' relative tilt). Same four-point rule on the smaller disk.
// The four points are material points of the smaller floe (along its body x and y axes), so the
// contact's elastic energy is a function of the configuration whose gradient is the points'
// forces: the manifold conserves energy exactly as the single point does.
inline bool disk_on_larger_face(const geometry::CoreDisk& A, const geometry::CoreDisk& B, double R2a, double R2b,
                                const Quat& qa, const Quat& qb, PairPoints* pp) {
  const bool a_small = A.R <= B.R;
  const geometry::CoreDisk& S = a_small ? A : B;
  const geometry::CoreDisk& L = a_small ? B : A;
  const V3 d = S.c - L.c;
  const V3 din = d - dot(d, L.a) * L.a;
  if (norm(din) + S.R > L.R) return false;
  V3 n = a_small ? B.a : A.a;
  if (dot(A.c - B.c, n) < 0.0) n = -n;  // from b to a
  const double r = S.R / std::sqrt(2.0);
  const Quat& qs = a_small ? qa : qb;
  const V3 ex = rotate(qs, V3{1.0, 0.0, 0.0}), ey = rotate(qs, V3{0.0, 1.0, 0.0});
  const V3 x[4] = {S.c + r * ex, S.c - r * ex, S.c + r * ey, S.c - r * ey};
  for (int q = 0; q < 4; ++q) {
    const double gap = a_small ? dot(x[q] - B.c, n) : dot(A.c - x[q], n);
    const V3 pa = a_small ? x[q] : x[q] + gap * n;
    pp->point[q] = geometry::contact_point(pa, n, gap, R2a, R2b);
    pp->overlap[q] = R2a + R2b - gap;
    pp->weight[q] = 0.25;
  }
  pp->normal = n;
  pp->count = 4;
  pp->manifold = true;
  return true;
}

inline void clear_state(double* st) {
  for (int q = 0; q < kSeedPairWidth; ++q) st[q] = 0.0;
}

}  // namespace

void SeedLaw::compute_pairs(const PairBatch& bt) const {
  const SeedLawParams p = p_;
  const bool periodic = bt.box.any();
  geometry::FloeFloeOptions gopt;
  gopt.fast_path = p.fast_path;
  // what the test of every listed pair reads, in locals: most pairs end at the bounding-sphere
  // test, and read through bt the compiler reloads each pointer after every store
  const std::int32_t* const pa = bt.a;
  const std::int32_t* const pb = bt.b;
  const double* const pos = bt.pos;
  const double* const radius = bt.radius;
  std::uint8_t* const touching = bt.touching;
  double* const pair_state = bt.pair_state;
  const PeriodicBox box = bt.box;
  const std::int64_t n_pairs = bt.n_pairs;
  // Blocks of listed pairs: a tight first loop tests every pair of a block for overlapping
  // bounding spheres (most are apart) and keeps the others, which the second loop computes; each
  // pair is computed as it would be in one loop, so the results are the same.
  constexpr std::int64_t kBlock = 256;
  constexpr double kSlabMargin = 1e-5;
  constexpr double kRimAngleOffset = 8.0;  // rim angles wrapped to [-pi, pi]: stored + 8, never 0
  const bool slab = p.slab_test;
  const double* const quat = bt.quat;
  const double* const core = bt.core_radius;
  const double* const dil = bt.dilation;
  auto z_half_extent = [&](int b) {
    const double* q = quat + 4 * b;
    const double az = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]);  // z component of the floe axis
    return dil[b] + core[b] * std::sqrt(std::max(0.0, 1.0 - az * az));
  };
  const std::int64_t n_blocks = (n_pairs + kBlock - 1) / kBlock;
#pragma omp parallel for schedule(dynamic, 1)
  for (std::int64_t blk = 0; blk < n_blocks; ++blk) {
    std::int64_t near_k[kBlock];
    V3 near_del[kBlock];
    int n_near = 0;
    const std::int64_t k_end = std::min(n_pairs, (blk + 1) * kBlock);
    for (std::int64_t k = blk * kBlock; k < k_end; ++k) {
      const int i = pa[k], j = pb[k];
      V3 del = load3(pos + 3 * i) - load3(pos + 3 * j);
      if (periodic) del = box.minimum_image(del);
      const double radsum = radius[i] + radius[j];
      if (dot(del, del) >= radsum * radsum) {  // bounding spheres apart
        if (touching[k]) {
          touching[k] = 0;
          clear_state(pair_state + kSeedPairWidth * k);
        }
        continue;
      }
      // A pair not touching whose solids lie in separate horizontal slabs (a floe resting
      // above another's layer, a layer dropped on a layer) ends as the second loop would end it:
      // a floe spans R2 + R1 sin(tilt) about its centre in z. The margin is ten times the
      // largest distance error the geometry allows itself (the fast path's 1e-6 m), so the
      // second loop would find these apart too.
      if (slab && !touching[k]) {
        const double adz = std::fabs(del.z);  // the thicknesses first: no square root for coplanar floes
        if (adz > dil[i] + dil[j] + kSlabMargin && adz > z_half_extent(i) + z_half_extent(j) + kSlabMargin) continue;
      }
      near_k[n_near] = k;
      near_del[n_near] = del;
      ++n_near;
    }
    for (int c = 0; c < n_near; ++c) {
      const std::int64_t k = near_k[c];
      const int i = pa[k], j = pb[k];
      const V3 del = near_del[c];
      double* st = pair_state + kSeedPairWidth * k;
      const V3 xa = load3(pos + 3 * i);
      const V3 xb = xa - del;  // b's image nearest to a
      const double R1a = bt.core_radius[i], R1b = bt.core_radius[j];
      const double R2a = bt.dilation[i], R2b = bt.dilation[j];
      // Two representations: the single closest point, and the face manifold of two nearly
      // parallel disks. The manifold holds below the manifold tilt, the single point above the
      // release tilt, and between them both act with shares s and 1 - s blended by a smoothstep
      // in the relative tilt beta. The blend's potential s U_m + (1 - s) U_s is kept exact by the
      // torque pair -(U_m - U_s) ds/dbeta dbeta/dphi, so a switch adds no energy.
      PairPoints single, face;
      double share = 0.0, dshare = 0.0;
      V3 tilt_axis{};  // (a x b') / sin beta
      if (R1a == 0.0 && R1b == 0.0) {
        const double r = norm(del);
        single.count = 1;
        single.normal = r > 0.0 ? (1.0 / r) * del : V3{0.0, 0.0, 1.0};
        single.overlap[0] = R2a + R2b - r;
        single.weight[0] = 1.0;
        single.point[0] = geometry::contact_point(xa, single.normal, r, R2a, R2b);
      } else {
        const double tg = bt.geometry_time ? phase_clock_s() : 0.0;  // phase timers
        const V3 ez{0.0, 0.0, 1.0};
        const Quat qa = load4(bt.quat + 4 * i), qb = load4(bt.quat + 4 * j);
        const geometry::CoreDisk A(xa, rotate(qa, ez), R1a);
        const geometry::CoreDisk B(xb, rotate(qb, ez), R1b);
        if (p.face_manifold && R1a > 0.0 && R1b > 0.0) {
          const geometry::FaceManifold fm = geometry::face_manifold(A, B, R2a, R2b, p.manifold_release_rad);
          if (fm.applies) {
            const V3 bs = dot(A.a, B.a) >= 0.0 ? B.a : -B.a;
            const V3 c = cross(A.a, bs);
            const double sb = norm(c);
            const double beta = std::atan2(sb, dot(A.a, bs));
            share = manifold_share(beta, p.manifold_tilt_rad, p.manifold_release_rad, &dshare);
            if (sb > 0.0) tilt_axis = (1.0 / sb) * c;
            if (!disk_on_larger_face(A, B, R2a, R2b, qa, qb, &face)) {
              face.count = geometry::kManifoldPoints;
              face.manifold = true;
              face.normal = fm.normal;
              for (int q = 0; q < face.count; ++q) {
                face.point[q] = fm.point[q];
                face.overlap[q] = R2a + R2b - fm.gap_m[q];
                face.weight[q] = fm.weight[q];
              }
            }
          }
        }
        if (share < 1.0) {
          // a persisting contact's last rim-to-rim pair seeds this step's (stored in [10] and
          // [11] as t + 8 and s + 8, so that a cleared state, all zeros, holds none)
          double ang[2] = {NAN, NAN};
          if (p.warm_rims && touching[k] && st[10] != 0.0) {
            ang[0] = st[10] - kRimAngleOffset;
            ang[1] = st[11] - kRimAngleOffset;
          }
          const geometry::ContactGeometry g = geometry::floe_floe_contact(A, B, R2a, R2b, gopt, ang);
          if (p.warm_rims && bt.update_history) {
            if (std::isfinite(ang[0]) && std::isfinite(ang[1])) {
              constexpr double kTwoPi = 6.283185307179586;
              st[10] = std::remainder(ang[0], kTwoPi) + kRimAngleOffset;
              st[11] = std::remainder(ang[1], kTwoPi) + kRimAngleOffset;
            } else if (st[10] != 0.0) {  // (a pair on the fast path stores nothing)
              st[10] = st[11] = 0.0;
            }
          }
          single.count = 1;
          single.normal = g.normal;
          single.overlap[0] = R2a + R2b - g.distance_m;
          single.weight[0] = 1.0;
          single.point[0] = g.point;
        }
        if (bt.geometry_time) bt.geometry_time[kPhaseLine * thread_index() + 1] += phase_clock_s() - tg;
      }
      double max_overlap = -INFINITY;
      for (int q = 0; q < face.count; ++q) max_overlap = std::max(max_overlap, face.overlap[q]);
      for (int q = 0; q < single.count; ++q) max_overlap = std::max(max_overlap, single.overlap[q]);
      if (!(max_overlap > 0.0) && !bt.touching[k]) continue;  // inside the bounding spheres, apart

      // pair stiffness and damping: the thinner floe's thickness, the pair's effective mass
      const double kn = p.E_contact * 2.0 * std::min(R2a, R2b);
      const double kt = p.kt_ratio * kn;
      const double imi = bt.inv_mass[i], imj = bt.inv_mass[j];
      const double meff = imi == 0.0 ? (imj == 0.0 ? 0.0 : 1.0 / imj) : (imj == 0.0 ? 1.0 / imi : 1.0 / (imi + imj));
      const double eta = 2.0 * p.damping_ratio * std::sqrt(kn * meff);
      const V3 va = load3(bt.vel + 3 * i), vb = load3(bt.vel + 3 * j);
      const V3 wa = load3(bt.omega + 3 * i), wb = load3(bt.omega + 3 * j);

      V3 F{}, Ta{}, Tb{};
      double e_n = 0.0, e_t = 0.0;
      bool any = false;
      // points 0-3: the manifold, point 4: the single point; each keeps its own history
      auto apply = [&](const PairPoints& pp, double rep_share, int first, int nslot, double* elastic) {
        double* np = st + nslot;
        const V3 n_prev = (np[0] == 0.0 && np[1] == 0.0 && np[2] == 0.0) ? pp.normal : V3{np[0], np[1], np[2]};
        const double twist = 0.5 * dot(wa + wb, pp.normal) * bt.dt;
        for (int q = 0; q < pp.count; ++q) {
          const V3 x = pp.point[q];
          const V3 v_rel = (va + cross(wa, x - xa)) - (vb + cross(wb, x - xb));
          const double w = rep_share * pp.weight[q];
          double* ft = st + kSeedPairHeader + kSeedPointWidth * (first + q);
          const SeedPointResult r = seed_point(pp.overlap[q], pp.normal, n_prev, twist, v_rel, w * kn, w * kt, w * eta,
                                               p.mu, bt.dt, bt.update_history, ft);
          ft[3] = r.active ? 1.0 : 0.0;
          if (!r.active) continue;
          any = true;
          F = F + r.force;
          Ta = Ta + cross(x - xa, r.force);
          Tb = Tb - cross(x - xb, r.force);
          const double u = 0.5 * pp.weight[q] * kn * pp.overlap[q] * pp.overlap[q];  // at full share
          *elastic += u;
          e_n += rep_share * u;
          const V3 t = load3(ft);
          if (w * kt > 0.0) e_t += 0.5 * dot(t, t) / (w * kt);
        }
        if (bt.update_history) store3(np, pp.normal);
      };
      auto clear_points = [&](int first, int count) {
        for (int q = first; q < first + count; ++q)
          for (int c = 0; c < kSeedPointWidth; ++c) st[kSeedPairHeader + kSeedPointWidth * q + c] = 0.0;
      };
      double u_face = 0.0, u_single = 0.0;
      if (share > 0.0) apply(face, share, 0, 1, &u_face);
      else clear_points(0, 4);
      if (share < 1.0) apply(single, 1.0 - share, 4, 7, &u_single);
      else clear_points(4, 1);
      if (dshare != 0.0) {
        // d/dphi_a of the blend's potential through beta: dbeta/dphi_a = -(a x b') / sin beta
        const V3 T = (u_face - u_single) * dshare * tilt_axis;
        Ta = Ta + T;
        Tb = Tb - T;
      }
      if (bt.update_history) st[0] = share;
      st[4] = e_n;
      st[5] = e_t;
      st[6] = max_overlap;
      bt.touching[k] = any ? 1 : 0;
      if (any && bt.in_contact != nullptr) {
        // the bodies of a pair may be flagged by several threads at once
        __atomic_store_n(bt.in_contact + i, std::uint8_t{1}, __ATOMIC_RELAXED);
        __atomic_store_n(bt.in_contact + j, std::uint8_t{1}, __ATOMIC_RELAXED);
      }
      double* s = bt.slot + kSlotWidth * k;
      s[0] = F.x; s[1] = F.y; s[2] = F.z;
      s[3] = Ta.x; s[4] = Ta.y; s[5] = Ta.z;
      s[6] = Tb.x; s[7] = Tb.y; s[8] = Tb.z;
    }
  }
}

}  // namespace floejam::dem
