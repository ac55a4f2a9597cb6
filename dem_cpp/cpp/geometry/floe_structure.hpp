// Floe against fixed structures (DESIGN section 3): a pier is its axis segment from the bed to
// its top dilated by the pier radius; a bed or bank triangle is not dilated. The kernels return
// the distance from the core disk to the segment or triangle (the caller subtracts R_pier + R2,
// or R2), with the normal from the structure (b) to the floe (a).
//
// Same scheme as floe_floe.hpp: GJK, then feasible candidates on the closest features, the
// smallest kept and certified by the dual bound
//   (c.n - R |P_a n|) - max over the structure's vertices of v.n.
// Candidates: each vertex (segment end, triangle corner) against the disk (closed form); the rim
// against each edge line (Newton in the rim angle, foot on the edge); the rim against the
// triangle's plane (closed form, foot inside the triangle). A disk face against an edge or face
// interior occurs only when they are parallel, where a vertex or rim candidate attains the same
// distance, so nothing is missed.
#pragma once
#include <algorithm>
#include <cmath>

#include "geometry/contact_geometry.hpp"
#include "geometry/floe_floe.hpp"
#include "geometry/gjk.hpp"
#include "geometry/refine.hpp"

namespace floejam::dem::geometry {

namespace structure_detail {

template <class Shape>
double separation(const CoreDisk& A, const Shape& S, V3 n) {
  return (dot(A.c, n) - A.R * A.in_plane_norm(n)) - S.support_value(n);
}

// Rim against the segment e0 -> e1 (as a line, foot kept only inside the segment), from two
// seeds: the GJK angle and the direction of the segment's midpoint. The closed-form stages pass
// the midpoint's angle as the first seed; the search is deterministic, so the same seed twice
// would give the same candidate, which cannot replace itself, and it is run once.
inline void rim_edge_candidates(const CoreDisk& A, V3 e0, V3 e1, double t_gjk, Candidate* best) {
  if (A.R == 0.0) return;
  const V3 ev = e1 - e0;
  const double L = norm(ev);
  if (!(L > 0.0)) return;
  // Every rim point lies within R of the centre, so no candidate on this edge comes closer than
  // the centre's distance to the segment minus R; an edge farther than the best candidate so far
  // (with a margin well above the rounding of both) cannot replace it and is not searched.
  if (best->valid) {
    const double reach = norm(A.c - Segment{e0, e1}.closest(A.c)) - A.R;
    const double d = std::sqrt(best->d2());
    if (reach > d + 1e-9 * (d + A.R + L)) return;
  }
  const V3 e = (1.0 / L) * ev;
  const double t_mid = A.angle_of(A.c + A.in_plane(0.5 * (e0 + e1) - A.c));
  const int n_seeds = t_mid == t_gjk ? 1 : 2;
  const double seeds[2] = {t_gjk, t_mid};
  for (int k = 0; k < n_seeds; ++k) {
    const double t0 = seeds[k];
    const Candidate c = rim_to_line(A, e0, e, t0);
    if (!c.valid) continue;
    const double foot = dot(c.q - e0, e);
    if (foot < 0.0 || foot > L) continue;
    if (c.d2() < best->d2()) *best = c;
  }
}

}  // namespace structure_detail

// A triangle's feature of a point q on it, with a tolerance: the exact Voronoi-region test puts
// a point that lies on an edge to round-off on either side of it, and the mesh rule needs the
// edge (or vertex) named whenever q is on it.
inline void triangle_feature(const Triangle& T, V3 q, double tol, int* f, int* k) {
  for (int j = 0; j < 3; ++j)
    if (norm(q - T.v[j]) <= tol) { *f = kVertex; *k = j; return; }
  for (int j = 0; j < 3; ++j) {
    const Segment e{T.v[j], T.v[(j + 1) % 3]};
    if (norm(q - e.closest(q)) <= tol) { *f = kEdge; *k = j; return; }
  }
  *f = kFace;
  *k = 0;
}
inline void structure_feature(const Segment& S, V3 p, V3, double, int* f, int* k) { S.closest(p, f, k); }
inline void structure_feature(const Triangle& T, V3 p, V3 q, double tol, int* f, int* k) {
  T.closest(p, f, k);
  if (*f == kFace) triangle_feature(T, q, tol, f, k);
}

template <class Shape>
ContactGeometry finish_structure(const CoreDisk& A, const Shape& S, const Candidate& c, double R2a, double R2b) {
  ContactGeometry r;
  r.point_a = c.p;
  r.point_b = c.q;
  const V3 D = c.p - c.q;
  r.distance_m = norm(D);
  r.normal = r.distance_m > 0.0 ? (1.0 / r.distance_m) * D : A.a;
  r.feature_a = A.feature_of(c.p);
  int fb = kFace, kb = 0;
  structure_feature(S, c.p, c.q, 1e-9 * (1.0 + norm(c.q - S.centre())), &fb, &kb);
  r.feature_b = fb;
  r.feature_index_b = kb;
  // as for two disks: at a face feature of the disk the exact normal is its axis
  double lb = structure_detail::separation(A, S, r.normal);
  if (r.feature_a == kFace)
    lb = std::max(lb, structure_detail::separation(A, S, (dot(r.normal, A.a) >= 0.0 ? 1.0 : -1.0) * A.a));
  r.certificate_m = std::max(0.0, r.distance_m - lb);
  r.point = contact_point(r.point_a, r.normal, r.distance_m, R2a, R2b);
  r.method = kGeneral;
  return r;
}

// Cores intersect (the segment or triangle cuts the core disk): penetration by the same support
// function search as for two disks, with the structure's support function.
template <class Shape>
ContactGeometry structure_penetration(const CoreDisk& A, const Shape& S, double R2a, double R2b, int iters) {
  auto h = [&](V3 n) { return dot(A.c, n) + A.R * A.in_plane_norm(n) + S.support_value(-1.0 * n); };
  V3 seeds[8] = {A.a, -1.0 * A.a, {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  double best = INFINITY;
  V3 nb = A.a;
  for (V3 n : seeds) {
    double hv = h(n);
    double step = 0.1;
    for (int it = 0; it < 200 && step > 1e-12; ++it) {
      // derivative-free descent on the sphere (h is piecewise smooth here)
      const V3 t1 = any_perpendicular(n), t2 = cross(n, t1);
      bool moved = false;
      for (V3 dd : {t1, -1.0 * t1, t2, -1.0 * t2}) {
        const V3 nn = normalized(n + step * dd);
        const double hn = h(nn);
        if (hn < hv) { n = nn; hv = hn; moved = true; break; }
      }
      if (!moved) step *= 0.5;
    }
    if (hv < best) { best = hv; nb = n; }
  }
  ContactGeometry r;
  r.method = kCoresIntersect;
  r.iterations = iters;
  r.distance_m = -best;
  r.normal = -1.0 * nb;
  r.point_a = A.support(nb);
  r.point_b = S.support(-1.0 * nb);
  r.feature_a = A.feature_of(r.point_a);
  int fb = kFace, kb = 0;
  S.closest(r.point_b, &fb, &kb);
  r.feature_b = fb;
  r.feature_index_b = kb;
  r.certificate_m = INFINITY;
  r.point = contact_point(r.point_a, r.normal, r.distance_m, R2a, R2b);
  return r;
}

// Core disk against a pier's axis segment [base, top]. Pass R2b = pier radius for the contact point.
inline ContactGeometry floe_segment_contact(const CoreDisk& A, const Segment& S, double R2a, double R2b) {
  const double scale = norm(A.c - S.centre()) + A.R + norm(S.s1 - S.s0);
  const double cert_tol = 1e-12 * scale + 1e-13;
  ContactGeometry out;
  // Rim to the axis from the direction of the axis's midpoint (a floe beside a pier): a converged
  // foot inside the segment that passes the rim's KKT check is a global minimiser; the
  // certificate confirms it.
  if (A.R > 0.0 && norm(S.s1 - S.s0) > 0.0) {
    Candidate best{A.closest(S.s0), S.s0, true};
    if (norm2(S.s1 - A.closest(S.s1)) < best.d2()) best = {A.closest(S.s1), S.s1, true};
    structure_detail::rim_edge_candidates(A, S.s0, S.s1, A.angle_of(A.c + A.in_plane(S.centre() - A.c)), &best);
    out = finish_structure(A, S, best, R2a, R2b);
    out.iterations = 0;
    if (out.certificate_m <= cert_tol) return out;
  }
  for (int pass = 0; pass < 2; ++pass) {
    const GjkResult g = gjk_distance(A, S, pass == 0 ? 1e-6 : 1e-14, 1e-13 * scale, pass == 0 ? 64 : 2000);
    if (g.intersecting) return structure_penetration(A, S, R2a, R2b, g.iterations);
    Candidate best{g.point_a, g.point_b, true};
    for (V3 e : {S.s0, S.s1}) {
      const Candidate c{A.closest(e), e, true};
      if (c.d2() < best.d2()) best = c;
    }
    structure_detail::rim_edge_candidates(A, S.s0, S.s1, A.angle_of(g.point_a), &best);
    if (A.R > 0.0) {
      const V3 pr = A.rim(A.angle_of(g.point_a));
      const Candidate c{pr, S.closest(pr), true};
      if (c.d2() < best.d2()) best = c;
    }
    out = finish_structure(A, S, best, R2a, R2b);
    out.iterations = g.iterations;
    if (out.certificate_m <= cert_tol) break;
  }
  return out;
}

// Core disk against a triangle (not dilated: R2b = 0).
inline ContactGeometry floe_triangle_contact(const CoreDisk& A, const Triangle& T, double R2a) {
  const double scale = norm(A.c - T.centre()) + A.R + norm(T.v[1] - T.v[0]) + norm(T.v[2] - T.v[0]);
  const double cert_tol = 1e-12 * scale + 1e-13;
  ContactGeometry out;
  // Rim on the triangle's face (a floe on the bed) in closed form first: valid means optimal
  // (see floe_floe_general), and the certificate confirms it.
  // Then the corners against the disk and the rim against each edge from the direction of the
  // edge's midpoint (a floe beside a bank's edge or corner), accepted on the certificate alone.
  if (A.R > 0.0) {
    const Candidate c = rim_to_plane(A, T.v[0], T.unit_normal());
    if (c.valid) {
      int f = kFace, k = 0;
      const V3 qt = T.closest(c.q, &f, &k);
      if (f == kFace && norm2(qt - c.q) <= 1e-24 * scale * scale) {
        out = finish_structure(A, T, c, R2a, 0.0);
        out.iterations = 0;
        if (out.certificate_m <= cert_tol) return out;
      }
    }
    Candidate best{A.closest(T.v[0]), T.v[0], true};
    for (int k = 1; k < 3; ++k)
      if (norm2(T.v[k] - A.closest(T.v[k])) < best.d2()) best = {A.closest(T.v[k]), T.v[k], true};
    for (int k = 0; k < 3; ++k) {
      const V3 e0 = T.v[k], e1 = T.v[(k + 1) % 3];
      structure_detail::rim_edge_candidates(A, e0, e1, A.angle_of(A.c + A.in_plane(0.5 * (e0 + e1) - A.c)), &best);
    }
    out = finish_structure(A, T, best, R2a, 0.0);
    out.iterations = 0;
    if (out.certificate_m <= cert_tol) return out;
  }
  for (int pass = 0; pass < 2; ++pass) {
    const GjkResult g = gjk_distance(A, T, pass == 0 ? 1e-6 : 1e-14, 1e-13 * scale, pass == 0 ? 64 : 2000);
    if (g.intersecting) return structure_penetration(A, T, R2a, 0.0, g.iterations);
    Candidate best{g.point_a, g.point_b, true};
    auto consider = [&](const Candidate& c) { if (c.valid && c.d2() < best.d2()) best = c; };
    if (A.R == 0.0) {
      consider({A.c, T.closest(A.c), true});
    } else {
      for (const V3& vk : T.v) consider({A.closest(vk), vk, true});
      for (int k = 0; k < 3; ++k) structure_detail::rim_edge_candidates(A, T.v[k], T.v[(k + 1) % 3], A.angle_of(g.point_a), &best);
      const V3 tn = T.unit_normal();
      Candidate c = rim_to_plane(A, T.v[0], tn);
      if (c.valid) {
        int f = kFace, k = 0;
        const V3 qt = T.closest(c.q, &f, &k);
        if (f == kFace && norm2(qt - c.q) <= 1e-24 * scale * scale) consider(c);
      }
      const V3 pr = A.rim(A.angle_of(g.point_a));
      consider({pr, T.closest(pr), true});
    }
    out = finish_structure(A, T, best, R2a, 0.0);
    out.iterations = g.iterations;
    if (out.certificate_m <= cert_tol) break;
  }
  return out;
}

}  // namespace floejam::dem::geometry
