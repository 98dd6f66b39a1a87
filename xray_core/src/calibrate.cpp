#include "layerscope/xray/calibrate.hpp"

#include <fmt/format.h>
#include <gsl/gsl_blas.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_multifit_nlinear.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>

#include "layerscope/error.hpp"
#include "layerscope/xray/budget.hpp"
#include "layerscope/xray/forward_model.hpp"

namespace layerscope::xray {
namespace {

constexpr const char* kFilterKey = "filter.al_um";
constexpr const char* kFilterName = "effective Al filter (calibrated)";

double parse_number(const std::string& cell, const std::string& where) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(cell, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != cell.size() || !std::isfinite(v))
    throw InputError(fmt::format("{}: '{}' is not a finite number", where, cell));
  return v;
}

struct FitData {
  const XrayConfig* base;
  const std::vector<WedgePoint>* wedge;
  const std::vector<std::string>* keys;
};

/// The fit's internal coordinate of a parameter: the take-off angle θ enters the anode's
/// self-absorption as 1/sin θ, which keeps its valley with the filter thickness nearly straight
/// (so that the linearised covariance holds); every other parameter is used as is.
bool is_angle(const std::string& key) {
  return key == "source.take_off_angle_deg";
}
double to_internal(const std::string& key, double v) {
  return is_angle(key) ? 1.0 / std::sin(v * M_PI / 180.0) : v;
}
double from_internal(const std::string& key, double u) {
  return is_angle(key) ? std::asin(1.0 / std::max(u, 1.0 + 1e-12)) * 180.0 / M_PI : u;
}
/// d(value)/d(internal) at the internal coordinate u.
double value_per_internal(const std::string& key, double u) {
  if (!is_angle(key)) return 1.0;
  const double th = from_internal(key, u) * M_PI / 180.0;
  return -std::sin(th) * std::sin(th) / std::cos(th) * 180.0 / M_PI;
}

XrayConfig apply(const FitData& d, const gsl_vector* x) {
  XrayConfig c = *d.base;
  for (std::size_t i = 0; i < d.keys->size(); ++i)
    c = with_parameter(c, (*d.keys)[i], from_internal((*d.keys)[i], gsl_vector_get(x, i)));
  return c;
}

/// Residuals f_i = (R(t_i) − T_i)/σ_i. A parameter outside its physical range (angle outside
/// (0.5, 89.5) deg, a negative thickness) is held at the range's edge.
int residuals(const gsl_vector* x, void* data, gsl_vector* f) {
  const auto& d = *static_cast<FitData*>(data);
  try {
    const XrayConfig c = apply(d, x);
    const ForwardModel m(beam_spectrum(c), c.detector, c.powder);
    for (std::size_t i = 0; i < d.wedge->size(); ++i) {
      const auto& p = (*d.wedge)[i];
      gsl_vector_set(f, i, (m.transmission(p.thickness_um) - p.transmission) / p.sigma);
    }
  } catch (const Error&) {
    return GSL_EDOM;
  }
  return GSL_SUCCESS;
}

}  // namespace

XrayConfig with_parameter(const XrayConfig& c0, const std::string& key, double v) {
  if (key == kFilterKey) {
    XrayConfig c = c0;
    const double t = std::max(0.0, v);
    for (auto& f : c.filters) {
      if (f.material.name == kFilterName) {
        f.thickness_um = t;
        return c;
      }
    }
    Layer al{pure_element(kFilterKey, "Al"), t};
    al.material.name = kFilterName;
    c.filters.push_back(al);
    return c;
  }
  if (key == "source.take_off_angle_deg") return with_input(c0, key, std::clamp(v, 0.5, 89.5));
  return with_input(c0, key, std::max(0.0, v));
}

double parameter_value(const XrayConfig& c, const std::string& key) {
  if (key == kFilterKey) {
    for (const auto& f : c.filters)
      if (f.material.name == kFilterName) return f.thickness_um;
    return 0.0;
  }
  return config_value(c, key);
}

std::vector<WedgePoint> read_step_wedge(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open the step-wedge file", path));
  std::vector<WedgePoint> out;
  std::string line;
  int n = 0;
  bool header = false;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');)
      cells.push_back(cell);
    const std::string where = fmt::format("{}: line {}", path, n);
    if (!header) {
      if (cells != std::vector<std::string>{"thickness_um", "transmission", "sigma"})
        throw InputError(
            fmt::format("{}: expected the header 'thickness_um,transmission,sigma'", where));
      header = true;
      continue;
    }
    if (cells.size() != 3)
      throw InputError(fmt::format("{}: expected 3 cells, found {}", where, cells.size()));
    if (out.size() >= 100000) throw InputError(fmt::format("{}: more than 100000 rows", path));
    WedgePoint p{parse_number(cells[0], where), parse_number(cells[1], where),
                 parse_number(cells[2], where), n};
    if (p.thickness_um < 0) throw InputError(fmt::format("{}: negative thickness", where));
    if (!(p.transmission > 0)) throw InputError(fmt::format("{}: transmission must be > 0", where));
    if (!(p.sigma > 0)) throw InputError(fmt::format("{}: sigma must be > 0", where));
    out.push_back(p);
  }
  if (out.empty()) throw InputError(fmt::format("{}: no data row", path));
  return out;
}

Calibration calibrate(const XrayConfig& c, const std::vector<WedgePoint>& wedge,
                      const std::vector<std::string>& keys) {
  if (keys.empty()) throw ConfigError("calibrate: no parameter to fit");
  std::set<std::string> seen;
  for (const auto& k : keys) {
    if (!seen.insert(k).second) throw ConfigError(fmt::format("calibrate: '{}' given twice", k));
    parameter_value(c, k);  // unknown keys refused here
  }
  const std::size_t n = wedge.size(), p = keys.size();
  if (n < p + 1)
    throw InputError(fmt::format(
        "calibrate: {} step-wedge points for {} parameters; at least {} are needed", n, p, p + 1));
  Calibration r;
  r.keys = keys;
  FitData data{&c, &wedge, &keys};
  gsl_set_error_handler_off();
  gsl_multifit_nlinear_fdf fdf{};
  fdf.f = residuals;
  fdf.df = nullptr;  // finite-difference Jacobian
  fdf.n = n;
  fdf.p = p;
  fdf.params = &data;
  // Central differences with a relative step of 1e-5: the forward model's quadrature is smooth to
  // ~1e-12, and the near-degenerate directions need an accurate Jacobian (forward differences at
  // √ε understate the covariance there).
  gsl_multifit_nlinear_parameters params = gsl_multifit_nlinear_default_parameters();
  params.fdtype = GSL_MULTIFIT_NLINEAR_CTRDIFF;
  params.h_df = 1e-5;
  std::unique_ptr<gsl_multifit_nlinear_workspace, decltype(&gsl_multifit_nlinear_free)> w(
      gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &params, n, p),
      gsl_multifit_nlinear_free);
  std::unique_ptr<gsl_vector, decltype(&gsl_vector_free)> x0(gsl_vector_alloc(p), gsl_vector_free);
  for (std::size_t i = 0; i < p; ++i) {
    r.start.push_back(parameter_value(c, keys[i]));
    gsl_vector_set(x0.get(), i, to_internal(keys[i], r.start.back()));
  }
  if (gsl_multifit_nlinear_init(x0.get(), &fdf, w.get()) != GSL_SUCCESS)
    throw AnalysisError("calibrate: the model cannot be evaluated at the starting values");
  int info = 0;
  const int status =
      gsl_multifit_nlinear_driver(200, 1e-10, 1e-10, 1e-10, nullptr, nullptr, &info, w.get());
  r.converged = status == GSL_SUCCESS;
  r.iterations = gsl_multifit_nlinear_niter(w.get());
  const gsl_vector* x = gsl_multifit_nlinear_position(w.get());
  const gsl_vector* f = gsl_multifit_nlinear_residual(w.get());
  const gsl_matrix* J = gsl_multifit_nlinear_jac(w.get());
  std::unique_ptr<gsl_matrix, decltype(&gsl_matrix_free)> cov(gsl_matrix_alloc(p, p),
                                                              gsl_matrix_free);
  gsl_multifit_nlinear_covar(J, 0.0, cov.get());
  std::vector<double> g(p);  // the covariance back in the parameters' own units (delta method)
  for (std::size_t i = 0; i < p; ++i) {
    const double u = gsl_vector_get(x, i);
    r.value.push_back(from_internal(keys[i], u));
    g[i] = value_per_internal(keys[i], u);
  }
  for (std::size_t i = 0; i < p; ++i) {
    for (std::size_t j = 0; j < p; ++j)
      r.covariance.push_back(g[i] * g[j] * gsl_matrix_get(cov.get(), i, j));
    r.sd.push_back(std::sqrt(r.covariance[i * p + i]));
  }
  for (std::size_t i = 0; i < n; ++i) {
    r.residual.push_back(gsl_vector_get(f, i));
    r.chi2 += r.residual.back() * r.residual.back();
  }
  r.dof = n - p;
  r.fitted = apply(data, x);
  return r;
}

}  // namespace layerscope::xray
