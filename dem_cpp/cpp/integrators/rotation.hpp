// Rigid-body rotation kernels on (q, L): q rotates body to space, L is the space-frame angular
// momentum, I the principal inertia. Pure functions, called by both integrators and the tests.
#pragma once
#include <cmath>

#include "util/vec3.hpp"

namespace floejam::dem {

struct Quat {
  double w = 1.0, x = 0.0, y = 0.0, z = 0.0;
};
inline Quat load4(const double* p) { return {p[0], p[1], p[2], p[3]}; }
inline void store4(double* p, const Quat& q) { p[0] = q.w; p[1] = q.x; p[2] = q.y; p[3] = q.z; }
inline Quat qmul(const Quat& a, const Quat& b) {
  return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z, a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
          a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x, a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}
inline Quat qnormalised(const Quat& q) {
  const double s = 1.0 / std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
  return {q.w * s, q.x * s, q.y * s, q.z * s};
}
// Renormalisation of a quaternion that is unit to rounding (|q|^2 = 1 + e, |e| ~ 1e-15): one
// Newton step for 1/sqrt(|q|^2), s = (3 - |q|^2) / 2, leaves an error of order e^2, below
// rounding, without a square root or a division.
inline Quat qrenormalised(const Quat& q) {
  const double n2 = q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z;
  const double s = 1.5 - 0.5 * n2;
  return {q.w * s, q.x * s, q.y * s, q.z * s};
}
// v_space = R(q) v_body
inline V3 rotate(const Quat& q, V3 v) {
  const V3 u{q.x, q.y, q.z};
  const V3 t = 2.0 * cross(u, v);
  return v + q.w * t + cross(u, t);
}
// v_body = R(q)^T v_space
inline V3 rotate_inv(const Quat& q, V3 v) {
  const V3 u{-q.x, -q.y, -q.z};
  const V3 t = 2.0 * cross(u, v);
  return v + q.w * t + cross(u, t);
}
// cos(angle/2) and sin(angle/2)/angle from the squared angle a2, accurate for small and large
// angles: below (angle/2)^2 = 1e-6 the Taylor series to h^6 in Horner form (error below 1e-20),
// with reciprocal factorials as constants so the hot loop has no division.
inline void half_turn(double a2, double* c, double* s) {
  const double h2 = 0.25 * a2;  // (angle/2)^2
  if (h2 < 1e-6) {
    constexpr double k2 = 1.0 / 2.0, k24 = 1.0 / 24.0, k720 = 1.0 / 720.0;
    constexpr double k6 = 1.0 / 6.0, k120 = 1.0 / 120.0, k5040 = 1.0 / 5040.0;
    *c = 1.0 - h2 * (k2 - h2 * (k24 - h2 * k720));
    *s = 0.5 * (1.0 - h2 * (k6 - h2 * (k120 - h2 * k5040)));
  } else {
    const double a = std::sqrt(a2);
    *c = std::cos(0.5 * a);
    *s = std::sin(0.5 * a) / a;
  }
}
// Unit quaternion of a rotation by angle |phi| about phi.
inline Quat rotation_quat(V3 phi) {
  double c, s;
  half_turn(dot(phi, phi), &c, &s);
  return {c, s * phi.x, s * phi.y, s * phi.z};
}
// rotation_quat({0, 0, angle}) without the products of the zero components
inline Quat rotation_quat_z(double angle) {
  double c, s;
  half_turn(angle * angle, &c, &s);
  return {c, 0.0, 0.0, s * angle};
}
// q <- r_z(angle) q for a rotation about the space z axis (planar mode): the same product as
// qmul(rotation_quat({0, 0, angle}), q) with the zero terms left out.
inline Quat rotate_about_z(const Quat& q, double angle) {
  const Quat r = rotation_quat(V3{0.0, 0.0, angle});
  return {r.w * q.w - r.z * q.z, r.w * q.x - r.z * q.y, r.w * q.y + r.z * q.x, r.w * q.z + r.z * q.w};
}
// The body z axis in space, R(q) e_z (the same arithmetic as rotate(q, {0, 0, 1})).
inline V3 body_z_axis(const Quat& q) {
  return {2.0 * (q.w * q.y + q.x * q.z), 2.0 * (q.y * q.z - q.w * q.x), -2.0 * (q.x * q.x + q.y * q.y) + 1.0};
}
// omega_space = R I^-1 R^T L. For an axisymmetric body (1/I1 = 1/I2 about the body x and y
// axes: every floe) R diag(1/I1, 1/I1, 1/I3) R^T = (1/I1) 1 + (1/I3 - 1/I1) a a^T with a the
// body z axis in space, so omega = L / I1 + (1/I3 - 1/I1) (a . L) a: the same matrix product in
// a third of the arithmetic of the two rotations.
inline V3 angular_velocity(const Quat& q, V3 L, const double* inv_inertia, bool isotropic) {
  if (isotropic) return inv_inertia[0] * L;
  if (inv_inertia[0] == inv_inertia[1]) {
    const V3 a = body_z_axis(q);
    return inv_inertia[0] * L + ((inv_inertia[2] - inv_inertia[0]) * dot(a, L)) * a;
  }
  V3 lb = rotate_inv(q, L);
  lb = {lb.x * inv_inertia[0], lb.y * inv_inertia[1], lb.z * inv_inertia[2]};
  return rotate(q, lb);
}

// Free rotation over dt, the torque-free part of the splitting. For an isotropic body it is
// one exact rotation about omega = L / I. Otherwise the symmetric sequence of rotations about
// body axes z, y, x, y, z with half/half/full/half/half steps (the NO_SQUISH free-rotor
// splitting of Miller et al., J. Chem. Phys. 116, 8649 (2002)), written on (q, L): each
// sub-step is an exact rotation about one body axis, L in space is untouched by construction,
// so the scheme is symplectic, time-reversible, second order and conserves L exactly.
inline Quat free_rotation(const Quat& q0, V3 L, const double* inertia, bool isotropic, double dt) {
  if (isotropic) return qrenormalised(qmul(rotation_quat((dt / inertia[0]) * L), q0));
  Quat q = q0;
  const int axis[5] = {2, 1, 0, 1, 2};
  const double frac[5] = {0.5, 0.5, 1.0, 0.5, 0.5};
  for (int s = 0; s < 5; ++s) {
    const int k = axis[s];
    const V3 lb = rotate_inv(q, L);
    const double angle = frac[s] * dt * (&lb.x)[k] / inertia[k];
    V3 phi{0.0, 0.0, 0.0};
    (&phi.x)[k] = angle;
    q = qmul(q, rotation_quat(phi));  // body-axis rotation multiplies on the right
  }
  return qrenormalised(q);
}

// Free rotation over dt of an axisymmetric body (inertia I1 = I2 about the body x and y axes,
// I3 about z; a floe), in closed form: the torque-free symmetric top (Landau & Lifshitz,
// Mechanics, sec. 33; Goldstein, Classical Mechanics, sec. 5.6). Its kinetic energy
//   |L|^2 / (2 I1) + (1 / I3 - 1 / I1) Lb_z^2 / 2     (Lb = R^T L, the body-frame momentum)
// is the sum of two parts that commute (|L|^2 is unchanged by any rotation), so the exact flow is
// the product of theirs: a turn about the space-fixed L by |L| dt / I1 (multiplying q on the left)
// and a turn about the body z axis by (1 / I3 - 1 / I1) Lb_z dt (on the right); Lb_z is constant
// under both. Exact where free_rotation's splitting has an O(dt^3) error per step, and about a
// fifth of its cost (two rotations instead of five in sequence). Takes the inverse inertia
// (1 / I1, 1 / I2, 1 / I3), so the step has no division.
inline Quat free_rotation_axisymmetric(const Quat& q0, V3 L, const double* inv_inertia, double dt) {
  const double lbz = dot(body_z_axis(q0), L);  // (R^T L)_z
  const Quat space = rotation_quat((dt * inv_inertia[0]) * L);
  const Quat body = rotation_quat_z(dt * (inv_inertia[2] - inv_inertia[0]) * lbz);
  const Quat q = qmul(space, q0);
  // q * body with body = (c, 0, 0, s): qmul's products with the zero parts left out
  return qrenormalised({q.w * body.w - q.z * body.z, q.x * body.w + q.y * body.z, q.y * body.w - q.x * body.z,
                        q.w * body.z + q.z * body.w});
}

}  // namespace floejam::dem
