// Feature refinements used after GJK: each returns a candidate closest-point pair (p on the
// disk, q on the other shape) that is feasible (both points lie on their shapes), so the
// smallest candidate distance is never below the true distance; each also checks the
// first-order optimality (KKT) conditions of its feature pair and is discarded if they fail.
#pragma once
#include <cmath>

#include "geometry/primitives.hpp"
#include "util/small_angle.hpp"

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

namespace refine_detail {
// A rim point as (cos t, sin t) and w = cos t u + sin t v.
struct RimPoint {
  double cs, sn;
  V3 w;
};
inline RimPoint rim_at(const CoreDisk& D, double t) {
  RimPoint r;
  r.cs = std::cos(t);
  r.sn = std::sin(t);
  r.w = r.cs * D.u + r.sn * D.v;
  return r;
}
// The point r (at angle t) turned by the angle d along its rim: for |d| <= 1e-2 by the sine and
// cosine of d (util/small_angle.hpp), otherwise by sincos of t + d.
inline RimPoint rim_turned(const CoreDisk& D, const RimPoint& r, double t, double d) {
  if (!(std::fabs(d) <= 1e-2)) return rim_at(D, t + d);
  double cd, sd;
  cos_sin(d, &cd, &sd);
  RimPoint n;
  n.cs = r.cs * cd - r.sn * sd;
  n.sn = r.sn * cd + r.cs * sd;
  n.w = n.cs * D.u + n.sn * D.v;
  return n;
}
// The rim point of r renormalised (a few turns leave (cos, sin) unit to within a few ulp).
inline V3 rim_point(const CoreDisk& D, const RimPoint& r) {
  const double k = 1.0 / std::sqrt(r.cs * r.cs + r.sn * r.sn);
  return D.c + D.R * ((r.cs * k) * D.u + (r.sn * k) * D.v);
}
// A full Newton step no longer than this ends a search: Newton converges quadratically, so the
// angle is then within about the square of the step of the minimiser.
constexpr double kTinyStep = 1e-9;
}  // namespace refine_detail

// Minimises |P(t) - Q(s)|^2 / 2 over the two rims by damped Newton from (t, s).
// Valid when converged and the KKT conditions of both rims hold (the other point lies on the
// outer side of each rim: (q - p) . e_rA >= 0 and (p - q) . e_rB >= 0, to round-off).
//
// Cost and round-off: a rim point is kept as (cos t, sin t) and a step turns it by the step's
// angle (util/small_angle.hpp); only the start and large steps call sincos. f is
// evaluated relative to A's centre, and a trial counts as no increase when it exceeds f by less
// than f's round-off: measured in absolute coordinates (floes hundreds of metres from the
// origin), f could not resolve the last Newton steps, the line search halved them twenty times
// and gave up, and a quarter of the settled contacts of bench/dem_throughput.py's mono scene
// lost their rim pair that way and went on to GJK. The search ends after a full Newton step
// (positive definite Hessian) no longer than kTinyStep.
inline Candidate rim_to_rim(const CoreDisk& A, const CoreDisk& B, double t, double s) {
  using namespace refine_detail;
  Candidate c;
  // coordinates relative to A's centre: f then carries the round-off of the floes' size, not of
  // their position in the reach
  const V3 bc = B.c - A.c;
  const double sc = A.R + B.R + norm(bc);
  const double f_tol = 4e-16 * sc * sc;  // f's round-off
  RimPoint ra = rim_at(A, t), rb = rim_at(B, s);
  V3 P = A.R * ra.w, Q = bc + B.R * rb.w;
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
    const bool newton = h11 > 0.0 && det > 1e-14 * (h11 * h22 + h12 * h12);
    if (newton) {
      dt = -(h22 * g1 - h12 * g2) / det;
      ds = -(-h12 * g1 + h11 * g2) / det;
    } else {  // not convex here: a gradient step scaled by the rims' radii
      dt = -g1 / (A.R * A.R + norm(D) * A.R);
      ds = -g2 / (B.R * B.R + norm(D) * B.R);
    }
    // keep steps within a quarter turn, then backtrack until f does not increase beyond its
    // round-off
    const double mx = std::max(std::fabs(dt), std::fabs(ds));
    if (mx > 0.785) { dt *= 0.785 / mx; ds *= 0.785 / mx; }
    double lam = 1.0;
    RimPoint na = rim_turned(A, ra, t, dt), nb = rim_turned(B, rb, s, ds);
    V3 NP = A.R * na.w, NQ = bc + B.R * nb.w;
    double fn = 0.5 * norm2(NP - NQ);
    while (fn > fv + f_tol && lam > 1e-6) {
      lam *= 0.5;
      na = rim_turned(A, ra, t, lam * dt);
      nb = rim_turned(B, rb, s, lam * ds);
      NP = A.R * na.w;
      NQ = bc + B.R * nb.w;
      fn = 0.5 * norm2(NP - NQ);
    }
    if (fn > fv + f_tol) { converged = std::fabs(g1) + std::fabs(g2) <= 1e-12 * (A.R * A.R + B.R * B.R + fv); break; }
    t += lam * dt; s += lam * ds; fv = std::min(fv, fn);
    ra = na;
    rb = nb;
    P = NP;
    Q = NQ;
    // a full Newton step this short leaves an error of about its square
    if ((newton && lam == 1.0 && mx <= kTinyStep) || (std::fabs(lam * dt) < 1e-14 && std::fabs(lam * ds) < 1e-14)) {
      converged = true;
      break;
    }
  }
  if (!converged) return c;
  c.p = rim_point(A, ra);
  c.q = rim_point(B, rb);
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
// Newton in the rim angle from t. The caller checks that the foot lies on its segment. As in
// rim_to_rim: relative to A's centre, rim points turned, f's round-off tolerated by the line
// search, a tiny full Newton step ends it.
inline Candidate rim_to_line(const CoreDisk& A, V3 s0, V3 e, double t) {
  using namespace refine_detail;
  Candidate c;
  auto perp = [&](V3 w) { return w - dot(w, e) * e; };
  const V3 o = s0 - A.c;
  const double sc = A.R + norm(o);
  const double f_tol = 4e-16 * sc * sc;
  RimPoint r = rim_at(A, t);
  V3 w = perp(A.R * r.w - o);
  double fv = 0.5 * norm2(w);
  bool converged = false;
  for (int it = 0; it < 40; ++it) {
    const V3 P1 = A.R * (-r.sn * A.u + r.cs * A.v), P2 = -A.R * r.w;
    const double g = dot(w, P1);
    const double h = norm2(perp(P1)) + dot(w, P2);
    const bool newton = h > 0.0;
    double dt = newton ? -g / h : -g / (A.R * A.R);
    const double mx = std::fabs(dt);
    if (mx > 0.785) dt = dt > 0 ? 0.785 : -0.785;
    double lam = 1.0;
    RimPoint nr = rim_turned(A, r, t, dt);
    V3 nw = perp(A.R * nr.w - o);
    double fn = 0.5 * norm2(nw);
    while (fn > fv + f_tol && lam > 1e-6) {
      lam *= 0.5;
      nr = rim_turned(A, r, t, lam * dt);
      nw = perp(A.R * nr.w - o);
      fn = 0.5 * norm2(nw);
    }
    if (fn > fv + f_tol) { converged = std::fabs(g) <= 1e-12 * (A.R * A.R + fv); break; }
    t += lam * dt;
    fv = std::min(fv, fn);
    r = nr;
    w = nw;
    if ((newton && lam == 1.0 && mx <= kTinyStep) || std::fabs(lam * dt) < 1e-14) { converged = true; break; }
  }
  if (!converged) return c;
  c.p = rim_point(A, r);
  c.q = s0 + dot(c.p - s0, e) * e;
  const V3 D = c.p - c.q;
  const V3 era = (1.0 / A.R) * (c.p - A.c);
  c.valid = dot(-1.0 * D, era) >= -1e-9 * norm(D);
  return c;
}

}  // namespace floejam::dem::geometry
