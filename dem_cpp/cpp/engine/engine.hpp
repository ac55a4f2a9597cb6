// The DEM engine: bodies, structures, neighbour search, contact law and integrator, stepped
// together. Knows nothing of files or the network. All state needed to continue a run
// bitwise identically is in snapshot().
#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bodies/body_store.hpp"
#include "contact/law.hpp"
#include "engine/fluid_step.hpp"
#include "engine/phase_times.hpp"
#include "engine/structure_contacts.hpp"
#include "integrators/integrator.hpp"
#include "neighbour/pair_list.hpp"
#include "neighbour/size_class_grid.hpp"
#include "structures/plane_wall.hpp"

namespace floejam::dem {

class SnapshotWriter;
class SnapshotReader;

struct EngineConfig {
  double dt_s = 0.0;
  std::string contact_law = "lammps/gran_hooke_history";
  std::map<std::string, double> law_params;
  std::string integrator = "splitting";
  bool planar = false;  // motion held in the x-y plane, rotation about z only
  bool periodic[3] = {false, false, false};
  double box_lo[3] = {0.0, 0.0, 0.0};
  double box_hi[3] = {0.0, 0.0, 0.0};
  double gravity[3] = {0.0, 0.0, 0.0};
  double skin_m = 0.3;
  double dt_safety_factor = 0.2;
  int threads = 0;  // 0: OpenMP's default
};

struct StableStep {
  double dt_critical_s = 0.0;  // stability limit of the stiffest single contact mode
  double safety_factor = 0.0;  // allowance for several contacts on one body
  double dt_max_s = 0.0;       // = safety_factor * dt_critical_s; larger steps are refused
  double omega_rad_s = 0.0;    // frequency of the limiting mode
  double damping_ratio = 0.0;  // damping ratio of the limiting mode
  std::string limiting_mode;   // e.g. "normal, bodies of radius 1.5 m and 1.5 m"
};

struct Energies {
  double translational_J = 0.0, rotational_J = 0.0;
  double normal_spring_J = 0.0, tangential_spring_J = 0.0;
  double gravity_potential_J = 0.0;  // -sum m g.x
};

struct ContactRecord {
  std::int64_t id_a, id_b;  // id_b = -1 - wall index for a wall contact
  double overlap_m;
  double force_on_a[3];
  double torque_on_a[3];
};

struct NeighbourStats {
  std::int64_t builds = 0;
  std::int64_t pairs = 0;
  std::int64_t size_classes = 0;
  std::int64_t cells = 0;
  std::int64_t spatial_layouts = 0;  // times the lean path laid the bodies out (spatial_order)
};

class Engine {
 public:
  explicit Engine(const EngineConfig& cfg);

  // Adds floes with ids greater than every existing id. Arrays are n x 3 (pos, vel, omega),
  // n x 4 (quat; null for identity) or n (the rest); vel, omega, quat, fixed may be null.
  void add_floes(std::int64_t n, const std::int64_t* ids, const double* pos, const double* core_radius,
                 const double* dilation, const double* density, const double* vel, const double* omega,
                 const double* quat, const std::uint8_t* fixed);
  // Takes the floes with these ids out of the engine for good (remove_floes.cpp): the others
  // keep their state and contact history bit for bit. Returns how many were removed; an id that
  // is not in the engine is an error.
  std::int64_t remove_floes(std::int64_t n, const std::int64_t* ids);
  void add_plane_wall(const double point[3], const double normal[3]);
  // Structures of the seed law (structure_contacts.cpp): vertical piers (centres n x 2) and
  // bed/bank triangles (n x 3 x 3 vertices), in a static grid.
  void add_piers(std::int64_t n, const double* centres_xy, const double* radius_m, const double* z_bed_m,
                 const double* z_top_m);
  void add_triangles(std::int64_t n, const double* vertices);
  // A plate (boom or gate): triangles (n x 3 x 3) the floes contact like the bed's, with the
  // pier friction, whose loads are summed as one structure with the overturning moment about
  // `base`. Returns the plate's index.
  std::int64_t add_plate(std::int64_t n, const double* vertices, const double base[3]);
  const StructureState& structures() const { return structures_; }
  // Pier loads (pier_loads.cpp): the last evaluation (P x 3 force on each pier, moment about its
  // base), the window since the last reset, and the full-rate series.
  LoadWindowReport pier_load_window(bool reset);
  void set_pier_series_interval(std::int64_t steps);
  std::vector<double> take_pier_series();
  LoadWindowReport plate_load_window(bool reset);

  void run(std::int64_t nsteps);
  // Force evaluation without advancing the contact history (LAMMPS "setup"); run() does it
  // itself when forces are stale (after adding floes or changing velocities).
  void setup_forces();

  BodyStore& bodies() { return bodies_; }
  const BodyStore& bodies() const { return bodies_; }
  void set_velocities(const double* vel);           // n x 3
  void set_angular_velocities(const double* omega); // n x 3, space frame
  void mark_state_changed() { forces_valid_ = false; }

  double time_s() const { return time_s_; }
  std::int64_t step_count() const { return step_; }
  double dt_s() const { return dt_; }
  void set_time_step(double dt);
  StableStep stable_time_step() const;
  const EngineConfig& config() const { return cfg_; }
  const ContactLaw& law() const { return *law_; }
  const std::vector<PlaneWall>& walls() const { return walls_; }
  NeighbourStats neighbour_stats() const;

  Energies energies() const;
  void momentum(double p[3], double angular[3]) const;  // angular about the origin
  std::vector<ContactRecord> contacts() const;

  std::vector<std::uint8_t> snapshot() const;
  void restore(const std::vector<std::uint8_t>& bytes);

  // Run options, like the thread count not part of the state (a restore keeps them):
  // track_orientation - advance the orientation of spheres (core radius 0, isotropic inertia);
  //   off, their quaternions stand still, which changes nothing else (body_pass_lean.cpp);
  // lean_body_pass - use the lean body pass where it applies (spheres only, no walls); it gives
  //   bitwise the results of the general pass.
  void set_track_orientation(bool on) { track_orientation_ = on; }
  bool track_orientation() const { return track_orientation_; }
  void set_lean_body_pass(bool on) { lean_enabled_ = on; }
  bool lean_body_pass_enabled() const { return lean_enabled_; }
  // fused_sphere_steps - within the lean path, each step as one loop over the bodies, every pair
  //   computed from both of its bodies (body_pass_lean.cpp); bitwise the results without it.
  void set_fused_sphere_steps(bool on) { fused_enabled_ = on; }
  bool fused_sphere_steps() const { return fused_enabled_; }
  // sweep_sphere_steps - within the lean path, move each body inside the pair loop as soon as the
  //   last of its pairs is computed, while its data are still in cache (body_pass_lean.cpp);
  //   bitwise the results without it.
  void set_sweep_sphere_steps(bool on) { sweep_enabled_ = on; }
  bool sweep_sphere_steps() const { return sweep_enabled_; }
  // spatial_order - within the lean path, when the bodies are not stored in a spatial order
  //   already (fewer than 90% of the pairs join bodies within n / 8 of each other in index), the
  //   steps of a run go on copies of the bodies laid out along a Z curve through space
  //   (recomputed every 1000 steps) and of the pair list renumbered to them, so that bodies in
  //   contact sit near each other in memory; every pair
  //   and body is computed as without it and sums its pairs in the same order, and the neighbour
  //   list is built as without it: bitwise the same results (body_pass_lean.cpp).
  void set_spatial_order(bool on) { order_enabled_ = on; }
  bool spatial_order() const { return order_enabled_; }
  // thread_affinity - within the lean path, each thread keeps one range of bodies for both loops
  //   of a step, so it moves the bodies whose pairs it computed, instead of chunks going to
  //   whichever thread is free (which suits cores taken by other work, and bodies stored in no
  //   spatial order). 0 (auto, the default): with affinity when at least 90% of the pairs join
  //   two bodies of one thread's range (bodies stored in a spatial order), checked at every
  //   neighbour build; 1 always; 2 never. Bitwise the same results in every mode.
  void set_thread_affinity(int mode) { affinity_mode_ = mode; }
  int thread_affinity() const { return affinity_mode_; }
  // grid_cell_pruning - the neighbour build passes over grid cells out of every body's reach
  //   (neighbour/size_class_grid.hpp); the same pairs either way.
  void set_grid_cell_pruning(bool on) { grid_.set_cell_pruning(on); }
  bool grid_cell_pruning() const { return grid_.cell_pruning(); }
  // cross_class_from_large - the neighbour build finds the pairs between size classes from the
  //   larger body's side (neighbour/size_class_grid.hpp); the same pair list either way.
  void set_cross_class_from_large(bool on) { grid_.set_cross_from_large(on); }
  bool cross_class_from_large() const { return grid_.cross_from_large(); }
  bool lean_path_applies() const;
  // exact_axisymmetric_rotation - the torque-free rotation of an axisymmetric body (a floe:
  //   equal inertia about its body x and y axes) in the splitting integrator in closed form
  //   (free_rotation_axisymmetric) instead of the five-rotation splitting (default on). The two
  //   differ by the splitting's O(dt^3) error per step; a run continued from a snapshot gives the
  //   same results only with the same setting.
  void set_exact_axisymmetric_rotation(bool on) { axisym_exact_ = on; }
  bool exact_axisymmetric_rotation() const { return axisym_exact_; }
  // floe_pass - the pass of each step of a run under the splitting integrator, in 3D, without
  //   walls or fluid, by a loop specialised to it (body_pass_floes.cpp) instead of the general
  //   body pass (default on); bitwise the same results.
  void set_floe_pass(bool on) { floe_pass_enabled_ = on; }
  bool floe_pass() const { return floe_pass_enabled_; }
  // Phase timers (engine/phase_times.hpp), a run option like the ones above: when on, run()
  // adds the wall time of each phase to phase_times() until reset_phase_times().
  void set_phase_timing(bool on) { timing_ = on; }
  bool phase_timing() const { return timing_; }
  const PhaseTimes& phase_times() const { return phase_; }
  void reset_phase_times() { phase_ = PhaseTimes{}; }

  // Test-only hooks (not reachable from a scenario): give a body an arbitrary principal
  // inertia; set a step beyond the stable one to measure the real blow-up step.
  void test_set_inertia(std::int64_t index, const double inertia[3]);
  void test_set_time_step_unchecked(double dt);

  // Fluid forces, the flow they come from and the horizontal hold (engine/engine_fluid.cpp,
  // engine/fluid_step.hpp, engine/flow_field.hpp; docs/fluid_forces.md, "In the engine").
  void set_centerline(std::int64_t n_points, const double* xy);
  void set_flow_window(double t0, double t1, std::int64_t n_sections, const double* station, const double* stage0,
                       const double* stage1, const double* vel0, const double* vel1);
  void set_fluid(const FluidSettings& s);
  void set_horizontal_hold(bool on);
  // Moves floes (all when indices is null) vertically to their equilibrium draft as level floes
  // under the local stage, with zero vertical velocity.
  void place_at_draft(std::int64_t n, const std::int64_t* indices);
  // Station and offset of every floe at its current position.
  void floe_stations(double* station, double* offset);
  const FluidStep& fluid() const { return fluid_; }
  // the fluid loads' update interval (steps) the last run used: FluidSettings::update_interval,
  // capped at 5 % of the fluid modes' stable step (1 with the fluid off)
  std::int64_t fluid_interval_used() const { return fluid_interval_used_; }

 private:
  void init_from_config();
  void evaluate_forces(bool update_history);
  void compute_pair_forces(bool update_history);
  void body_pass(bool gather, bool update_history, bool kick_end, bool kick_drift);
  bool floe_pass_scene() const;  // the floe pass covers this scene's run steps
  bool floe_pass_applies(bool gather, bool update_history, bool kick_end, bool kick_drift) const;
  void run_floe_pass();
  template <bool kStructures>
  double floe_pass_loop();
  void refresh_rotation_kinds();
  void rebuild_neighbours();
  void carry_pair_state(const PairList& old);
  void compute_structure_forces(bool update_history);
  void accumulate_pier_loads(bool update_history);
  void accumulate_plate_loads(bool update_history);
  void structure_energies(Energies* e) const;
  StableStep seed_stable_time_step() const;
  void write_structures(SnapshotWriter& w) const;
  void read_structures(SnapshotReader& r);
  void refresh_omega(std::int64_t i, const double* L, double* omega_out) const;
  bool isotropic(std::int64_t i) const;
  int threads() const;
  void refresh_lean_applicability();
  void lean_body_pass(bool gather, bool kick_end, bool kick_drift);
  void lean_arrays(void* out, bool kick_drift);  // the lean pass's array bundle (body_pass_lean.cpp)
  bool lean_steps_apply() const;
  void lean_steps(std::int64_t nsteps);
  void build_full_list();

  EngineConfig cfg_;
  std::unique_ptr<ContactLaw> law_;
  IntegratorKind kind_ = IntegratorKind::Splitting;
  PeriodicBox box_;
  double dt_ = 0.0;
  double time_s_ = 0.0;
  std::int64_t step_ = 0;
  bool forces_valid_ = false;
  bool neighbours_valid_ = false;

  BodyStore bodies_;
  std::vector<PlaneWall> walls_;
  std::vector<double> wall_history_;         // walls x N x kHistoryWidth
  std::vector<std::uint8_t> wall_touching_;  // walls x N

  // neighbour state
  SizeClasses classes_;
  SizeClassGrid grid_;
  PairList pairs_;
  std::vector<double> pos_at_build_;  // N x 3
  double max_disp_sq_ = 0.0;
  std::int64_t builds_ = 0;

  // velocities the forces are evaluated with (the synchronised estimate, or the half step)
  std::vector<double> vel_eval_, omega_eval_;
  std::vector<std::uint8_t> rot_iso_;  // 1: isotropic inertia, omega = L / I

  FluidStep fluid_;  // fluid loads, flow field, horizontal hold
  // the body pass's fluid load: evaluated (at the state predicted fluid_tau_ s ahead) or held
  // from the last evaluation (FluidSettings::update_interval; set by run())
  bool fluid_refresh_ = true;
  double fluid_tau_ = 0.0;
  std::int64_t fluid_interval_used_ = 1;
  // the update interval of a run: the setting, capped at this share of the fluid modes' step
  static constexpr double kFluidIntervalShare = 0.05;
  std::int64_t fluid_interval_for_run();
  // shape-aware laws: per-pair state (pairs x law_->pair_state_width()), structures
  std::vector<double> pair_state_;
  StructureState structures_;
  // lean body pass (body_pass_lean.cpp)
  bool track_orientation_ = true;
  bool lean_enabled_ = true;
  bool lean_applies_ = false;  // every body a sphere and no walls; refreshed with rot_iso_
  // phase timers (engine/phase_times.hpp)
  bool axisym_exact_ = true;
  bool floe_pass_enabled_ = true;
  // per body: 1 when a pair of it touched in the last pair loop (the seed law sets it in scenes
  // the floe pass covers, the floe pass reads and clears it)
  std::vector<std::uint8_t> contact_flag_;
  bool seed_law_ = false;  // law_ is the seed law (set with law_)
  bool timing_ = false;
  bool timing_active_ = false;  // timing_ while run() runs
  PhaseTimes phase_;
  std::vector<double> thread_acc_;  // threads x kPhaseLine
  double* thread_lines(int team);   // zeroed accumulators for a team, or null when not timing
  double thread_sum(int which, int team) const;
  void timed_body_pass(bool gather, bool update_history, bool kick_end, bool kick_drift);
  // fused sphere steps (body_pass_lean.cpp): every body's pairs from both sides, in the order the
  // gather sums them (its own pairs, then those it is the partner of), rebuilt with the pair list;
  // the partner's copy of each shear history (negated); second buffers of the state the pair
  // kernel reads, so a body can move while its neighbours still read where it was.
  bool fused_enabled_ = false;
  std::vector<std::int64_t> full_start_, full_owned_end_, full_pair_;
  std::vector<std::int32_t> full_other_;
  std::vector<double> full_mirror_;
  std::vector<double> buf_x_, buf_v_, buf_w_;
  // sweep sphere steps (body_pass_lean.cpp): per block of owners, the bodies whose pairs are all
  // computed once that block's pairs are (CSR), and the bodies left for after the pair sweep
  bool sweep_enabled_ = false;
  std::vector<std::int64_t> sweep_release_start_;
  std::vector<std::int32_t> sweep_release_, sweep_deferred_;
  void build_sweep_lists(std::int64_t chunk, std::int64_t block);
  int affinity_mode_ = 0;  // thread_affinity (body_pass_lean.cpp)
  void wrap_into_box();
  // spatial order of the lean steps (body_pass_lean.cpp): slot -> body and body -> slot of the
  // laid-out copies (recomputed every kOrderSteps steps) and the step it was computed at; the
  // current pairs renumbered to it (new -> old pair index, owner and partner slots, CSR of
  // both sides); the copies the steps run on
  bool order_enabled_ = true;
  std::int64_t order_step_ = -1;
  std::int64_t order_layouts_ = 0;
  std::vector<std::int32_t> order_body_, order_slot_;
  std::vector<std::int64_t> order_pair_, order_ostart_, order_pstart_, order_ppair_;
  std::vector<std::int32_t> order_a_, order_b_;
  std::vector<double> ord_pos_, ord_vel_, ord_angm_, ord_omg_, ord_frc_, ord_trq_, ord_quat_, ord_mass_,
      ord_inv_mass_, ord_ii_, ord_xb_, ord_radius_, ord_ve_, ord_oe_, ord_hist_, ord_slot_;
  std::vector<std::uint8_t> ord_fixed_, ord_touch_;
  void build_spatial_order();
  void build_ordered_pairs();
  void ordered_bodies(bool in, bool sync, bool tq, const double* mass, const double* inv_i);
  void ordered_pairs(bool in);
  void rebuild_neighbours_ordered();
  void lean_steps_ordered(std::int64_t nsteps, const double* mass, const double* inv_i);
  bool pairs_local_to_threads(const std::int32_t* a, const std::int32_t* b, double share) const;
  void count_steps(std::int64_t done);  // the step counter and clock after `done` lean steps
  bool pairs_near_in_index() const;
};

}  // namespace floejam::dem
