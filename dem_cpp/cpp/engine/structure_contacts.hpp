// State of the floe-structure contacts of the seed law (plane walls, piers, bed/bank triangles)
// and of the pier loads. Owned by the Engine; the pass itself is in structure_contacts.cpp.
#pragma once
#include <cstdint>
#include <vector>

#include "engine/load_window.hpp"
#include "geometry/primitives.hpp"
#include "structures/pier.hpp"
#include "structures/triangle_mesh.hpp"

namespace floejam::dem {

enum StructureKind : std::int32_t { kPlaneWall = 0, kPierStructure = 1, kTriangleStructure = 2 };

// One contact point of a floe with a structure, kept from step to step (the tangential force
// history) and read by the pier loads and energies.
struct StructureContact {
  std::int32_t kind = 0;   // StructureKind
  std::int32_t index = 0;  // wall, pier or triangle index
  std::int32_t point = 0;  // manifold point on a plane wall, else 0
  std::int32_t points = 1; // number of points of this structure's contact with the floe
  double ft[3] = {0, 0, 0};       // stored tangential force (space frame)
  double n_prev[3] = {0, 0, 0};   // normal at the last evaluation
  double force[3] = {0, 0, 0};    // on the floe, last evaluation
  double at[3] = {0, 0, 0};       // contact point
  double overlap = 0.0;
  double energy_n = 0.0, energy_t = 0.0;
};
constexpr int kStructureContactDoubles = 19;  // serialised width
// Margin of the box whose structures a floe keeps (StructureState::QueryCache): a floe drifting
// at 1 m/s in steps of 0.7 ms queries the grid about once every 700 steps.
constexpr double kStructureCacheMarginM = 0.5;

// Loads on the plates (booms and gates, DESIGN section 2): per plate the force summed over the
// floe contacts with its triangles and the overturning moment about its base point; the last
// evaluation and the accumulation window, as for the piers, with the force vector at the step
// its magnitude peaked kept in the engine (plates have no per-step series).
struct PlateLoads {
  std::vector<double> base;           // Q x 3: the moment's reference point
  std::vector<double> force, moment;  // Q x 3, last evaluation
  LoadWindow window{true};
  std::size_t count() const { return base.size() / 3; }
  void resize() {
    const std::size_t Q = count();
    force.resize(3 * Q, 0.0);
    moment.resize(3 * Q, 0.0);
    window.resize(Q);
  }
};

struct StructureState {
  std::vector<Pier> piers;
  std::vector<geometry::Triangle> triangles;
  std::vector<std::int32_t> triangle_plate;  // per triangle: its plate, or -1 (bed and banks)
  PlateLoads plates;
  StructureGrid grid;  // scratch: rebuilt from piers and triangles
  // Per body (scratch, not saved): the grid's structures meeting a box [lo, hi] around the floe,
  // with a margin; while the floe's own box stays inside it, the floe's query is a selection from
  // this list (the seed law's structure_cache).
  struct QueryCache {
    V3 lo, hi;
    std::uint64_t generation = 0;  // the grid's build it was made from (0: none)
    std::vector<std::int32_t> items;
  };
  std::vector<QueryCache> query_cache;
  std::vector<std::vector<StructureContact>> per_body;
  std::vector<double> force, torque;  // N x 3: each body's sum over its structure contacts

  // pier loads: last evaluation, and the accumulation window
  std::vector<double> pier_force, pier_moment;  // P x 3
  LoadWindow pier_window{false};
  std::int64_t series_interval = 0;  // steps between series rows (0: no series)
  std::vector<double> series;        // rows of 1 + 6 P: time, then force and moment per pier

  void resize_piers() {
    const std::size_t P = piers.size();
    pier_force.resize(3 * P, 0.0);
    pier_moment.resize(3 * P, 0.0);
    pier_window.resize(P);
  }
};

}  // namespace floejam::dem
