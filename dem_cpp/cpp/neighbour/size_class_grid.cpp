#include "neighbour/size_class_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "util/team.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace floejam::dem {

void PairList::build_partner_index(std::int64_t n) {
  partner_start.assign(n + 1, 0);
  for (std::int64_t k = 0; k < size(); ++k) ++partner_start[b[k] + 1];
  for (std::int64_t i = 0; i < n; ++i) partner_start[i + 1] += partner_start[i];
  partner_pair.resize(size());
  std::vector<std::int64_t> fill(partner_start.begin(), partner_start.end() - 1);
  for (std::int64_t k = 0; k < size(); ++k) partner_pair[fill[b[k]]++] = k;
}

SizeClasses make_size_classes(const std::vector<double>& radius, double ratio) {
  SizeClasses sc;
  std::vector<double> r(radius);
  std::sort(r.begin(), r.end());
  r.erase(std::unique(r.begin(), r.end()), r.end());
  std::vector<double> lower;  // smallest radius of each class
  for (double x : r) {
    if (lower.empty() || x > ratio * lower.back()) {
      lower.push_back(x);
      sc.upper_radius.push_back(x);
    } else {
      sc.upper_radius.back() = x;
    }
  }
  sc.of_body.resize(radius.size());
  for (std::size_t i = 0; i < radius.size(); ++i) {
    auto it = std::upper_bound(lower.begin(), lower.end(), radius[i]);
    sc.of_body[i] = static_cast<std::int32_t>(it - lower.begin()) - 1;
  }
  return sc;
}

namespace {

inline int cell_coord(double x, double lo, double h, int n) {
  int c = static_cast<int>(std::floor((x - lo) / h));
  return c < 0 ? 0 : (c >= n ? n - 1 : c);
}

}  // namespace

void SizeClassGrid::build(const double* pos, const double* radius, std::int64_t n,
                          const SizeClasses& classes, const PeriodicBox& box, double skin,
                          PairList* out, bool zero_state) {
  const int nclass = static_cast<int>(classes.upper_radius.size());
  // Extent of the bodies in the open directions.
  double bmin[3], bmax[3];
  for (int d = 0; d < 3; ++d) {
    bmin[d] = std::numeric_limits<double>::infinity();
    bmax[d] = -std::numeric_limits<double>::infinity();
  }
  for (std::int64_t i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) {
      bmin[d] = std::min(bmin[d], pos[3 * i + d]);
      bmax[d] = std::max(bmax[d], pos[3 * i + d]);
    }

  grids_.resize(nclass);
  cells_total_ = 0;
  for (int c = 0; c < nclass; ++c) {
    Grid& g = grids_[c];
    const double want = 2.0 * classes.upper_radius[c] + skin;
    for (int d = 0; d < 3; ++d) {
      if (box.periodic[d]) {
        // The stencil visits each neighbouring cell once only if there are at least 3 cells.
        const int nc = static_cast<int>(std::floor(box.length[d] / want));
        if (nc < 3) {
          std::ostringstream os;
          os << "periodic box length " << box.length[d] << " m along axis " << "xyz"[d]
             << " is too short for bodies of radius " << classes.upper_radius[c]
             << " m: it must be at least 3 x (2 r + skin) = " << 3.0 * want << " m";
          throw std::invalid_argument(os.str());
        }
        g.lo[d] = box.lo[d];
        g.n[d] = nc;
        g.cell[d] = box.length[d] / nc;
      } else {
        const double span = n > 0 ? bmax[d] - bmin[d] : 0.0;
        const int nc = std::max(1, std::min(1 << 20, static_cast<int>(std::floor(span / want)) + 1));
        g.lo[d] = n > 0 ? bmin[d] : 0.0;
        g.n[d] = nc;
        g.cell[d] = std::max(want, span / nc + 1e-12 * (1.0 + std::fabs(span)));
      }
    }
    const std::int64_t ncell = static_cast<std::int64_t>(g.n[0]) * g.n[1] * g.n[2];
    if (ncell > (std::int64_t(1) << 31))
      throw std::invalid_argument("neighbour grid would need more than 2^31 cells: the bodies are spread "
                                  "too far apart for the smallest size class");
    cells_total_ += ncell;
    g.start.assign(ncell + 1, 0);
  }
  // Counting sort of each class's bodies by cell (stable in body index).
  std::vector<std::int64_t> cell_of(n);
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    const Grid& g = grids_[classes.of_body[i]];
    const double* x = pos + 3 * i;
    const std::int64_t cx = cell_coord(x[0], g.lo[0], g.cell[0], g.n[0]);
    const std::int64_t cy = cell_coord(x[1], g.lo[1], g.cell[1], g.n[1]);
    const std::int64_t cz = cell_coord(x[2], g.lo[2], g.cell[2], g.n[2]);
    cell_of[i] = (cz * g.n[1] + cy) * g.n[0] + cx;
  }
  for (std::int64_t i = 0; i < n; ++i) ++grids_[classes.of_body[i]].start[cell_of[i] + 1];
  for (auto& g : grids_) {
    std::partial_sum(g.start.begin(), g.start.end(), g.start.begin());
    g.bodies.resize(g.start.back());
  }
  {
    std::vector<std::vector<std::int64_t>> fill(nclass);
    for (int c = 0; c < nclass; ++c) fill[c].assign(grids_[c].start.begin(), grids_[c].start.end() - 1);
    for (std::int64_t i = 0; i < n; ++i) {
      const int c = classes.of_body[i];
      grids_[c].bodies[fill[c][cell_of[i]]++] = static_cast<std::int32_t>(i);
    }
  }

  // The box around each cell's body centres and its largest radius.
  for (auto& g : grids_) {
    const std::int64_t ncell = static_cast<std::int64_t>(g.start.size()) - 1;
    g.reach_box.assign(6 * ncell, 0.0);
    g.reach_r.assign(ncell, 0.0);
#pragma omp parallel for schedule(static, 1024)
    for (std::int64_t c = 0; c < ncell; ++c) {
      if (!prune_ || g.start[c + 1] - g.start[c] < 2) continue;  // such cells are checked body by body
      double lo[3], hi[3], rm = 0.0;
      for (int d = 0; d < 3; ++d) {
        lo[d] = std::numeric_limits<double>::infinity();
        hi[d] = -std::numeric_limits<double>::infinity();
      }
      for (std::int64_t k = g.start[c]; k < g.start[c + 1]; ++k) {
        const std::int32_t j = g.bodies[k];
        for (int d = 0; d < 3; ++d) {
          lo[d] = std::min(lo[d], pos[3 * j + d]);
          hi[d] = std::max(hi[d], pos[3 * j + d]);
        }
        rm = std::max(rm, radius[j]);
      }
      for (int d = 0; d < 3; ++d) {
        g.reach_box[6 * c + d] = 0.5 * (lo[d] + hi[d]);
        g.reach_box[6 * c + 3 + d] = 0.5 * (hi[d] - lo[d]);
      }
      g.reach_r[c] = rm;
    }
  }
  // Whether body i (centre xi, radius ri) may be within reach of a body of cell `cell`: the
  // distance to the box around the cell's centres (minimum image, which one correction gives
  // here: every centre is inside the box) is at most that of any centre in it, so a cell farther
  // than ri + (its largest radius) + skin holds no pair. The margin keeps the test on the safe
  // side of rounding, so the pairs found are exactly those of checking every body.
  auto may_reach = [&](const Grid& g, std::int64_t cell, const V3& xi, double ri) {
    if (!prune_ || g.start[cell + 1] - g.start[cell] < 2) return true;
    const double* bx = g.reach_box.data() + 6 * cell;
    V3 u = xi - V3{bx[0], bx[1], bx[2]};
    if (box.any()) u = box.minimum_image(u);
    const double gx = std::max(0.0, std::fabs(u.x) - bx[3]);
    const double gy = std::max(0.0, std::fabs(u.y) - bx[4]);
    const double gz = std::max(0.0, std::fabs(u.z) - bx[5]);
    const double cut = ri + g.reach_r[cell] + skin;
    const double margin = 1e-9 * (1.0 + cut + std::fabs(xi.x) + std::fabs(xi.y) + std::fabs(xi.z) + bx[3] + bx[4] + bx[5]);
    const double lim = cut + margin;
    return gx * gx + gy * gy + gz * gz <= lim * lim;
  };

  // Visit the candidates of owner i in a fixed order: classes ascending, stencil cells in
  // z, y, x order, bodies in a cell by index. `emit(j)` is called for each pair within reach.
  auto visit = [&](std::int64_t i, auto&& emit) {
    const int ci = classes.of_body[i];
    const V3 xi = load3(pos + 3 * i);
    const double ri = radius[i];
    const int cj_end = cross_from_large_ ? ci + 1 : nclass;
    for (int cj = ci; cj < cj_end; ++cj) {
      const Grid& g = grids_[cj];
      int c0[3];
      for (int d = 0; d < 3; ++d) c0[d] = cell_coord((&xi.x)[d], g.lo[d], g.cell[d], g.n[d]);
      for (int dz = -1; dz <= 1; ++dz) {
        int cz = c0[2] + dz;
        if (box.periodic[2]) cz = (cz + g.n[2]) % g.n[2];
        else if (cz < 0 || cz >= g.n[2]) continue;
        for (int dy = -1; dy <= 1; ++dy) {
          int cy = c0[1] + dy;
          if (box.periodic[1]) cy = (cy + g.n[1]) % g.n[1];
          else if (cy < 0 || cy >= g.n[1]) continue;
          for (int dx = -1; dx <= 1; ++dx) {
            int cx = c0[0] + dx;
            if (box.periodic[0]) cx = (cx + g.n[0]) % g.n[0];
            else if (cx < 0 || cx >= g.n[0]) continue;
            const std::int64_t cell = (static_cast<std::int64_t>(cz) * g.n[1] + cy) * g.n[0] + cx;
            if (!may_reach(g, cell, xi, ri)) continue;
            for (std::int64_t k = g.start[cell]; k < g.start[cell + 1]; ++k) {
              const std::int32_t j = g.bodies[k];
              if (cj == ci && j <= i) continue;
              V3 d = xi - load3(pos + 3 * j);
              if (box.any()) d = box.minimum_image(d);
              const double cut = ri + radius[j] + skin;
              if (dot(d, d) < cut * cut) emit(j);
            }
          }
        }
      }
    }
  };

  // Pairs between classes from the larger body's side (cross_from_large_): body J of class cj
  // scans the cells of each smaller class ci's grid within ri_max + rJ + skin of it (every body
  // i of ci within reach of J is in them), tests each body of those cells as visit() would test
  // J from i (d = x_i - x_J, the same cut), and records (i, J) with the place visit() would give
  // J among i's partners: class cj, then the stencil cell of J around i's cell in grid cj (z, y,
  // x order), then J's index. Sorting each owner's records by that key gives the same list as
  // visit() over classes cj > ci.
  struct Cross {
    std::int32_t owner, partner;
    std::int64_t key;
  };
  std::vector<std::int64_t> cross_start;  // CSR over owners, records sorted by key
  std::vector<Cross> cross;
  if (cross_from_large_ && nclass > 1) {
    std::vector<std::int32_t> large;
    for (int cj = 1; cj < nclass; ++cj) large.insert(large.end(), grids_[cj].bodies.begin(), grids_[cj].bodies.end());
    // grids_[cj].bodies is in cell order; the records of each J are sorted below, so any order of J works
    std::vector<std::vector<Cross>> part;
#pragma omp parallel
    {
      const TeamPlace place = team_place();
      const int tid = place.tid, nth = place.nth;
#pragma omp single
      part.resize(nth);
      std::vector<Cross>& mine = part[tid];
      const std::int64_t nl = static_cast<std::int64_t>(large.size());
      for (std::int64_t q = nl * tid / nth; q < nl * (tid + 1) / nth; ++q) {
        const std::int32_t J = large[q];
        const int cj = classes.of_body[J];
        const V3 xJ = load3(pos + 3 * J);
        const double rJ = radius[J];
        const Grid& gj = grids_[cj];
        int cJ[3];
        for (int d = 0; d < 3; ++d) cJ[d] = cell_coord((&xJ.x)[d], gj.lo[d], gj.cell[d], gj.n[d]);
        for (int ci = 0; ci < cj; ++ci) {
          const Grid& g = grids_[ci];
          const double reach = classes.upper_radius[ci] + rJ + skin;
          int lo[3], cnt[3];
          for (int d = 0; d < 3; ++d) {
            const double x = (&xJ.x)[d];
            if (box.periodic[d]) {
              const int a = static_cast<int>(std::floor((x - reach - g.lo[d]) / g.cell[d]));
              const int b = static_cast<int>(std::floor((x + reach - g.lo[d]) / g.cell[d]));
              cnt[d] = std::min(b - a + 1, g.n[d]);
              lo[d] = ((a % g.n[d]) + g.n[d]) % g.n[d];
            } else {
              lo[d] = cell_coord(x - reach, g.lo[d], g.cell[d], g.n[d]);
              cnt[d] = cell_coord(x + reach, g.lo[d], g.cell[d], g.n[d]) - lo[d] + 1;
            }
          }
          for (int iz = 0; iz < cnt[2]; ++iz) {
            const int cz = (lo[2] + iz) % g.n[2];
            for (int iy = 0; iy < cnt[1]; ++iy) {
              const int cy = (lo[1] + iy) % g.n[1];
              for (int ix = 0; ix < cnt[0]; ++ix) {
                const int cx = (lo[0] + ix) % g.n[0];
                const std::int64_t cell = (static_cast<std::int64_t>(cz) * g.n[1] + cy) * g.n[0] + cx;
                for (std::int64_t k = g.start[cell]; k < g.start[cell + 1]; ++k) {
                  const std::int32_t i = g.bodies[k];
                  const V3 xi = load3(pos + 3 * i);
                  V3 dv = xi - xJ;
                  if (box.any()) dv = box.minimum_image(dv);
                  const double cut = radius[i] + rJ + skin;
                  if (!(dot(dv, dv) < cut * cut)) continue;
                  // J's stencil cell around i's cell in grid cj
                  int rank = 0;
                  for (int d = 2; d >= 0; --d) {
                    const int c0 = cell_coord((&xi.x)[d], gj.lo[d], gj.cell[d], gj.n[d]);
                    int o = cJ[d] - c0;
                    if (box.periodic[d]) o = ((o + gj.n[d] + 1) % gj.n[d]) - 1;
                    rank = 3 * rank + (o + 1);
                  }
                  mine.push_back({i, J, (static_cast<std::int64_t>(cj) * 27 + rank) * (std::int64_t(1) << 32) + J});
                }
              }
            }
          }
        }
      }
    }
    cross_start.assign(n + 1, 0);
    for (const auto& v : part)
      for (const Cross& c : v) ++cross_start[c.owner + 1];
    for (std::int64_t i = 0; i < n; ++i) cross_start[i + 1] += cross_start[i];
    cross.resize(cross_start[n]);
    std::vector<std::int64_t> fill(cross_start.begin(), cross_start.end() - 1);
    for (const auto& v : part)
      for (const Cross& c : v) cross[fill[c.owner]++] = c;
#pragma omp parallel for schedule(dynamic, 1024)
    for (std::int64_t i = 0; i < n; ++i)
      if (cross_start[i + 1] - cross_start[i] > 1)
        std::sort(cross.begin() + cross_start[i], cross.begin() + cross_start[i + 1],
                  [](const Cross& x, const Cross& y) { return x.key < y.key; });
  }
  const bool has_cross = !cross_start.empty();

  // One visit per owner: each thread takes a contiguous range of owners and keeps their
  // partners in its own buffer; the buffers are then laid end to end in owner order, so the
  // list is the same for any number of threads.
  counts_.assign(n + 1, 0);
  std::vector<std::vector<std::int32_t>> found;
  std::vector<std::int64_t> first_owner;
#pragma omp parallel
  {
    const TeamPlace place = team_place();
    const int tid = place.tid, nth = place.nth;
#pragma omp single
    {
      found.resize(nth);
      first_owner.resize(nth + 1);
      for (int t = 0; t <= nth; ++t) first_owner[t] = n * t / nth;
    }
    std::vector<std::int32_t>& mine = found[tid];
    for (std::int64_t i = first_owner[tid]; i < first_owner[tid + 1]; ++i) {
      const std::size_t before = mine.size();
      visit(i, [&](std::int32_t j) { mine.push_back(j); });
      if (has_cross)
        for (std::int64_t q = cross_start[i]; q < cross_start[i + 1]; ++q) mine.push_back(cross[q].partner);
      counts_[i + 1] = static_cast<std::int64_t>(mine.size() - before);
    }
  }
  out->owner_start.assign(n + 1, 0);
  for (std::int64_t i = 0; i < n; ++i) out->owner_start[i + 1] = out->owner_start[i] + counts_[i + 1];
  const std::int64_t np = out->owner_start[n];
  out->a.resize(np);
  out->b.resize(np);
  const int nparts = static_cast<int>(found.size());
#pragma omp parallel for schedule(static, 1)
  for (int t = 0; t < nparts; ++t) {
    std::int64_t k = out->owner_start[first_owner[t]];
    std::copy(found[t].begin(), found[t].end(), out->b.begin() + k);
    for (std::int64_t i = first_owner[t]; i < first_owner[t + 1]; ++i)
      for (std::int64_t q = out->owner_start[i]; q < out->owner_start[i + 1]; ++q) out->a[q] = static_cast<std::int32_t>(i);
  }
  if (zero_state) {
    out->history.assign(np * kHistoryWidth, 0.0);
    out->touching.assign(np, 0);
    out->slot.assign(np * kSlotWidth, 0.0);
  } else {
    out->history.resize(np * kHistoryWidth);
    out->touching.resize(np);
    out->slot.resize(np * kSlotWidth);
  }
  out->build_partner_index(n);
}

}  // namespace floejam::dem
