// Engine::snapshot / Engine::restore: the complete state, including the contact history,
// the neighbour list and the displacement reference of the Verlet skin, so that a restored
// engine continues bitwise identically to one that was never stopped.
#include <algorithm>
#include <cstring>
#include <stdexcept>

#include "contact/registry.hpp"
#include "engine/engine.hpp"
#include "snapshot/snapshot.hpp"
#include "util/crc32.hpp"

namespace floejam::dem {

namespace {

template <class T>
void put_column(SnapshotWriter& w, const char* tag, const Column<T>& c) {
  w.put_array(tag, c.data(), c.size());
}

template <class T>
void get_column(SnapshotReader& r, const char* tag, Column<T>& c, std::size_t rows) {
  auto v = r.get_array<T>(tag);
  if (v.size() != rows * c.width()) throw std::invalid_argument(std::string("snapshot section ") + tag + " has the wrong size");
  c.resize_rows(rows);
  std::copy(v.begin(), v.end(), c.data());
}

}  // namespace

std::vector<std::uint8_t> Engine::snapshot() const {
  SnapshotWriter w;
  w.bytes().insert(w.bytes().end(), kSnapshotMagic, kSnapshotMagic + 8);
  w.put(kSnapshotVersion);
  // configuration
  w.put_string("law", cfg_.contact_law);
  std::vector<double> lp;
  std::string lk;
  for (const auto& kv : cfg_.law_params) {
    lk += kv.first + '\n';
    lp.push_back(kv.second);
  }
  w.put_string("lawkeys", lk);
  w.put_array("lawvals", lp.data(), lp.size());
  w.put_string("integr", cfg_.integrator);
  const std::uint8_t flags[4] = {cfg_.planar, cfg_.periodic[0], cfg_.periodic[1], cfg_.periodic[2]};
  w.put_array("flags", flags, 4);
  const double reals[12] = {cfg_.box_lo[0], cfg_.box_lo[1], cfg_.box_lo[2], cfg_.box_hi[0], cfg_.box_hi[1], cfg_.box_hi[2],
                            cfg_.gravity[0], cfg_.gravity[1], cfg_.gravity[2], cfg_.skin_m, cfg_.dt_safety_factor,
                            cfg_.dt_s};
  w.put_array("reals", reals, 12);
  // clock
  const double clock[2] = {dt_, time_s_};
  w.put_array("clock", clock, 2);
  const std::int64_t counters[4] = {step_, builds_, forces_valid_ ? 1 : 0, neighbours_valid_ ? 1 : 0};
  w.put_array("counters", counters, 4);
  // bodies
  const BodyStore& b = bodies_;
  put_column(w, "id", b.id);
  put_column(w, "corerad", b.core_radius);
  put_column(w, "dilation", b.dilation);
  put_column(w, "radius", b.radius);
  put_column(w, "density", b.density);
  put_column(w, "mass", b.mass);
  put_column(w, "invmass", b.inv_mass);
  put_column(w, "inertia", b.inertia);
  put_column(w, "invinert", b.inv_inertia);
  put_column(w, "fixed", b.fixed);
  put_column(w, "pos", b.pos);
  put_column(w, "vel", b.vel);
  put_column(w, "quat", b.quat);
  put_column(w, "angmom", b.ang_mom);
  put_column(w, "omega", b.omega);
  put_column(w, "force", b.force);
  put_column(w, "torque", b.torque);
  put_column(w, "image", b.image);
  // walls and their history
  std::vector<double> wd;
  for (const auto& wl : walls_) {
    for (double x : {wl.point.x, wl.point.y, wl.point.z, wl.normal.x, wl.normal.y, wl.normal.z}) wd.push_back(x);
  }
  w.put_array("walls", wd.data(), wd.size());
  w.put_array("wallhist", wall_history_.data(), wall_history_.size());
  w.put_array("walltch", wall_touching_.data(), wall_touching_.size());
  // neighbour state
  w.put_array("pa", pairs_.a.data(), pairs_.a.size());
  w.put_array("pb", pairs_.b.data(), pairs_.b.size());
  w.put_array("pown", pairs_.owner_start.data(), pairs_.owner_start.size());
  w.put_array("phist", pairs_.history.data(), pairs_.history.size());
  w.put_array("ptouch", pairs_.touching.data(), pairs_.touching.size());
  w.put_array("pslot", pairs_.slot.data(), pairs_.slot.size());
  w.put_array("xbuild", pos_at_build_.data(), pos_at_build_.size());
  w.put_array("maxdisp", &max_disp_sq_, 1);
  w.put_array("veleval", vel_eval_.data(), vel_eval_.size());
  w.put_array("omeval", omega_eval_.data(), omega_eval_.size());
  write_structures(w);
  const std::uint32_t crc = crc32(w.bytes().data(), w.bytes().size());
  w.put(crc);
  return std::move(w.bytes());
}

void Engine::restore(const std::vector<std::uint8_t>& bytes) {
  if (bytes.size() < 16 || std::memcmp(bytes.data(), kSnapshotMagic, 8) != 0)
    throw std::invalid_argument("not a floejam DEM snapshot (bad magic)");
  std::uint32_t stored;
  std::memcpy(&stored, bytes.data() + bytes.size() - 4, 4);
  if (crc32(bytes.data(), bytes.size() - 4) != stored) throw std::invalid_argument("snapshot checksum mismatch");
  SnapshotReader r(bytes.data() + 8, bytes.size() - 12);
  const auto version = r.get<std::uint32_t>();
  if (version != kSnapshotVersion)
    throw std::invalid_argument("snapshot format version " + std::to_string(version) + " is not supported (expected " +
                                std::to_string(kSnapshotVersion) + ")");
  EngineConfig cfg;
  cfg.contact_law = r.get_string("law");
  const std::string keys = r.get_string("lawkeys");
  const auto vals = r.get_array<double>("lawvals");
  {
    std::size_t start = 0, k = 0;
    for (std::size_t p = 0; p < keys.size(); ++p)
      if (keys[p] == '\n') {
        if (k >= vals.size()) throw std::invalid_argument("snapshot is malformed: law parameters");
        cfg.law_params[keys.substr(start, p - start)] = vals[k++];
        start = p + 1;
      }
  }
  cfg.integrator = r.get_string("integr");
  const auto flags = r.get_array<std::uint8_t>("flags");
  const auto reals = r.get_array<double>("reals");
  if (flags.size() != 4 || reals.size() != 12) throw std::invalid_argument("snapshot is malformed: configuration");
  cfg.planar = flags[0];
  for (int d = 0; d < 3; ++d) {
    cfg.periodic[d] = flags[1 + d];
    cfg.box_lo[d] = reals[d];
    cfg.box_hi[d] = reals[3 + d];
    cfg.gravity[d] = reals[6 + d];
  }
  cfg.skin_m = reals[9];
  cfg.dt_safety_factor = reals[10];
  cfg.dt_s = reals[11];
  cfg.threads = cfg_.threads;  // thread count is the host's choice, not part of the state
  const auto clock = r.get_array<double>("clock");
  const auto counters = r.get_array<std::int64_t>("counters");
  if (clock.size() != 2 || counters.size() != 4) throw std::invalid_argument("snapshot is malformed: clock");

  Engine e(cfg);
  e.dt_ = clock[0];
  e.time_s_ = clock[1];
  e.step_ = counters[0];
  e.builds_ = counters[1];
  e.forces_valid_ = counters[2] != 0;
  e.neighbours_valid_ = counters[3] != 0;
  BodyStore& b = e.bodies_;
  auto ids = r.get_array<std::int64_t>("id");
  const std::size_t n = ids.size();
  b.resize(static_cast<std::int64_t>(n));
  std::copy(ids.begin(), ids.end(), b.id.data());
  get_column(r, "corerad", b.core_radius, n);
  get_column(r, "dilation", b.dilation, n);
  get_column(r, "radius", b.radius, n);
  get_column(r, "density", b.density, n);
  get_column(r, "mass", b.mass, n);
  get_column(r, "invmass", b.inv_mass, n);
  get_column(r, "inertia", b.inertia, n);
  get_column(r, "invinert", b.inv_inertia, n);
  get_column(r, "fixed", b.fixed, n);
  get_column(r, "pos", b.pos, n);
  get_column(r, "vel", b.vel, n);
  get_column(r, "quat", b.quat, n);
  get_column(r, "angmom", b.ang_mom, n);
  get_column(r, "omega", b.omega, n);
  get_column(r, "force", b.force, n);
  get_column(r, "torque", b.torque, n);
  get_column(r, "image", b.image, n);
  const auto wd = r.get_array<double>("walls");
  for (std::size_t k = 0; k + 6 <= wd.size(); k += 6)
    e.walls_.push_back(PlaneWall{{wd[k], wd[k + 1], wd[k + 2]}, {wd[k + 3], wd[k + 4], wd[k + 5]}});
  e.wall_history_ = r.get_array<double>("wallhist");
  e.wall_touching_ = r.get_array<std::uint8_t>("walltch");
  if (e.wall_history_.size() != e.walls_.size() * n * kHistoryWidth || e.wall_touching_.size() != e.walls_.size() * n)
    throw std::invalid_argument("snapshot is malformed: wall history");
  e.pairs_.a = r.get_array<std::int32_t>("pa");
  e.pairs_.b = r.get_array<std::int32_t>("pb");
  e.pairs_.owner_start = r.get_array<std::int64_t>("pown");
  e.pairs_.history = r.get_array<double>("phist");
  e.pairs_.touching = r.get_array<std::uint8_t>("ptouch");
  e.pairs_.slot = r.get_array<double>("pslot");
  const std::size_t np = e.pairs_.a.size();
  if (e.pairs_.b.size() != np || e.pairs_.history.size() != np * kHistoryWidth || e.pairs_.touching.size() != np ||
      e.pairs_.slot.size() != np * kSlotWidth || (np > 0 && e.pairs_.owner_start.size() != n + 1))
    throw std::invalid_argument("snapshot is malformed: pair list");
  for (std::size_t k = 0; k < np; ++k)
    if (e.pairs_.a[k] < 0 || e.pairs_.b[k] < 0 || static_cast<std::size_t>(e.pairs_.a[k]) >= n ||
        static_cast<std::size_t>(e.pairs_.b[k]) >= n)
      throw std::invalid_argument("snapshot is malformed: pair index out of range");
  if (e.pairs_.owner_start.size() == n + 1) e.pairs_.build_partner_index(static_cast<std::int64_t>(n));
  e.pos_at_build_ = r.get_array<double>("xbuild");
  const auto md = r.get_array<double>("maxdisp");
  e.max_disp_sq_ = md.empty() ? 0.0 : md[0];
  e.vel_eval_ = r.get_array<double>("veleval");
  e.omega_eval_ = r.get_array<double>("omeval");
  e.read_structures(r);
  e.classes_ = make_size_classes(std::vector<double>(b.radius.data(), b.radius.data() + n));
  // The grid itself is scratch: it is rebuilt from positions at the next rebuild.
  e.track_orientation_ = track_orientation_;  // run options stay the host's choice
  e.lean_enabled_ = lean_enabled_;
  e.axisym_exact_ = axisym_exact_;
  e.timing_ = timing_;
  e.phase_ = phase_;
  e.fused_enabled_ = fused_enabled_;
  e.sweep_enabled_ = sweep_enabled_;
  e.grid_.set_cell_pruning(grid_.cell_pruning());
  *this = std::move(e);
}

}  // namespace floejam::dem
