// The fluid in the engine's time step (DESIGN section 3, "Fluid forces", "Time step"; section 5):
// per floe, the flow at its station (FlowField), the fluid kernel (fluid/fluid_load.hpp), the
// shielded fraction from the floes it rests on, and the body-frame factors with which the kick
// applies the added mass implicitly. Also the horizontal hold of the spin-up.
//
// The engine calls, per floe and inside its body pass:
//   add_floe_load   at the force evaluation (after the contacts, before gravity): adds the
//                   explicit fluid force and moment and stores the added-mass factors;
//   kick_load       before the kicks: turns the total force and torque into the ones the kick
//                   with the structural mass must apply so that (m + m_a) dv = F dt holds on each
//                   body axis (and (I + I_a) d omega = T dt), and applies the hold.
// Both touch only floe i's own slots, so the pass stays deterministic under OpenMP.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "bodies/body_store.hpp"
#include "engine/flow_field.hpp"
#include "fluid/fluid_load.hpp"
#include "util/column.hpp"

namespace floejam::dem {

struct StableStep;

struct FluidSettings {
  bool enabled = false;
  fluid::FluidConfig kernel;            // term switches, densities, coefficients, convention, regime
  bool vertical_water_velocity = true;  // d(stage)/dt in the water velocity (seed step 6)
  bool shielding = true;                // no drag on the plan area resting on a floe beneath
  // The fluid loads evaluated every `update_interval` steps of a run and held in between, each
  // evaluation at the floe's state predicted to the middle of the steps it serves (position
  // moved by v tau, orientation turned by omega tau, the flow sampled at t + tau). The first
  // and the last force level of every run are evaluated exactly (tau = 0), so a run resumed
  // from a snapshot at a run boundary repeats the uninterrupted one. 1: every step (exact).
  int update_interval = 1;
};

// The engine's pair list as the shielding estimate reads it (touching pairs of each floe).
struct PairView {
  const std::int32_t* a = nullptr;
  const std::int32_t* b = nullptr;
  const std::uint8_t* touching = nullptr;
  const std::int64_t* owner_start = nullptr;
  const std::int64_t* partner_start = nullptr;
  const std::int64_t* partner_pair = nullptr;
};

class FluidStep {
 public:
  FlowField& flow() { return flow_; }
  const FlowField& flow() const { return flow_; }
  const FluidSettings& settings() const { return settings_; }
  // gravity_z: the engine's gravity z component (must be < 0 when the fluid is enabled).
  void set_settings(const FluidSettings& s, double gravity_z);
  void set_hold(bool on) { hold_ = on; }
  bool hold() const { return hold_; }
  bool active() const { return settings_.enabled; }
  bool any() const { return settings_.enabled || hold_; }
  // Checks, before a run, that the flow is defined when the fluid is on.
  void check_ready() const;

  // Sizes the per-floe arrays (new rows: no fluid load, kick factors 1, search hint unset).
  void resize(std::int64_t n);

  // Evaluates floe i's fluid load at time t, stores it and adds it to force and torque. With
  // tau > 0 the state is first predicted tau seconds ahead from the rates of the last force
  // level, `prev_force` and `prev_torque` (the total load before the kick's scaling, which this
  // applies): v + a tau, omega + alpha tau, the position and orientation moved by the mean rates.
  // The shielded fraction is the one prepare_shielding computed before the pass.
  void add_floe_load(std::int64_t i, const BodyStore& b, const double* vel, const double* omega, double t,
                     V3* force, V3* torque, double tau = 0.0, V3 prev_force = {}, V3 prev_torque = {});
  // Adds the fluid load stored by the last evaluation (the held load between evaluations).
  void add_held_load(std::int64_t i, V3* force, V3* torque) const {
    *force = *force + load3(this->force.row(i));
    *torque = *torque + load3(this->torque.row(i));
  }
  void kick_load(std::int64_t i, const double* quat, V3* force, V3* torque, double* vel, double* ang_mom) const;
  // What kick_load makes of a force and torque (the added mass's scaling and the hold), without
  // touching the velocities.
  void kick_scaled(std::int64_t i, const double* quat, V3* force, V3* torque) const;

  // Shielded share of floe i's plan area: the plan overlap with the touching floes beneath it
  // (centre lower by more than the thinner floe's half thickness), summed and capped at 1.
  double shielded_fraction(std::int64_t i, const BodyStore& b, const PairView& pairs) const;
  // The shielded fractions of every floe at the current positions, for the evaluations of the
  // body pass that follows (which moves floes while others read their neighbours; parallel).
  void prepare_shielding(const BodyStore& b, const PairView& pairs);
  bool shielding_on() const;

  // Bounds the step by the waterplane (heave, tilt) modes with their radiation damping, on the
  // structural mass, for every distinct floe shape; lowers best->dt_critical_s if needed.
  void bound_step(const BodyStore& b, StableStep* best) const;

  // Centre height that puts a level floe i at its equilibrium draft under the local stage.
  double draft_height(std::int64_t i, const BodyStore& b, double t);

  Column<double> force{3}, torque{3}, drag_force{3};  // fluid loads of the last evaluation
  Column<double> station{1}, offset{1};
  std::vector<double> kick_factor;  // N x 6: m / (m + m_a) per body axis, then I / (I + I_a)
  std::vector<std::int32_t> segment_hint;
  std::vector<double> shield;  // per floe, from prepare_shielding

 private:
  FluidSettings settings_;
  FlowField flow_;
  bool hold_ = false;
};

}  // namespace floejam::dem
