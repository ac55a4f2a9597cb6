// The engine's fluid methods on floejam.dem._core.Engine: flow field, fluid switches, the
// horizontal hold, the fluid loads of the last step, stations and placement at the draft.
// No physics here (engine/fluid_step.hpp, engine/flow_field.hpp; docs/fluid_forces.md).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <set>
#include <string>

#include "bindings/array_input.hpp"
#include "engine/engine.hpp"

namespace py = pybind11;
namespace fd = floejam::dem;

namespace {

using DArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// Read-only zero-copy (rows, 3) view of a fluid column; zeros while no step has filled it.
py::array fluid_column(const fd::Engine& e, const fd::Column<double>& c) {
  const py::ssize_t n = static_cast<py::ssize_t>(e.bodies().size());
  const py::ssize_t w = static_cast<py::ssize_t>(c.width());
  std::vector<py::ssize_t> shape = w == 1 ? std::vector<py::ssize_t>{n} : std::vector<py::ssize_t>{n, w};
  if (static_cast<py::ssize_t>(c.rows()) != n || n == 0 || c.data() == nullptr) {
    py::array_t<double> z(shape);
    std::fill(z.mutable_data(), z.mutable_data() + z.size(), 0.0);
    return std::move(z);
  }
  std::vector<py::ssize_t> strides = w == 1 ? std::vector<py::ssize_t>{sizeof(double)}
                                            : std::vector<py::ssize_t>{w * (py::ssize_t)sizeof(double), sizeof(double)};
  auto* holder = new std::shared_ptr<double[]>(c.buffer());
  py::capsule owner(holder, [](void* p) { delete static_cast<std::shared_ptr<double[]>*>(p); });
  py::array a(py::dtype::of<double>(), shape, strides, c.data(), owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

DArray section_values(const char* name, const py::object& v, py::ssize_t n) {
  DArray out(n);
  if (py::isinstance<py::float_>(v) || py::isinstance<py::int_>(v)) {
    std::fill(out.mutable_data(), out.mutable_data() + n, v.cast<double>());
    return out;
  }
  DArray a = DArray::ensure(v);
  if (!a || a.ndim() != 1 || a.shape(0) != n)
    throw py::value_error(std::string(name) + ": expected a number or an array of shape (" + std::to_string(n) + ",)");
  return a;
}

const char* convention_name(floejam::dem::fluid::DragConvention c) {
  return c == floejam::dem::fluid::DragConvention::kStandard ? "standard" : "seed_eq5";
}
const char* regime_name(floejam::dem::fluid::AddedMassRegime r) {
  return r == floejam::dem::fluid::AddedMassRegime::kDeep ? "deep" : "shallow";
}

py::dict settings_dict(const fd::FluidSettings& s) {
  const auto& k = s.kernel;
  py::dict d;
  d["enabled"] = s.enabled;
  d["buoyancy"] = k.buoyancy;
  d["drag"] = k.drag;
  d["rotational_drag"] = k.rotational_drag;
  d["added_mass"] = k.added_mass;
  d["radiation_damping"] = k.radiation_damping;
  d["radiation_damping_scale"] = k.radiation_damping_scale;
  d["froude_krylov"] = k.froude_krylov;
  d["level_hydrostatics"] = k.level_hydrostatics;
  d["vertical_water_velocity"] = s.vertical_water_velocity;
  d["shielding"] = s.shielding;
  d["update_interval"] = s.update_interval;
  d["drag_convention"] = convention_name(k.drag_convention);
  d["added_mass_regime"] = regime_name(k.added_mass_regime);
  d["water_density_kg_m3"] = k.water_density_kg_m3;
  d["cd_normal"] = k.drag_coefficients.normal;
  d["cd_tangential"] = k.drag_coefficients.tangential;
  d["gravity_m_s2"] = k.gravity_m_s2;
  return d;
}

}  // namespace

void bind_engine_fluid(py::module_& m) {
  auto cls = py::reinterpret_borrow<py::class_<fd::Engine>>(m.attr("Engine"));
  cls.def("set_centerline",
          [](fd::Engine& e, const py::object& points_xy) {
            DArray p = DArray::ensure(points_xy);
            if (!p || p.ndim() != 2 || p.shape(1) != 2) throw py::value_error("points_xy: expected an (P, 2) array");
            e.set_centerline(p.shape(0), p.data());
          },
          py::arg("points_xy"),
          "The channel centerline as a polyline; station = arc length from the first point.");
  cls.def("set_flow_window",
          [](fd::Engine& e, double t0_s, double t1_s, const py::object& station_m, const py::object& stage0_m,
             const py::object& stage1_m, const py::object& velocity0_m_s, const py::object& velocity1_m_s) {
            DArray st = DArray::ensure(station_m);
            if (!st || st.ndim() != 1) throw py::value_error("station_m: expected a 1-D array");
            const py::ssize_t n = st.shape(0);
            DArray h0 = section_values("stage0_m", stage0_m, n), h1 = section_values("stage1_m", stage1_m, n);
            DArray u0 = section_values("velocity0_m_s", velocity0_m_s, n);
            DArray u1 = section_values("velocity1_m_s", velocity1_m_s, n);
            e.set_flow_window(t0_s, t1_s, n, st.data(), h0.data(), h1.data(), u0.data(), u1.data());
          },
          py::arg("t0_s"), py::arg("t1_s"), py::arg("station_m"), py::arg("stage0_m"), py::arg("stage1_m"),
          py::arg("velocity0_m_s"), py::arg("velocity1_m_s"),
          "Section stage and velocity at the start (t0) and end (t1) of the coupling window, linear in time "
          "between; before t0 / after t1 the values at t0 / t1 with zero time rates.");
  cls.def("set_fluid",
          [](fd::Engine& e, py::kwargs kw) {
            static const std::set<std::string> known = {
                "enabled", "buoyancy", "drag", "rotational_drag", "added_mass", "radiation_damping",
                "radiation_damping_scale", "froude_krylov", "vertical_water_velocity", "shielding",
                "drag_convention", "added_mass_regime", "water_density_kg_m3", "cd_normal", "cd_tangential",
                "level_hydrostatics", "update_interval"};
            fd::FluidSettings s = e.fluid().settings();
            s.enabled = true;
            auto& k = s.kernel;
            for (auto item : kw) {
              const std::string key = py::str(item.first);
              const py::handle v = item.second;
              if (!known.count(key)) {
                std::string list;
                for (const auto& q : known) list += (list.empty() ? "" : ", ") + q;
                throw py::value_error("set_fluid: unknown setting '" + key + "'; known: " + list);
              }
              if (key == "enabled") s.enabled = v.cast<bool>();
              else if (key == "buoyancy") k.buoyancy = v.cast<bool>();
              else if (key == "drag") k.drag = v.cast<bool>();
              else if (key == "rotational_drag") k.rotational_drag = v.cast<bool>();
              else if (key == "added_mass") k.added_mass = v.cast<bool>();
              else if (key == "radiation_damping") k.radiation_damping = v.cast<bool>();
              else if (key == "radiation_damping_scale") k.radiation_damping_scale = v.cast<double>();
              else if (key == "froude_krylov") k.froude_krylov = v.cast<bool>();
              else if (key == "level_hydrostatics") k.level_hydrostatics = v.cast<bool>();
              else if (key == "update_interval") {
                if (py::isinstance<py::bool_>(v) || !py::isinstance<py::int_>(v))
                  throw py::value_error("set_fluid: update_interval must be a whole number of steps (int)");
                const long long u = v.cast<long long>();
                if (u < 1 || u > 10000)
                  throw py::value_error("set_fluid: update_interval must be from 1 to 10000 steps, got " + std::to_string(u));
                s.update_interval = static_cast<int>(u);
              }
              else if (key == "vertical_water_velocity") s.vertical_water_velocity = v.cast<bool>();
              else if (key == "shielding") s.shielding = v.cast<bool>();
              else if (key == "water_density_kg_m3") k.water_density_kg_m3 = v.cast<double>();
              else if (key == "cd_normal") k.drag_coefficients.normal = v.cast<double>();
              else if (key == "cd_tangential") k.drag_coefficients.tangential = v.cast<double>();
              else if (key == "drag_convention") {
                const std::string c = v.cast<std::string>();
                if (c == "standard") k.drag_convention = floejam::dem::fluid::DragConvention::kStandard;
                else if (c == "seed_eq5") k.drag_convention = floejam::dem::fluid::DragConvention::kSeedEq5;
                else throw py::value_error("set_fluid: drag_convention '" + c + "' unknown; known: standard, seed_eq5");
              } else if (key == "added_mass_regime") {
                const std::string c = v.cast<std::string>();
                if (c == "deep") k.added_mass_regime = floejam::dem::fluid::AddedMassRegime::kDeep;
                else if (c == "shallow") k.added_mass_regime = floejam::dem::fluid::AddedMassRegime::kShallow;
                else throw py::value_error("set_fluid: added_mass_regime '" + c + "' unknown; known: deep, shallow");
              }
            }
            e.set_fluid(s);
          },
          "Turns the fluid forces on (or off with enabled=False) and sets their switches; settings not named "
          "keep their values. See fluid_settings() for the names.");
  cls.def("fluid_settings", [](const fd::Engine& e) { return settings_dict(e.fluid().settings()); });
  cls.def_property_readonly(
      "fluid_interval_used", [](const fd::Engine& e) { return e.fluid_interval_used(); },
      "Steps between fluid evaluations in the last run: the update_interval setting, capped at 5 % of the "
      "fluid modes' stable step (1 with the fluid off or before a run).");
  cls.def("set_horizontal_hold", &fd::Engine::set_horizontal_hold, py::arg("hold"),
          "While held, floes move only vertically and do not turn about their own axis (spin-up).");
  cls.def_property_readonly("horizontal_hold", [](const fd::Engine& e) { return e.fluid().hold(); });
  cls.def_property_readonly("fluid_forces", [](const fd::Engine& e) { return fluid_column(e, e.fluid().force); },
                            "Fluid force on each floe at the last force evaluation (N, 3), explicit terms.");
  cls.def_property_readonly("fluid_torques", [](const fd::Engine& e) { return fluid_column(e, e.fluid().torque); },
                            "Fluid moment about each floe's centre at the last force evaluation (N, 3).");
  cls.def_property_readonly("fluid_drag_forces",
                            [](const fd::Engine& e) { return fluid_column(e, e.fluid().drag_force); },
                            "The drag part of fluid_forces (N, 3).");
  cls.def("floe_stations",
          [](fd::Engine& e) {
            const py::ssize_t n = static_cast<py::ssize_t>(e.bodies().size());
            py::array_t<double> s(n), o(n);
            e.floe_stations(s.mutable_data(), o.mutable_data());
            return py::make_tuple(s, o);
          },
          "(station_m (N,), offset_m (N,)) of every floe at its current position (offset positive to the right looking downstream, as floejam.dem.channel).");
  cls.def("place_at_draft",
          [](fd::Engine& e, const py::object& indices) {
            if (indices.is_none()) {
              e.place_at_draft(0, nullptr);
              return;
            }
            auto idx = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(indices);
            if (!idx || idx.ndim() != 1) throw py::value_error("indices: expected a 1-D array of integers");
            e.place_at_draft(idx.shape(0), idx.data());
          },
          py::arg("indices") = py::none(),
          "Moves floes vertically to the equilibrium draft of a level floe under the local stage.");
}
