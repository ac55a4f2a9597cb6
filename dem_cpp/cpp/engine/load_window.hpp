// The accumulation window of the loads on a set of structures, the same for the piers and the
// plates (DESIGN section 3, "Loads on structures"); the methods are in pier_loads.cpp.
#pragma once
#include <cstddef>
#include <vector>

namespace floejam::dem {

// What a window reports (Engine::pier_load_window, Engine::plate_load_window), n structures.
struct LoadWindowReport {
  bool keeps_peak = false;                   // whether the two peak fields below are filled
  std::vector<double> mean_force_N;          // n x 3 (impulse / duration; zero for an empty window)
  std::vector<double> max_force_N;           // n: largest |force| at a step
  std::vector<double> peak_force_N;          // n x 3 with keeps_peak: the force at that step
  std::vector<double> impulse_Ns;            // n x 3 (trapezoidal, as the kicks)
  std::vector<double> magnitude_impulse_Ns;  // n with keeps_peak: time integral of |force| (trapezoidal)
  std::vector<double> max_moment_Nm;         // n: largest overturning moment |(M_x, M_y)| at a step
  double duration_s = 0.0;
};

// Per structure: the impulse of the per-step force (the trapezoidal integral, which is exactly
// the momentum the kick-drift-kick integrator gives the floes: half kicks at both ends of every
// step), the largest |force| and overturning moment |(M_x, M_y)| at a step, and the window's
// duration. With keeps_peak (the plates) also the force vector at the step |force| peaked and the
// integral of |force|; without (the piers) those two stay empty, and the snapshot has no
// sections for them.
struct LoadWindow {
  bool keeps_peak = false;
  std::vector<double> impulse;                // n x 3
  std::vector<double> max_force, max_moment;  // n
  std::vector<double> peak_force;             // n x 3 with keeps_peak
  std::vector<double> magnitude_impulse;      // n with keeps_peak
  double duration_s = 0.0;

  explicit LoadWindow(bool keeps_peak_vector) : keeps_peak(keeps_peak_vector) {}
  std::size_t count() const { return max_force.size(); }
  void resize(std::size_t n);          // to n structures, new ones at zero
  bool sized_for(std::size_t n) const;  // every array the right length for n structures
  // One step of dt_s: the n x 3 forces at its start and at its end, the n x 3 moments at its end.
  void add_step(double dt_s, const std::vector<double>& start, const std::vector<double>& end,
                const std::vector<double>& moment);
  // The window so far, and with `reset` a new window begun.
  LoadWindowReport report(bool reset);
};

}  // namespace floejam::dem
