// Neighbour search fit for a 20:1 size ratio: one cell grid per size class (in the spirit of
// LAMMPS `neighbor multi`, Shire, Hanley & Stratford 2021), each sized for its own largest
// body, with a Verlet skin. A pair within one class is found from its lower-index body in that
// class's grid; a pair across classes is found from the smaller body in the larger class's
// grid, where a 3x3x3 stencil suffices. Pair orientation (owner, partner) is therefore fixed
// for the life of a pair, so contact history carries over rebuilds without sign flips.
#pragma once
#include <cstdint>
#include <vector>

#include "contact/law.hpp"
#include "neighbour/pair_list.hpp"

namespace floejam::dem {

struct SizeClasses {
  std::vector<double> upper_radius;   // largest bounding radius in each class
  std::vector<std::int32_t> of_body;  // class of each body
};

// Groups bodies so that within a class the largest radius is at most `ratio` times the smallest.
SizeClasses make_size_classes(const std::vector<double>& radius, double ratio = 2.0);

class SizeClassGrid {
 public:
  // Rebuilds `out` (pairs, empty history and slots) from positions. Positions must already be
  // wrapped into the periodic box. Throws std::invalid_argument if a periodic box is too short.
  // With zero_state false the history, touching flags and slots are only sized, not zeroed (for
  // a caller that writes all of them).
  void build(const double* pos, const double* radius, std::int64_t n, const SizeClasses& classes,
             const PeriodicBox& box, double skin, PairList* out, bool zero_state = true);
  std::int64_t cells_total() const { return cells_total_; }
  // Passing over cells none of whose bodies can be within reach (on by default); the pairs found
  // are the same either way (dem_cpp/tests/test_lean_pass.py), off checks every body of the stencil.
  void set_cell_pruning(bool on) { prune_ = on; }
  bool cell_pruning() const { return prune_; }
  // Finding the pairs between size classes from the larger body's side (on by default): each
  // body of a larger class scans the cells of a smaller class's grid within its reach, instead
  // of every smaller body scanning the 27 large cells around it. The pairs, their orientation
  // and their order are the same either way (dem_cpp/tests/test_lean_pass.py).
  void set_cross_from_large(bool on) { cross_from_large_ = on; }
  bool cross_from_large() const { return cross_from_large_; }

 private:
  struct Grid {
    double lo[3], cell[3];
    int n[3];
    std::vector<std::int64_t> start;   // cell -> first index into `bodies`
    std::vector<std::int32_t> bodies;  // bodies of this class sorted by cell, then index
    // per cell: centre and half extent of the box around its bodies' centres (6 values), and
    // the largest radius in it, to pass over a cell none of whose bodies can be within reach
    std::vector<double> reach_box, reach_r;
  };
  std::vector<Grid> grids_;
  std::vector<std::int64_t> counts_;
  std::int64_t cells_total_ = 0;
  bool prune_ = true;
  bool cross_from_large_ = true;
};

}  // namespace floejam::dem
