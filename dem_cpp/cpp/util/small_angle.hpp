// Cosine and sine of an angle that is usually small (a Newton step along a rim, a contact frame's
// turn in one time step): below 1e-2 rad from their Taylor series to x^8 and x^9, whose first
// omitted terms (x^10 / 10! and x^11 / 11!) are below 1e-26, so the result is the correctly
// rounded value to within an ulp or two; above, std::cos and std::sin.
#pragma once
#include <cmath>

namespace floejam::dem {

inline void cos_sin(double x, double* c, double* s) {
  if (!(std::fabs(x) <= 1e-2)) {
    *c = std::cos(x);
    *s = std::sin(x);
    return;
  }
  const double x2 = x * x;
  *s = x * (1.0 - x2 * (1.0 / 6.0) * (1.0 - x2 * (1.0 / 20.0) * (1.0 - x2 * (1.0 / 42.0) * (1.0 - x2 * (1.0 / 72.0)))));
  *c = 1.0 - x2 * 0.5 * (1.0 - x2 * (1.0 / 12.0) * (1.0 - x2 * (1.0 / 30.0) * (1.0 - x2 * (1.0 / 56.0))));
}

}  // namespace floejam::dem
