// The lean body pass: the same per-body operations as Engine::body_pass, in the same order, for
// scenes whose bodies are all spheres (core radius 0, isotropic inertia) and that have no walls
// and no other per-body loads. Everything the general pass decides per body (wall loop, rotation
// kind, general angular velocity) is decided once per call here, so the loop is short and
// branch-light; results are bitwise those of the general pass (dem.lean_body_pass in the tests).
//
// Inside a run (lean_steps) the pair loop flags the bodies of every touching pair and the body
// loop sums pair forces for flagged bodies only; a body in no contact would sum nothing.
//
// With track_orientation off the quaternions are not advanced: a sphere's orientation enters
// neither its contacts nor its motion, so positions, velocities and angular momenta stay
// bitwise the same and only the reported orientations stand still.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "contact/hooke_history_lammps.hpp"
#include "engine/engine.hpp"
#include "util/team.hpp"
#include "integrators/rotation.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace floejam::dem {

void Engine::refresh_lean_applicability() {
  // Any per-body force or rotation the general pass adds beyond the LAMMPS law's contacts and
  // gravity (walls, piers and triangles, fluid loads, added mass, the horizontal hold) turns
  // this path off.
  bool ok = walls_.empty() && structures_.piers.empty() && structures_.triangles.empty() && !fluid_.any() &&
            dynamic_cast<const HookeHistoryLammps*>(law_.get()) != nullptr;
  const std::int64_t n = bodies_.size();
  for (std::int64_t i = 0; ok && i < n; ++i) ok = bodies_.core_radius[i] == 0.0 && rot_iso_[i] == 1;
  lean_applies_ = ok;
}

bool Engine::lean_path_applies() const { return lean_enabled_ && lean_applies_; }

bool Engine::lean_steps_apply() const {
  return lean_path_applies() && dynamic_cast<const HookeHistoryLammps*>(law_.get()) != nullptr;
}

namespace {

struct LeanArrays {
  const double* slot;
  const std::uint8_t* touch;
  const std::int64_t* ostart;
  const std::int64_t* pstart;
  const std::int64_t* ppair;
  double *pos, *vel, *angm, *omg, *frc, *trq, *quat;
  const double *mass, *inv_mass, *inv_inertia, *xb;
  // the inverse inertia of body i is ii[ii_stride * i]: the engine's N x 3 array, or (inside a
  // run of lean steps) a compact copy of its first column, a third of the memory traffic
  const double* ii = nullptr;
  std::int64_t ii_stride = 3;
  const std::uint8_t* fixed;
  double *ve_out, *oe_out;
  V3 g;
  // gravity exactly zero: a moving body's gravity term is then + 0.0 (m g is +0 for a positive
  // finite mass), added without reading the mass
  bool g_zero = false;
  double dt, dtf;
  // when set: 1 for a body with a touching pair in this step's pair loop (else 0), which lets
  // the gather skip the bodies in no contact (their sums are the zero they start from); the
  // gather resets it for the next pair loop
  std::uint8_t* in_contact = nullptr;
};

// One body: gather, kicks, drift; returns its squared displacement since the last neighbour
// build when it drifted (else 0). With store_ft false the gathered totals are used but not
// stored, nor is the angular velocity (a step inside a run of lean steps: nothing reads them
// before the next gather; the pair loop there takes a sphere's angular velocity from its angular
// momentum, the same product ii * L).
template <bool kPlanar, bool kSync, bool kTrackQ>
inline double lean_body(const LeanArrays& a, std::int64_t i, bool gather, int nkick, bool kick_drift,
                        bool store_ft = true) {
  const double dt = a.dt, dtf = a.dtf;
  {
    V3 F = load3(a.frc + 3 * i), T = load3(a.trq + 3 * i);
    if (gather) {
      F = {0.0, 0.0, 0.0};
      T = {0.0, 0.0, 0.0};
      const bool sum = a.in_contact == nullptr || a.in_contact[i];
      if (a.in_contact != nullptr && sum) a.in_contact[i] = 0;
      if (sum) {
        for (std::int64_t k = a.ostart[i]; k < a.ostart[i + 1]; ++k) {
          if (!a.touch[k]) continue;
          const double* s = a.slot + kSlotWidth * k;
          F.x += s[0]; F.y += s[1]; F.z += s[2];
          T.x += s[3]; T.y += s[4]; T.z += s[5];
        }
        for (std::int64_t q = a.pstart[i]; q < a.pstart[i + 1]; ++q) {
          const std::int64_t k = a.ppair[q];
          if (!a.touch[k]) continue;
          const double* s = a.slot + kSlotWidth * k;
          F.x -= s[0]; F.y -= s[1]; F.z -= s[2];
          T.x += s[6]; T.y += s[7]; T.z += s[8];
        }
      }
      if (!a.fixed[i]) F = a.g_zero ? F + V3{0.0, 0.0, 0.0} : F + a.mass[i] * a.g;
      if (kPlanar) {
        F.z = 0.0;
        T.x = T.y = 0.0;
      }
      if (store_ft) {
        store3(a.frc + 3 * i, F);
        store3(a.trq + 3 * i, T);
      }
    }
    if (a.fixed[i]) {
      if (kSync && kick_drift) {
        store3(a.ve_out + 3 * i, V3{});
        store3(a.oe_out + 3 * i, V3{});
      }
      return 0.0;
    }
    double* v = a.vel + 3 * i;
    double* L = a.angm + 3 * i;
    const double dtfm = dtf * a.inv_mass[i];
    for (int kk = 0; kk < nkick; ++kk) {
      v[0] += dtfm * F.x; v[1] += dtfm * F.y; v[2] += dtfm * F.z;
      L[0] += dtf * T.x; L[1] += dtf * T.y; L[2] += dtf * T.z;
      if (kPlanar) {
        v[2] = 0.0;
        L[0] = L[1] = 0.0;
      }
    }
    const double ii = a.ii[a.ii_stride * i];
    double* w = a.omg + 3 * i;
    if (kick_drift) {
      double* x = a.pos + 3 * i;
      x[0] += dt * v[0]; x[1] += dt * v[1]; x[2] += dt * v[2];
      if (kTrackQ) {
        const Quat q = load4(a.quat + 4 * i);
        if (kPlanar) {
          // the general pass's planar isotropic branch: omega = (0, 0, L_z / I), turn about z
          store4(a.quat + 4 * i, qrenormalised(rotate_about_z(q, dt * (ii * L[2]))));
        } else {
          const V3 wv{ii * L[0], ii * L[1], ii * L[2]};
          store4(a.quat + 4 * i, qrenormalised(qmul(rotation_quat(dt * wv), q)));
        }
      }
      if (kSync) {
        double* ve = a.ve_out + 3 * i;
        double Le[3] = {L[0] + dtf * T.x, L[1] + dtf * T.y, L[2] + dtf * T.z};
        ve[0] = v[0] + dtfm * F.x; ve[1] = v[1] + dtfm * F.y; ve[2] = v[2] + dtfm * F.z;
        if (kPlanar) {
          ve[2] = 0.0;
          Le[0] = Le[1] = 0.0;
        }
        double* oe = a.oe_out + 3 * i;
        oe[0] = ii * Le[0]; oe[1] = ii * Le[1]; oe[2] = ii * Le[2];
      }
      if (store_ft) {
        w[0] = ii * L[0]; w[1] = ii * L[1]; w[2] = ii * L[2];
      }
      const double dx = x[0] - a.xb[3 * i], dy = x[1] - a.xb[3 * i + 1], dz = x[2] - a.xb[3 * i + 2];
      return dx * dx + dy * dy + dz * dz;
    }
    if (store_ft) {
      w[0] = ii * L[0]; w[1] = ii * L[1]; w[2] = ii * L[2];
    }
    return 0.0;
  }
}

// The pass as its own parallel loop.
template <bool kPlanar, bool kSync, bool kTrackQ>
double lean_loop(const LeanArrays& a, std::int64_t n, bool gather, bool kick_end, bool kick_drift) {
  const int nkick = (kick_end ? 1 : 0) + (kick_drift ? 1 : 0);
  double maxd = 0.0;
#pragma omp parallel for schedule(static) reduction(max : maxd)
  for (std::int64_t i = 0; i < n; ++i)
    maxd = std::max(maxd, lean_body<kPlanar, kSync, kTrackQ>(a, i, gather, nkick, kick_drift));
  return maxd;
}

}  // namespace

#define FLOEJAM_LEAN_DISPATCH(CALL)                                          \
  do {                                                                       \
    if (planar) {                                                            \
      if (sync) { if (tq) CALL(true, true, true) else CALL(true, true, false) }    \
      else { if (tq) CALL(true, false, true) else CALL(true, false, false) }       \
    } else {                                                                 \
      if (sync) { if (tq) CALL(false, true, true) else CALL(false, true, false) }  \
      else { if (tq) CALL(false, false, true) else CALL(false, false, false) }     \
    }                                                                        \
  } while (0)

void Engine::lean_arrays(void* out, bool kick_drift) {
  const std::int64_t n = bodies_.size();
  if (kind_ == IntegratorKind::Splitting && kick_drift) {
    vel_eval_.resize(3 * n);
    omega_eval_.resize(3 * n);
  }
  LeanArrays& a = *static_cast<LeanArrays*>(out);
  a.slot = pairs_.slot.data();
  a.touch = pairs_.touching.data();
  a.ostart = pairs_.owner_start.data();
  a.pstart = pairs_.partner_start.data();
  a.ppair = pairs_.partner_pair.data();
  a.pos = bodies_.pos.data();
  a.vel = bodies_.vel.data();
  a.angm = bodies_.ang_mom.data();
  a.omg = bodies_.omega.data();
  a.frc = bodies_.force.data();
  a.trq = bodies_.torque.data();
  a.quat = bodies_.quat.data();
  a.mass = bodies_.mass.data();
  a.inv_mass = bodies_.inv_mass.data();
  a.inv_inertia = bodies_.inv_inertia.data();
  a.ii = a.inv_inertia;
  a.ii_stride = 3;
  a.xb = pos_at_build_.data();
  a.fixed = bodies_.fixed.data();
  a.ve_out = vel_eval_.data();
  a.oe_out = omega_eval_.data();
  a.g = load3(cfg_.gravity);
  a.g_zero = a.g.x == 0.0 && a.g.y == 0.0 && a.g.z == 0.0 && !std::signbit(a.g.x) && !std::signbit(a.g.y) &&
             !std::signbit(a.g.z);
  a.dt = dt_;
  a.dtf = 0.5 * dt_;
}

void Engine::lean_body_pass(bool gather, bool kick_end, bool kick_drift) {
  const std::int64_t n = bodies_.size();
  const bool sync = kind_ == IntegratorKind::Splitting;
  LeanArrays a;
  lean_arrays(&a, kick_drift);
  const bool planar = cfg_.planar, tq = track_orientation_;
  double maxd = 0.0;
#define FLOEJAM_LEAN_PASS(P, S, Q) { maxd = lean_loop<P, S, Q>(a, n, gather, kick_end, kick_drift); }
  FLOEJAM_LEAN_DISPATCH(FLOEJAM_LEAN_PASS);
#undef FLOEJAM_LEAN_PASS
  if (kick_drift) max_disp_sq_ = maxd;
}

namespace {

// A sphere's angular velocity from its angular momentum, as lean_body computes it.
struct SpinFromAngMom {
  const double *L, *ii;
  std::int64_t ii_stride;
  const std::uint8_t* fixed;
  const double* omega;
  V3 operator()(std::int32_t i) const {
    if (fixed[i]) return load3(omega + 3 * i);
    const double s = ii[ii_stride * i];
    return {s * L[3 * i], s * L[3 * i + 1], s * L[3 * i + 2]};
  }
};

// Both loops hand out chunks dynamically: every pair and every body is computed the same way
// whichever thread takes it (pairs into their own slots, bodies from those slots in a fixed
// order, the maximum displacement by max), so the results do not depend on the schedule, and a
// thread that is delayed (a shared machine) leaves its chunks to the others instead of holding
// everyone at the barrier. Chunks of a few thousand pairs or bodies keep the hand-out cost small.
constexpr std::int64_t kLeanPairChunk = 2048, kLeanBodyChunk = 1024;
// Owners per chunk of the sweep step: larger chunks leave fewer bodies with a pair in another
// chunk (on a raft stored row by row, about a row's worth per chunk), smaller ones share the
// work more evenly between threads.
constexpr std::int64_t kSweepChunk = 1024;
// Owners per block inside a chunk: a block's bodies (about 200 B each) stay in the first-level
// cache between its pair loop and its body loop.
constexpr std::int64_t kSweepBlock = 64;
static_assert(kSweepChunk % kSweepBlock == 0, "a chunk is a whole number of blocks");

// Steps in one parallel region until the run ends or the Verlet skin asks for a rebuild: per
// step the pair loop, a barrier, the body loop, a barrier, and every thread reading the same
// per-thread maxima (so each takes the same decision). Returns the steps done; *maxd_out is the
// largest displacement after the last drift, *drifted whether the region drifted at all.
// The totals F, T are stored only at the run's last step: within the run they are used where
// they are gathered and nothing else reads them before the next gather.
template <bool kPlanar, bool kSync, bool kTrackQ>
__attribute__((flatten)) std::int64_t lean_steps_region(const LeanArrays& a, std::int64_t n, const HookeHistoryParams& p, const PairBatch& bt,
                               const double* mass, std::int64_t todo, double limit, double* maxd_out,
                               bool* drifted, bool affine) {
  const bool periodic = bt.box.any();
#ifdef _OPENMP
  std::vector<double> tmax(static_cast<std::size_t>(omp_get_max_threads()), 0.0);
#else
  std::vector<double> tmax(1, 0.0);
#endif
  std::int64_t done_out = 0;
  double md_out = 0.0;
#pragma omp parallel
  {
    const TeamPlace place = team_place();
    const int tid = place.tid, nth = place.nth;
    const LeanArrays la = a;  // a private copy: its pointers stay in registers
    // the pair loop's angular velocities: with the LAMMPS order those the body loop would have
    // stored (ii * L of a moving sphere; a fixed body's stays as it was set); the splitting
    // integrator's evaluation estimates are stored every step
    const SpinFromAngMom spin{la.angm, la.ii, la.ii_stride, la.fixed, bt.omega};
    std::int64_t done = 0;
    double md = 0.0;
    // affine: each thread keeps one range of owners for both loops, so the bodies it moves are
    // those whose pairs it computed (their data stay in its core's cache from step to step)
    // The ranges split the work f(i) = owned pairs + partner pairs + 2 per body before body i
    // (monotone in i) evenly.
    auto work_before = [&](std::int64_t i) { return la.ostart[i] + la.pstart[i] + 2 * i; };
    auto split = [&](int t) {
      if (t <= 0) return std::int64_t{0};
      if (t >= nth) return n;
      const std::int64_t goal = work_before(n) * t / nth;
      std::int64_t lo = 0, hi = n;
      while (lo < hi) {
        const std::int64_t mid = lo + (hi - lo) / 2;
        if (work_before(mid) < goal) lo = mid + 1;
        else hi = mid;
      }
      return lo;
    };
    const std::int64_t own_lo = affine ? split(tid) : 0, own_hi = affine ? split(tid + 1) : n;
    while (true) {
      if (affine) {
        const std::int64_t k1 = la.ostart[own_hi];
        for (std::int64_t k = la.ostart[own_lo]; k < k1; ++k) {
          if (kSync) hooke_history_list_pair(p, bt, periodic, k, mass);
          else hooke_history_list_pair(p, bt, periodic, k, mass, spin);
          if (la.in_contact != nullptr && bt.touching[k]) {
            __atomic_store_n(la.in_contact + bt.a[k], std::uint8_t{1}, __ATOMIC_RELAXED);
            __atomic_store_n(la.in_contact + bt.b[k], std::uint8_t{1}, __ATOMIC_RELAXED);
          }
        }
#pragma omp barrier
      } else {
#pragma omp for schedule(dynamic, kLeanPairChunk)
      for (std::int64_t k = 0; k < bt.n_pairs; ++k) {
        if (kSync) hooke_history_list_pair(p, bt, periodic, k, mass);
        else hooke_history_list_pair(p, bt, periodic, k, mass, spin);
        if (la.in_contact != nullptr && bt.touching[k]) {
          // both bodies of a pair may be flagged by several threads at once: relaxed atomic stores
          __atomic_store_n(la.in_contact + bt.a[k], std::uint8_t{1}, __ATOMIC_RELAXED);
          __atomic_store_n(la.in_contact + bt.b[k], std::uint8_t{1}, __ATOMIC_RELAXED);
        }
      }
      }
      const bool last = done + 1 == todo;
      double m = 0.0;
      if (affine) {
        for (std::int64_t i = own_lo; i < own_hi; ++i)
          m = std::max(m, lean_body<kPlanar, kSync, kTrackQ>(la, i, true, last ? 1 : 2, !last, last));
      } else {
#pragma omp for schedule(dynamic, kLeanBodyChunk) nowait
      for (std::int64_t i = 0; i < n; ++i)
        m = std::max(m, lean_body<kPlanar, kSync, kTrackQ>(la, i, true, last ? 1 : 2, !last, last));
      }
      tmax[tid] = m;
#pragma omp barrier
      ++done;
      if (last) break;
      md = 0.0;
      for (int t = 0; t < nth; ++t) md = std::max(md, tmax[t]);
      if (md > limit) break;
    }
    if (tid == 0) {
      done_out = done;
      md_out = md;
    }
  }
  *maxd_out = md_out;
  // every step but the run's last ends with a drift
  *drifted = !(done_out == 1 && done_out == todo);
  return done_out;
}


// The sweep step: the pair loop goes over the owners in chunks of kSweepChunk bodies, and a body
// all of whose pairs are owned inside its own chunk moves (gather, kicks, drift) right after the
// last of them, at the owner position sweep lists give, while its data and its pairs' slots are
// still in cache. Every pair reads the state at the start of the step: a body moves only after
// every pair that reads it, and no other chunk reads it. The other bodies (those with a pair owned
// in another chunk) move after the sweep, as in lean_steps_region. Each body's operations are
// those of lean_body, and the chunks are handed out dynamically, so the results are bitwise
// those of lean_steps_region for any schedule.
template <bool kPlanar, bool kSync, bool kTrackQ>
__attribute__((flatten)) std::int64_t lean_sweep_region(const LeanArrays& a, std::int64_t n, const HookeHistoryParams& p,
                                                        const PairBatch& bt, const double* mass, const std::int64_t* rstart,
                                                        const std::int32_t* rbody, const std::int32_t* deferred,
                                                        std::int64_t n_deferred, std::int64_t todo, double limit,
                                                        double* maxd_out, bool* drifted) {
  const bool periodic = bt.box.any();
  const std::int64_t nchunk = (n + kSweepChunk - 1) / kSweepChunk;
#ifdef _OPENMP
  std::vector<double> tmax(static_cast<std::size_t>(omp_get_max_threads()), 0.0);
#else
  std::vector<double> tmax(1, 0.0);
#endif
  std::int64_t done_out = 0;
  double md_out = 0.0;
#pragma omp parallel
  {
    const TeamPlace place = team_place();
    const int tid = place.tid, nth = place.nth;
    const LeanArrays la = a;  // a private copy: its pointers stay in registers
    const SpinFromAngMom spin{la.angm, la.ii, la.ii_stride, la.fixed, bt.omega};
    std::int64_t done = 0;
    double md = 0.0;
    while (true) {
      const bool last = done + 1 == todo;
      const int nk = last ? 1 : 2;
      double m = 0.0;
#pragma omp for schedule(dynamic, 1)
      for (std::int64_t c = 0; c < nchunk; ++c) {
        // block by block: the pairs of its owners, then the bodies whose last pair that was (two
        // flat loops, not a short loop per owner)
        const std::int64_t b1 = std::min((n + kSweepBlock - 1) / kSweepBlock, (c + 1) * (kSweepChunk / kSweepBlock));
        for (std::int64_t blk = c * (kSweepChunk / kSweepBlock); blk < b1; ++blk) {
          const std::int64_t k1 = la.ostart[std::min(n, (blk + 1) * kSweepBlock)];
          for (std::int64_t k = la.ostart[blk * kSweepBlock]; k < k1; ++k) {
            if (kSync) hooke_history_list_pair(p, bt, periodic, k, mass);
            else hooke_history_list_pair(p, bt, periodic, k, mass, spin);
            if (bt.touching[k]) {
              // a pair owned in another chunk flags a body another thread may flag at once
              __atomic_store_n(la.in_contact + bt.a[k], std::uint8_t{1}, __ATOMIC_RELAXED);
              __atomic_store_n(la.in_contact + bt.b[k], std::uint8_t{1}, __ATOMIC_RELAXED);
            }
          }
          for (std::int64_t r = rstart[blk]; r < rstart[blk + 1]; ++r)
            m = std::max(m, lean_body<kPlanar, kSync, kTrackQ>(la, rbody[r], true, nk, !last, last));
        }
      }
#pragma omp for schedule(dynamic, kLeanBodyChunk) nowait
      for (std::int64_t q = 0; q < n_deferred; ++q)
        m = std::max(m, lean_body<kPlanar, kSync, kTrackQ>(la, deferred[q], true, nk, !last, last));
      tmax[tid] = m;
#pragma omp barrier
      ++done;
      if (last) break;
      md = 0.0;
      for (int t = 0; t < nth; ++t) md = std::max(md, tmax[t]);
      if (md > limit) break;
    }
    if (tid == 0) {
      done_out = done;
      md_out = md;
    }
  }
  *maxd_out = md_out;
  *drifted = !(done_out == 1 && done_out == todo);
  return done_out;
}

// The fused step. Each body computes every pair it is in from its own side: as the owner (del =
// x_i - x_j, the list's orientation) with the pair's history, as the partner (del = x_j - x_i)
// with its own copy of that history, held negated. The law's arithmetic is odd in (del, relative
// velocity, shear) and even in everything else it uses (sums and products of the two bodies'
// radii, masses and spins commute), so seen from the partner the force comes out exactly negated
// and the torque term exactly equal, bitwise; a difference can only be the sign of a result that
// is exactly zero. The body then sums them in the gather's order (its owned pairs in list order,
// then the pairs it is partner of in pair order; F - s is F + (-s) in IEEE arithmetic), and kicks
// and drifts at once: the pair kernel reads positions and velocities from buffer c and every body
// writes its new ones to buffer 1 - c, so one loop and one barrier make a step. Only the owner
// writes the pair's history, touching flag and force slot, which are then those of the pair loop.
struct FusedArrays {
  LeanArrays la;
  const std::int64_t *fstart, *fown, *fpair;
  const std::int32_t* fother;
  double* mirror;
  double* hist;
  std::uint8_t* touch;
  double* slot;
  const double* radius;
  const double* mass_eff;  // 1 / inv_mass
  const double *x[2], *kv[2], *kw[2];
  double *x_out[2], *kv_out[2], *kw_out[2];
  PeriodicBox box;
  bool periodic;
  HookeHistoryParams p;
};

// The pair of body i with body j seen from i, with history h: adds the force on i and its torque
// to F, T; returns whether they touch. `owner`: write the pair's touching flag and slot k.
template <bool kOwner>
inline void fused_pair(const FusedArrays& a, const double* X, const double* KV, const double* KW,
                       std::int64_t i, std::int32_t j, std::int64_t k, double* h, V3 xi, double radi,
                       V3* F, V3* T) {
  V3 del = xi - load3(X + 3 * j);
  if (a.periodic) del = a.box.minimum_image(del);
  const double radj = a.radius[j];
  const double radsum = radi + radj;
  if (del.x * del.x + del.y * del.y + del.z * del.z >= radsum * radsum) {
    if (kOwner) {
      if (a.touch[k]) {
        a.touch[k] = 0;
        h[0] = h[1] = h[2] = 0.0;
      }
    } else if (h[0] != 0.0 || h[1] != 0.0 || h[2] != 0.0) {
      h[0] = h[1] = h[2] = 0.0;
    }
    return;
  }
  const double imi = a.la.inv_mass[i], imj = a.la.inv_mass[j];
  const double* m = a.mass_eff;
  double meff;
  if (imi == 0.0) meff = m[j];
  else if (imj == 0.0) meff = m[i];
  else meff = m[i] * m[j] / (m[i] + m[j]);
  HookeHistoryResult res;
  hooke_history_pair(a.p, del, radi, radj, load3(KV + 3 * i), load3(KV + 3 * j), load3(KW + 3 * i),
                     load3(KW + 3 * j), meff, a.la.dt, true, h, &res);
  const double t0 = -radi * res.tor.x, t1 = -radi * res.tor.y, t2 = -radi * res.tor.z;
  F->x += res.force_i.x; F->y += res.force_i.y; F->z += res.force_i.z;
  T->x += t0; T->y += t1; T->z += t2;
  if (kOwner) {
    if (!a.touch[k]) a.touch[k] = 1;
    double* s = a.slot + kSlotWidth * k;
    s[0] = res.force_i.x; s[1] = res.force_i.y; s[2] = res.force_i.z;
    s[3] = t0; s[4] = t1; s[5] = t2;
    s[6] = -radj * res.tor.x; s[7] = -radj * res.tor.y; s[8] = -radj * res.tor.z;
  }
}

// One body's whole step: its pairs, the gather's gravity and planar rules, the kicks and (unless
// `last`) the drift, the operations of lean_body in the same order. Returns the squared
// displacement since the last build after a drift, else 0.
template <bool kPlanar, bool kSync, bool kTrackQ>
inline double fused_body(const FusedArrays& fa, int c, std::int64_t i, bool last) {
  const LeanArrays& a = fa.la;
  const double* X = fa.x[c];
  const double* KV = fa.kv[c];
  const double* KW = fa.kw[c];
  double* X1 = fa.x_out[1 - c];
  double* KV1 = fa.kv_out[1 - c];
  double* KW1 = fa.kw_out[1 - c];
  const V3 xi = load3(X + 3 * i);
  const double radi = fa.radius[i];
  V3 F{0.0, 0.0, 0.0}, T{0.0, 0.0, 0.0};
  const std::int64_t q0 = fa.fstart[i], q1 = fa.fown[i], q2 = fa.fstart[i + 1];
  for (std::int64_t q = q0; q < q1; ++q) {
    const std::int64_t k = fa.fpair[q];
    fused_pair<true>(fa, X, KV, KW, i, fa.fother[q], k, fa.hist + kHistoryWidth * k, xi, radi, &F, &T);
  }
  for (std::int64_t q = q1; q < q2; ++q)
    fused_pair<false>(fa, X, KV, KW, i, fa.fother[q], 0, fa.mirror + kHistoryWidth * q, xi, radi, &F, &T);
  if (!a.fixed[i]) F = F + a.mass[i] * a.g;
  if (kPlanar) {
    F.z = 0.0;
    T.x = T.y = 0.0;
  }
  if (last) {
    store3(a.frc + 3 * i, F);
    store3(a.trq + 3 * i, T);
  }
  if (a.fixed[i]) {
    store3(X1 + 3 * i, xi);
    if (kSync && !last) {
      store3(KV1 + 3 * i, V3{});
      store3(KW1 + 3 * i, V3{});
    } else {
      store3(KV1 + 3 * i, load3(KV + 3 * i));
      store3(KW1 + 3 * i, load3(KW + 3 * i));
    }
    return 0.0;
  }
  const double dt = a.dt, dtf = a.dtf;
  // velocity and spin: in place with the splitting integrator (the kernel reads the synchronised
  // estimates), double-buffered with the LAMMPS order (the kernel reads them)
  const double* vin = kSync ? a.vel + 3 * i : KV + 3 * i;
  double* vout = kSync ? a.vel + 3 * i : KV1 + 3 * i;
  double* wout = kSync ? a.omg + 3 * i : KW1 + 3 * i;
  double v[3] = {vin[0], vin[1], vin[2]};
  double* L = a.angm + 3 * i;
  const double dtfm = dtf * a.inv_mass[i];
  const int nkick = last ? 1 : 2;
  for (int kk = 0; kk < nkick; ++kk) {
    v[0] += dtfm * F.x; v[1] += dtfm * F.y; v[2] += dtfm * F.z;
    L[0] += dtf * T.x; L[1] += dtf * T.y; L[2] += dtf * T.z;
    if (kPlanar) {
      v[2] = 0.0;
      L[0] = L[1] = 0.0;
    }
  }
  vout[0] = v[0]; vout[1] = v[1]; vout[2] = v[2];
  const double ii = a.inv_inertia[3 * i];
  if (last) {
    store3(X1 + 3 * i, xi);
    if (kSync) {
      store3(KV1 + 3 * i, load3(KV + 3 * i));
      store3(KW1 + 3 * i, load3(KW + 3 * i));
    }
    wout[0] = ii * L[0]; wout[1] = ii * L[1]; wout[2] = ii * L[2];
    return 0.0;
  }
  double x[3] = {xi.x, xi.y, xi.z};
  x[0] += dt * v[0]; x[1] += dt * v[1]; x[2] += dt * v[2];
  X1[3 * i] = x[0]; X1[3 * i + 1] = x[1]; X1[3 * i + 2] = x[2];
  if (kTrackQ) {
    const Quat q = load4(a.quat + 4 * i);
    if (kPlanar) {
      store4(a.quat + 4 * i, qrenormalised(rotate_about_z(q, dt * (ii * L[2]))));
    } else {
      const V3 wv{ii * L[0], ii * L[1], ii * L[2]};
      store4(a.quat + 4 * i, qrenormalised(qmul(rotation_quat(dt * wv), q)));
    }
  }
  if (kSync) {
    double Le[3] = {L[0] + dtf * T.x, L[1] + dtf * T.y, L[2] + dtf * T.z};
    double* ve = KV1 + 3 * i;
    ve[0] = v[0] + dtfm * F.x; ve[1] = v[1] + dtfm * F.y; ve[2] = v[2] + dtfm * F.z;
    if (kPlanar) {
      ve[2] = 0.0;
      Le[0] = Le[1] = 0.0;
    }
    double* oe = KW1 + 3 * i;
    oe[0] = ii * Le[0]; oe[1] = ii * Le[1]; oe[2] = ii * Le[2];
  }
  wout[0] = ii * L[0]; wout[1] = ii * L[1]; wout[2] = ii * L[2];
  const double dx = x[0] - a.xb[3 * i], dy = x[1] - a.xb[3 * i + 1], dz = x[2] - a.xb[3 * i + 2];
  return dx * dx + dy * dy + dz * dz;
}

// Fused steps in one parallel region, with the same stopping rules as lean_steps_region; per
// step one loop over the bodies and one barrier. *c_out is the buffer holding the state at the
// end (0: the engine's own arrays).
template <bool kPlanar, bool kSync, bool kTrackQ>
__attribute__((flatten)) std::int64_t fused_steps_region(const FusedArrays& fa, std::int64_t n, std::int64_t todo,
                                                         double limit, double* maxd_out, bool* drifted, int* c_out) {
#ifdef _OPENMP
  const std::size_t nt = static_cast<std::size_t>(omp_get_max_threads());
#else
  const std::size_t nt = 1;
#endif
  // two rows of per-thread maxima, alternating, so a thread writing the next step's maximum
  // never overwrites one another thread is still reading
  std::vector<double> tmax(2 * nt, 0.0);
  std::int64_t done_out = 0;
  double md_out = 0.0;
  int c_final = 0;
#pragma omp parallel
  {
    const TeamPlace place = team_place();
    const int tid = place.tid, nth = place.nth;
    const FusedArrays f = fa;  // a private copy: its pointers stay in registers
    std::int64_t done = 0;
    double md = 0.0;
    int c = 0, row = 0;
    while (true) {
      const bool last = done + 1 == todo;
      double m = 0.0;
#pragma omp for schedule(static) nowait
      for (std::int64_t i = 0; i < n; ++i) m = std::max(m, fused_body<kPlanar, kSync, kTrackQ>(f, c, i, last));
      tmax[row * nt + tid] = m;
#pragma omp barrier
      c = 1 - c;
      ++done;
      if (last) break;
      md = 0.0;
      for (int t = 0; t < nth; ++t) md = std::max(md, tmax[row * nt + t]);
      row = 1 - row;
      if (md > limit) break;
    }
    if (tid == 0) {
      done_out = done;
      md_out = md;
      c_final = c;
    }
  }
  *maxd_out = md_out;
  *drifted = !(done_out == 1 && done_out == todo);
  *c_out = c_final;
  return done_out;
}

}  // namespace

void Engine::build_sweep_lists(std::int64_t chunk, std::int64_t block) {
  const std::int64_t n = bodies_.size();
  // the lowest and highest owner of a pair each body is in (itself for the pairs it owns)
  std::vector<std::int32_t> lo(static_cast<std::size_t>(n)), hi(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) lo[i] = hi[i] = static_cast<std::int32_t>(i);
  for (std::int64_t k = 0; k < pairs_.size(); ++k) {
    const std::int32_t o = pairs_.a[k], b = pairs_.b[k];
    lo[b] = std::min(lo[b], o);
    hi[b] = std::max(hi[b], o);
  }
  const std::int64_t nblock = (n + block - 1) / block;
  sweep_release_start_.assign(nblock + 1, 0);
  sweep_deferred_.clear();
  auto inside = [&](std::int64_t i) { return lo[i] / chunk == i / chunk && hi[i] / chunk == i / chunk; };
  for (std::int64_t i = 0; i < n; ++i) {
    if (inside(i)) ++sweep_release_start_[hi[i] / block + 1];
    else sweep_deferred_.push_back(static_cast<std::int32_t>(i));
  }
  for (std::int64_t b = 0; b < nblock; ++b) sweep_release_start_[b + 1] += sweep_release_start_[b];
  sweep_release_.resize(sweep_release_start_[nblock]);
  std::vector<std::int64_t> fill(sweep_release_start_.begin(), sweep_release_start_.end() - 1);
  for (std::int64_t i = 0; i < n; ++i)
    if (inside(i)) sweep_release_[fill[hi[i] / block]++] = static_cast<std::int32_t>(i);
}

void Engine::build_full_list() {
  const std::int64_t n = bodies_.size();
  const auto& os = pairs_.owner_start;
  const auto& ps = pairs_.partner_start;
  full_start_.assign(n + 1, 0);
  full_owned_end_.resize(n);
  for (std::int64_t i = 0; i < n; ++i)
    full_start_[i + 1] = full_start_[i] + (os[i + 1] - os[i]) + (ps[i + 1] - ps[i]);
  const std::int64_t ne = full_start_[n];
  full_other_.resize(ne);
  full_pair_.resize(ne);
  full_mirror_.resize(kHistoryWidth * ne);
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    std::int64_t q = full_start_[i];
    for (std::int64_t k = os[i]; k < os[i + 1]; ++k, ++q) {
      full_other_[q] = pairs_.b[k];
      full_pair_[q] = k;
    }
    full_owned_end_[i] = q;
    for (std::int64_t r = ps[i]; r < ps[i + 1]; ++r, ++q) {
      const std::int64_t k = pairs_.partner_pair[r];
      full_other_[q] = pairs_.a[k];
      full_pair_[q] = k;
      for (int h = 0; h < kHistoryWidth; ++h) full_mirror_[kHistoryWidth * q + h] = -pairs_.history[kHistoryWidth * k + h];
    }
  }
}

namespace {

// Steps between two recomputations of the spatial order: bodies move little in that time, and
// the order is only a memory layout (LAMMPS sorts its atoms every 1000 steps by default).
constexpr std::int64_t kOrderSteps = 1000;

// The bits of x (below 2^21) spread to every third bit.
inline std::uint64_t spread3(std::uint64_t x) {
  x &= 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffULL;
  x = (x | x << 16) & 0x1f0000ff0000ffULL;
  x = (x | x << 8) & 0x100f00f00f00f00fULL;
  x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
  x = (x | x << 2) & 0x1249249249249249ULL;
  return x;
}

// Rows of width w: laid out (out[s] = in[order[s]]) or back (out[order[s]] = in[s]).
template <typename T, typename I>
void permute_rows(const T* in, T* out, const I* order, std::int64_t rows, int w, bool lay_out) {
#pragma omp parallel for schedule(static)
  for (std::int64_t s = 0; s < rows; ++s) {
    const std::int64_t i = order[s];
    if (lay_out)
      for (int c = 0; c < w; ++c) out[w * s + c] = in[w * i + c];
    else
      for (int c = 0; c < w; ++c) out[w * i + c] = in[w * s + c];
  }
}

}  // namespace

void Engine::build_spatial_order() {
  // Z-curve (Morton) order of the cells of a grid as fine as the smallest size class's, over
  // the bodies' bounding box; ties by body index. Only the memory layout depends on it.
  const std::int64_t n = bodies_.size();
  const double* pos = bodies_.pos.data();
  double lo[3] = {pos[0], pos[1], pos[2]};
  for (std::int64_t i = 1; i < n; ++i)
    for (int d = 0; d < 3; ++d) lo[d] = std::min(lo[d], pos[3 * i + d]);
  const double r0 = classes_.upper_radius.empty() ? 1.0 : classes_.upper_radius[0];
  const double h = std::max(2.0 * r0 + cfg_.skin_m, 1e-9);
  std::vector<std::pair<std::uint64_t, std::int32_t>> key(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    std::uint64_t c[3];
    for (int d = 0; d < 3; ++d) {
      const double f = std::floor((pos[3 * i + d] - lo[d]) / h);
      c[d] = f <= 0.0 ? 0 : (f >= 2097151.0 ? 2097151 : static_cast<std::uint64_t>(f));
    }
    key[i] = {spread3(c[0]) | spread3(c[1]) << 1 | spread3(c[2]) << 2, static_cast<std::int32_t>(i)};
  }
  std::sort(key.begin(), key.end());
  order_body_.resize(n);
  order_slot_.resize(n);
  for (std::int64_t s = 0; s < n; ++s) {
    order_body_[s] = key[s].second;
    order_slot_[key[s].second] = static_cast<std::int32_t>(s);
  }
  order_step_ = step_;
  ++order_layouts_;
}

void Engine::build_ordered_pairs() {
  // Pairs keep their orientation (owner, partner) and are listed by owner slot, each owner's
  // pairs in their order in pairs_; each body's partner pairs are listed in pairs_'s order.
  // The gather then sums every body's pairs in the order it does without the layout.
  const std::int64_t n = bodies_.size();
  const std::int64_t np = pairs_.size();
  const std::int32_t* slot = order_slot_.data();
  order_ostart_.assign(n + 1, 0);
  order_pstart_.assign(n + 1, 0);
  for (std::int64_t k = 0; k < np; ++k) {
    ++order_ostart_[slot[pairs_.a[k]] + 1];
    ++order_pstart_[slot[pairs_.b[k]] + 1];
  }
  for (std::int64_t s = 0; s < n; ++s) {
    order_ostart_[s + 1] += order_ostart_[s];
    order_pstart_[s + 1] += order_pstart_[s];
  }
  order_pair_.resize(np);
  order_a_.resize(np);
  order_b_.resize(np);
  std::vector<std::int64_t> old_to_new(static_cast<std::size_t>(np));
  std::vector<std::int64_t> fill(order_ostart_.begin(), order_ostart_.end() - 1);
  for (std::int64_t k = 0; k < np; ++k) {
    const std::int64_t q = fill[slot[pairs_.a[k]]]++;
    order_pair_[q] = k;
    old_to_new[k] = q;
    order_a_[q] = slot[pairs_.a[k]];
    order_b_[q] = slot[pairs_.b[k]];
  }
  order_ppair_.resize(np);
  fill.assign(order_pstart_.begin(), order_pstart_.end() - 1);
  for (std::int64_t k = 0; k < np; ++k) order_ppair_[fill[slot[pairs_.b[k]]]++] = old_to_new[k];
}

void Engine::ordered_bodies(bool in, bool sync, bool tq, const double* mass, const double* inv_i) {
  // in: every per-body array the lean region reads or writes, laid out; out: those it writes, back
  const std::int64_t n = bodies_.size();
  const std::int32_t* ord = order_body_.data();
  auto move = [&](auto* id_space, auto& laid, int w) {
    if (in) {
      laid.resize(static_cast<std::size_t>(w) * n);
      permute_rows(id_space, laid.data(), ord, n, w, true);
    } else {
      permute_rows(laid.data(), id_space, ord, n, w, false);
    }
  };
  move(bodies_.pos.data(), ord_pos_, 3);
  move(bodies_.vel.data(), ord_vel_, 3);
  move(bodies_.ang_mom.data(), ord_angm_, 3);
  move(bodies_.omega.data(), ord_omg_, 3);
  move(bodies_.force.data(), ord_frc_, 3);
  move(bodies_.torque.data(), ord_trq_, 3);
  if (tq) move(bodies_.quat.data(), ord_quat_, 4);
  if (sync) {
    move(vel_eval_.data(), ord_ve_, 3);
    move(omega_eval_.data(), ord_oe_, 3);
  }
  if (in) {  // read only in the region
    auto lay = [&](const auto* id_space, auto& laid, int w) {
      laid.resize(static_cast<std::size_t>(w) * n);
      permute_rows(id_space, laid.data(), ord, n, w, true);
    };
    lay(mass, ord_mass_, 1);
    lay(bodies_.inv_mass.data(), ord_inv_mass_, 1);
    lay(inv_i, ord_ii_, 1);
    lay(pos_at_build_.data(), ord_xb_, 3);
    lay(bodies_.radius.data(), ord_radius_, 1);
    lay(bodies_.fixed.data(), ord_fixed_, 1);
  }
}

void Engine::ordered_pairs(bool in) {
  const std::int64_t np = pairs_.size();
  const std::int64_t* ord = order_pair_.data();
  if (in) {
    ord_hist_.resize(static_cast<std::size_t>(kHistoryWidth) * np);
    ord_touch_.resize(np);
    ord_slot_.resize(static_cast<std::size_t>(kSlotWidth) * np);
  }
  permute_rows(in ? pairs_.history.data() : ord_hist_.data(), in ? ord_hist_.data() : pairs_.history.data(), ord, np,
               kHistoryWidth, in);
  permute_rows(in ? pairs_.touching.data() : ord_touch_.data(), in ? ord_touch_.data() : pairs_.touching.data(), ord,
               np, 1, in);
  permute_rows(in ? pairs_.slot.data() : ord_slot_.data(), in ? ord_slot_.data() : pairs_.slot.data(), ord, np,
               kSlotWidth, in);
}

void Engine::rebuild_neighbours_ordered() {
  // rebuild_neighbours with the pair state held laid out: the same wrap, the same list (built
  // from the positions in body order), each pair's history and touching flag carried from the
  // laid-out old list (a pair keeps its orientation, so (owner slot, partner slot) matches),
  // the slots zero as a fresh list has them.
  const double t_start = timing_active_ ? phase_clock_s() : 0.0;
  const std::int64_t n = bodies_.size();
  const std::int32_t* ord = order_body_.data();
  permute_rows(ord_pos_.data(), bodies_.pos.data(), ord, n, 3, false);
  wrap_into_box();
  std::vector<std::int64_t> old_start;
  std::vector<std::int32_t> old_b;
  std::vector<double> old_hist;
  std::vector<std::uint8_t> old_touch;
  old_start.swap(order_ostart_);
  old_b.swap(order_b_);
  old_hist.swap(ord_hist_);
  old_touch.swap(ord_touch_);
  // the list's own history, flags and slots are written back from the laid-out ones at the end
  grid_.build(bodies_.pos.data(), bodies_.radius.data(), n, classes_, box_, cfg_.skin_m, &pairs_, false);
  build_ordered_pairs();
  const std::int64_t np = pairs_.size();
  ord_hist_.assign(static_cast<std::size_t>(kHistoryWidth) * np, 0.0);
  ord_touch_.assign(np, 0);
  ord_slot_.assign(static_cast<std::size_t>(kSlotWidth) * np, 0.0);
  if (old_start.size() == static_cast<std::size_t>(n + 1)) {
#pragma omp parallel for schedule(dynamic, 512)
    for (std::int64_t s = 0; s < n; ++s) {
      const std::int64_t o0 = old_start[s], o1 = old_start[s + 1];
      if (o0 == o1) continue;
      for (std::int64_t q = order_ostart_[s]; q < order_ostart_[s + 1]; ++q) {
        const std::int32_t t = order_b_[q];
        for (std::int64_t r = o0; r < o1; ++r)
          if (old_b[r] == t) {
            for (int h = 0; h < kHistoryWidth; ++h) ord_hist_[kHistoryWidth * q + h] = old_hist[kHistoryWidth * r + h];
            ord_touch_[q] = old_touch[r];
            break;
          }
      }
    }
  }
  permute_rows(bodies_.pos.data(), ord_pos_.data(), ord, n, 3, true);
  pos_at_build_.assign(bodies_.pos.data(), bodies_.pos.data() + 3 * n);
  ord_xb_ = ord_pos_;
  neighbours_valid_ = true;
  ++builds_;
  if (timing_active_) {
    phase_.neighbour_s += phase_clock_s() - t_start;
    ++phase_.neighbour_builds;
  }
}

void Engine::lean_steps_ordered(std::int64_t nsteps, const double* mass, const double* inv_i) {
  const HookeHistoryParams p = static_cast<const HookeHistoryLammps&>(*law_).params();
  const std::int64_t n = bodies_.size();
  const bool sync = kind_ == IntegratorKind::Splitting;
  const bool planar = cfg_.planar, tq = track_orientation_;
  const double limit = 0.25 * cfg_.skin_m * cfg_.skin_m;
  if (!neighbours_valid_ || max_disp_sq_ > limit) {
    rebuild_neighbours();
    max_disp_sq_ = 0.0;
  }
  if (kind_ == IntegratorKind::Splitting) {
    vel_eval_.resize(3 * n);
    omega_eval_.resize(3 * n);
  }
  auto lay_out = [&]() {
    if (order_step_ < 0 || step_ - order_step_ >= kOrderSteps || static_cast<std::int64_t>(order_body_.size()) != n)
      build_spatial_order();
    build_ordered_pairs();
    ordered_bodies(true, sync, tq, mass, inv_i);
    ordered_pairs(true);
  };
  auto bring_back = [&]() {
    ordered_bodies(false, sync, tq, mass, inv_i);
    ordered_pairs(false);
  };
  lay_out();
  std::vector<std::uint8_t> contact_flag(static_cast<std::size_t>(n), 0);
  bool affine = affinity_mode_ == 1;
  bool need_affinity = true;
  std::int64_t s = 0;
  while (s < nsteps) {
    if (max_disp_sq_ > limit) {
      if (step_ - order_step_ >= kOrderSteps) {
        // a new layout: everything back to body order, the plain rebuild, laid out again
        bring_back();
        rebuild_neighbours();
        lay_out();
      } else {
        rebuild_neighbours_ordered();
      }
      max_disp_sq_ = 0.0;
      need_affinity = true;
    }
    if (need_affinity && affinity_mode_ == 0) {
      affine = pairs_local_to_threads(order_a_.data(), order_b_.data(), 0.9);  // laid-out numbering
      need_affinity = false;
    }
    PairBatch bt;
    bt.n_pairs = pairs_.size();
    bt.a = order_a_.data();
    bt.b = order_b_.data();
    bt.pos = ord_pos_.data();
    bt.vel = sync ? ord_ve_.data() : ord_vel_.data();
    bt.omega = sync ? ord_oe_.data() : ord_omg_.data();
    bt.radius = ord_radius_.data();
    bt.inv_mass = ord_inv_mass_.data();
    bt.box = box_;
    bt.dt = dt_;
    bt.update_history = true;
    bt.history = ord_hist_.data();
    bt.touching = ord_touch_.data();
    bt.slot = ord_slot_.data();
    LeanArrays a;
    lean_arrays(&a, true);
    a.slot = ord_slot_.data();
    a.touch = ord_touch_.data();
    a.ostart = order_ostart_.data();
    a.pstart = order_pstart_.data();
    a.ppair = order_ppair_.data();
    a.pos = ord_pos_.data();
    a.vel = ord_vel_.data();
    a.angm = ord_angm_.data();
    a.omg = ord_omg_.data();
    a.frc = ord_frc_.data();
    a.trq = ord_trq_.data();
    a.quat = tq ? ord_quat_.data() : nullptr;
    a.mass = ord_mass_.data();
    a.inv_mass = ord_inv_mass_.data();
    a.inv_inertia = nullptr;  // the region reads the compact a.ii
    a.ii = ord_ii_.data();
    a.ii_stride = 1;
    a.xb = ord_xb_.data();
    a.fixed = ord_fixed_.data();
    a.ve_out = sync ? ord_ve_.data() : nullptr;
    a.oe_out = sync ? ord_oe_.data() : nullptr;
    a.in_contact = contact_flag.data();
    double md = 0.0;
    bool drifted = false;
    std::int64_t done = 0;
#define FLOEJAM_LEAN_REGION(P, S, Q) \
  { done = lean_steps_region<P, S, Q>(a, n, p, bt, ord_mass_.data(), nsteps - s, limit, &md, &drifted, affine); }
    FLOEJAM_LEAN_DISPATCH(FLOEJAM_LEAN_REGION);
#undef FLOEJAM_LEAN_REGION
    s += done;
    count_steps(done);
    if (drifted) max_disp_sq_ = md;
  }
  bring_back();
}

void Engine::count_steps(std::int64_t done) {
  // one addition of dt per step, as a run of single steps advances the clock
  for (std::int64_t k = 0; k < done; ++k) {
    ++step_;
    time_s_ += dt_;
  }
}

bool Engine::pairs_near_in_index() const {
  // bodies stored in a spatial order already (a lattice stored row by row): at least 90% of the
  // pairs join bodies at most n / 8 apart in index
  const std::int64_t n = bodies_.size(), np = pairs_.size();
  const std::int64_t near = std::max<std::int64_t>(64, n / 8);
  std::int64_t count = 0;
  for (std::int64_t k = 0; k < np; ++k) count += std::abs(static_cast<std::int64_t>(pairs_.a[k]) - pairs_.b[k]) <= near;
  return static_cast<double>(count) >= 0.9 * static_cast<double>(np);
}

bool Engine::pairs_local_to_threads(const std::int32_t* a, const std::int32_t* b, double share) const {
  // the owner ranges an even split by owners gives (the region splits by work, close to this
  // on a uniform raft); a pair (a[k], b[k]) of the current list is local when both its bodies
  // are in one range
  const int nth = threads();
  const std::int64_t n = bodies_.size(), np = pairs_.size();
  if (nth <= 1 || np == 0) return true;
  std::int64_t local = 0;
  for (std::int64_t k = 0; k < np; ++k)
    local += (static_cast<std::int64_t>(a[k]) * nth / n) == (static_cast<std::int64_t>(b[k]) * nth / n);
  return static_cast<double>(local) >= share * static_cast<double>(np);
}

void Engine::lean_steps(std::int64_t nsteps) {
  const HookeHistoryParams p = static_cast<const HookeHistoryLammps&>(*law_).params();
  const std::int64_t n = bodies_.size();
  const bool sync = kind_ == IntegratorKind::Splitting;
  const bool planar = cfg_.planar, tq = track_orientation_;
  const double limit = 0.25 * cfg_.skin_m * cfg_.skin_m;
  // 1 / inv_mass, as the pair kernel would compute it for every touching pair (infinite for a
  // fixed body, as there)
  std::vector<double> mass(static_cast<std::size_t>(n)), inv_i(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    mass[i] = 1.0 / bodies_.inv_mass[i];
    inv_i[i] = bodies_.inv_inertia[3 * i];
  }
  if (order_enabled_ && !fused_enabled_ && !sweep_enabled_ && n > 1) {
    if (!neighbours_valid_ || max_disp_sq_ > limit) {
      rebuild_neighbours();
      max_disp_sq_ = 0.0;
    }
    if (!pairs_near_in_index()) {
      lean_steps_ordered(nsteps, mass.data(), inv_i.data());
      return;
    }
  }
  std::int64_t s = 0;
  bool need_full = true;  // the full list (and the partners' history copies) of the current pairs
  bool need_affinity = true;  // whether the current pairs suit thread affinity (auto)
  bool affine = affinity_mode_ == 1;
  bool need_sweep = true;  // the sweep lists of the current pairs
  std::vector<std::uint8_t> contact_flag;  // per body, for the pair loop and body loop steps
  while (s < nsteps) {
    if (!neighbours_valid_ || max_disp_sq_ > limit) {
      rebuild_neighbours();
      max_disp_sq_ = 0.0;
      need_full = true;
      need_sweep = true;
      need_affinity = true;
    }
    if (need_affinity && affinity_mode_ == 0) {
      affine = pairs_local_to_threads(pairs_.a.data(), pairs_.b.data(), 0.9);
      need_affinity = false;
    }
    // the batch compute_pair_forces would hand the law (history updated)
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
    bt.update_history = true;
    bt.history = pairs_.history.data();
    bt.touching = pairs_.touching.data();
    bt.slot = pairs_.slot.data();
    LeanArrays a;
    lean_arrays(&a, true);
    double md = 0.0;
    bool drifted = false;
    std::int64_t done = 0;
    if (fused_enabled_) {
      if (need_full) {
        build_full_list();
        need_full = false;
      }
      FusedArrays fa;
      fa.la = a;
      fa.fstart = full_start_.data();
      fa.fown = full_owned_end_.data();
      fa.fpair = full_pair_.data();
      fa.fother = full_other_.data();
      fa.mirror = full_mirror_.data();
      fa.hist = pairs_.history.data();
      fa.touch = pairs_.touching.data();
      fa.slot = pairs_.slot.data();
      fa.radius = bodies_.radius.data();
      fa.mass_eff = mass.data();
      buf_x_.resize(3 * n);
      buf_v_.resize(3 * n);
      buf_w_.resize(3 * n);
      double* own_v = sync ? vel_eval_.data() : bodies_.vel.data();
      double* own_w = sync ? omega_eval_.data() : bodies_.omega.data();
      fa.x[0] = fa.x_out[0] = bodies_.pos.data();
      fa.kv[0] = fa.kv_out[0] = own_v;
      fa.kw[0] = fa.kw_out[0] = own_w;
      fa.x[1] = fa.x_out[1] = buf_x_.data();
      fa.kv[1] = fa.kv_out[1] = buf_v_.data();
      fa.kw[1] = fa.kw_out[1] = buf_w_.data();
      fa.box = box_;
      fa.periodic = box_.any();
      fa.p = p;
      int c = 0;
#define FLOEJAM_FUSED_REGION(P, S, Q) \
  { done = fused_steps_region<P, S, Q>(fa, n, nsteps - s, limit, &md, &drifted, &c); }
      FLOEJAM_LEAN_DISPATCH(FLOEJAM_FUSED_REGION);
#undef FLOEJAM_FUSED_REGION
      if (c == 1) {  // the state ended in the second buffers: bring it home
        std::copy(buf_x_.begin(), buf_x_.end(), bodies_.pos.data());
        std::copy(buf_v_.begin(), buf_v_.end(), own_v);
        std::copy(buf_w_.begin(), buf_w_.end(), own_w);
      }
    } else {
      contact_flag.assign(static_cast<std::size_t>(n), 0);
      a.in_contact = contact_flag.data();
      a.ii = inv_i.data();
      a.ii_stride = 1;
      if (sweep_enabled_) {
        if (need_sweep) {
          build_sweep_lists(kSweepChunk, kSweepBlock);
          need_sweep = false;
        }
        const std::int64_t nd = static_cast<std::int64_t>(sweep_deferred_.size());
#define FLOEJAM_SWEEP_REGION(P, S, Q)                                                                             \
  {                                                                                                               \
    done = lean_sweep_region<P, S, Q>(a, n, p, bt, mass.data(), sweep_release_start_.data(), sweep_release_.data(), \
                                      sweep_deferred_.data(), nd, nsteps - s, limit, &md, &drifted);              \
  }
        FLOEJAM_LEAN_DISPATCH(FLOEJAM_SWEEP_REGION);
#undef FLOEJAM_SWEEP_REGION
      } else {
#define FLOEJAM_LEAN_REGION(P, S, Q) \
  { done = lean_steps_region<P, S, Q>(a, n, p, bt, mass.data(), nsteps - s, limit, &md, &drifted, affine); }
        FLOEJAM_LEAN_DISPATCH(FLOEJAM_LEAN_REGION);
#undef FLOEJAM_LEAN_REGION
      }
    }
    s += done;
    count_steps(done);
    if (drifted) max_disp_sq_ = md;  // as the general pass leaves it after each drift
  }
}

}  // namespace floejam::dem
