#include "structures/triangle_mesh.hpp"

#include <algorithm>
#include <cmath>

namespace floejam::dem {

void StructureGrid::build(const std::vector<Pier>& piers, const std::vector<geometry::Triangle>& tris) {
  ++generation_;
  n_piers_ = static_cast<std::int64_t>(piers.size());
  n_tris_ = static_cast<std::int64_t>(tris.size());
  boxes_.clear();
  for (const Pier& p : piers)
    boxes_.push_back({{p.x - p.radius_m, p.y - p.radius_m, std::min(p.z_bed_m, p.z_top_m) - p.radius_m},
                      {p.x + p.radius_m, p.y + p.radius_m, std::max(p.z_bed_m, p.z_top_m) + p.radius_m}});
  for (const auto& t : tris) {
    Box b;
    for (int d = 0; d < 3; ++d) {
      b.lo[d] = std::min({(&t.v[0].x)[d], (&t.v[1].x)[d], (&t.v[2].x)[d]});
      b.hi[d] = std::max({(&t.v[0].x)[d], (&t.v[1].x)[d], (&t.v[2].x)[d]});
    }
    boxes_.push_back(b);
  }
  start_.clear();
  items_.clear();
  nx_ = ny_ = 0;
  if (boxes_.empty()) return;
  double lo[2] = {boxes_[0].lo[0], boxes_[0].lo[1]}, hi[2] = {boxes_[0].hi[0], boxes_[0].hi[1]};
  std::vector<double> sizes;
  for (const Box& b : boxes_) {
    for (int d = 0; d < 2; ++d) {
      lo[d] = std::min(lo[d], b.lo[d]);
      hi[d] = std::max(hi[d], b.hi[d]);
    }
    sizes.push_back(std::max(b.hi[0] - b.lo[0], b.hi[1] - b.lo[1]));
  }
  // cells of about the median footprint, at most 2^22 of them
  std::nth_element(sizes.begin(), sizes.begin() + sizes.size() / 2, sizes.end());
  cell_ = std::max(sizes[sizes.size() / 2], 1e-3);
  const double span = std::max(hi[0] - lo[0], hi[1] - lo[1]);
  cell_ = std::max(cell_, span / 2048.0);
  x0_ = lo[0];
  y0_ = lo[1];
  nx_ = static_cast<std::int64_t>((hi[0] - lo[0]) / cell_) + 1;
  ny_ = static_cast<std::int64_t>((hi[1] - lo[1]) / cell_) + 1;
  std::vector<std::int64_t> count(nx_ * ny_ + 1, 0);
  for (std::size_t s = 0; s < boxes_.size(); ++s) {
    std::int64_t i0, i1, j0, j1;
    cell_range(boxes_[s].lo, boxes_[s].hi, &i0, &i1, &j0, &j1);
    for (std::int64_t j = j0; j <= j1; ++j)
      for (std::int64_t i = i0; i <= i1; ++i) ++count[j * nx_ + i + 1];
  }
  for (std::size_t c = 1; c < count.size(); ++c) count[c] += count[c - 1];
  start_ = count;
  items_.resize(count.back());
  std::vector<std::int64_t> fill(count.begin(), count.end() - 1);
  for (std::size_t s = 0; s < boxes_.size(); ++s) {
    std::int64_t i0, i1, j0, j1;
    cell_range(boxes_[s].lo, boxes_[s].hi, &i0, &i1, &j0, &j1);
    for (std::int64_t j = j0; j <= j1; ++j)
      for (std::int64_t i = i0; i <= i1; ++i) items_[fill[j * nx_ + i]++] = static_cast<std::int32_t>(s);
  }
}

void StructureGrid::cell_range(const double lo[3], const double hi[3], std::int64_t* i0, std::int64_t* i1,
                               std::int64_t* j0, std::int64_t* j1) const {
  auto clampi = [](double v, std::int64_t n) {
    return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(v)), 0, n - 1);
  };
  *i0 = clampi((lo[0] - x0_) / cell_, nx_);
  *i1 = clampi((hi[0] - x0_) / cell_, nx_);
  *j0 = clampi((lo[1] - y0_) / cell_, ny_);
  *j1 = clampi((hi[1] - y0_) / cell_, ny_);
}

void StructureGrid::items(V3 lo, V3 hi, std::vector<std::int32_t>* out) const {
  out->clear();
  if (boxes_.empty()) return;
  const double l[3] = {lo.x, lo.y, lo.z}, h[3] = {hi.x, hi.y, hi.z};
  std::int64_t i0, i1, j0, j1;
  cell_range(l, h, &i0, &i1, &j0, &j1);
  for (std::int64_t j = j0; j <= j1; ++j)
    for (std::int64_t i = i0; i <= i1; ++i)
      for (std::int64_t q = start_[j * nx_ + i]; q < start_[j * nx_ + i + 1]; ++q) {
        const Box& b = boxes_[items_[q]];
        bool meets = true;
        for (int d = 0; d < 3; ++d) meets = meets && b.lo[d] <= h[d] && b.hi[d] >= l[d];
        if (meets) out->push_back(items_[q]);
      }
  std::sort(out->begin(), out->end());
  out->erase(std::unique(out->begin(), out->end()), out->end());
}

void StructureGrid::select(const std::vector<std::int32_t>& items, V3 lo, V3 hi, std::vector<std::int32_t>* piers,
                           std::vector<std::int32_t>* tris) const {
  piers->clear();
  tris->clear();
  const double l[3] = {lo.x, lo.y, lo.z}, h[3] = {hi.x, hi.y, hi.z};
  for (std::int32_t s : items) {
    const Box& b = boxes_[s];
    bool meets = true;
    for (int d = 0; d < 3; ++d) meets = meets && b.lo[d] <= h[d] && b.hi[d] >= l[d];
    if (!meets) continue;
    if (s < n_piers_) piers->push_back(s);
    else tris->push_back(static_cast<std::int32_t>(s - n_piers_));
  }
}

void StructureGrid::query(V3 lo, V3 hi, std::vector<std::int32_t>* piers, std::vector<std::int32_t>* tris) const {
  thread_local std::vector<std::int32_t> hits;  // scratch: no allocation per query once grown
  items(lo, hi, &hits);
  select(hits, lo, hi, piers, tris);
}

}  // namespace floejam::dem
