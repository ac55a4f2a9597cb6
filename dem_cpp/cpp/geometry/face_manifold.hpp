// Contact manifold for two nearly parallel floes lying face to face (stacking, rafting).
//
// The overlap region is the intersection of the two core disks seen along the mean normal m: a
// lens of two circles (the tilt's foreshortening, a relative O(beta^2) change of the radii, is
// neglected, which is why the manifold is limited to small relative tilts). The contact is
// treated as a uniform elastic foundation over the lens (each area element carries stiffness
// k_n dA / A and damping eta dA / A); the manifold replaces that integral by four points of equal
// weight 1/4 placed at the lens centroid +- sqrt(2 lambda_i) along its principal axes, where
// lambda_i are the lens's central second moments per unit area. The rule integrates every
// polynomial of degree <= 2 over the lens exactly, so for a planar gap field (two flat faces)
// the total force, both moments and the rotational stiffness of the four points equal those of
// the foundation, the weights sum to 1 (the stacked contact keeps the stiffness and damping
// ratio that were set), and a floe resting off-centre feels no spurious torque.
#pragma once
#include <algorithm>
#include <cmath>

#include "geometry/floe_floe.hpp"
#include "geometry/primitives.hpp"

namespace floejam::dem::geometry {

struct LensMoments {
  double area = 0.0;
  double cx = 0.0;              // centroid along the centre line (from circle 1's centre)
  double var_x = 0.0, var_y = 0.0;  // central second moments per unit area
};

namespace manifold_detail {
// Segment of a circle of radius r beyond the chord x = h (x from h to r):
// area, first moment in x, second moments in x and y about the circle's centre.
// With x = r cos t, t in [0, alpha], alpha = acos(h / r):
//   A = r^2 (alpha - sin 2alpha / 2),  Mx = (2/3) r^3 sin^3 alpha,
//   Ixx = int x^2 dA = r^4 (alpha / 4 - sin 4alpha / 16),
//   Iyy = int y^2 dA = (2/3) r^4 (3 alpha / 8 - sin 2alpha / 4 + sin 4alpha / 32).
// The sines of alpha, 2 alpha and 4 alpha come from cos alpha = h / r algebraically (one acos for
// alpha itself, no sine calls).
inline void segment(double r, double h, double* A, double* Mx, double* Ixx, double* Iyy) {
  const double c = std::clamp(h / r, -1.0, 1.0);
  const double al = std::acos(c);
  const double r2 = r * r, r4 = r2 * r2, s = std::sqrt((1.0 - c) * (1.0 + c));
  const double s2 = 2.0 * s * c, c2 = (c - s) * (c + s), s4 = 2.0 * s2 * c2;
  *A = r2 * (al - 0.5 * s2);
  *Mx = (2.0 / 3.0) * r2 * r * s * s * s;
  *Ixx = r4 * (0.25 * al - s4 / 16.0);
  *Iyy = (2.0 / 3.0) * r4 * (0.375 * al - 0.25 * s2 + s4 / 32.0);
}
}  // namespace manifold_detail

// Intersection of the disk of radius r1 at the origin with the disk of radius r2 at (D, 0).
inline LensMoments lens_moments(double r1, double r2, double D) {
  LensMoments m;
  if (D >= r1 + r2) return m;
  if (D <= std::fabs(r1 - r2)) {  // the smaller disk lies inside the larger
    const double r = std::min(r1, r2);
    m.area = 3.14159265358979323846 * r * r;
    m.cx = r1 <= r2 ? 0.0 : D;
    m.var_x = m.var_y = 0.25 * r * r;
    return m;
  }
  const double xc = (D * D + r1 * r1 - r2 * r2) / (2.0 * D);  // the common chord
  double A1, M1, X1, Y1, A2, M2, X2, Y2;
  manifold_detail::segment(r1, xc, &A1, &M1, &X1, &Y1);        // circle 1, x >= xc
  manifold_detail::segment(r2, D - xc, &A2, &M2, &X2, &Y2);    // circle 2, mirrored: x' = D - x
  const double A = A1 + A2;
  const double Mx = M1 + (D * A2 - M2);
  const double Ixx = X1 + (D * D * A2 - 2.0 * D * M2 + X2);
  const double Iyy = Y1 + Y2;
  m.area = A;
  m.cx = Mx / A;
  m.var_x = std::max(0.0, Ixx / A - m.cx * m.cx);
  m.var_y = Iyy / A;
  return m;
}

constexpr int kManifoldPoints = 4;

struct FaceManifold {
  bool applies = false;
  V3 normal;                       // from b to a (the mean normal of the faces)
  double lens_area_m2 = 0.0;
  V3 point[kManifoldPoints];       // contact points (DESIGN 3 definition, per point)
  V3 point_a[kManifoldPoints], point_b[kManifoldPoints];  // on the core planes of a and b
  double gap_m[kManifoldPoints];   // local core gap along the normal (overlap = R2a + R2b - gap)
  double weight[kManifoldPoints];  // share of the contact's stiffness and damping (sum 1)
};

// The manifold applies to two disks (R1 > 0) whose planes are within max_tilt_rad of each other
// and whose projections on the mean plane overlap with the faces facing each other (the core
// offset along the mean normal exceeds the in-plane spread of the tilted faces).
inline FaceManifold face_manifold(const CoreDisk& A, const CoreDisk& B, double R2a, double R2b, double max_tilt_rad) {
  FaceManifold f;
  if (A.R == 0.0 || B.R == 0.0) return f;
  const double s = dot(A.a, B.a) >= 0.0 ? 1.0 : -1.0;
  const V3 bs = s * B.a;
  const double beta = 2.0 * std::asin(std::min(1.0, 0.5 * norm(A.a - bs)));
  if (beta > max_tilt_rad) return f;
  V3 m = normalized(A.a + bs);
  const V3 d = A.c - B.c;
  if (dot(d, m) < 0.0) m = -1.0 * m;
  const double h = dot(d, m);
  const V3 din = d - h * m;
  const double D = norm(din);
  const LensMoments L = lens_moments(B.R, A.R, D);
  if (!(L.area > 0.0)) return f;
  // the faces face each other: the tilted planes do not cross inside the lens
  const double spread = (A.R + B.R) * std::sin(0.5 * beta) * 2.0;
  if (!(h > spread)) return f;
  const V3 e1 = D > 0.0 ? (1.0 / D) * din : any_perpendicular(m);
  const V3 e2 = cross(m, e1);
  const V3 o = B.c + L.cx * e1;  // lens centroid, on the plane through c_b normal to m
  const double s1 = std::sqrt(2.0 * L.var_x), s2 = std::sqrt(2.0 * L.var_y);
  const V3 x[kManifoldPoints] = {o + s1 * e1, o - s1 * e1, o + s2 * e2, o - s2 * e2};
  const double ma = dot(m, A.a), mb = dot(m, B.a);
  for (int k = 0; k < kManifoldPoints; ++k) {
    // where the line x + t m meets the core planes of a and b
    const double ta = dot(A.c - x[k], A.a) / ma, tb = dot(B.c - x[k], B.a) / mb;
    f.point_a[k] = x[k] + ta * m;
    f.point_b[k] = x[k] + tb * m;
    f.gap_m[k] = ta - tb;
    f.weight[k] = 1.0 / kManifoldPoints;
    f.point[k] = contact_point(f.point_a[k], m, f.gap_m[k], R2a, R2b);
  }
  f.normal = m;
  f.lens_area_m2 = L.area;
  f.applies = true;
  return f;
}

}  // namespace floejam::dem::geometry
