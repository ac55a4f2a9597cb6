// Engine::remove_floes: take floes out of the engine for good (a floe that has left the reach).
//
// Every per-body array is compacted in id order, so the remaining floes keep their state bit for
// bit: body columns, wall and structure contact histories, the fluid step's per-body values and
// the synchronised velocities. The pair list is renumbered (pairs with a removed floe dropped,
// the others keeping their history, touching flag, slot and law state); the next neighbour build
// carries the history over from it as from any previous list. Forces are evaluated afresh before
// the next step, as after add_floes.
#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/engine.hpp"

namespace floejam::dem {
namespace {

template <class T>
void compact_column(Column<T>& c, const std::vector<std::int64_t>& kept) {
  const std::size_t w = c.width();
  for (std::size_t k = 0; k < kept.size(); ++k)
    if (static_cast<std::int64_t>(k) != kept[k]) std::copy(c.row(kept[k]), c.row(kept[k]) + w, c.row(k));
  c.resize_rows(kept.size());
}

template <class T>
void compact_rows(std::vector<T>& v, std::size_t n_old, const std::vector<std::int64_t>& kept) {
  if (n_old == 0 || v.size() % n_old != 0) return;  // not a per-body array (yet)
  const std::size_t w = v.size() / n_old;
  for (std::size_t k = 0; k < kept.size(); ++k)
    if (static_cast<std::int64_t>(k) != kept[k])
      std::copy(v.begin() + kept[k] * w, v.begin() + (kept[k] + 1) * w, v.begin() + k * w);
  v.resize(kept.size() * w);
}

}  // namespace

std::int64_t Engine::remove_floes(std::int64_t n, const std::int64_t* ids) {
  const std::int64_t n_old = bodies_.size();
  std::vector<std::int64_t> new_index(n_old, 0);
  const std::int64_t* id = bodies_.id.data();
  for (std::int64_t k = 0; k < n; ++k) {
    const std::int64_t* at = std::lower_bound(id, id + n_old, ids[k]);
    if (at == id + n_old || *at != ids[k])
      throw std::invalid_argument("remove_floes: no floe with id " + std::to_string(ids[k]) + " in the engine");
    new_index[at - id] = -1;
  }
  std::vector<std::int64_t> kept;
  kept.reserve(n_old);
  for (std::int64_t i = 0; i < n_old; ++i) {
    if (new_index[i] < 0) continue;
    new_index[i] = static_cast<std::int64_t>(kept.size());
    kept.push_back(i);
  }
  const std::int64_t removed = n_old - static_cast<std::int64_t>(kept.size());
  if (removed == 0) return 0;
  const std::int64_t n_new = static_cast<std::int64_t>(kept.size());

  // bodies
  BodyStore& b = bodies_;
  compact_column(b.id, kept);
  for (auto* c : {&b.core_radius, &b.dilation, &b.radius, &b.density, &b.mass, &b.inv_mass, &b.inertia,
                  &b.inv_inertia, &b.pos, &b.vel, &b.quat, &b.ang_mom, &b.omega, &b.force, &b.torque})
    compact_column(*c, kept);
  compact_column(b.fixed, kept);
  compact_column(b.image, kept);

  // walls: one history row per body and wall
  if (!walls_.empty()) {
    std::vector<double> wh(walls_.size() * n_new * kHistoryWidth);
    std::vector<std::uint8_t> wt(walls_.size() * n_new);
    for (std::size_t w = 0; w < walls_.size(); ++w)
      for (std::int64_t k = 0; k < n_new; ++k) {
        std::copy(wall_history_.begin() + (w * n_old + kept[k]) * kHistoryWidth,
                  wall_history_.begin() + (w * n_old + kept[k] + 1) * kHistoryWidth,
                  wh.begin() + (w * n_new + k) * kHistoryWidth);
        wt[w * n_new + k] = wall_touching_[w * n_old + kept[k]];
      }
    wall_history_.swap(wh);
    wall_touching_.swap(wt);
  }

  // structures (piers, bed and banks): each body's contacts with their history
  if (static_cast<std::int64_t>(structures_.per_body.size()) == n_old) {
    for (std::int64_t k = 0; k < n_new; ++k)
      if (k != kept[k]) structures_.per_body[k] = std::move(structures_.per_body[kept[k]]);
    structures_.per_body.resize(n_new);
  }
  compact_rows(structures_.force, n_old, kept);
  compact_rows(structures_.torque, n_old, kept);

  // fluid step
  if (static_cast<std::int64_t>(fluid_.force.rows()) == n_old) {
    for (auto* c : {&fluid_.force, &fluid_.torque, &fluid_.drag_force, &fluid_.station, &fluid_.offset})
      compact_column(*c, kept);
    compact_rows(fluid_.kick_factor, n_old, kept);
    compact_rows(fluid_.segment_hint, n_old, kept);
  }

  // per-body scratch of the integrator and the neighbour build
  compact_rows(vel_eval_, n_old, kept);
  compact_rows(omega_eval_, n_old, kept);
  compact_rows(rot_iso_, n_old, kept);
  contact_flag_.clear();  // set again (all 1) by the next pair loop
  compact_rows(pos_at_build_, n_old, kept);

  // pairs: drop those with a removed floe, renumber the others (the owner order is kept, so
  // the list stays grouped by owner)
  const int sw = law_->pair_state_width();
  const bool has_state = sw > 0 && pair_state_.size() == static_cast<std::size_t>(pairs_.size()) * sw;
  PairList next;
  std::vector<double> next_state;
  next.owner_start.assign(n_new + 1, 0);
  const std::size_t slot_w = pairs_.size() > 0 ? pairs_.slot.size() / pairs_.size() : 0;
  for (std::int64_t q = 0; q < pairs_.size(); ++q) {
    const std::int64_t a = new_index[pairs_.a[q]], c = new_index[pairs_.b[q]];
    if (a < 0 || c < 0) continue;
    next.a.push_back(static_cast<std::int32_t>(a));
    next.b.push_back(static_cast<std::int32_t>(c));
    next.owner_start[a + 1] += 1;
    next.history.insert(next.history.end(), pairs_.history.begin() + q * kHistoryWidth,
                        pairs_.history.begin() + (q + 1) * kHistoryWidth);
    next.touching.push_back(pairs_.touching[q]);
    if (slot_w > 0)
      next.slot.insert(next.slot.end(), pairs_.slot.begin() + q * slot_w, pairs_.slot.begin() + (q + 1) * slot_w);
    if (has_state)
      next_state.insert(next_state.end(), pair_state_.begin() + q * sw, pair_state_.begin() + (q + 1) * sw);
  }
  for (std::int64_t i = 0; i < n_new; ++i) next.owner_start[i + 1] += next.owner_start[i];
  next.build_partner_index(n_new);
  pairs_ = std::move(next);
  if (has_state) pair_state_.swap(next_state);

  classes_ = make_size_classes(std::vector<double>(b.radius.data(), b.radius.data() + n_new));
  neighbours_valid_ = false;
  forces_valid_ = false;
  refresh_rotation_kinds();
  return removed;
}

}  // namespace floejam::dem
