// Floe-floe contact geometry (DESIGN section 3): the distance between two core disks.
//
// General method: GJK on the two disks (support point c + R P_a d / |P_a d|), then refinement on
// the closest features: rim against the other face (closed form), rim against rim (Newton on
// the two rim angles), a point core against a disk (closed form), exactly parallel disks (closed
// form); the smallest feasible candidate is kept, and its optimality is certified by the dual
// bound: for any unit n, the separation of the cores along n,
//   min_{x in A} x.n - max_{y in B} y.n = (c_a - c_b).n - R_a |P_a n| - R_b |P_b n|,
// is a lower bound on the distance (weak duality), so |p - q| minus that bound at
// n = (p - q) / |p - q| bounds the error. If the certificate is not within tolerance, GJK is rerun
// to a tight tolerance and the refinement repeated; the certificate is reported either way.
//
// Fast path (switchable): two nearly parallel disks are replaced by the disks turned about their
// centres onto the mean plane, whose distance has a closed form; the error is at most
// (R_a + R_b) sin(beta / 2) for a relative tilt beta (derivation in docs/contact_geometry.md),
// so it is used only where that bound is within the stated tolerance.
#pragma once
#include <algorithm>
#include <cmath>

#include "geometry/contact_geometry.hpp"
#include "geometry/gjk.hpp"
#include "geometry/refine.hpp"

namespace floejam::dem::geometry {

// The fast path's distance error is proven (bound below) but its normal's is not: where the
// closest points are rim to rim, a tilt far below the distance bound's range can still turn the
// normal by more than the distance case's normal tolerance (measured in dem.fast_path_bound).
// So it is off unless asked for; with exactly parallel floes (planar mode, floes held
// horizontal) it is exact in distance and normal.
struct FloeFloeOptions {
  bool fast_path = false;                // allow the nearly-parallel closed form
  double fast_path_tolerance_m = 1e-6;   // used only where its proven error bound is within this
};

// Separation of the cores along the unit n (a lower bound on their distance).
inline double disk_separation(const CoreDisk& A, const CoreDisk& B, V3 n) {
  return (dot(A.c, n) - A.R * A.in_plane_norm(n)) - (dot(B.c, n) + B.R * B.in_plane_norm(n));
}

// Proven bound on the fast path's distance error: (R_a + R_b) sin(beta / 2), beta the angle
// between the disk planes (|a - b| = 2 sin(beta / 2) with b flipped into a's hemisphere).
inline double fast_path_bound_m(const CoreDisk& A, const CoreDisk& B) {
  const double s = dot(A.a, B.a) >= 0.0 ? 1.0 : -1.0;
  return 0.5 * (A.R + B.R) * norm(A.a - s * B.a);
}

// Closest pair of two disks both normal to the unit m (exact when they are parallel): in-plane
// offset rho of the centres and offset h along m. Apart in plane: rim to rim along the centre
// line; overlapping in plane: the middle of the overlap of the two diameters along that line.
inline Candidate parallel_disks_pair(const CoreDisk& A, const CoreDisk& B, V3 m, int* fa, int* fb) {
  Candidate c;
  const V3 d = A.c - B.c;
  const double h = dot(d, m);
  const V3 din = d - h * m;
  const double rho = norm(din);
  const V3 e = rho > 0.0 ? (1.0 / rho) * din : any_perpendicular(m);
  if (rho >= A.R + B.R) {
    c.q = B.c + B.R * e;
    c.p = A.c - A.R * e;
    *fa = A.R == 0.0 ? kPoint : kRim;
    *fb = B.R == 0.0 ? kPoint : kRim;
  } else {
    const double lo = std::max(rho - A.R, -B.R), hi = std::min(rho + A.R, B.R);
    const double t = 0.5 * (lo + hi);
    c.q = B.c + t * e;
    c.p = c.q + h * m;
    *fa = A.R == 0.0 ? kPoint : kFace;
    *fb = B.R == 0.0 ? kPoint : kFace;
  }
  c.valid = true;
  return c;
}

// Cores intersect: penetration depth = min over unit n of h_{A-B}(n)
//   = (c_a - c_b).n + R_a |P_a n| + R_b |P_b n|,
// searched from the face normals (where h is not smooth), their cross product and the axes, each
// improved by projected gradient descent on the sphere. Not certified (a local search).
inline ContactGeometry floe_floe_penetration(const CoreDisk& A, const CoreDisk& B, double R2a, double R2b, int iters) {
  const V3 dc = A.c - B.c;
  auto h = [&](V3 n) { return dot(dc, n) + A.R * A.in_plane_norm(n) + B.R * B.in_plane_norm(n); };
  V3 seeds[12] = {A.a, -1.0 * A.a, B.a, -1.0 * B.a, normalized(cross(A.a, B.a)), -1.0 * normalized(cross(A.a, B.a)),
                  {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  double best = INFINITY;
  V3 nbest = A.a;
  for (V3 n : seeds) {
    if (!(norm2(n) > 0.5)) continue;
    double hv = h(n);
    for (int it = 0; it < 60; ++it) {
      const V3 pa = A.in_plane(n), pb = B.in_plane(n);
      const double na = norm(pa), nb = norm(pb);
      V3 g = dc;
      if (na > 1e-14) g = g + (A.R / na) * pa;
      if (nb > 1e-14) g = g + (B.R / nb) * pb;
      g = g - dot(g, n) * n;
      if (!(norm(g) > 1e-15 * (1.0 + std::fabs(hv)))) break;
      double step = 0.5 / (norm(g) + 1e-300) * std::min(1.0, norm(g) / (A.R + B.R + norm(dc) + 1e-300));
      bool moved = false;
      for (int k = 0; k < 30; ++k) {
        const V3 nn = normalized(n - step * g);
        const double hn = h(nn);
        if (hn < hv) { n = nn; hv = hn; moved = true; break; }
        step *= 0.5;
      }
      if (!moved) break;
    }
    if (hv < best) { best = hv; nbest = n; }
  }
  ContactGeometry r;
  r.method = kCoresIntersect;
  r.iterations = iters;
  r.distance_m = -best;
  r.normal = -1.0 * nbest;
  r.point_a = A.support(nbest);
  r.point_b = B.support(-1.0 * nbest);
  r.feature_a = A.feature_of(r.point_a);
  r.feature_b = B.feature_of(r.point_b);
  r.point = contact_point(r.point_a, r.normal, r.distance_m, R2a, R2b);
  r.certificate_m = INFINITY;
  return r;
}

inline ContactGeometry finish_pair(const CoreDisk& A, const CoreDisk& B, const Candidate& c, double R2a, double R2b) {
  ContactGeometry r;
  r.point_a = c.p;
  r.point_b = c.q;
  const V3 D = c.p - c.q;
  r.distance_m = norm(D);
  r.normal = r.distance_m > 0.0 ? (1.0 / r.distance_m) * D : A.a;
  r.feature_a = A.feature_of(c.p);
  r.feature_b = B.feature_of(c.q);
  // The dual bound has a kink at the face normals, so a normal a round-off away from +-a or +-b
  // loosens it by R |P n|; at a face feature the exact normal is that face's, and every unit n
  // gives a valid bound, so the largest is kept.
  double lb = disk_separation(A, B, r.normal);
  if (r.feature_a == kFace) lb = std::max(lb, disk_separation(A, B, (dot(r.normal, A.a) >= 0.0 ? 1.0 : -1.0) * A.a));
  if (r.feature_b == kFace) lb = std::max(lb, disk_separation(A, B, (dot(r.normal, B.a) >= 0.0 ? 1.0 : -1.0) * B.a));
  r.certificate_m = std::max(0.0, r.distance_m - lb);
  r.point = contact_point(r.point_a, r.normal, r.distance_m, R2a, R2b);
  return r;
}

// Nearly parallel floes whose outlines cross (one's rim passes over the other's face): the
// closest pair is then often rim to rim near a crossing of the two rims seen along the mean
// normal, where the distance along the rims is nearly flat and Newton from the centre line does
// not reach it. Seeds there: the intersections of the two projected circles.
inline void crossing_rim_seeds(const CoreDisk& A, const CoreDisk& B, Candidate* best) {
  if (!(norm(cross(A.a, B.a)) < 0.1)) return;
  const double s = dot(A.a, B.a) >= 0.0 ? 1.0 : -1.0;
  const V3 m = normalized(A.a + s * B.a);
  const V3 d = A.c - B.c;
  const V3 din = d - dot(d, m) * m;
  const double D = norm(din);
  if (!(D > std::fabs(A.R - B.R)) || !(D < A.R + B.R)) return;
  const V3 e1 = (1.0 / D) * din, e2 = cross(m, e1);
  const double x = (D * D + B.R * B.R - A.R * A.R) / (2.0 * D);
  const double y = std::sqrt(std::max(0.0, B.R * B.R - x * x));
  for (double sg : {1.0, -1.0}) {
    const V3 X = B.c + x * e1 + (sg * y) * e2;
    const Candidate c = rim_to_rim(A, B, A.angle_of(X), B.angle_of(X));
    if (c.valid && (!best->valid || c.d2() < best->d2())) *best = c;
  }
}

// rim_angles (optional, in and out): on entry the rim angles (t on A, s on B) of a rim-to-rim
// pair to try as the first rim-to-rim seed (NaN: none; the last step's pair of a persisting
// contact), on return those of the pair taken when it is rim to rim from the closed-form
// stage (NaN otherwise). A seed changes only where Newton starts: the pair must pass the same
// checks.
inline ContactGeometry floe_floe_general(const CoreDisk& A, const CoreDisk& B, double R2a, double R2b,
                                         double* rim_angles = nullptr) {
  const double seed_t = rim_angles ? rim_angles[0] : NAN, seed_s = rim_angles ? rim_angles[1] : NAN;
  if (rim_angles) rim_angles[0] = rim_angles[1] = NAN;
  const double scale = norm(A.c - B.c) + A.R + B.R;
  const double abs_tol = 1e-13 * scale;
  const double cert_tol = 1e-12 * scale + 1e-13;
  ContactGeometry out;
  // Rim on the other floe's face (a floe resting on another, edge to face) first, in closed form:
  // a valid candidate satisfies the optimality (KKT) conditions of both shapes, which for a
  // convex problem makes it a global minimiser, so GJK is not needed; the certificate confirms it.
  if (A.R > 0.0 && B.R > 0.0) {
    Candidate best;
    const Candidate c1 = rim_to_plane(A, B.c, B.a);
    if (c1.valid && B.in_plane_norm(c1.q - B.c) <= B.R) best = c1;
    const Candidate c2 = rim_to_plane(B, A.c, A.a);
    if (c2.valid && A.in_plane_norm(c2.q - A.c) <= A.R && (!best.valid || c2.d2() < best.d2()))
      best = {c2.q, c2.p, true};
    // Rim to rim from the centre-line angles (floes side by side): a converged pair that passes
    // both rims' KKT checks is likewise a global minimiser.
    // exactly parallel: the closed form (the closest pairs are not unique; it takes a face pair)
    if (!best.valid && norm(cross(A.a, B.a)) < 1e-13) {
      int fa, fb;
      best = parallel_disks_pair(A, B, A.a, &fa, &fb);
    }
    if (!best.valid && std::isfinite(seed_t) && std::isfinite(seed_s)) best = rim_to_rim(A, B, seed_t, seed_s);
    if (!best.valid)
      best = rim_to_rim(A, B, A.angle_of(A.c + A.in_plane(B.c - A.c)), B.angle_of(B.c + B.in_plane(A.c - B.c)));
    if (!best.valid) crossing_rim_seeds(A, B, &best);
    if (best.valid) {
      out = finish_pair(A, B, best, R2a, R2b);
      out.iterations = 0;
      out.method = kGeneral;
      if (out.certificate_m <= cert_tol) {
        if (rim_angles) {
          rim_angles[0] = best.t;
          rim_angles[1] = best.s;
        }
        return out;
      }
    }
  }
  for (int pass = 0; pass < 2; ++pass) {
    const GjkResult g = gjk_distance(A, B, pass == 0 ? 1e-6 : 1e-14, abs_tol, pass == 0 ? 64 : 2000);
    if (g.intersecting) return floe_floe_penetration(A, B, R2a, R2b, g.iterations);
    Candidate best{g.point_a, g.point_b, true};
    auto consider = [&](const Candidate& c) { if (c.valid && c.d2() < best.d2()) best = c; };
    if (A.R == 0.0 || B.R == 0.0) {
      if (A.R == 0.0) consider({A.c, B.closest(A.c), true});
      else consider({A.closest(B.c), B.c, true});
    } else {
      if (norm(cross(A.a, B.a)) < 1e-13) {
        int fa, fb;
        consider(parallel_disks_pair(A, B, A.a, &fa, &fb));
      }
      Candidate c1 = rim_to_plane(A, B.c, B.a);
      if (c1.valid && B.in_plane_norm(c1.q - B.c) <= B.R) consider(c1);
      Candidate c2 = rim_to_plane(B, A.c, A.a);
      if (c2.valid && A.in_plane_norm(c2.q - A.c) <= A.R) consider({c2.q, c2.p, true});
      consider(rim_to_rim(A, B, A.angle_of(g.point_a), B.angle_of(g.point_b)));
      consider(rim_to_rim(A, B, A.angle_of(A.c + A.in_plane(B.c - A.c)), B.angle_of(B.c + B.in_plane(A.c - B.c))));
      Candidate cross_seed;
      crossing_rim_seeds(A, B, &cross_seed);
      consider(cross_seed);
      // a rim point of A at the GJK angle against its closest point of B: feasible, improves GJK
      const V3 pr = A.rim(A.angle_of(g.point_a));
      consider({pr, B.closest(pr), true});
      const V3 qr = B.rim(B.angle_of(g.point_b));
      consider({A.closest(qr), qr, true});
    }
    out = finish_pair(A, B, best, R2a, R2b);
    out.iterations = g.iterations;
    out.method = kGeneral;
    if (out.certificate_m <= cert_tol) break;
  }
  return out;
}

// Returns false (and leaves r untouched) when the fast path does not apply.
inline bool floe_floe_fast_path(const CoreDisk& A, const CoreDisk& B, double R2a, double R2b, ContactGeometry* r) {
  const double s = dot(A.a, B.a) >= 0.0 ? 1.0 : -1.0;
  const V3 m = normalized(A.a + s * B.a);
  int fa, fb;
  const Candidate c = parallel_disks_pair(A, B, m, &fa, &fb);
  const V3 D = c.p - c.q;
  const double d = norm(D);
  if (!(d > 0.0)) return false;  // the turned disks intersect: leave it to the general method
  r->distance_m = d;
  r->normal = (1.0 / d) * D;
  r->point_a = c.p;
  r->point_b = c.q;
  r->feature_a = fa;
  r->feature_b = fb;
  r->feature_index_b = 0;
  r->certificate_m = fast_path_bound_m(A, B);
  r->method = kFastPath;
  r->iterations = 0;
  r->point = contact_point(c.p, r->normal, d, R2a, R2b);
  return true;
}

inline ContactGeometry floe_floe_contact(const CoreDisk& A, const CoreDisk& B, double R2a, double R2b,
                                         const FloeFloeOptions& opt = {}, double* rim_angles = nullptr) {
  if (opt.fast_path && fast_path_bound_m(A, B) <= opt.fast_path_tolerance_m) {
    ContactGeometry r;
    if (floe_floe_fast_path(A, B, R2a, R2b, &r)) {
      if (rim_angles) rim_angles[0] = rim_angles[1] = NAN;
      return r;
    }
  }
  return floe_floe_general(A, B, R2a, R2b, rim_angles);
}

}  // namespace floejam::dem::geometry
