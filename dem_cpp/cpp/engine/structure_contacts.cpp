// The seed law against structures: plane walls, piers and bed/bank triangles, one pass over the
// floes after the pair loop. Each floe finds its structures in the static grid, computes its
// contact points (a disk lying flat on a plane wall: a four-point face manifold; a floe on a
// triangle mesh: the mesh rule keeps each contact across shared edges and vertices once), applies
// seed_point with the floe's history, and sums its own forces in a fixed order (walls, piers,
// triangles, each in index order), so the result does not depend on the thread count.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "contact/seed_law.hpp"
#include "engine/engine.hpp"
#include "geometry/floe_structure.hpp"
#include "geometry/mesh_rule.hpp"
#include "integrators/rotation.hpp"

namespace floejam::dem {

namespace {

const SeedLaw* seed_law(const ContactLaw& law) { return dynamic_cast<const SeedLaw*>(&law); }

void require_seed_law(const ContactLaw& law, const char* what) {
  if (!seed_law(law))
    throw std::invalid_argument(std::string(what) + " need the contact law 'seed/hopkins_daly' (the floe shapes "
                                "against structures); the engine runs '" + law.name() + "'");
}

struct Candidate {
  std::int32_t kind, index, point, points;
  double overlap;
  V3 normal, at;
  double weight, mu;
  std::int32_t group = -1;  // blend group (a face against a plane), -1: none
  std::int32_t rep = 1;     // 0: a point of the face manifold, 1: the single point
};

// A disk against a plane (a wall or a triangle's plane) within the blend band of the seed law:
// the face manifold of its own disk (four points at R1 / sqrt(2) along two diameters, weight 1/4
// each; exact for the degree-2 moments of the disk, as in geometry/face_manifold.hpp) below
// manifold_tilt_rad, the single lowest point above manifold_release_rad, both with shares s and
// 1 - s between. The blend's torque (see seed_law.cpp) needs ds/dbeta and the tilt axis.
struct BlendGroup {
  double dshare = 0.0;
  V3 axis;  // (a' x n) / sin beta
  double u_face = 0.0, u_single = 0.0;
};

double manifold_share(double beta, double b1, double b2, double* dshare) {
  *dshare = 0.0;
  if (beta <= b1) return 1.0;
  if (beta >= b2) return 0.0;
  const double x = (b2 - beta) / (b2 - b1);
  *dshare = -6.0 * x * (1.0 - x) / (b2 - b1);
  return x * x * (3.0 - 2.0 * x);
}

// Adds the face points (and shares the single candidate `single`, already in `out` at index
// `single_at`, or -1) for a disk against the plane through `p0` with unit normal `nrm` (towards
// the floe). Returns false when the disk is outside the blend band.
// The four points are material points of the floe (along its body x and y axes: ex, ey), so the
// manifold's elastic energy is a function of the configuration and conserves energy exactly.
bool face_on_plane(const geometry::CoreDisk& A, V3 ex, V3 ey, double R2, V3 p0, V3 nrm, std::int32_t kind, std::int32_t index,
                   double mu, double tilt_rad, double release_rad, std::vector<Candidate>* out,
                   std::vector<BlendGroup>* groups, std::int64_t single_at) {
  const double sb = A.in_plane_norm(nrm);
  const double beta = std::asin(std::min(1.0, sb));
  if (!(beta < release_rad)) return false;
  BlendGroup g;
  const double share = manifold_share(beta, tilt_rad, release_rad, &g.dshare);
  const V3 af = dot(A.a, nrm) >= 0.0 ? A.a : -A.a;
  const V3 c = cross(af, nrm);
  if (sb > 0.0) g.axis = (1.0 / norm(c)) * c;
  const std::int32_t gid = static_cast<std::int32_t>(groups->size());
  groups->push_back(g);
  if (single_at >= 0) {
    (*out)[single_at].weight = 1.0 - share;
    (*out)[single_at].group = gid;
    (*out)[single_at].rep = 1;
  }
  const double r = A.R / std::sqrt(2.0);
  const V3 x[4] = {A.c + r * ex, A.c - r * ex, A.c + r * ey, A.c - r * ey};
  for (int q = 0; q < 4; ++q) {
    const double gap = dot(x[q] - p0, nrm);
    Candidate cd{kind, index, q, 4, R2 - gap, nrm, geometry::contact_point(x[q], nrm, gap, R2, 0.0), 0.25 * share, mu};
    cd.group = gid;
    cd.rep = 0;
    if (share > 0.0) out->push_back(cd);
  }
  if (single_at >= 0 && share >= 1.0) (*out)[single_at].weight = 0.0;  // dropped below
  return true;
}

// A floe against a plane wall: a sphere's point, the lowest rim point of a disk, blended with
// the disk's face manifold near parallel.
void plane_candidates(const PlaneWall& wall, std::int32_t w, const geometry::CoreDisk& A, V3 ex, V3 ey, double R2, double reach,
                      const SeedLawParams& p, std::vector<Candidate>* out, std::vector<BlendGroup>* groups) {
  const V3 nw = wall.normal;
  const double hc = dot(A.c - wall.point, nw);
  if (hc >= reach) return;
  if (A.R == 0.0) {
    out->push_back({kPlaneWall, w, 0, 1, R2 - hc, nw, geometry::contact_point(A.c, nw, hc, R2, 0.0), 1.0, p.bed_friction});
    return;
  }
  double len;
  const V3 dir = A.in_plane_dir(nw, &len);
  const V3 low = A.c - A.R * dir;  // the rim's lowest point towards the wall
  const double gap = dot(low - wall.point, nw);
  out->push_back({kPlaneWall, w, 0, 1, R2 - gap, nw, geometry::contact_point(low, nw, gap, R2, 0.0), 1.0, p.bed_friction});
  if (p.face_manifold)
    face_on_plane(A, ex, ey, R2, wall.point, nw, kPlaneWall, w, p.bed_friction, p.manifold_tilt_rad, p.manifold_release_rad,
                  out, groups, static_cast<std::int64_t>(out->size()) - 1);
}

// Whether the disk's projection on the triangle's plane lies inside the triangle (then a flat
// floe on it touches it alone and can take the face manifold).
bool disk_inside_triangle(const geometry::CoreDisk& A, const geometry::Triangle& T) {
  const V3 n = T.unit_normal();
  const V3 c = A.c - dot(A.c - T.v[0], n) * n;
  for (int k = 0; k < 3; ++k) {
    const V3 e = T.v[(k + 1) % 3] - T.v[k];
    const V3 inward = geometry::normalized(cross(n, e));  // counter-clockwise about n
    if (dot(c - T.v[k], inward) < A.R) return false;
  }
  return true;
}

}  // namespace

void Engine::add_piers(std::int64_t n, const double* xy, const double* radius, const double* z_bed,
                       const double* z_top) {
  require_seed_law(*law_, "piers");
  for (std::int64_t k = 0; k < n; ++k) {
    std::ostringstream who;
    who << "pier " << structures_.piers.size() + k;
    if (!std::isfinite(xy[2 * k]) || !std::isfinite(xy[2 * k + 1]))
      throw std::invalid_argument(who.str() + ": centres_xy must be finite");
    if (!(radius[k] > 0.0) || !std::isfinite(radius[k]))
      throw std::invalid_argument(who.str() + ": radius_m must be > 0");
    if (!(z_top[k] > z_bed[k]) || !std::isfinite(z_top[k]) || !std::isfinite(z_bed[k]))
      throw std::invalid_argument(who.str() + ": z_top_m must exceed z_bed_m");
  }
  for (std::int64_t k = 0; k < n; ++k)
    structures_.piers.push_back({xy[2 * k], xy[2 * k + 1], radius[k], z_bed[k], z_top[k]});
  structures_.resize_piers();
  structures_.grid.build(structures_.piers, structures_.triangles);
  forces_valid_ = false;
}

namespace {

void check_triangles(std::int64_t first, std::int64_t n, const double* v) {
  for (std::int64_t k = 0; k < n; ++k) {
    geometry::Triangle t;
    for (int c = 0; c < 3; ++c) t.v[c] = load3(v + 9 * k + 3 * c);
    for (int d = 0; d < 9; ++d)
      if (!std::isfinite(v[9 * k + d]))
        throw std::invalid_argument("triangle " + std::to_string(first + k) +
                                    ": vertices must be finite");
    if (!(norm(cross(t.v[1] - t.v[0], t.v[2] - t.v[0])) > 0.0))
      throw std::invalid_argument("triangle " + std::to_string(first + k) +
                                  ": vertices are collinear (zero area)");
  }
}

}  // namespace

void Engine::add_triangles(std::int64_t n, const double* v) {
  require_seed_law(*law_, "triangles");
  check_triangles(static_cast<std::int64_t>(structures_.triangles.size()), n, v);
  for (std::int64_t k = 0; k < n; ++k) {
    geometry::Triangle t;
    for (int c = 0; c < 3; ++c) t.v[c] = load3(v + 9 * k + 3 * c);
    structures_.triangles.push_back(t);
    structures_.triangle_plate.push_back(-1);
  }
  structures_.grid.build(structures_.piers, structures_.triangles);
  forces_valid_ = false;
}

std::int64_t Engine::add_plate(std::int64_t n, const double* v, const double base[3]) {
  require_seed_law(*law_, "plates");
  PlateLoads& Q = structures_.plates;
  const std::int64_t plate = static_cast<std::int64_t>(Q.count());
  if (n < 1) throw std::invalid_argument("plate " + std::to_string(plate) + ": needs at least one triangle");
  for (int d = 0; d < 3; ++d)
    if (!std::isfinite(base[d])) throw std::invalid_argument("plate " + std::to_string(plate) + ": base must be finite");
  check_triangles(static_cast<std::int64_t>(structures_.triangles.size()), n, v);
  for (std::int64_t k = 0; k < n; ++k) {
    geometry::Triangle t;
    for (int c = 0; c < 3; ++c) t.v[c] = load3(v + 9 * k + 3 * c);
    structures_.triangles.push_back(t);
    structures_.triangle_plate.push_back(static_cast<std::int32_t>(plate));
  }
  Q.base.insert(Q.base.end(), base, base + 3);
  Q.resize();
  structures_.grid.build(structures_.piers, structures_.triangles);
  forces_valid_ = false;
  return plate;
}

void Engine::carry_pair_state(const PairList& old) {
  const int w = law_->pair_state_width();
  if (w == 0) return;
  std::vector<double> next(static_cast<std::size_t>(pairs_.size()) * w, 0.0);
  const std::int64_t n = bodies_.size();
  const std::int64_t n_old = old.owner_start.empty() ? 0 : static_cast<std::int64_t>(old.owner_start.size()) - 1;
  if (pair_state_.size() == static_cast<std::size_t>(old.size()) * w) {
    // the same matching as the history: pair orientation is stable over rebuilds
#pragma omp parallel for schedule(dynamic, 512)
    for (std::int64_t i = 0; i < std::min(n, n_old); ++i) {
      const std::int64_t o0 = old.owner_start[i], o1 = old.owner_start[i + 1];
      if (o0 == o1) continue;
      for (std::int64_t k = pairs_.owner_start[i]; k < pairs_.owner_start[i + 1]; ++k)
        for (std::int64_t q = o0; q < o1; ++q)
          if (old.b[q] == pairs_.b[k]) {
            std::copy(pair_state_.begin() + q * w, pair_state_.begin() + (q + 1) * w, next.begin() + k * w);
            break;
          }
    }
  }
  pair_state_.swap(next);
}

void Engine::compute_structure_forces(bool update_history) {
  const SeedLaw* law = seed_law(*law_);
  StructureState& S = structures_;
  const std::int64_t n = bodies_.size();
  if (!law || (walls_.empty() && S.piers.empty() && S.triangles.empty())) {
    S.force.clear();
    S.torque.clear();
    S.per_body.clear();
    return;
  }
  const SeedLawParams& p = law->params();
  S.force.assign(3 * n, 0.0);
  S.torque.assign(3 * n, 0.0);
  S.per_body.resize(n);
  S.query_cache.resize(n);
  const bool sync = (kind_ == IntegratorKind::Splitting) && update_history;
  const double* vel = sync ? vel_eval_.data() : bodies_.vel.data();
  const double* om = sync ? omega_eval_.data() : bodies_.omega.data();
  const double dt = dt_;
  const std::int64_t nw = static_cast<std::int64_t>(walls_.size());
#pragma omp parallel
  {
    std::vector<std::int32_t> pier_hits, tri_hits;
    std::vector<Candidate> cand;
    std::vector<geometry::TriangleContact> tc;
    std::vector<geometry::Triangle> tt;
    std::vector<std::uint8_t> keep;
    std::vector<StructureContact> next;
    std::vector<BlendGroup> groups;
#pragma omp for schedule(dynamic, 64)
    for (std::int64_t i = 0; i < n; ++i) {
      std::vector<StructureContact>& hist = S.per_body[i];
      if (bodies_.fixed[i]) {
        hist.clear();
        continue;
      }
      const V3 x = load3(bodies_.pos.row(i));
      const double R1 = bodies_.core_radius[i], R2 = bodies_.dilation[i], r = bodies_.radius[i];
      // a floe farther from every wall than its bounding radius (plane_candidates' own first
      // test) and near no pier or triangle has no candidate: no force and no history
      bool far = true;
      for (std::int64_t w = 0; w < nw && far; ++w) far = dot(x - walls_[w].point, walls_[w].normal) >= r;
      if (!S.grid.empty()) {
        const V3 lo = x - V3{r, r, r}, hi = x + V3{r, r, r};
        if (p.structure_cache) {
          // the structures meeting a box with a margin around the floe, kept while the floe's
          // box stays inside that box: a selection from them is exactly the grid's query
          StructureState::QueryCache& c = S.query_cache[i];
          const bool inside = lo.x >= c.lo.x && lo.y >= c.lo.y && lo.z >= c.lo.z && hi.x <= c.hi.x &&
                              hi.y <= c.hi.y && hi.z <= c.hi.z;
          if (c.generation != S.grid.generation() || !inside) {
            const double g = r + kStructureCacheMarginM;
            c.lo = x - V3{g, g, g};
            c.hi = x + V3{g, g, g};
            S.grid.items(c.lo, c.hi, &c.items);
            c.generation = S.grid.generation();
          }
          S.grid.select(c.items, lo, hi, &pier_hits, &tri_hits);
        } else {
          S.grid.query(lo, hi, &pier_hits, &tri_hits);
        }
        far = far && pier_hits.empty() && tri_hits.empty();
      }
      if (far) {
        hist.clear();
        continue;  // S.force, S.torque: zero already
      }
      const Quat qi = load4(bodies_.quat.row(i));
      const geometry::CoreDisk A(x, rotate(qi, V3{0.0, 0.0, 1.0}), R1);
      const V3 ex = rotate(qi, V3{1.0, 0.0, 0.0}), ey = rotate(qi, V3{0.0, 1.0, 0.0});
      cand.clear();
      groups.clear();
      for (std::int64_t w = 0; w < nw; ++w)
        plane_candidates(walls_[w], static_cast<std::int32_t>(w), A, ex, ey, R2, r, p, &cand, &groups);
      if (!S.grid.empty()) {  // pier_hits, tri_hits: queried above
        for (std::int32_t k : pier_hits) {
          const Pier& pr = S.piers[k];
          const geometry::Segment seg = pr.axis();
          double dist;
          V3 nrm, at;
          if (R1 == 0.0) {
            const V3 q = seg.closest(x);
            dist = norm(x - q);
            nrm = dist > 0.0 ? (1.0 / dist) * (x - q) : V3{1.0, 0.0, 0.0};
            at = geometry::contact_point(x, nrm, dist, R2, pr.radius_m);
          } else {
            const geometry::ContactGeometry g = geometry::floe_segment_contact(A, seg, R2, pr.radius_m);
            dist = g.distance_m;
            nrm = g.normal;
            at = g.point;
          }
          const double ov = R2 + pr.radius_m - dist;
          if (ov > 0.0) cand.push_back({kPierStructure, k, 0, 1, ov, nrm, at, 1.0, p.pier_friction});
        }
        tc.clear();
        tt.clear();
        for (std::int32_t k : tri_hits) {
          const geometry::Triangle& T = S.triangles[k];
          if (p.plane_cull) {
            // Every point of the core disk lies within R1 sin(angle between its axis and the
            // plane's normal) of the centre along that normal, so a centre farther than that
            // plus the rim radius from the triangle's plane cannot touch the triangle. The
            // margin (1e-5 m, as the slab test's) stays clear of the geometry's rounding.
            const V3 nt = T.unit_normal();
            const double an = dot(A.a, nt);
            const double reach = R1 * std::sqrt(std::max(0.0, 1.0 - an * an)) + R2 + 1e-5;
            if (std::fabs(dot(x - T.v[0], nt)) > reach) continue;
          }
          geometry::ContactGeometry g;
          if (R1 == 0.0) {
            int f = geometry::kFace, fi = 0;
            const V3 q = T.closest(x, &f, &fi);
            g.distance_m = norm(x - q);
            g.normal = g.distance_m > 0.0 ? (1.0 / g.distance_m) * (x - q) : T.unit_normal();
            g.point_a = x;
            g.point_b = q;
            g.feature_a = geometry::kPoint;
            g.feature_b = f;
            g.feature_index_b = fi;
            g.point = geometry::contact_point(x, g.normal, g.distance_m, R2, 0.0);
          } else {
            g = geometry::floe_triangle_contact(A, T, R2);
          }
          if (R2 - g.distance_m > 0.0) {
            tc.push_back({k, g});
            tt.push_back(T);
          }
        }
        if (!tc.empty()) {
          geometry::mesh_contact_rule(tc, tt, 1e-9, &keep);
          for (std::size_t q = 0; q < tc.size(); ++q)
            if (keep[q]) {
              // a plate is a structure like a pier; the bed and banks have their own friction
              const double friction = S.triangle_plate[tc[q].triangle] >= 0 ? p.pier_friction : p.bed_friction;
              cand.push_back({kTriangleStructure, static_cast<std::int32_t>(tc[q].triangle), 0, 1,
                              R2 - tc[q].g.distance_m, tc[q].g.normal, tc[q].g.point, 1.0, friction});
              const geometry::Triangle& T = S.triangles[tc[q].triangle];
              if (p.face_manifold && R1 > 0.0 && disk_inside_triangle(A, T)) {
                V3 tn = T.unit_normal();
                if (dot(x - T.v[0], tn) < 0.0) tn = -tn;
                face_on_plane(A, ex, ey, R2, T.v[0], tn, kTriangleStructure, static_cast<std::int32_t>(tc[q].triangle),
                              friction, p.manifold_tilt_rad, p.manifold_release_rad, &cand, &groups,
                              static_cast<std::int64_t>(cand.size()) - 1);
              }
            }
        }
      }

      // history: by structure and point; a contact that changes representation on a wall, or
      // passes from one triangle to its neighbour, hands its tangential force over
      next.clear();
      std::vector<std::uint8_t> used(hist.size(), 0);
      const double m = bodies_.mass[i];
      const double kn = law->normal_stiffness(2.0 * R2);
      const double kt = p.kt_ratio * kn;
      const double eta = law->damping(kn, m);
      const V3 v = load3(vel + 3 * i), wv = load3(om + 3 * i);
      V3 F{}, T{};
      for (const Candidate& c : cand) {
        if (!(c.weight > 0.0)) continue;  // a representation without share
        StructureContact sc;
        sc.kind = c.kind;
        sc.index = c.index;
        sc.point = c.point;
        sc.points = c.points;
        V3 n_prev = c.normal;
        bool found = false;
        for (std::size_t h = 0; h < hist.size() && !found; ++h)
          if (!used[h] && hist[h].kind == c.kind && hist[h].index == c.index && hist[h].points == c.points &&
              hist[h].point == c.point) {
            used[h] = 1;
            found = true;
            for (int d = 0; d < 3; ++d) sc.ft[d] = hist[h].ft[d];
            n_prev = load3(hist[h].n_prev);
          }
        if (!found && c.kind == kTriangleStructure) {
          for (std::size_t h = 0; h < hist.size() && !found; ++h)
            if (!used[h] && hist[h].kind == kTriangleStructure && hist[h].points == c.points &&
                hist[h].point == c.point && dot(load3(hist[h].n_prev), c.normal) > 0.8) {
              bool still = false;  // the old triangle still in contact keeps its own history
              for (const Candidate& o : cand) still = still || (o.kind == kTriangleStructure && o.index == hist[h].index);
              if (still) continue;
              used[h] = 1;
              found = true;
              for (int d = 0; d < 3; ++d) sc.ft[d] = hist[h].ft[d];
              n_prev = load3(hist[h].n_prev);
            }
        }
        const V3 v_rel = v + cross(wv, c.at - x);
        const double twist = 0.5 * dot(wv, c.normal) * dt;
        const SeedPointResult res = seed_point(c.overlap, c.normal, n_prev, twist, v_rel, c.weight * kn,
                                               c.weight * kt, c.weight * eta, c.mu, dt, update_history, sc.ft);
        if (!res.active) continue;
        store3(sc.n_prev, c.normal);
        store3(sc.force, res.force);
        store3(sc.at, c.at);
        sc.overlap = c.overlap;
        sc.energy_n = 0.5 * c.weight * kn * c.overlap * c.overlap;
        if (c.group >= 0) {
          const double share = c.rep == 0 ? 4.0 * c.weight : c.weight;  // of the representation
          const double u = share > 0.0 ? sc.energy_n / share : 0.0;     // at full share
          (c.rep == 0 ? groups[c.group].u_face : groups[c.group].u_single) += u;
        }
        sc.energy_t = c.weight * kt > 0.0 ? 0.5 * dot(load3(sc.ft), load3(sc.ft)) / (c.weight * kt) : 0.0;
        F = F + res.force;
        T = T + cross(c.at - x, res.force);
        next.push_back(sc);
      }
      // the blend's torque: -(U_m - U_s) ds/dbeta dbeta/dphi, dbeta/dphi = -(a' x n) / sin beta
      for (const BlendGroup& g : groups)
        if (g.dshare != 0.0) T = T + ((g.u_face - g.u_single) * g.dshare) * g.axis;
      // a set-up evaluation (same positions as the last step) leaves the stored forces as they
      // were: seed_point does not advance them then
      hist.swap(next);
      store3(S.force.data() + 3 * i, F);
      store3(S.torque.data() + 3 * i, T);
    }
  }
  accumulate_pier_loads(update_history);
  accumulate_plate_loads(update_history);
}

void Engine::structure_energies(Energies* e) const {
  for (const auto& hist : structures_.per_body)
    for (const auto& c : hist) {
      if (c.force[0] == 0.0 && c.force[1] == 0.0 && c.force[2] == 0.0) continue;
      e->normal_spring_J += c.energy_n;
      e->tangential_spring_J += c.energy_t;
    }
}

StableStep Engine::seed_stable_time_step() const {
  const SeedLaw& law = static_cast<const SeedLaw&>(*law_);
  const SeedLawParams& p = law.params();
  StableStep best;
  best.safety_factor = cfg_.dt_safety_factor;
  best.dt_critical_s = std::numeric_limits<double>::infinity();
  // Representatives per shape: the smallest mass, and the smallest effective masses at the rim:
  // along the axis (a thin disk pushed at its rim out of its plane responds like m / 5:
  // 1/m + R^2/I_xx with I_xx = m R^2 / 4) and, for a sphere, the tangential one (1/m + R^2/I).
  struct Rep {
    double R1, R2, m, m_rim;
  };
  std::vector<Rep> reps;
  for (std::int64_t i = 0; i < bodies_.size(); ++i) {
    if (bodies_.fixed[i]) continue;
    const double* I = bodies_.inertia.row(i);
    const double imin = std::min(I[0], std::min(I[1], I[2]));
    const double r = bodies_.radius[i], m = bodies_.mass[i];
    const Rep rp{bodies_.core_radius[i], bodies_.dilation[i], m, 1.0 / (1.0 / m + r * r / imin)};
    bool merged = false;
    for (auto& e : reps)
      if (e.R1 == rp.R1 && e.R2 == rp.R2) {
        e.m = std::min(e.m, rp.m);
        e.m_rim = std::min(e.m_rim, rp.m_rim);
        merged = true;
        break;
      }
    if (!merged && reps.size() < 64) reps.push_back(rp);
  }
  auto fmt = [](double x) {
    std::ostringstream os;
    os.precision(6);
    os << x;
    return os.str();
  };
  auto mode = [&](double k, double m_mode, double eta, const std::string& what) {
    const double w = std::sqrt(k / m_mode);
    const double z = eta / (2.0 * std::sqrt(k * m_mode));
    const double dt = 2.0 / w * (std::sqrt(1.0 + z * z) - z);  // velocity Verlet, damped oscillator
    if (dt < best.dt_critical_s) best = {dt, cfg_.dt_safety_factor, 0.0, w, z, what};
  };
  auto consider = [&](double h_min, double m_t, double m_rim, const std::string& what) {
    const double kn = law.normal_stiffness(h_min);
    const double eta = law.damping(kn, m_t);  // set from the translational effective mass
    mode(kn, m_t, eta, "normal mode, " + what);
    mode(kn, m_rim, eta, "normal mode at the rim (rotational response), " + what);
    mode(p.kt_ratio * kn, m_rim, 0.0, "tangential mode at the rim, " + what);
  };
  for (std::size_t a = 0; a < reps.size(); ++a) {
    for (std::size_t b = a; b < reps.size(); ++b)
      consider(2.0 * std::min(reps[a].R2, reps[b].R2), 1.0 / (1.0 / reps[a].m + 1.0 / reps[b].m),
               1.0 / (1.0 / reps[a].m_rim + 1.0 / reps[b].m_rim),
               "floes R1 = " + fmt(reps[a].R1) + " m, R2 = " + fmt(reps[a].R2) + " m and R1 = " + fmt(reps[b].R1) +
                   " m, R2 = " + fmt(reps[b].R2) + " m");
    consider(2.0 * reps[a].R2, reps[a].m, reps[a].m_rim,
             "floe R1 = " + fmt(reps[a].R1) + " m, R2 = " + fmt(reps[a].R2) + " m against a fixed body or structure");
  }
  best.safety_factor = cfg_.dt_safety_factor;
  best.dt_max_s = best.safety_factor * best.dt_critical_s;
  if (reps.empty()) best.dt_max_s = std::numeric_limits<double>::infinity();
  return best;
}

}  // namespace floejam::dem
