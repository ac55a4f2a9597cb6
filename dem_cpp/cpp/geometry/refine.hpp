// Feature refinements used after GJK: each returns a candidate closest-point pair (p on the
// disk, q on the other shape) that is feasible (both points lie on their shapes), so the
// smallest candidate distance is never below the true distance; each also checks the
// first-order optimality (KKT) conditions of its feature pair and is discarded if they fail.
#pragma once
#include <cmath>

#include "geometry/primitives.hpp"

namespace floejam::dem::geometry {

struct Candidate {
  V3 p, q;
  bool valid = false;
  double t = NAN, s = NAN;  // rim angles of p and q when the candidate is rim to rim
  double d2() const { return norm2(p - q); }
};

// Rim of disk A against the plane through `origin` with unit normal nrm (face of disk B or of a
// triangle): the rim point nearest the plane is c - sign(s0) R nperp / |nperp| in closed form
// (the height of a rim point is s0 + R (e_r . n), minimised in |.| by that e_r). Valid when the
// rim does not cross the plane; the caller checks that q lies on its face.
inline Candidate rim_to_plane(const CoreDisk& A, V3 origin, V3 nrm) {
  Candidate c;
  if (A.R == 0.0) return c;
  double np;
  const V3 eperp = A.in_plane_dir(nrm, &np);
  if (!(np > 1e-13)) return c;  // parallel faces: handled by the parallel closed form
  const double s0 = dot(A.c - origin, nrm);
  const double h = std::fabs(s0) - A.R * np;
  if (!(h > 0.0)) return c;     // the rim crosses the plane
  const double sg = s0 > 0.0 ? 1.0 : -1.0;
  c.p = A.c - (sg * A.R) * eperp;
  c.q = c.p - (dot(c.p - origin, nrm)) * nrm;
  c.valid = true;
  return c;
}

// Minimises |P(t) - Q(s)|^2 / 2 over the two rims by damped Newton from (t, s).
// Valid when converged and the KKT conditions of both rims hold (the other point lies on the
// outer side of each rim: (q - p) . e_rA >= 0 and (p - q) . e_rB >= 0, to round-off).
inline Candidate rim_to_rim(const CoreDisk& A, const CoreDisk& B, double t, double s) {
  Candidate c;
  // A rim point and its two derivatives from one cosine and sine (the arithmetic of
  // CoreDisk::rim, rim_d1 and rim_d2), kept for the next iteration when a trial step is taken.
  struct RimPoint {
    double cs, sn;
    V3 w;  // cos u + sin v
  };
  auto at = [](const CoreDisk& D, double tt) {
    RimPoint r;
    r.cs = std::cos(tt);
    r.sn = std::sin(tt);
    r.w = r.cs * D.u + r.sn * D.v;
    return r;
  };
  RimPoint ra = at(A, t), rb = at(B, s);
  V3 P = A.c + A.R * ra.w, Q = B.c + B.R * rb.w;
  double fv = 0.5 * norm2(P - Q);
  bool converged = false;
  for (int it = 0; it < 40; ++it) {
    const V3 P1 = A.R * (-ra.sn * A.u + ra.cs * A.v), P2 = -A.R * ra.w;
    const V3 Q1 = B.R * (-rb.sn * B.u + rb.cs * B.v), Q2 = -B.R * rb.w;
    const V3 D = P - Q;
    const double g1 = dot(D, P1), g2 = -dot(D, Q1);
    const double h11 = dot(P1, P1) + dot(D, P2), h22 = dot(Q1, Q1) - dot(D, Q2), h12 = -dot(P1, Q1);
    const double det = h11 * h22 - h12 * h12;
    double dt, ds;
    if (h11 > 0.0 && det > 1e-14 * (h11 * h22 + h12 * h12)) {
      dt = -(h22 * g1 - h12 * g2) / det;
      ds = -(-h12 * g1 + h11 * g2) / det;
    } else {  // not convex here: a gradient step scaled by the rims' radii
      dt = -g1 / (A.R * A.R + norm(D) * A.R);
      ds = -g2 / (B.R * B.R + norm(D) * B.R);
    }
    // keep steps within a quarter turn, then backtrack until f does not increase
    const double mx = std::max(std::fabs(dt), std::fabs(ds));
    if (mx > 0.785) { dt *= 0.785 / mx; ds *= 0.785 / mx; }
    double lam = 1.0;
    RimPoint na = at(A, t + dt), nb = at(B, s + ds);
    V3 NP = A.c + A.R * na.w, NQ = B.c + B.R * nb.w;
    double fn = 0.5 * norm2(NP - NQ);
    while (fn > fv && lam > 1e-6) {
      lam *= 0.5;
      na = at(A, t + lam * dt);
      nb = at(B, s + lam * ds);
      NP = A.c + A.R * na.w;
      NQ = B.c + B.R * nb.w;
      fn = 0.5 * norm2(NP - NQ);
    }
    if (fn > fv) { converged = std::fabs(g1) + std::fabs(g2) <= 1e-12 * (A.R * A.R + B.R * B.R + fv); break; }
    t += lam * dt; s += lam * ds; fv = fn;
    // the accepted trial point was evaluated at the same sums t + lam dt, s + lam ds: reused
    ra = na;
    rb = nb;
    P = NP;
    Q = NQ;
    if (std::fabs(lam * dt) < 1e-14 && std::fabs(lam * ds) < 1e-14) { converged = true; break; }
  }
  if (!converged) return c;
  c.p = A.rim(t);
  c.q = B.rim(s);
  c.t = t;
  c.s = s;
  const V3 D = c.p - c.q;
  const double dn = norm(D);
  const double tol = 1e-9 * dn;
  const V3 era = (1.0 / A.R) * (c.p - A.c), erb = (1.0 / B.R) * (c.q - B.c);
  c.valid = dot(-1.0 * D, era) >= -tol && dot(D, erb) >= -tol;
  return c;
}

// Minimises the distance from disk A's rim to the line through s0 along the unit e by damped
// Newton in the rim angle from t. The caller checks that the foot lies on its segment.
inline Candidate rim_to_line(const CoreDisk& A, V3 s0, V3 e, double t) {
  Candidate c;
  auto perp = [&](V3 w) { return w - dot(w, e) * e; };
  auto f = [&](double tt) { return 0.5 * norm2(perp(A.rim(tt) - s0)); };
  double fv = f(t);
  bool converged = false;
  for (int it = 0; it < 40; ++it) {
    const V3 P = A.rim(t), P1 = A.rim_d1(t), P2 = A.rim_d2(t);
    const V3 w = perp(P - s0);
    const double g = dot(w, P1);
    const double h = norm2(perp(P1)) + dot(w, P2);
    double dt = h > 0.0 ? -g / h : -g / (A.R * A.R);
    if (std::fabs(dt) > 0.785) dt = dt > 0 ? 0.785 : -0.785;
    double lam = 1.0, fn = f(t + dt);
    while (fn > fv && lam > 1e-6) { lam *= 0.5; fn = f(t + lam * dt); }
    if (fn > fv) { converged = std::fabs(g) <= 1e-12 * (A.R * A.R + fv); break; }
    t += lam * dt; fv = fn;
    if (std::fabs(lam * dt) < 1e-14) { converged = true; break; }
  }
  if (!converged) return c;
  c.p = A.rim(t);
  c.q = s0 + dot(c.p - s0, e) * e;
  const V3 D = c.p - c.q;
  const V3 era = (1.0 / A.R) * (c.p - A.c);
  c.valid = dot(-1.0 * D, era) >= -1e-9 * norm(D);
  return c;
}

}  // namespace floejam::dem::geometry
