// `import layerscope`: the C++ libraries for Python (docs/python.md). Arrays cross without a copy
// where the layout allows (a LayerMap's grids are views that keep the map alive); results that the
// CLI writes as JSON come back as the same dicts (parsed from the same JSON writers).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <toml++/toml.h>

#include <sstream>

#include "layerscope/compare.hpp"
#include "layerscope/dem/depth.hpp"
#include "layerscope/error.hpp"
#include "layerscope/psd.hpp"
#include "layerscope/reports/compare.hpp"
#include "layerscope/reports/format.hpp"
#include "layerscope/reports/tables.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"
#include "layerscope/washboard.hpp"
#include "layerscope/xray/config.hpp"
#include "layerscope/xray/inversion.hpp"

namespace py = pybind11;
using namespace layerscope;

namespace {

py::object json_to_py(const reports::ordered_json& j) {
  return py::module_::import("json").attr("loads")(
      j.dump(-1, ' ', false, reports::ordered_json::error_handler_t::replace));
}

/// A read-only-shape view of a grid owned by the map `owner` (no copy).
template <class Grid>
py::array grid_view(Grid& g, py::handle owner) {
  using T = typename Grid::Scalar;
  return py::array_t<T>(
      {g.rows(), g.cols()},
      {static_cast<py::ssize_t>(sizeof(T)) * g.cols(), static_cast<py::ssize_t>(sizeof(T))},
      g.data(), owner);
}

/// A 2-D C-contiguous array of exactly type T, copied into a grid; TypeError otherwise (no silent
/// conversion of dtype or layout).
template <class Grid>
Grid grid_from(const py::array& a, const char* what) {
  using T = typename Grid::Scalar;
  if (!py::isinstance<py::array_t<T>>(a) || a.ndim() != 2 || !(a.flags() & py::array::c_style)) {
    throw py::type_error(std::string(what) + ": expected a 2-D C-contiguous numpy array of " +
                         (sizeof(T) == 4 ? "float32" : "uint8") + ", got " +
                         py::str(a.dtype()).cast<std::string>() + " with " +
                         std::to_string(a.ndim()) + " dimension(s)" +
                         (a.flags() & py::array::c_style ? "" : ", not C-contiguous") +
                         " (np.ascontiguousarray(x, dtype=...) makes one)");
  }
  Grid g(a.shape(0), a.shape(1));
  std::memcpy(g.data(), a.data(), sizeof(T) * static_cast<std::size_t>(g.size()));
  return g;
}

/// A 1-D float64 array as a vector; TypeError for another dtype or rank.
std::vector<double> vector_from(const py::array& a, const char* what) {
  if (!py::isinstance<py::array_t<double>>(a) || a.ndim() != 1)
    throw py::type_error(std::string(what) + ": expected a 1-D numpy array of float64");
  const auto v = a.unchecked<double, 1>();
  std::vector<double> out(static_cast<std::size_t>(v.shape(0)));
  for (py::ssize_t i = 0; i < v.shape(0); ++i)
    out[static_cast<std::size_t>(i)] = v(i);
  return out;
}

LayerMap checked(LayerMap m) {
  validate_layer_map(m, m.name);
  return m;
}

py::dict spectrum_dict(const Spectrum1D& s) {
  std::vector<double> lo, hi, c, var, dens, noise;
  std::vector<std::size_t> cells;
  for (const auto& b : s.bins) {
    lo.push_back(b.f_lo_per_mm);
    hi.push_back(b.f_hi_per_mm);
    c.push_back(b.f_centre_per_mm);
    cells.push_back(b.cells);
    var.push_back(b.variance_um2);
    dens.push_back(b.density_um2_mm);
    noise.push_back(b.noise_variance_um2);
  }
  py::dict d;
  d["f_lo_per_mm"] = py::array(py::cast(lo));
  d["f_hi_per_mm"] = py::array(py::cast(hi));
  d["f_centre_per_mm"] = py::array(py::cast(c));
  d["cells"] = py::array(py::cast(cells));
  d["variance_um2"] = py::array(py::cast(var));
  d["density_um2_mm"] = py::array(py::cast(dens));
  d["noise_variance_um2"] = py::array(py::cast(noise));
  d["below_variance_um2"] = s.below_variance_um2;
  d["beyond_variance_um2"] = s.beyond_variance_um2;
  d["total_variance_um2"] = s.total_variance_um2;
  d["half_angle_deg"] = s.half_angle_deg;
  return d;
}

/// A Python dict (nested dicts, lists, numbers, strings, booleans) as TOML text.
toml::table toml_of(const py::dict& d);
toml::array toml_array_of(const py::list& l) {
  toml::array a;
  for (const auto& v : l) {
    if (py::isinstance<py::bool_>(v))
      a.push_back(v.cast<bool>());
    else if (py::isinstance<py::int_>(v))
      a.push_back(v.cast<std::int64_t>());
    else if (py::isinstance<py::float_>(v))
      a.push_back(v.cast<double>());
    else if (py::isinstance<py::str>(v))
      a.push_back(v.cast<std::string>());
    else if (py::isinstance<py::dict>(v))
      a.push_back(toml_of(v.cast<py::dict>()));
    else
      throw py::type_error("config: unsupported value in a list");
  }
  return a;
}
toml::table toml_of(const py::dict& d) {
  toml::table t;
  for (const auto& [k, v] : d) {
    const std::string key = py::str(k).cast<std::string>();
    if (py::isinstance<py::bool_>(v))
      t.insert(key, v.cast<bool>());
    else if (py::isinstance<py::int_>(v))
      t.insert(key, v.cast<std::int64_t>());
    else if (py::isinstance<py::float_>(v))
      t.insert(key, v.cast<double>());
    else if (py::isinstance<py::str>(v))
      t.insert(key, v.cast<std::string>());
    else if (py::isinstance<py::dict>(v))
      t.insert(key, toml_of(v.cast<py::dict>()));
    else if (py::isinstance<py::list>(v))
      t.insert(key, toml_array_of(v.cast<py::list>()));
    else
      throw py::type_error("config: unsupported value for key '" + key + "'");
  }
  return t;
}

xray::XrayConfig xray_config(const py::object& config) {
  if (py::isinstance<py::dict>(config)) {
    std::ostringstream s;
    s << toml_of(config.cast<py::dict>());
    return xray::parse_xray_config(s.str(), "(dict)");
  }
  return xray::load_xray_config(py::str(config).cast<std::string>());
}

py::dict info_dict(const LayerInfo& i) {
  py::dict d;
  d["source"] = to_string(i.source);
  d["material"] = i.material;
  d["nominal_thickness_um"] = i.nominal_thickness_um;
  d["traverse_mm_s"] = i.traverse_mm_s;
  d["roller_rpm"] = i.roller_rpm;
  d["roller_diameter_mm"] = i.roller_diameter_mm;
  d["runout_um"] = i.runout_um;
  d["provenance"] = i.provenance;
  d["parameters"] = i.parameters;
  return d;
}

}  // namespace

PYBIND11_MODULE(layerscope, m) {
  m.doc() =
      "layerscope: effective-depth maps of powder layers (metrics, PSD, washboard, X-ray "
      "inversion, DEM depth, experiment-vs-simulation comparison)";
  m.attr("__version__") = reports::version_json().value("version", "");

  // Exceptions follow the CLI's exit codes: InputError 3, ConfigError 4, AnalysisError 5,
  // OutputError 6, Interrupted 7 (each has .exit_code).
  static py::exception<Error> error(m, "Error", PyExc_RuntimeError);
  static py::exception<InputError> input_error(m, "InputError", error.ptr());
  static py::exception<ConfigError> config_error(m, "ConfigError", error.ptr());
  static py::exception<AnalysisError> analysis_error(m, "AnalysisError", error.ptr());
  static py::exception<OutputError> output_error(m, "OutputError", error.ptr());
  static py::exception<Interrupted> interrupted(m, "Interrupted", error.ptr());
  error.attr("exit_code") = 1;
  input_error.attr("exit_code") = 3;
  config_error.attr("exit_code") = 4;
  analysis_error.attr("exit_code") = 5;
  output_error.attr("exit_code") = 6;
  interrupted.attr("exit_code") = 7;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    } catch (const ConfigError& e) {
      PyErr_SetString(config_error.ptr(), e.what());
    } catch (const AnalysisError& e) {
      PyErr_SetString(analysis_error.ptr(), e.what());
    } catch (const OutputError& e) {
      PyErr_SetString(output_error.ptr(), e.what());
    } catch (const Interrupted& e) {
      PyErr_SetString(interrupted.ptr(), e.what());
    } catch (const Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    }
  });

  py::class_<LayerMap>(
      m, "LayerMap",
      "An effective-depth map: rows = y (transverse), columns = x (spreading), "
      "square pixels of pixel_size_um. Grids are numpy views of the map (no copy); "
      "assigning one copies a 2-D C-contiguous array of the exact dtype.")
      .def(py::init([](const py::array& depth_um, double pixel_size_um,
                       const std::optional<py::array>& uncertainty_um,
                       const std::optional<py::array>& valid, const std::string& name) {
             LayerMap lm;
             lm.name = name;
             lm.depth_um = grid_from<DepthGrid>(depth_um, "depth_um");
             lm.pixel_size_um = pixel_size_um;
             if (uncertainty_um)
               lm.uncertainty_um = grid_from<DepthGrid>(*uncertainty_um, "uncertainty_um");
             if (valid) lm.valid = grid_from<MaskGrid>(*valid, "valid");
             return checked(std::move(lm));
           }),
           py::arg("depth_um"), py::arg("pixel_size_um"), py::arg("uncertainty_um") = py::none(),
           py::arg("valid") = py::none(), py::arg("name") = "layer")
      .def_readwrite("name", &LayerMap::name)
      .def_readwrite("pixel_size_um", &LayerMap::pixel_size_um)
      .def_property(
          "depth_um",
          [](py::object self) { return grid_view(self.cast<LayerMap&>().depth_um, self); },
          [](LayerMap& lm, const py::array& a) {
            auto g = grid_from<DepthGrid>(a, "depth_um");
            if (g.rows() != lm.rows() || g.cols() != lm.cols())
              throw py::value_error("depth_um: shape differs from the map's");
            lm.depth_um = std::move(g);
          })
      .def_property_readonly("uncertainty_um",
                             [](py::object self) -> py::object {
                               auto& lm = self.cast<LayerMap&>();
                               if (!lm.uncertainty_um) return py::none();
                               return grid_view(*lm.uncertainty_um, self);
                             })
      .def_property_readonly("systematic_um",
                             [](py::object self) -> py::object {
                               auto& lm = self.cast<LayerMap&>();
                               if (!lm.systematic_um) return py::none();
                               return grid_view(*lm.systematic_um, self);
                             })
      .def_property_readonly(
          "valid", [](py::object self) { return grid_view(self.cast<LayerMap&>().valid, self); })
      .def_property_readonly("attributes", [](const LayerMap& lm) { return info_dict(lm.info); })
      .def_property_readonly(
          "shape", [](const LayerMap& lm) { return py::make_tuple(lm.rows(), lm.cols()); })
      .def("__repr__", [](const LayerMap& lm) {
        return "<layerscope.LayerMap '" + lm.name + "' " + std::to_string(lm.rows()) + "x" +
               std::to_string(lm.cols()) + " px at " + reports::format_number(lm.pixel_size_um) +
               " um>";
      });

  m.def(
      "read_maps",
      [](const std::string& spec, double pixel_size_um) {
        LoadOptions o;
        o.fallback_pixel_size_um = pixel_size_um;
        return load_maps(spec, o);
      },
      py::arg("spec"), py::arg("pixel_size_um") = 0.0,
      "Every map of 'file.h5', 'file.h5:layer' or a float TIFF (pixel_size_um > 0 overrides the "
      "TIFF's tags).");
  m.def(
      "read_map",
      [](const std::string& spec, double pixel_size_um) {
        LoadOptions o;
        o.fallback_pixel_size_um = pixel_size_um;
        auto maps = load_maps(spec, o);
        if (maps.size() != 1)
          throw InputError(spec + ": holds " + std::to_string(maps.size()) +
                           " layers; name one as 'file.h5:layer' or use read_maps");
        return std::move(maps[0]);
      },
      py::arg("spec"), py::arg("pixel_size_um") = 0.0, "The one map of a file or 'file.h5:layer'.");
  m.def(
      "write_map",
      [](const std::string& path, const py::object& maps, bool force) {
        std::vector<LayerMap> v;
        if (py::isinstance<LayerMap>(maps))
          v.push_back(maps.cast<LayerMap>());
        else
          v = maps.cast<std::vector<LayerMap>>();
        const std::string ext = fs::path(path).extension().string();
        if (ext == ".tif" || ext == ".tiff") {
          if (v.size() != 1) throw OutputError(path + ": a TIFF holds one map");
          write_map_tiff(path, v[0], force);
        } else {
          write_layers_h5(path, v, force);
        }
      },
      py::arg("path"), py::arg("maps"), py::arg("force") = false,
      "Writes maps to an HDF5 layer file, or one map to a float32 TIFF (by extension); atomic, "
      "refuses an existing file unless force.");
  m.def(
      "metrics",
      [](const LayerMap& lm, std::optional<double> nominal_um,
         std::optional<double> coverage_threshold_um, double k_sigma,
         std::optional<std::vector<double>> percentiles) {
        SummaryOptions o;
        o.nominal_thickness_um = nominal_um;
        o.coverage.threshold_um = coverage_threshold_um;
        o.coverage.k_sigma = k_sigma;
        if (percentiles) o.percentiles = *percentiles;
        Summary s;
        {
          py::gil_scoped_release release;
          s = summarize(lm, o);
        }
        return json_to_py(reports::summary_json(lm.name, s));
      },
      py::arg("map"), py::arg("nominal_um") = py::none(),
      py::arg("coverage_threshold_um") = py::none(), py::arg("k_sigma") = 3.0,
      py::arg("percentiles") = py::none(),
      "Summary statistics: the dict of one entry of `layerscope metrics --json`'s 'layers'.");
  m.def(
      "psd",
      [](const LayerMap& lm, const std::string& detrend, const std::string& window,
         int bins_per_decade, double half_angle_deg) {
        PsdOptions o;
        if (detrend == "plane")
          o.detrend = Detrend::plane;
        else if (detrend != "mean")
          throw ConfigError("detrend: expected mean or plane");
        if (window == "hann")
          o.window = Window::hann;
        else if (window != "none")
          throw ConfigError("window: expected none or hann");
        PsdSpectra s;
        Psd2D p;
        {
          py::gil_scoped_release release;
          p = psd_2d(lm, o);
          s = psd_spectra(p, log_bins(p, bins_per_decade), half_angle_deg);
        }
        py::dict d;
        d["radial"] = spectrum_dict(s.radial);
        d["spreading_wedge"] = spectrum_dict(s.spreading);
        d["transverse_wedge"] = spectrum_dict(s.transverse);
        d["variance_um2"] = p.variance_um2;
        d["noise_corrected_variance_um2"] = s.noise_corrected_variance_um2;
        return d;
      },
      py::arg("map"), py::arg("detrend") = "mean", py::arg("window") = "none",
      py::arg("bins_per_decade") = 8, py::arg("half_angle_deg") = 15.0,
      "Radial and wedge-integrated PSD (as `layerscope psd`): per region, arrays of bin edges and "
      "centres (1/mm), cells, band variance (um^2), density (um^2 mm), noise share.");
  m.def(
      "washboard_predict",
      [](double traverse_mm_s, double rpm, double runout_um, double packing_fraction,
         int harmonics) {
        const WashboardInput in{traverse_mm_s, rpm, runout_um, packing_fraction, harmonics};
        return json_to_py(reports::washboard_json(in, predict_washboard(in)));
      },
      py::arg("traverse_mm_s"), py::arg("rpm"), py::arg("runout_um"), py::arg("packing_fraction"),
      py::arg("harmonics") = 3, "Washboard period, frequency and amplitude from roller runout.");
  m.def(
      "washboard_find",
      [](const LayerMap& lm, double traverse_mm_s, double rpm, double runout_um,
         double packing_fraction, double half_angle_deg) {
        const WashboardInput in{traverse_mm_s, rpm, runout_um, packing_fraction, 3};
        WashboardDetection d;
        {
          py::gil_scoped_release release;
          d = detect_washboard(psd_2d(lm), in, half_angle_deg);
        }
        return json_to_py(reports::detection_json(d));
      },
      py::arg("map"), py::arg("traverse_mm_s"), py::arg("rpm"), py::arg("runout_um"),
      py::arg("packing_fraction"), py::arg("half_angle_deg") = 15.0,
      "The washboard's band variance in the map against the prediction.");
  m.def(
      "cdf_band",
      [](const std::vector<LayerMap>& maps, double band_sigma) {
        LayerSetOptions o;
        o.band_sigma = band_sigma;
        LayerSetStats s;
        {
          py::gil_scoped_release release;
          s = summarize_set(maps, {}, o);
        }
        py::dict d = json_to_py(reports::set_json(s)).cast<py::dict>();
        std::vector<double> t;
        for (std::size_t i = 0; i < s.grid.count; ++i)
          t.push_back(s.grid.at(i));
        d["t_um"] = py::array(py::cast(t));
        d["cdf_mean"] = py::array(py::cast(s.cdf_mean));
        d["cdf_sd"] = py::array(py::cast(s.cdf_sd));
        d["cdf_lower"] = py::array(py::cast(s.cdf_lower));
        d["cdf_upper"] = py::array(py::cast(s.cdf_upper));
        return d;
      },
      py::arg("maps"), py::arg("band_sigma") = 3.0,
      "Layer-set statistics and the pointwise CDF band (as `metrics --set`), with numpy arrays.");
  m.def(
      "depth_from_particles",
      [](const py::array& x, const py::array& y, const py::array& z, const py::array& r,
         double x0_m, double y0_m, double length_x_m, double length_y_m, double pixel_m,
         int subsample, double period_y_m) {
        dem::SphereSet s;
        s.x = vector_from(x, "x");
        s.y = vector_from(y, "y");
        s.z = vector_from(z, "z");
        s.r = vector_from(r, "r");
        if (s.y.size() != s.x.size() || s.z.size() != s.x.size() || s.r.size() != s.x.size())
          throw py::value_error("x, y, z, r: expected arrays of one length");
        const dem::DepthGridSpec spec{x0_m,    y0_m,      length_x_m, length_y_m,
                                      pixel_m, subsample, period_y_m};
        spec.validate();
        py::gil_scoped_release release;
        return dem::effective_depth_map(s, spec);
      },
      py::arg("x"), py::arg("y"), py::arg("z"), py::arg("r"), py::arg("x0_m"), py::arg("y0_m"),
      py::arg("length_x_m"), py::arg("length_y_m"), py::arg("pixel_m") = 15.5e-6,
      py::arg("subsample") = 16, py::arg("period_y_m") = 0.0,
      "Effective-depth map (um) of spheres (metres, float64 arrays) by vertical ray casting.");
  m.def(
      "invert_stacks",
      [](const py::object& config, const std::vector<std::string>& dark,
         const std::vector<std::string>& baseline, const std::vector<std::string>& sample) {
        const xray::XrayConfig c = xray_config(config);
        xray::InversionReport rep;
        LayerMap lm;
        {
          py::gil_scoped_release release;
          lm = xray::invert_stacks(c, {dark, baseline, sample, true}, rep);
        }
        return lm;
      },
      py::arg("config"), py::arg("dark"), py::arg("baseline"), py::arg("sample"),
      "Dark/baseline/sample stacks to an effective-depth map with uncertainty; config is a path "
      "or a dict of the TOML keys.");
  m.def(
      "compare",
      [](const std::vector<LayerMap>& experiment, const std::vector<LayerMap>& simulation,
         std::optional<std::string> parameter, const std::string& noise, std::size_t bootstrap,
         Eigen::Index block_px, std::uint64_t seed) {
        CompareOptions o;
        o.noise = noise_model_from_string(noise);
        o.bootstrap_resamples = bootstrap;
        o.bootstrap_block_px = block_px;
        o.seed = seed;
        std::string name = parameter.value_or("");
        const std::vector<std::optional<double>> values =
            reports::parameter_values(simulation, name);
        CompareResult r;
        {
          py::gil_scoped_release release;
          r = compare_layers(experiment, simulation, values, name, o);
        }
        py::list layers;
        for (const auto& c : r.layers) {
          py::dict d;
          d["layer"] = c.name;
          d["parameter"] = c.parameter;
          d["w1_um"] = c.raw.w1_um;
          d["ks"] = c.raw.ks;
          d["band_exit"] = c.raw.band_exit;
          if (c.noise_aware) {
            d["w1_um_noise_aware"] = c.noise_aware->w1_um;
            d["ks_noise_aware"] = c.noise_aware->ks;
            d["band_exit_noise_aware"] = c.noise_aware->band_exit;
          }
          d["d_mean_um"] = c.mean_um.value;
          d["d_variance_um2"] = c.variance_um2.value;
          d["d_skewness_g1"] = c.skewness_g1.value;
          d["d_coverage"] = c.coverage.value;
          d["psd_log_rms"] = c.psd_log_rms;
          layers.append(d);
        }
        py::list best;
        for (const auto& b : r.best) {
          py::dict d;
          d["distance"] = b.distance;
          d["parameter"] = b.parameter;
          d["at_edge"] = b.at_edge;
          d["interpolated"] = b.interpolated;
          d["interval_16_84"] = py::make_tuple(b.lower_16, b.upper_84);
          d["member_interval_16_84"] = py::make_tuple(b.member_lower_16, b.member_upper_84);
          best.append(d);
        }
        py::dict out;
        out["parameter"] = name;
        out["noise"] = to_string(r.noise);
        out["pixel_size_um"] = r.pixel_size_um;
        out["layers"] = layers;
        out["best"] = best;
        return out;
      },
      py::arg("experiment"), py::arg("simulation"), py::arg("parameter") = py::none(),
      py::arg("noise") = "sigma-distribution", py::arg("bootstrap") = 200, py::arg("block_px") = 16,
      py::arg("seed") = 1,
      "Experiment against simulation (as `layerscope compare`): per simulated layer the CDF "
      "distances and differences, per distance the best match.");
}
