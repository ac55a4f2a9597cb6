// Loads on piers (DESIGN section 3, "Loads on structures"): per pier the force vector summed over
// its floe contacts and the overturning moment about its base at the bed, sum of
// (contact point - base) x force; per step, accumulated over a window (mean, largest |force|,
// impulse, largest overturning moment), and as a full-rate series every chosen number of steps.
// The plates' loads likewise, about each plate's base point, with the same window (which also
// keeps the force at the peak and the impulse of |force|) and no series.
// Also the snapshot sections of the structures.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "engine/engine.hpp"
#include "snapshot/snapshot.hpp"

namespace floejam::dem {

void LoadWindow::resize(std::size_t n) {
  impulse.resize(3 * n, 0.0);
  max_force.resize(n, 0.0);
  max_moment.resize(n, 0.0);
  if (keeps_peak) {
    peak_force.resize(3 * n, 0.0);
    magnitude_impulse.resize(n, 0.0);
  }
}

bool LoadWindow::sized_for(std::size_t n) const {
  const std::size_t peak_n = keeps_peak ? n : 0;
  return impulse.size() == 3 * n && max_force.size() == n && max_moment.size() == n &&
         peak_force.size() == 3 * peak_n && magnitude_impulse.size() == peak_n;
}

void LoadWindow::add_step(double dt_s, const std::vector<double>& start, const std::vector<double>& end,
                          const std::vector<double>& moment) {
  for (std::size_t k = 0; k < count(); ++k) {
    const double* f0 = &start[3 * k];
    const double* f = &end[3 * k];
    for (int d = 0; d < 3; ++d) impulse[3 * k + d] += 0.5 * dt_s * (f0[d] + f[d]);
    const double fm = std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    if (keeps_peak) {
      magnitude_impulse[k] += 0.5 * dt_s * (std::sqrt(f0[0] * f0[0] + f0[1] * f0[1] + f0[2] * f0[2]) + fm);
      if (fm > max_force[k]) std::copy(f, f + 3, &peak_force[3 * k]);
    }
    max_force[k] = std::max(max_force[k], fm);
    max_moment[k] = std::max(max_moment[k], std::hypot(moment[3 * k], moment[3 * k + 1]));
  }
  duration_s += dt_s;
}

LoadWindowReport LoadWindow::report(bool reset) {
  LoadWindowReport w;
  w.keeps_peak = keeps_peak;
  w.duration_s = duration_s;
  w.impulse_Ns = impulse;
  w.max_force_N = max_force;
  w.peak_force_N = peak_force;
  w.magnitude_impulse_Ns = magnitude_impulse;
  w.max_moment_Nm = max_moment;
  w.mean_force_N.assign(impulse.size(), 0.0);
  if (duration_s > 0.0)
    for (std::size_t q = 0; q < impulse.size(); ++q) w.mean_force_N[q] = impulse[q] / duration_s;
  if (reset) {
    duration_s = 0.0;
    for (std::vector<double>* v : {&impulse, &max_force, &max_moment, &peak_force, &magnitude_impulse})
      std::fill(v->begin(), v->end(), 0.0);
  }
  return w;
}

namespace {

// A window's snapshot sections, the tag `prefix` + field ("pimpulse", "pmaxf", ... for the
// piers); the peak fields only for a window that keeps them.
void write_window(SnapshotWriter& w, const std::string& prefix, const LoadWindow& L) {
  auto put = [&](const char* field, const std::vector<double>& v) { w.put_array((prefix + field).c_str(), v.data(), v.size()); };
  put("impulse", L.impulse);
  if (L.keeps_peak) put("peakf", L.peak_force);
  put("maxf", L.max_force);
  put("maxm", L.max_moment);
  if (L.keeps_peak) put("magimp", L.magnitude_impulse);
  const double duration[1] = {L.duration_s};
  w.put_array((prefix + "window").c_str(), duration, 1);
}

void read_window(SnapshotReader& r, const std::string& prefix, LoadWindow& L) {
  auto get = [&](const char* field) { return r.get_array<double>((prefix + field).c_str()); };
  L.impulse = get("impulse");
  if (L.keeps_peak) L.peak_force = get("peakf");
  L.max_force = get("maxf");
  L.max_moment = get("maxm");
  if (L.keeps_peak) L.magnitude_impulse = get("magimp");
  L.duration_s = get("window").at(0);
}

// Into f and m (n x 3): the force on each of n structures and its moment about the structure's
// base, summed over the floe contacts that structure_of(contact) gives an index (-1: another
// kind of structure) in a fixed order: bodies in id order, each body's contacts in its own order.
template <class StructureOf, class BaseOf>
void sum_loads(const std::vector<std::vector<StructureContact>>& per_body, std::size_t n, StructureOf structure_of,
               BaseOf base_of, std::vector<double>& f, std::vector<double>& m) {
  f.assign(3 * n, 0.0);
  m.assign(3 * n, 0.0);
  for (const auto& hist : per_body)
    for (const auto& c : hist) {
      const std::int32_t k = structure_of(c);
      if (k < 0) continue;
      const V3 on_structure = -load3(c.force);
      const V3 mo = cross(load3(c.at) - base_of(k), on_structure);
      for (int d = 0; d < 3; ++d) {
        f[3 * k + d] += (&on_structure.x)[d];
        m[3 * k + d] += (&mo.x)[d];
      }
    }
}

}  // namespace

void Engine::accumulate_pier_loads(bool update_history) {
  StructureState& S = structures_;
  const std::size_t P = S.piers.size();
  if (P == 0) return;
  std::vector<double> f, m;
  sum_loads(
      S.per_body, P, [](const StructureContact& c) { return c.kind == kPierStructure ? c.index : -1; },
      [&](std::int32_t k) { return S.piers[k].base(); }, f, m);
  if (update_history) {
    S.pier_window.add_step(dt_, S.pier_force, f, m);
    if (S.series_interval > 0 && (step_ + 1) % S.series_interval == 0) {
      S.series.push_back(time_s_ + dt_);
      for (std::size_t k = 0; k < P; ++k) {
        for (int d = 0; d < 3; ++d) S.series.push_back(f[3 * k + d]);
        for (int d = 0; d < 3; ++d) S.series.push_back(m[3 * k + d]);
      }
    }
  }
  S.pier_force.swap(f);
  S.pier_moment.swap(m);
}

void Engine::accumulate_plate_loads(bool update_history) {
  StructureState& S = structures_;
  PlateLoads& L = S.plates;
  const std::size_t Q = L.count();
  if (Q == 0) return;
  std::vector<double> f, m;
  // a triangle of the bed or the banks belongs to no plate (-1)
  sum_loads(
      S.per_body, Q,
      [&](const StructureContact& c) { return c.kind == kTriangleStructure ? S.triangle_plate[c.index] : -1; },
      [&](std::int32_t q) { return load3(&L.base[3 * q]); }, f, m);
  if (update_history) L.window.add_step(dt_, L.force, f, m);
  L.force.swap(f);
  L.moment.swap(m);
}

LoadWindowReport Engine::pier_load_window(bool reset) { return structures_.pier_window.report(reset); }

LoadWindowReport Engine::plate_load_window(bool reset) { return structures_.plates.window.report(reset); }

void Engine::set_pier_series_interval(std::int64_t steps) {
  if (steps < 0) throw std::invalid_argument("pier series interval = " + std::to_string(steps) + " must be >= 0 steps (0: off)");
  structures_.series_interval = steps;
}

std::vector<double> Engine::take_pier_series() {
  std::vector<double> out;
  out.swap(structures_.series);
  return out;
}

void Engine::write_structures(SnapshotWriter& w) const {
  const StructureState& S = structures_;
  w.put_array("pairstat", pair_state_.data(), pair_state_.size());
  std::vector<double> piers;
  for (const Pier& p : S.piers)
    for (double x : {p.x, p.y, p.radius_m, p.z_bed_m, p.z_top_m}) piers.push_back(x);
  w.put_array("piers", piers.data(), piers.size());
  std::vector<double> tris;
  for (const auto& t : S.triangles)
    for (int c = 0; c < 3; ++c)
      for (double x : {t.v[c].x, t.v[c].y, t.v[c].z}) tris.push_back(x);
  w.put_array("tris", tris.data(), tris.size());
  std::vector<std::int64_t> counts;
  std::vector<double> recs;
  for (const auto& hist : S.per_body) {
    counts.push_back(static_cast<std::int64_t>(hist.size()));
    for (const auto& c : hist) {
      for (double x : {double(c.kind), double(c.index), double(c.point), double(c.points)}) recs.push_back(x);
      recs.insert(recs.end(), c.ft, c.ft + 3);
      recs.insert(recs.end(), c.n_prev, c.n_prev + 3);
      recs.insert(recs.end(), c.force, c.force + 3);
      recs.insert(recs.end(), c.at, c.at + 3);
      for (double x : {c.overlap, c.energy_n, c.energy_t}) recs.push_back(x);
    }
  }
  w.put_array("scount", counts.data(), counts.size());
  w.put_array("scontact", recs.data(), recs.size());
  w.put_array("sforce", S.force.data(), S.force.size());
  w.put_array("storque", S.torque.data(), S.torque.size());
  w.put_array("pforce", S.pier_force.data(), S.pier_force.size());
  w.put_array("pmoment", S.pier_moment.data(), S.pier_moment.size());
  write_window(w, "p", S.pier_window);
  const std::int64_t si[1] = {S.series_interval};
  w.put_array("pseriesn", si, 1);
  w.put_array("pseries", S.series.data(), S.series.size());
  w.put_array("tplate", S.triangle_plate.data(), S.triangle_plate.size());
  const PlateLoads& L = S.plates;
  w.put_array("qbase", L.base.data(), L.base.size());
  w.put_array("qforce", L.force.data(), L.force.size());
  w.put_array("qmoment", L.moment.data(), L.moment.size());
  write_window(w, "q", L.window);
}

void Engine::read_structures(SnapshotReader& r) {
  StructureState S;
  pair_state_ = r.get_array<double>("pairstat");
  if (pair_state_.size() != static_cast<std::size_t>(pairs_.size()) * law_->pair_state_width())
    throw std::invalid_argument("snapshot is malformed: pair state");
  const auto piers = r.get_array<double>("piers");
  for (std::size_t k = 0; k + 5 <= piers.size(); k += 5)
    S.piers.push_back({piers[k], piers[k + 1], piers[k + 2], piers[k + 3], piers[k + 4]});
  const auto tris = r.get_array<double>("tris");
  for (std::size_t k = 0; k + 9 <= tris.size(); k += 9) {
    geometry::Triangle t;
    for (int c = 0; c < 3; ++c) t.v[c] = load3(&tris[k + 3 * c]);
    S.triangles.push_back(t);
  }
  const auto counts = r.get_array<std::int64_t>("scount");
  const auto recs = r.get_array<double>("scontact");
  std::size_t off = 0;
  for (std::int64_t cnt : counts) {
    std::vector<StructureContact> hist;
    for (std::int64_t q = 0; q < cnt; ++q) {
      if (off + kStructureContactDoubles > recs.size()) throw std::invalid_argument("snapshot is malformed: structure contacts");
      const double* x = recs.data() + off;
      StructureContact c;
      c.kind = static_cast<std::int32_t>(x[0]);
      c.index = static_cast<std::int32_t>(x[1]);
      c.point = static_cast<std::int32_t>(x[2]);
      c.points = static_cast<std::int32_t>(x[3]);
      std::copy(x + 4, x + 7, c.ft);
      std::copy(x + 7, x + 10, c.n_prev);
      std::copy(x + 10, x + 13, c.force);
      std::copy(x + 13, x + 16, c.at);
      c.overlap = x[16];
      c.energy_n = x[17];
      c.energy_t = x[18];
      hist.push_back(c);
      off += kStructureContactDoubles;
    }
    S.per_body.push_back(std::move(hist));
  }
  S.force = r.get_array<double>("sforce");
  S.torque = r.get_array<double>("storque");
  S.pier_force = r.get_array<double>("pforce");
  S.pier_moment = r.get_array<double>("pmoment");
  read_window(r, "p", S.pier_window);
  S.series_interval = r.get_array<std::int64_t>("pseriesn").at(0);
  S.series = r.get_array<double>("pseries");
  const std::size_t P = S.piers.size();
  if (S.pier_force.size() != 3 * P || S.pier_moment.size() != 3 * P || !S.pier_window.sized_for(P))
    throw std::invalid_argument("snapshot is malformed: pier loads");
  S.triangle_plate = r.get_array<std::int32_t>("tplate");
  PlateLoads& L = S.plates;
  L.base = r.get_array<double>("qbase");
  L.force = r.get_array<double>("qforce");
  L.moment = r.get_array<double>("qmoment");
  read_window(r, "q", L.window);
  const std::size_t Q = L.count();
  bool plates_ok = S.triangle_plate.size() == S.triangles.size() && L.base.size() == 3 * Q &&
                   L.force.size() == 3 * Q && L.moment.size() == 3 * Q && L.window.sized_for(Q);
  for (std::int32_t q : S.triangle_plate) plates_ok = plates_ok && q >= -1 && q < static_cast<std::int32_t>(Q);
  if (!plates_ok) throw std::invalid_argument("snapshot is malformed: plates");
  S.grid.build(S.piers, S.triangles);
  structures_ = std::move(S);
}

}  // namespace floejam::dem
