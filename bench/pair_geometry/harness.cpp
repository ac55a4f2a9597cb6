// Times the floe-floe contact geometry (geometry/floe_floe.hpp) on a file of pairs written by
// bench/pair_geometry.py: two consecutive states of each pair, 18 float64 per pair and state
// (centre, quaternion w x y z, R1, R2 of floe a, then of floe b). The first state gives each
// touching pair its rim angles, which seed the second state's search as in the engine (the law's
// warm_rims); the second state is then timed over --reps passes.
//
//   harness PAIRS_FILE REPS [OUT_FILE]
//
// Prints one JSON object; OUT_FILE (optional) receives per pair the distance, the normal, the
// contact point, the certificate and the method (9 float64).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "geometry/floe_floe.hpp"
#include "integrators/rotation.hpp"

using namespace floejam::dem;
using namespace floejam::dem::geometry;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: harness PAIRS_FILE REPS [OUT_FILE]\n");
    return 2;
  }
  FILE* f = std::fopen(argv[1], "rb");
  if (!f) {
    std::fprintf(stderr, "cannot open %s\n", argv[1]);
    return 2;
  }
  std::vector<double> d;
  double buf[18];
  while (std::fread(buf, 8, 18, f) == 18) d.insert(d.end(), buf, buf + 18);
  std::fclose(f);
  const size_t n = d.size() / 36;
  const int reps = std::atoi(argv[2]);
  const V3 ez{0.0, 0.0, 1.0};
  auto disk = [&](int state, size_t k, int which, double* R2) {
    const double* r = d.data() + (state * n + k) * 18 + which * 9;
    *R2 = r[8];
    return CoreDisk(V3{r[0], r[1], r[2]}, rotate(load4(r + 3), ez), r[7]);
  };
  FloeFloeOptions opt;
  opt.fast_path = true;  // as the scenarios and bench/dem_throughput.py set the law
  std::vector<double> ang(2 * n, NAN);
  std::vector<char> touch(n, 0);
  for (size_t k = 0; k < n; ++k) {
    double R2a, R2b;
    const CoreDisk A = disk(0, k, 0, &R2a), B = disk(0, k, 1, &R2b);
    double a[2] = {NAN, NAN};
    const ContactGeometry g = floe_floe_contact(A, B, R2a, R2b, opt, a);
    ang[2 * k] = a[0];
    ang[2 * k + 1] = a[1];
    touch[k] = g.distance_m < R2a + R2b;
  }
  auto pass = [&](size_t k, ContactGeometry* g) {
    double R2a, R2b;
    const CoreDisk A = disk(1, k, 0, &R2a), B = disk(1, k, 1, &R2b);
    double a[2] = {touch[k] ? ang[2 * k] : NAN, touch[k] ? ang[2 * k + 1] : NAN};
    *g = floe_floe_contact(A, B, R2a, R2b, opt, a);
    return R2a + R2b;
  };
  long n_touch = 0, n_fast = 0, n_gjk = 0;
  double sum = 0.0;
  for (size_t k = 0; k < n; ++k) {
    ContactGeometry g;
    const double r2 = pass(k, &g);
    n_touch += g.distance_m < r2;
    n_fast += g.method == kFastPath;
    n_gjk += g.method == kGeneral && g.iterations > 0;
  }
  const auto t0 = std::chrono::steady_clock::now();
  for (int rep = 0; rep < reps; ++rep)
    for (size_t k = 0; k < n; ++k) {
      ContactGeometry g;
      pass(k, &g);
      sum += g.distance_m;
    }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (argc > 3) {
    FILE* o = std::fopen(argv[3], "wb");
    for (size_t k = 0; k < n; ++k) {
      ContactGeometry g;
      pass(k, &g);
      const double row[9] = {g.distance_m, g.normal.x, g.normal.y, g.normal.z, g.point.x, g.point.y, g.point.z,
                             g.certificate_m, double(g.method)};
      std::fwrite(row, 8, 9, o);
    }
    std::fclose(o);
  }
  std::printf("{\"pairs\": %zu, \"touching\": %ld, \"reps\": %d, \"ns_per_pair\": %.2f, \"fast_path_share\": %.4f, "
              "\"gjk_share\": %.4f, \"distance_sum_m\": %.12g}\n",
              n, n_touch, reps, 1e9 * wall / (double(reps) * n), double(n_fast) / n, double(n_gjk) / n, sum / reps);
  return 0;
}
