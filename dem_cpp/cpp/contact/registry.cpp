#include "contact/registry.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "contact/hooke_history_lammps.hpp"
#include "contact/seed_law.hpp"

namespace floejam::dem {

namespace {

std::string join_names(const std::vector<std::string>& names) {
  std::ostringstream os;
  for (std::size_t k = 0; k < names.size(); ++k) os << (k ? ", " : "") << "'" << names[k] << "'";
  return os.str();
}

// Fill defaults, reject unknown keys and missing required ones.
std::map<std::string, double> resolve(const LawEntry& e, const std::map<std::string, double>& given) {
  std::vector<std::string> known;
  for (const auto& p : e.parameters) known.push_back(p.name);
  for (const auto& kv : given) {
    bool ok = false;
    for (const auto& n : known) ok = ok || (n == kv.first);
    if (!ok)
      throw std::invalid_argument("contact law '" + e.name + "': unknown parameter '" + kv.first +
                                  "'; expected one of " + join_names(known));
    if (!std::isfinite(kv.second))
      throw std::invalid_argument("contact law '" + e.name + "': parameter '" + kv.first +
                                  "' must be a finite number");
  }
  std::map<std::string, double> out;
  for (const auto& p : e.parameters) {
    auto it = given.find(p.name);
    if (it != given.end()) out[p.name] = it->second;
    else if (p.required)
      throw std::invalid_argument("contact law '" + e.name + "': missing required parameter '" +
                                  p.name + "' (" + p.description + ", " + p.unit + ")");
    else out[p.name] = p.default_value;
  }
  return out;
}

void require_non_negative(const std::string& law, const std::map<std::string, double>& p,
                          const std::string& key) {
  if (p.at(key) < 0.0) {
    std::ostringstream os;
    os << "contact law '" << law << "': parameter '" << key << "' = " << p.at(key)
       << " must be >= 0";
    throw std::invalid_argument(os.str());
  }
}

std::unique_ptr<ContactLaw> make_hooke_history(const std::map<std::string, double>& p) {
  const std::string law = "lammps/gran_hooke_history";
  for (const char* k : {"kn", "gamma_n", "mu"}) require_non_negative(law, p, k);
  HookeHistoryParams hp;
  hp.kn = p.at("kn");
  if (hp.kn <= 0.0) throw std::invalid_argument("contact law '" + law + "': parameter 'kn' must be > 0");
  // LAMMPS: kt = NULL means 2/7 kn; gamma_t = NULL means gamma_n / 2. A negative value is our NULL.
  hp.kt = p.at("kt") < 0.0 ? 2.0 / 7.0 * hp.kn : p.at("kt");
  if (hp.kt <= 0.0) throw std::invalid_argument("contact law '" + law + "': parameter 'kt' must be > 0");
  hp.gamma_n = p.at("gamma_n");
  hp.gamma_t = p.at("gamma_t") < 0.0 ? 0.5 * hp.gamma_n : p.at("gamma_t");
  hp.mu = p.at("mu");
  hp.damp_tangential = p.at("damp_tangential") != 0.0;
  hp.limit_damping = p.at("limit_damping") != 0.0;
  return std::make_unique<HookeHistoryLammps>(hp);
}

std::unique_ptr<ContactLaw> make_seed_law(const std::map<std::string, double>& p) {
  const std::string law = "seed/hopkins_daly";
  SeedLawParams sp;
  sp.E_contact = p.at("E_contact");
  if (!(sp.E_contact > 0.0))
    throw std::invalid_argument("contact law '" + law + "': parameter 'E_contact' = " + std::to_string(sp.E_contact) +
                                " must be > 0 (Pa)");
  for (const char* k : {"damping_ratio", "kt_ratio", "mu", "manifold_tilt_rad"}) require_non_negative(law, p, k);
  sp.damping_ratio = p.at("damping_ratio");
  if (!(sp.damping_ratio < 1.0))
    throw std::invalid_argument("contact law '" + law + "': parameter 'damping_ratio' = " +
                                std::to_string(sp.damping_ratio) + " must be < 1 (an underdamped contact)");
  sp.kt_ratio = p.at("kt_ratio");
  sp.mu = p.at("mu");
  // negative: the floe-floe coefficient
  sp.pier_friction = p.at("pier_friction") < 0.0 ? sp.mu : p.at("pier_friction");
  sp.bed_friction = p.at("bed_friction") < 0.0 ? sp.mu : p.at("bed_friction");
  sp.manifold_tilt_rad = p.at("manifold_tilt_rad");
  sp.manifold_release_rad = p.at("manifold_release_rad") < 0.0 ? 1.4 * sp.manifold_tilt_rad : p.at("manifold_release_rad");
  if (sp.manifold_release_rad < sp.manifold_tilt_rad)
    throw std::invalid_argument("contact law '" + law + "': parameter 'manifold_release_rad' must be >= 'manifold_tilt_rad'");
  sp.fast_path = p.at("fast_path") != 0.0;
  sp.face_manifold = p.at("face_manifold") != 0.0;
  sp.slab_test = p.at("slab_test") != 0.0;
  sp.warm_rims = p.at("warm_rims") != 0.0;
  sp.plane_cull = p.at("plane_cull") != 0.0;
  sp.structure_cache = p.at("structure_cache") != 0.0;
  return std::make_unique<SeedLaw>(sp);
}

}  // namespace

const std::vector<LawEntry>& contact_law_registry() {
  static const std::vector<LawEntry> table = {
      {"lammps/gran_hooke_history",
       "LAMMPS pair_style gran/hooke/history (and fix wall/gran hooke/history): linear spring-"
       "dashpot normal force allowing tension, incremental tangential spring projected onto the "
       "tangent plane, Coulomb limit on spring plus damping",
       {
           {"kn", "N/m", "normal spring stiffness", true, 0.0},
           {"kt", "N/m", "tangential spring stiffness (negative: LAMMPS NULL, 2/7 kn)", false, -1.0},
           {"gamma_n", "1/s", "normal damping rate; damping force meff*gamma_n*v_n", true, 0.0},
           {"gamma_t", "1/s", "tangential damping rate (negative: LAMMPS NULL, gamma_n/2)", false, -1.0},
           {"mu", "-", "Coulomb friction coefficient", true, 0.0},
           {"damp_tangential", "0|1", "LAMMPS dampflag: 1 applies tangential damping", false, 1.0},
           {"limit_damping", "0|1", "1 removes tensile normal forces (LAMMPS limit_damping)", false, 0.0},
       },
       make_hooke_history},
      {"seed/hopkins_daly",
       "Hopkins & Daly (2003) eqs. 3-4 on the floe shapes: normal spring-dashpot without tension "
       "(the contact ends when the force returns to zero), k_n = E_contact * h_min, damping from a "
       "damping ratio and the pair's effective mass; incremental tangential spring k_t = 0.6 k_n "
       "turned with the contact frame and capped at mu |F_n|; face manifold for stacked floes; "
       "the same law against piers, bed/bank triangles and plane walls",
       {
           {"E_contact", "Pa", "contact modulus: k_n = E_contact * thinner floe's thickness", false, 1e7},
           {"damping_ratio", "-", "damping ratio of the normal dashpot, in [0, 1)", false, 0.9},
           {"mu", "-", "floe-floe Coulomb friction coefficient", true, 0.0},
           {"pier_friction", "-", "floe-pier friction (negative: mu)", false, -1.0},
           {"bed_friction", "-", "friction against bed/bank triangles and plane walls (negative: mu)", false, -1.0},
           {"kt_ratio", "-", "tangential stiffness k_t / k_n", false, 0.6},
           {"manifold_tilt_rad", "rad", "two floes closer to parallel than this touch through a face manifold", false, 0.05},
           {"manifold_release_rad", "rad", "a manifold pair returns to one point above this tilt (negative: 1.4 x manifold_tilt_rad)", false, -1.0},
           {"fast_path", "0|1", "1 allows the nearly-parallel closed form of the floe-floe distance within its proven bound", false, 0.0},
           {"face_manifold", "0|1", "0 makes every contact a single point (no face manifold), for comparison", false, 1.0},
           {"slab_test", "0|1", "1 skips the geometry of untouching pairs whose floes lie in separate horizontal slabs (the same results; 0 for comparison)", false, 1.0},
           {"warm_rims", "0|1", "1 starts a touching pair's rim-to-rim closest-point search from the last step's pair (results the same to rounding; 0 for comparison)", false, 1.0},
           {"plane_cull", "0|1", "1 skips the contact geometry of a bed, bank or plate triangle whose plane lies beyond the floe's reach along its normal (the same results; 0 for comparison)", false, 1.0},
           {"structure_cache", "0|1", "1 keeps per floe the bed, bank, pier and plate structures near it (a 0.5 m margin) and selects its structure candidates from them while it stays inside, instead of querying the grid at every step (the same results; 0 for comparison)", false, 1.0},
       },
       make_seed_law},
  };
  return table;
}

std::unique_ptr<ContactLaw> make_contact_law(const std::string& name,
                                             const std::map<std::string, double>& params) {
  std::vector<std::string> names;
  for (const auto& e : contact_law_registry()) {
    if (e.name == name) return e.factory(resolve(e, params));
    names.push_back(e.name);
  }
  throw std::invalid_argument("unknown contact law '" + name + "'; known laws: " + join_names(names));
}

}  // namespace floejam::dem
