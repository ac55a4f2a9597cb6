// The static structures of a scene (piers and bed/bank triangles) in a fixed 2D cell grid over
// the plan: built once when structures are added, queried per floe with its bounding box. Piers
// are vertical and the bed is a height field seen from above, so the plan grid suits both;
// a steep bank triangle simply covers the cells of its plan footprint.
#pragma once
#include <cstdint>
#include <vector>

#include "geometry/primitives.hpp"
#include "structures/pier.hpp"

namespace floejam::dem {

class StructureGrid {
 public:
  // Rebuilds the grid over every pier and triangle.
  void build(const std::vector<Pier>& piers, const std::vector<geometry::Triangle>& tris);
  // Indices of the piers and triangles whose plan footprint (and height range) meets the box
  // [lo, hi], each once, in increasing order.
  void query(V3 lo, V3 hi, std::vector<std::int32_t>* piers, std::vector<std::int32_t>* tris) const;
  // The same in two parts: the structures (piers 0 .. P-1, then triangles P + t) whose boxes
  // meet [lo, hi], in increasing order; then, from such a list made for a box that contains
  // [lo, hi], those that meet [lo, hi], split into piers and triangles. select(items(B), b) for
  // b inside B gives exactly query(b): every structure meeting b meets B.
  void items(V3 lo, V3 hi, std::vector<std::int32_t>* out) const;
  void select(const std::vector<std::int32_t>& items, V3 lo, V3 hi, std::vector<std::int32_t>* piers,
              std::vector<std::int32_t>* tris) const;
  bool empty() const { return n_piers_ == 0 && n_tris_ == 0; }
  // Counts the builds: a list made from an earlier build is stale.
  std::uint64_t generation() const { return generation_; }

 private:
  struct Box { double lo[3], hi[3]; };
  void cell_range(const double lo[3], const double hi[3], std::int64_t* i0, std::int64_t* i1, std::int64_t* j0,
                  std::int64_t* j1) const;
  double x0_ = 0.0, y0_ = 0.0, cell_ = 1.0;
  std::int64_t nx_ = 0, ny_ = 0;
  std::int64_t n_piers_ = 0, n_tris_ = 0;
  std::vector<Box> boxes_;              // piers first, then triangles
  std::vector<std::int64_t> start_;     // CSR over cells
  std::vector<std::int32_t> items_;     // structure index (piers: k, triangles: n_piers + t)
  std::uint64_t generation_ = 0;
};

}  // namespace floejam::dem
