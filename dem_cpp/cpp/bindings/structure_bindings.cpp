// Engine methods for the structures of the seed law (piers, bed/bank triangles) and the pier
// loads, added to the Engine class of module.cpp. No physics here.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <sstream>

#include "engine/engine.hpp"

namespace py = pybind11;
namespace fd = floejam::dem;

namespace {

using DArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

DArray per_pier(const char* name, const py::object& v, py::ssize_t n) {
  if (py::isinstance<py::float_>(v) || py::isinstance<py::int_>(v)) {
    DArray a(n);
    auto m = a.mutable_unchecked<1>();
    for (py::ssize_t i = 0; i < n; ++i) m(i) = v.cast<double>();
    return a;
  }
  DArray a = DArray::ensure(v);
  if (!a || a.ndim() != 1 || a.shape(0) != n)
    throw py::value_error(std::string(name) + ": expected a number or an array of shape (" + std::to_string(n) + ",)");
  return a;
}

py::array_t<double> rows(const std::vector<double>& v, py::ssize_t n, py::ssize_t w) {
  py::array_t<double> a(w == 0 ? std::vector<py::ssize_t>{n} : std::vector<py::ssize_t>{n, w});
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

// The last force evaluation on n structures (piers or plates), each n x 3.
py::dict last_loads(const std::vector<double>& force, const std::vector<double>& moment) {
  const py::ssize_t n = static_cast<py::ssize_t>(force.size() / 3);
  py::dict d;
  d["force_N"] = rows(force, n, 3);
  d["moment_Nm"] = rows(moment, n, 3);
  return d;
}

// A load window as a dict; a window that keeps the peak (the plates') adds the force vector at
// it after the largest |force|, and the impulse of |force| after the impulse.
py::dict window_dict(const fd::LoadWindowReport& w) {
  const py::ssize_t n = static_cast<py::ssize_t>(w.max_force_N.size());
  py::dict d;
  d["mean_force_N"] = rows(w.mean_force_N, n, 3);
  d["max_force_N"] = rows(w.max_force_N, n, 0);
  if (w.keeps_peak) d["peak_force_N"] = rows(w.peak_force_N, n, 3);
  d["impulse_Ns"] = rows(w.impulse_Ns, n, 3);
  if (w.keeps_peak) d["magnitude_impulse_Ns"] = rows(w.magnitude_impulse_Ns, n, 0);
  d["max_moment_Nm"] = rows(w.max_moment_Nm, n, 0);
  d["duration_s"] = w.duration_s;
  return d;
}

}  // namespace

void bind_structures(py::module_& m) {
  auto cls = py::reinterpret_borrow<py::class_<fd::Engine>>(m.attr("Engine"));
  cls.def("add_piers",
          [](fd::Engine& e, py::object centres_xy, py::object radius_m, py::object z_bed_m, py::object z_top_m) {
            DArray c = DArray::ensure(centres_xy);
            if (!c || c.ndim() != 2 || c.shape(1) != 2)
              throw py::value_error("centres_xy: expected an array of shape (P, 2)");
            const py::ssize_t n = c.shape(0);
            DArray r = per_pier("radius_m", radius_m, n);
            DArray zb = per_pier("z_bed_m", z_bed_m, n);
            DArray zt = per_pier("z_top_m", z_top_m, n);
            e.add_piers(n, c.data(), r.data(), zb.data(), zt.data());
          },
          py::arg("centres_xy"), py::arg("radius_m"), py::arg("z_bed_m"), py::arg("z_top_m"),
          "Vertical piers from z_bed_m to z_top_m (scalars broadcast); needs the seed law.");
  cls.def("add_triangles",
          [](fd::Engine& e, py::object vertices) {
            DArray v = DArray::ensure(vertices);
            if (!v || v.ndim() != 3 || v.shape(1) != 3 || v.shape(2) != 3)
              throw py::value_error("vertices: expected an array of shape (T, 3, 3)");
            e.add_triangles(v.shape(0), v.data());
          },
          py::arg("vertices"), "Bed/bank triangles (T, 3, 3); needs the seed law.");
  cls.def("add_plate",
          [](fd::Engine& e, py::object vertices, py::object base) {
            DArray v = DArray::ensure(vertices);
            if (!v || v.ndim() != 3 || v.shape(1) != 3 || v.shape(2) != 3)
              throw py::value_error("vertices: expected an array of shape (T, 3, 3)");
            DArray b = DArray::ensure(base);
            if (!b || b.ndim() != 1 || b.shape(0) != 3) throw py::value_error("base: expected 3 numbers (x, y, z)");
            return e.add_plate(v.shape(0), v.data(), b.data());
          },
          py::arg("vertices"), py::arg("base"),
          "A plate (boom or gate) of triangles (T, 3, 3) that floes contact with the pier friction; its loads are "
          "summed as one structure, the overturning moment taken about `base` (3,). Returns the plate's index; "
          "needs the seed law.");
  cls.def_property_readonly("n_plates", [](const fd::Engine& e) { return e.structures().plates.count(); });
  cls.def("plate_loads",
          [](const fd::Engine& e) { return last_loads(e.structures().plates.force, e.structures().plates.moment); },
          "Last force evaluation: force on each plate (Q, 3) and moment about its base (Q, 3).");
  cls.def("plate_load_window",
          [](fd::Engine& e, bool reset) { return window_dict(e.plate_load_window(reset)); },
          py::arg("reset") = true,
          "Plate loads accumulated since the last reset: mean force, largest |force| and the force vector at that "
          "step, impulse (of the vector and of |force|), largest overturning moment, duration.");
  cls.def_property_readonly("n_piers", [](const fd::Engine& e) { return e.structures().piers.size(); });
  cls.def_property_readonly("n_triangles", [](const fd::Engine& e) { return e.structures().triangles.size(); });
  cls.def("pier_loads",
          [](const fd::Engine& e) { return last_loads(e.structures().pier_force, e.structures().pier_moment); },
          "Last force evaluation: force on each pier (P, 3) and moment about its base at the bed (P, 3).");
  cls.def("pier_load_window",
          [](fd::Engine& e, bool reset) { return window_dict(e.pier_load_window(reset)); },
          py::arg("reset") = true,
          "Pier loads accumulated since the last reset: mean force, largest |force|, impulse, largest "
          "overturning moment, duration.");
  cls.def(
      "structure_contacts",
      [](const fd::Engine& e) {
        const auto& per_body = e.structures().per_body;
        const auto& ids = e.bodies().id;
        py::ssize_t n = 0;
        for (const auto& hist : per_body) n += static_cast<py::ssize_t>(hist.size());
        py::array_t<std::int64_t> id(n);
        py::array_t<std::int32_t> kind(n), index(n);
        py::array_t<double> force({n, py::ssize_t(3)}), at({n, py::ssize_t(3)});
        auto pi = id.mutable_unchecked<1>();
        auto pk = kind.mutable_unchecked<1>();
        auto px = index.mutable_unchecked<1>();
        auto pf = force.mutable_unchecked<2>();
        auto pa = at.mutable_unchecked<2>();
        py::ssize_t r = 0;
        for (std::size_t i = 0; i < per_body.size(); ++i)
          for (const auto& c : per_body[i]) {
            pi(r) = ids[i];
            pk(r) = c.kind;
            px(r) = c.index;
            for (int d = 0; d < 3; ++d) {
              pf(r, d) = c.force[d];
              pa(r, d) = c.at[d];
            }
            ++r;
          }
        py::dict d;
        d["id"] = id;
        d["kind"] = kind;
        d["index"] = index;
        d["force_on_floe_N"] = force;
        d["point_m"] = at;
        return d;
      },
      "Floe-structure contacts of the seed law at the last force evaluation: the floe's id, the "
      "structure's kind (0 plane wall, 1 pier, 2 triangle of the bed, the banks or a plate) and index, "
      "the force on the floe (n, 3) and the contact point (n, 3).");
  cls.def("set_pier_series_interval", &fd::Engine::set_pier_series_interval, py::arg("steps"),
          "Record the pier loads every `steps` steps (0: off).");
  cls.def("take_pier_series",
          [](fd::Engine& e, py::object pier) {
            const std::vector<double> s = e.take_pier_series();
            const py::ssize_t P = static_cast<py::ssize_t>(e.structures().piers.size());
            const py::ssize_t w = 1 + 6 * P;
            const py::ssize_t K = w > 0 ? static_cast<py::ssize_t>(s.size()) / w : 0;
            if (pier.is_none()) return rows(s, K, w);
            const py::ssize_t k = pier.cast<py::ssize_t>();
            if (k < 0 || k >= P) throw py::index_error("pier " + std::to_string(k) + " out of range (" + std::to_string(P) + " piers)");
            std::vector<double> one;
            for (py::ssize_t r = 0; r < K; ++r) {
              one.push_back(s[r * w]);
              for (int c = 0; c < 6; ++c) one.push_back(s[r * w + 1 + 6 * k + c]);
            }
            return rows(one, K, 7);
          },
          py::arg("pier") = py::none(),
          "The recorded series since the last take, and clears it: (K, 1 + 6 P) rows of time, then force (3) "
          "and moment (3) per pier; with `pier`, that pier's (K, 7). Taking it with `pier` clears it too.");
}
