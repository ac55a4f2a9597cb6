// The pybind11 module floejam.dem._core: a thin layer over the engine; no physics here.
// Arrays cross in id order; state arrays come out as read-only zero-copy views that keep the
// engine's buffer alive; inputs are taken without a copy when already C-contiguous float64.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <sstream>

#include "bodies/mass_properties.hpp"
#include "contact/hooke_history_lammps.hpp"
#include "contact/registry.hpp"
#include "engine/build_info.hpp"
#include "engine/engine.hpp"

namespace py = pybind11;
namespace fd = floejam::dem;

// Kernels of parts 2 and 3, each in its own bindings file: submodules `geometry` (contact
// geometry of the floe shapes), `fluid` (fluid loads) and `coupling` (per-section statistics).
void bind_geometry(py::module_& m);
void bind_fluid(py::module_& m);
void bind_coupling(py::module_& m);
// The engine's fluid methods, added to the Engine class bound below.
void bind_engine_fluid(py::module_& m);
// Engine methods for piers, triangles and pier loads (structure_bindings.cpp).
void bind_structures(py::module_& m);

namespace {

using DArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

template <class T>
py::array column_view(const fd::Column<T>& c) {
  const py::ssize_t rows = static_cast<py::ssize_t>(c.rows());
  const py::ssize_t width = static_cast<py::ssize_t>(c.width());
  std::vector<py::ssize_t> shape = width == 1 ? std::vector<py::ssize_t>{rows} : std::vector<py::ssize_t>{rows, width};
  if (rows == 0 || c.data() == nullptr) return py::array(py::dtype::of<T>(), shape);
  std::vector<py::ssize_t> strides = width == 1 ? std::vector<py::ssize_t>{sizeof(T)}
                                                : std::vector<py::ssize_t>{width * (py::ssize_t)sizeof(T), sizeof(T)};
  auto* holder = new std::shared_ptr<T[]>(c.buffer());
  py::capsule owner(holder, [](void* p) { delete static_cast<std::shared_ptr<T[]>*>(p); });
  py::array a(py::dtype::of<T>(), shape, strides, c.data(), owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

// Checks an input array's shape and names it in the error.
void check_shape(const char* name, const py::array& a, py::ssize_t rows, py::ssize_t cols) {
  bool ok = cols == 0 ? (a.ndim() == 1 && a.shape(0) == rows)
                      : (a.ndim() == 2 && a.shape(0) == rows && a.shape(1) == cols);
  if (!ok) {
    std::ostringstream os;
    os << name << ": expected shape (" << rows << (cols ? ", " + std::to_string(cols) : std::string(",")) << ") but got (";
    for (py::ssize_t k = 0; k < a.ndim(); ++k) os << (k ? ", " : "") << a.shape(k);
    os << ")";
    throw py::value_error(os.str());
  }
}

DArray per_body(const char* name, const py::object& v, py::ssize_t n) {
  // a scalar is broadcast to every body
  if (py::isinstance<py::float_>(v) || py::isinstance<py::int_>(v)) {
    DArray a(n);
    auto m = a.mutable_unchecked<1>();
    for (py::ssize_t i = 0; i < n; ++i) m(i) = v.cast<double>();
    return a;
  }
  DArray a = DArray::ensure(v);
  if (!a) throw py::value_error(std::string(name) + ": expected a number or an array of numbers");
  check_shape(name, a, n, 0);
  return a;
}

py::dict stable_step_dict(const fd::StableStep& s) {
  py::dict d;
  d["dt_critical_s"] = s.dt_critical_s;
  d["safety_factor"] = s.safety_factor;
  d["dt_max_s"] = s.dt_max_s;
  d["omega_rad_s"] = s.omega_rad_s;
  d["damping_ratio"] = s.damping_ratio;
  d["limiting_mode"] = s.limiting_mode;
  return d;
}

fd::EngineConfig make_config(double dt_s, const std::string& law, const std::map<std::string, double>& law_params,
                             const std::string& integrator, bool planar, std::array<bool, 3> periodic,
                             std::array<double, 3> box_lo, std::array<double, 3> box_hi,
                             std::array<double, 3> gravity, double skin_m, double dt_safety_factor, int threads) {
  fd::EngineConfig c;
  c.dt_s = dt_s;
  c.contact_law = law;
  c.law_params = law_params;
  c.integrator = integrator;
  c.planar = planar;
  for (int d = 0; d < 3; ++d) {
    c.periodic[d] = periodic[d];
    c.box_lo[d] = box_lo[d];
    c.box_hi[d] = box_hi[d];
    c.gravity[d] = gravity[d];
  }
  c.skin_m = skin_m;
  c.dt_safety_factor = dt_safety_factor;
  if (threads < 0) throw py::value_error("threads = " + std::to_string(threads) + " must be >= 0 (0: OpenMP default)");
  c.threads = threads;
  return c;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "floejam DEM engine (compiled core)";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const std::invalid_argument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const std::out_of_range& e) {
      PyErr_SetString(PyExc_IndexError, e.what());
    }
  });

  m.def("build_info", []() {
    const fd::BuildInfo b = fd::build_info();
    py::dict d;
    d["version"] = b.version;
    d["compiler"] = b.compiler;
    d["cxx_flags"] = b.cxx_flags;
    d["build_type"] = b.build_type;
    d["eigen_version"] = b.eigen_version;
    d["native_tuning"] = b.native_tuning;
    d["sanitizers"] = b.sanitizers;
    d["openmp"] = b.openmp;
    d["openmp_version"] = b.openmp_version;
    d["threads_available"] = b.threads_available;
    return d;
  }, "The engine's build: version, compiler, flags, build type, OpenMP on/off, threads available.");

  m.def("floe_mass_properties", [](double core_radius_m, double dilation_m, double density_kg_m3) {
    if (!(core_radius_m >= 0.0) || !(dilation_m > 0.0) || !(density_kg_m3 > 0.0))
      throw py::value_error("floe_mass_properties: need core_radius_m >= 0, dilation_m > 0, density_kg_m3 > 0");
    const fd::MassProperties mp = fd::floe_mass_properties({core_radius_m, dilation_m}, density_kg_m3);
    py::dict d;
    d["volume_m3"] = mp.volume_m3;
    d["mass_kg"] = mp.mass_kg;
    d["inertia_kg_m2"] = py::make_tuple(mp.inertia_kg_m2[0], mp.inertia_kg_m2[1], mp.inertia_kg_m2[2]);
    return d;
  }, py::arg("core_radius_m"), py::arg("dilation_m"), py::arg("density_kg_m3"),
     "Exact volume, mass and principal inertia (body x, y in the disk plane, z the axis) of a floe.");

  m.def("contact_laws", []() {
    py::list out;
    for (const auto& e : fd::contact_law_registry()) {
      py::dict d;
      d["name"] = e.name;
      d["description"] = e.description;
      py::list ps;
      for (const auto& p : e.parameters) {
        py::dict pd;
        pd["name"] = p.name;
        pd["unit"] = p.unit;
        pd["description"] = p.description;
        pd["required"] = p.required;
        if (!p.required) pd["default"] = p.default_value;
        ps.append(pd);
      }
      d["parameters"] = ps;
      out.append(d);
    }
    return out;
  }, "The contact-law registry: name, description and parameters of every law.");
  m.def("integrators", []() { return fd::integrator_names(); });

  m.def("lammps_hooke_history_pair",
        [](std::map<std::string, double> params, std::array<double, 3> del, double radi, double radj,
           std::array<double, 3> vi, std::array<double, 3> vj, std::array<double, 3> wi, std::array<double, 3> wj,
           double meff, double dt, std::array<double, 3> shear, bool update) {
          auto law = fd::make_contact_law("lammps/gran_hooke_history", params);
          const auto& p = static_cast<const fd::HookeHistoryLammps&>(*law).params();
          fd::HookeHistoryResult res{};
          double sh[3] = {shear[0], shear[1], shear[2]};
          auto v3 = [](const std::array<double, 3>& a) { return fd::V3{a[0], a[1], a[2]}; };
          const bool t = fd::hooke_history_pair(p, v3(del), radi, radj, v3(vi), v3(vj), v3(wi), v3(wj), meff, dt,
                                                update, sh, &res);
          py::dict d;
          d["touching"] = t;
          d["force_on_i"] = py::make_tuple(res.force_i.x, res.force_i.y, res.force_i.z);
          d["torque_on_i"] = py::make_tuple(-radi * res.tor.x, -radi * res.tor.y, -radi * res.tor.z);
          d["torque_on_j"] = py::make_tuple(-radj * res.tor.x, -radj * res.tor.y, -radj * res.tor.z);
          d["shear"] = py::make_tuple(sh[0], sh[1], sh[2]);
          return d;
        },
        py::arg("params"), py::arg("delta"), py::arg("radius_i"), py::arg("radius_j"), py::arg("v_i"), py::arg("v_j"),
        py::arg("omega_i"), py::arg("omega_j"), py::arg("meff"), py::arg("dt"), py::arg("shear"),
        py::arg("update_history") = true,
        "The pure LAMMPS gran/hooke/history pair kernel (for tests against hand calculations).");

  py::class_<fd::Engine>(m, "Engine")
      .def(py::init([](double dt_s, const std::string& contact_law, const std::map<std::string, double>& law_params,
                       const std::string& integrator, bool planar, std::array<bool, 3> periodic,
                       std::array<double, 3> box_lo, std::array<double, 3> box_hi, std::array<double, 3> gravity,
                       double skin_m, double dt_safety_factor, int threads) {
             return new fd::Engine(make_config(dt_s, contact_law, law_params, integrator, planar, periodic, box_lo,
                                               box_hi, gravity, skin_m, dt_safety_factor, threads));
           }),
           py::arg("dt_s"), py::arg("contact_law") = "lammps/gran_hooke_history",
           py::arg("law_params") = std::map<std::string, double>{}, py::arg("integrator") = "splitting",
           py::arg("planar") = false, py::arg("periodic") = std::array<bool, 3>{false, false, false},
           py::arg("box_lo") = std::array<double, 3>{0, 0, 0}, py::arg("box_hi") = std::array<double, 3>{0, 0, 0},
           py::arg("gravity") = std::array<double, 3>{0, 0, 0}, py::arg("skin_m") = 0.3,
           py::arg("dt_safety_factor") = 0.2, py::arg("threads") = 0)
      .def("add_floes",
           [](fd::Engine& e, py::object ids, py::object positions, py::object core_radius_m, py::object dilation_m,
              py::object density_kg_m3, py::object velocities, py::object angular_velocities, py::object orientations,
              py::object fixed) {
             auto id = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(ids);
             if (!id || id.ndim() != 1) throw py::value_error("ids: expected a 1-D array of integers");
             const py::ssize_t n = id.shape(0);
             DArray pos = DArray::ensure(positions);
             if (!pos) throw py::value_error("positions: expected an (n, 3) array");
             check_shape("positions", pos, n, 3);
             DArray r1 = per_body("core_radius_m", core_radius_m, n);
             DArray r2 = per_body("dilation_m", dilation_m, n);
             DArray rho = per_body("density_kg_m3", density_kg_m3, n);
             DArray vel, om, q;
             py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast> fx;
             if (!velocities.is_none()) {
               vel = DArray::ensure(velocities);
               check_shape("velocities", vel, n, 3);
             }
             if (!angular_velocities.is_none()) {
               om = DArray::ensure(angular_velocities);
               check_shape("angular_velocities", om, n, 3);
             }
             if (!orientations.is_none()) {
               q = DArray::ensure(orientations);
               check_shape("orientations", q, n, 4);
             }
             if (!fixed.is_none()) {
               fx = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(fixed);
               check_shape("fixed", fx, n, 0);
             }
             e.add_floes(n, id.data(), pos.data(), r1.data(), r2.data(), rho.data(),
                         velocities.is_none() ? nullptr : vel.data(), angular_velocities.is_none() ? nullptr : om.data(),
                         orientations.is_none() ? nullptr : q.data(), fixed.is_none() ? nullptr : fx.data());
           },
           py::arg("ids"), py::arg("positions"), py::arg("core_radius_m"), py::arg("dilation_m"),
           py::arg("density_kg_m3"), py::arg("velocities") = py::none(), py::arg("angular_velocities") = py::none(),
           py::arg("orientations") = py::none(), py::arg("fixed") = py::none())
      .def("remove_floes",
           [](fd::Engine& e, py::object ids) {
             auto id = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(ids);
             if (!id || id.ndim() != 1) throw py::value_error("ids: expected a 1-D array of integers");
             return e.remove_floes(id.shape(0), id.data());
           },
           py::arg("ids"),
           "Take the floes with these ids out of the engine for good; the others keep their state and "
           "contact history. Returns how many were removed; an id not in the engine is an error.")
      .def("add_plane_wall",
           [](fd::Engine& e, std::array<double, 3> point, std::array<double, 3> normal) {
             e.add_plane_wall(point.data(), normal.data());
           },
           py::arg("point"), py::arg("normal"))
      .def("run", &fd::Engine::run, py::arg("steps"), py::call_guard<py::gil_scoped_release>(),
           "Advance by `steps` time steps (the GIL is released meanwhile).")
      .def("setup_forces", &fd::Engine::setup_forces, py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("n_bodies", [](const fd::Engine& e) { return e.bodies().size(); })
      .def("__len__", [](const fd::Engine& e) { return e.bodies().size(); })
      .def_property_readonly("ids", [](const fd::Engine& e) { return column_view(e.bodies().id); })
      .def_property_readonly("positions", [](const fd::Engine& e) { return column_view(e.bodies().pos); })
      .def_property_readonly("velocities", [](const fd::Engine& e) { return column_view(e.bodies().vel); })
      .def_property_readonly("angular_velocities", [](const fd::Engine& e) { return column_view(e.bodies().omega); })
      .def_property_readonly("angular_momenta", [](const fd::Engine& e) { return column_view(e.bodies().ang_mom); })
      .def_property_readonly("orientations", [](const fd::Engine& e) { return column_view(e.bodies().quat); })
      .def_property_readonly("forces", [](const fd::Engine& e) { return column_view(e.bodies().force); })
      .def_property_readonly("torques", [](const fd::Engine& e) { return column_view(e.bodies().torque); })
      .def_property_readonly("masses", [](const fd::Engine& e) { return column_view(e.bodies().mass); })
      .def_property_readonly("inertia", [](const fd::Engine& e) { return column_view(e.bodies().inertia); })
      .def_property_readonly("radii", [](const fd::Engine& e) { return column_view(e.bodies().radius); })
      .def_property_readonly("core_radii", [](const fd::Engine& e) { return column_view(e.bodies().core_radius); })
      .def_property_readonly("dilations", [](const fd::Engine& e) { return column_view(e.bodies().dilation); })
      .def_property_readonly("images", [](const fd::Engine& e) { return column_view(e.bodies().image); })
      .def("set_velocities",
           [](fd::Engine& e, DArray v) {
             check_shape("velocities", v, e.bodies().size(), 3);
             e.set_velocities(v.data());
           }, py::arg("velocities"))
      .def("set_angular_velocities",
           [](fd::Engine& e, DArray v) {
             check_shape("angular_velocities", v, e.bodies().size(), 3);
             e.set_angular_velocities(v.data());
           }, py::arg("angular_velocities"))
      .def_property_readonly("time_s", &fd::Engine::time_s)
      .def_property_readonly("step_count", &fd::Engine::step_count)
      .def_property_readonly("dt_s", &fd::Engine::dt_s)
      .def("set_time_step", &fd::Engine::set_time_step, py::arg("dt_s"))
      .def("stable_time_step", [](const fd::Engine& e) { return stable_step_dict(e.stable_time_step()); })
      .def("energies",
           [](const fd::Engine& e) {
             const fd::Energies en = e.energies();
             py::dict d;
             d["translational_J"] = en.translational_J;
             d["rotational_J"] = en.rotational_J;
             d["kinetic_J"] = en.translational_J + en.rotational_J;
             d["normal_spring_J"] = en.normal_spring_J;
             d["tangential_spring_J"] = en.tangential_spring_J;
             d["gravity_potential_J"] = en.gravity_potential_J;
             return d;
           })
      .def("momentum",
           [](const fd::Engine& e) {
             double p[3], a[3];
             e.momentum(p, a);
             py::dict d;
             d["linear_kg_m_s"] = py::make_tuple(p[0], p[1], p[2]);
             d["angular_kg_m2_s"] = py::make_tuple(a[0], a[1], a[2]);
             return d;
           })
      .def("contacts",
           [](const fd::Engine& e) {
             const auto cs = e.contacts();
             const py::ssize_t n = static_cast<py::ssize_t>(cs.size());
             py::array_t<std::int64_t> ia(n), ib(n);
             py::array_t<double> ov(n), f({n, py::ssize_t(3)}), t({n, py::ssize_t(3)});
             auto pa = ia.mutable_unchecked<1>();
             auto pb = ib.mutable_unchecked<1>();
             auto po = ov.mutable_unchecked<1>();
             auto pf = f.mutable_unchecked<2>();
             auto pt = t.mutable_unchecked<2>();
             for (py::ssize_t k = 0; k < n; ++k) {
               pa(k) = cs[k].id_a;
               pb(k) = cs[k].id_b;
               po(k) = cs[k].overlap_m;
               for (int d = 0; d < 3; ++d) {
                 pf(k, d) = cs[k].force_on_a[d];
                 pt(k, d) = cs[k].torque_on_a[d];
               }
             }
             py::dict d;
             d["id_a"] = ia;
             d["id_b"] = ib;
             d["overlap_m"] = ov;
             d["force_on_a_N"] = f;
             d["torque_on_a_N_m"] = t;
             return d;
           },
           "Touching contacts: ids (id_b = -1 - wall index for walls), overlap, force and torque on body a.")
      .def("neighbour_stats",
           [](const fd::Engine& e) {
             const auto s = e.neighbour_stats();
             py::dict d;
             d["builds"] = s.builds;
             d["pairs"] = s.pairs;
             d["size_classes"] = s.size_classes;
             d["cells"] = s.cells;
             d["spatial_layouts"] = s.spatial_layouts;
             return d;
           })
      .def("contact_law",
           [](const fd::Engine& e) {
             py::dict d;
             d["name"] = e.law().name();
             d["parameters"] = e.law().parameters();
             return d;
           })
      .def_property_readonly("integrator", [](const fd::Engine& e) { return e.config().integrator; })
      .def_property_readonly("planar", [](const fd::Engine& e) { return e.config().planar; })
      .def_property("track_orientation", &fd::Engine::track_orientation, &fd::Engine::set_track_orientation,
                    "Advance the orientation of spheres (default True). Off, their quaternions stand still; "
                    "positions, velocities and spins are bitwise the same. A run option, not part of a snapshot.")
      .def_property("lean_body_pass", &fd::Engine::lean_body_pass_enabled, &fd::Engine::set_lean_body_pass,
                    "Use the lean body pass where it applies (every body a sphere, no walls; default True). "
                    "Bitwise the results of the general pass. A run option, not part of a snapshot.")
      .def_property("spatial_order", &fd::Engine::spatial_order, &fd::Engine::set_spatial_order,
                    "Within the lean path, when the bodies are not stored in a spatial order already (fewer than 90% "
                    "of the pairs join bodies within n / 8 of each other in index), run the steps on copies of the "
                    "bodies laid out along a Z curve through space (recomputed every 1000 steps) and of the pair list renumbered to them (default True). "
                    "Every pair and body is computed as without it and sums its pairs in the same order: bitwise "
                    "the results without it. A run option, not part of a snapshot.")
      .def_property(
          "thread_affinity",
          [](const fd::Engine& e) { return std::string(e.thread_affinity() == 1 ? "on" : e.thread_affinity() == 2 ? "off" : "auto"); },
          [](fd::Engine& e, const std::string& m) {
            if (m == "auto") e.set_thread_affinity(0);
            else if (m == "on") e.set_thread_affinity(1);
            else if (m == "off") e.set_thread_affinity(2);
            else throw py::value_error("thread_affinity must be 'auto', 'on' or 'off', not '" + m + "'");
          },
          "Within the lean path, whether each thread keeps one range of bodies for both loops of a step: "
          "'auto' (default) when at least 90% of the pairs join two bodies of one thread's range (bodies "
          "stored in a spatial order), 'on', 'off' (chunks to whichever thread is free). Bitwise the same "
          "results. A run option, not part of a snapshot.")
      .def_property("sweep_sphere_steps", &fd::Engine::sweep_sphere_steps, &fd::Engine::set_sweep_sphere_steps,
                    "Within the lean path, move each body inside the pair loop as soon as the last of its pairs "
                    "is computed (default False: not measured faster); bodies with pairs owned in other chunks of the loop move after it. "
                    "Bitwise the results without it. A run option, not part of a snapshot.")
      .def_property("fused_sphere_steps", &fd::Engine::fused_sphere_steps, &fd::Engine::set_fused_sphere_steps,
                    "Within the lean path, run each step as one loop over the bodies, every pair computed "
                    "from both of its bodies (default False: measured slower than the pair loop and body loop). Bitwise the results without it. A run option, "
                    "not part of a snapshot.")
      .def_property("grid_cell_pruning", &fd::Engine::grid_cell_pruning, &fd::Engine::set_grid_cell_pruning,
                    "Let the neighbour build pass over grid cells out of every body's reach (default True). "
                    "The pairs found are the same; off checks every body of the stencil. A run option, "
                    "not part of a snapshot.")
      .def_property("cross_class_from_large", &fd::Engine::cross_class_from_large,
                    &fd::Engine::set_cross_class_from_large,
                    "Let the neighbour build find the pairs between size classes from the larger body's side "
                    "(default True): each large body scans the small grid cells within its reach instead of every "
                    "small body scanning the large cells around it. The same pair list, in the same order. A run "
                    "option, not part of a snapshot.")
      .def_property_readonly("lean_path_applies", &fd::Engine::lean_path_applies,
                             "Whether the next run takes the lean body pass (as of the last run or set-up).")
      .def_property("exact_axisymmetric_rotation", &fd::Engine::exact_axisymmetric_rotation,
                    &fd::Engine::set_exact_axisymmetric_rotation,
                    "Splitting integrator: turn axisymmetric bodies (floes) by the closed-form torque-free "
                    "symmetric top instead of the five-rotation splitting (default True). Results differ by "
                    "the splitting's error; a run option, not part of a snapshot (a restore keeps it).")
      .def_property("floe_pass", &fd::Engine::floe_pass, &fd::Engine::set_floe_pass,
                    "Splitting integrator in 3D without walls or fluid: the steps of a run take a body pass "
                    "specialised to them (default True). Bitwise the same results; a run option, not part "
                    "of a snapshot.")
      .def_property("phase_timing", &fd::Engine::phase_timing, &fd::Engine::set_phase_timing,
                    "Accumulate the wall time of each phase of run() (default False; off it costs a flag test "
                    "per call). A run option, not part of a snapshot. See phase_times().")
      .def("phase_times",
           [](const fd::Engine& e) {
             const fd::PhaseTimes& p = e.phase_times();
             py::dict d;
             d["neighbour_search_s"] = p.neighbour_s;
             d["contact_forces_s"] = p.contact_s;
             d["contact_geometry_s"] = p.contact_geometry_s;
             d["fluid_forces_s"] = p.fluid_s;
             d["integration_s"] = p.integration_s;
             d["fused_sphere_step_s"] = p.fused_s;
             d["other_s"] = p.other_s();
             d["total_s"] = p.total_s;
             d["steps"] = p.steps;
             d["neighbour_builds"] = p.neighbour_builds;
             return d;
           },
           "Wall time of each phase of run() since the last reset_phase_times(), while phase_timing is on "
           "(docs/performance.md, \"Phase timers\"). contact_geometry_s is part of contact_forces_s; "
           "other_s = total_s minus the phases.")
      .def("reset_phase_times", &fd::Engine::reset_phase_times, "Set every phase time to zero.")
      .def("snapshot",
           [](const fd::Engine& e) {
             const auto b = e.snapshot();
             return py::bytes(reinterpret_cast<const char*>(b.data()), b.size());
           })
      .def("restore",
           [](fd::Engine& e, const py::bytes& data) {
             const std::string s = data;
             std::vector<std::uint8_t> v(s.begin(), s.end());
             e.restore(v);
           },
           py::arg("snapshot"));

  bind_geometry(m);
  bind_fluid(m);
  bind_coupling(m);
  bind_engine_fluid(m);
  bind_structures(m);

  py::module_ t = m.def_submodule("_testing", "Test-only hooks; not reachable from a scenario.");
  t.def("set_inertia",
        [](fd::Engine& e, std::int64_t index, std::array<double, 3> inertia) { e.test_set_inertia(index, inertia.data()); },
        py::arg("engine"), py::arg("index"), py::arg("inertia_kg_m2"));
  t.def("set_time_step_unchecked", [](fd::Engine& e, double dt) { e.test_set_time_step_unchecked(dt); },
        py::arg("engine"), py::arg("dt_s"));
}
