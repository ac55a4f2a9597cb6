// The contact-law interface. A law turns contact geometry and relative motion into forces and
// torques and owns the per-contact history it needs (e.g. the stored shear displacement).
// The pair loop runs inside the law (one virtual call per step, not per pair), over the
// engine's per-pair force slots, so every pair is computed independently of the thread count.
#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "util/vec3.hpp"

namespace floejam::dem {

// Periodic box: a displacement d is wrapped to the minimum image in each periodic direction.
// Positions are wrapped into the box at every neighbour rebuild and move less than half the
// skin between rebuilds, so |d| < L + skin and one correction by L suffices.
struct PeriodicBox {
  bool periodic[3] = {false, false, false};
  double lo[3] = {0.0, 0.0, 0.0};
  double length[3] = {0.0, 0.0, 0.0};
  static double wrap(double d, double L) {
    const double h = 0.5 * L;
    return d > h ? d - L : (d < -h ? d + L : d);
  }
  V3 minimum_image(V3 d) const {
    if (periodic[0]) d.x = wrap(d.x, length[0]);
    if (periodic[1]) d.y = wrap(d.y, length[1]);
    if (periodic[2]) d.z = wrap(d.z, length[2]);
    return d;
  }
  bool any() const { return periodic[0] || periodic[1] || periodic[2]; }
};

// Width of one per-pair force slot: force on a (3), torque on a (3), torque on b (3).
constexpr int kSlotWidth = 9;
// Width of the per-contact history a law may keep.
constexpr int kHistoryWidth = 3;

// Everything the pair loop reads and writes, as raw arrays (bodies in id order, pairs in list order).
struct PairBatch {
  std::int64_t n_pairs = 0;
  const std::int32_t* a = nullptr;  // pair owner (body index)
  const std::int32_t* b = nullptr;  // pair partner
  const double* pos = nullptr;      // N x 3
  const double* vel = nullptr;      // N x 3, the velocities the forces are evaluated with
  const double* omega = nullptr;    // N x 3, space-frame angular velocity
  const double* radius = nullptr;   // N, sphere radius (bounding radius)
  const double* inv_mass = nullptr; // N, 0 for a fixed body
  PeriodicBox box;
  double dt = 0.0;
  bool update_history = true;       // false on a set-up evaluation (LAMMPS "setupflag")
  double* history = nullptr;        // n_pairs x kHistoryWidth
  std::uint8_t* touching = nullptr; // n_pairs
  double* slot = nullptr;           // n_pairs x kSlotWidth
  // For laws that see the floe shapes (pair_state_width() > 0): orientation (N x 4, body to
  // space), core radius R1 and dilation R2 of every body, and the law's wider per-pair state.
  const double* quat = nullptr;
  const double* core_radius = nullptr;
  const double* dilation = nullptr;
  double* pair_state = nullptr;     // n_pairs x pair_state_width()
  // Phase timers (engine/phase_times.hpp): when not null, a shape-aware law adds the wall time
  // of its contact-geometry kernels to geometry_time[kPhaseLine * thread + 1].
  double* geometry_time = nullptr;
  // When not null (the seed law's pair loop, feeding the floe pass): set to 1 for both bodies of
  // every pair touching after this loop (relaxed atomic stores; the floe pass clears a body's
  // flag when it sums its pairs, so a body in no contact is skipped).
  std::uint8_t* in_contact = nullptr;
};

// One body against a fixed plane (a partner of infinite mass, zero radius, at rest).
struct WallContactInput {
  V3 del;            // body centre minus its closest point on the wall
  double radius = 0;
  V3 vel, omega;
  double inv_mass = 0;
  double dt = 0;
  bool update_history = true;
};

struct ContactEnergy {
  double normal_J = 0.0;
  double tangential_J = 0.0;
};

class ContactLaw {
 public:
  virtual ~ContactLaw() = default;
  virtual std::string name() const = 0;
  virtual std::map<std::string, double> parameters() const = 0;
  // Fill the slot of every pair; pairs not touching get touching = 0 and their history cleared.
  virtual void compute_pairs(const PairBatch& batch) const = 0;
  // One wall contact: returns true when touching and writes force/torque on the body.
  virtual bool compute_wall(const WallContactInput& in, double* history, V3* force, V3* torque) const = 0;
  // Elastic energy stored in one contact (for energy checks), given overlap and history.
  virtual ContactEnergy stored_energy(double overlap_m, const double* history) const = 0;
  // Stiffest spring and the damping it comes with, for the stable time step:
  // largest stiffness (N/m) and damping coefficient for a pair of effective mass meff (kg/s).
  virtual double max_stiffness() const = 0;
  virtual double damping_coefficient(double meff) const = 0;
  // Laws that see the floe shapes keep a per-pair state of this width (0: the sphere laws,
  // which use the history above); the engine carries it over neighbour rebuilds and snapshots.
  virtual int pair_state_width() const { return 0; }
  virtual ContactEnergy pair_state_energy(const double*) const { return {}; }
  virtual double pair_state_overlap(const double*) const { return 0.0; }
};

}  // namespace floejam::dem
