// Convex primitives of the contact geometry (DESIGN section 3): the core disk of a floe, the axis
// segment of a pier, a bed/bank triangle. Each gives its support point (the GJK interface) and
// the closest point to a given point (closed forms used by the refinement and the candidates).
#pragma once
#include <algorithm>
#include <cmath>

#include "util/vec3.hpp"

namespace floejam::dem::geometry {

inline V3 normalized(V3 v) {
  const double n = norm(v);
  return n > 0.0 ? (1.0 / n) * v : V3{0.0, 0.0, 0.0};
}
inline double norm2(V3 v) { return dot(v, v); }

// A unit vector perpendicular to the unit vector a (any one; used to build an in-plane basis).
inline V3 any_perpendicular(V3 a) {
  const V3 t = std::fabs(a.x) < 0.57 ? V3{1.0, 0.0, 0.0} : (std::fabs(a.y) < 0.57 ? V3{0.0, 1.0, 0.0} : V3{0.0, 0.0, 1.0});
  return normalized(cross(a, t));
}

// Where a closest point lies on its shape.
enum Feature : int {
  kPoint = 0,     // the whole core is a point (a sphere's core, R1 = 0)
  kFace = 1,      // interior of a flat face (disk or triangle)
  kRim = 2,       // the core disk's rim circle
  kEdge = 3,      // interior of a triangle edge, or of a pier's axis segment
  kVertex = 4,    // a triangle vertex, or an end of a pier's axis segment
};

// The core disk of a floe: centre c, unit axis a, radius R >= 0 (R = 0: a point).
struct CoreDisk {
  V3 c, a;
  double R = 0.0;
  V3 u, v;  // orthonormal in-plane basis (u, v, a right-handed)

  CoreDisk() = default;
  CoreDisk(V3 centre, V3 axis, double radius) : c(centre), a(normalized(axis)), R(radius) {
    u = any_perpendicular(a);
    v = cross(a, u);
  }
  V3 centre() const { return c; }
  // In-plane part of a direction.
  V3 in_plane(V3 d) const { return d - dot(d, a) * a; }
  // Support point: a point of the disk maximising x . d. For d along the axis every point of the
  // disk is a maximiser; the centre is returned.
  // Unit in-plane direction of d, built from its (u, v) coordinates so that it lies in the
  // plane to round-off even when d is nearly along the axis (d - (d.a) a would carry the
  // round-off of the subtraction, amplified by 1 / |P_a d|). Returns |P_a d| in *len.
  V3 in_plane_dir(V3 d, double* len) const {
    const double du = dot(d, u), dv = dot(d, v);
    const double n = std::sqrt(du * du + dv * dv);  // (no overflow at floe scales; hypot is slower)
    *len = n;
    return n > 0.0 ? (du / n) * u + (dv / n) * v : u;
  }
  V3 support(V3 d) const {
    if (R == 0.0) return c;
    double n;
    const V3 e = in_plane_dir(d, &n);
    if (!(n > 0.0)) return c;
    return c + R * e;
  }
  // Support function h(d) = max x . d over the disk.
  double in_plane_norm(V3 d) const {
    const double du = dot(d, u), dv = dot(d, v);
    return std::sqrt(du * du + dv * dv);
  }
  double support_value(V3 d) const { return dot(c, d) + R * in_plane_norm(d); }
  V3 rim(double t) const { return c + R * (std::cos(t) * u + std::sin(t) * v); }
  V3 rim_d1(double t) const { return R * (-std::sin(t) * u + std::cos(t) * v); }
  V3 rim_d2(double t) const { return -R * (std::cos(t) * u + std::sin(t) * v); }
  double angle_of(V3 x) const { const V3 w = x - c; return std::atan2(dot(w, v), dot(w, u)); }
  // Closest point of the disk to x, and its feature.
  V3 closest(V3 x, int* feature = nullptr) const {
    const V3 w = x - c;
    const V3 r = w - dot(w, a) * a;
    const double rn = norm(r);
    if (R == 0.0) { if (feature) *feature = kPoint; return c; }
    if (rn <= R) { if (feature) *feature = kFace; return c + dot(w, u) * u + dot(w, v) * v; }
    if (feature) *feature = kRim;
    double n;
    return c + R * in_plane_dir(w, &n);
  }
  // Feature of a point known to lie on the disk (rim within a relative 1e-9 of the radius).
  int feature_of(V3 p) const {
    if (R == 0.0) return kPoint;
    return in_plane_norm(p - c) >= R * (1.0 - 1e-9) ? kRim : kFace;
  }
};

// A segment from s0 to s1 (a pier's axis from the bed to its top).
struct Segment {
  V3 s0, s1;
  V3 centre() const { return 0.5 * (s0 + s1); }
  V3 support(V3 d) const { return dot(s1 - s0, d) > 0.0 ? s1 : s0; }
  double support_value(V3 d) const { return std::max(dot(s0, d), dot(s1, d)); }
  V3 closest(V3 x, int* feature = nullptr, int* index = nullptr) const {
    const V3 e = s1 - s0;
    const double L2 = dot(e, e);
    double t = L2 > 0.0 ? dot(x - s0, e) / L2 : 0.0;
    int f = kEdge, k = 0;
    if (t <= 0.0) { t = 0.0; f = kVertex; k = 0; }
    else if (t >= 1.0) { t = 1.0; f = kVertex; k = 1; }
    if (feature) *feature = f;
    if (index) *index = k;
    return s0 + t * e;
  }
};

// A triangle v[0], v[1], v[2]; edge k runs from v[k] to v[(k+1)%3].
struct Triangle {
  V3 v[3];
  V3 centre() const { return (1.0 / 3.0) * (v[0] + v[1] + v[2]); }
  V3 support(V3 d) const {
    const double h0 = dot(v[0], d), h1 = dot(v[1], d), h2 = dot(v[2], d);
    return h0 >= h1 ? (h0 >= h2 ? v[0] : v[2]) : (h1 >= h2 ? v[1] : v[2]);
  }
  double support_value(V3 d) const { return std::max({dot(v[0], d), dot(v[1], d), dot(v[2], d)}); }
  V3 unit_normal() const { return normalized(cross(v[1] - v[0], v[2] - v[0])); }
  // Closest point to x by Voronoi regions (Ericson, Real-Time Collision Detection, 5.1.5);
  // feature kFace, kEdge (index = edge) or kVertex (index = vertex).
  V3 closest(V3 x, int* feature = nullptr, int* index = nullptr) const {
    const V3 a = v[0], b = v[1], c = v[2];
    const V3 ab = b - a, ac = c - a, ap = x - a;
    int f = kFace, k = 0;
    V3 q;
    const double d1 = dot(ab, ap), d2 = dot(ac, ap);
    const V3 bp = x - b;
    const double d3 = dot(ab, bp), d4 = dot(ac, bp);
    const V3 cp = x - c;
    const double d5 = dot(ab, cp), d6 = dot(ac, cp);
    const double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
    if (d1 <= 0.0 && d2 <= 0.0) { q = a; f = kVertex; k = 0; }
    else if (d3 >= 0.0 && d4 <= d3) { q = b; f = kVertex; k = 1; }
    else if (d6 >= 0.0 && d5 <= d6) { q = c; f = kVertex; k = 2; }
    else if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) { q = a + (d1 / (d1 - d3)) * ab; f = kEdge; k = 0; }
    else if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) { q = a + (d2 / (d2 - d6)) * ac; f = kEdge; k = 2; }
    else if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
      q = b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b); f = kEdge; k = 1;
    } else {
      const double den = 1.0 / (va + vb + vc);
      q = a + (vb * den) * ab + (vc * den) * ac;
    }
    if (feature) *feature = f;
    if (index) *index = k;
    return q;
  }
};

}  // namespace floejam::dem::geometry
