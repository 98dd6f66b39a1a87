#include "layerscope/xray/forward_model.hpp"

#include <fmt/format.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_interp.h>

#include <cmath>

#include "layerscope/error.hpp"

namespace layerscope::xray {

ForwardModel::ForwardModel(const Spectrum& beam, const Detector& detector, const Material& powder) {
  double norm = 0.0, e_acc = 0.0;
  for (std::size_t k = 0; k < beam.energy_kev.size(); ++k) {
    const double e = beam.energy_kev[k];
    const double w = beam.weight[k] * detector.response(e);
    if (!(w > 0.0)) continue;
    a_.push_back(w);
    mu_.push_back(powder.linear_attenuation_per_cm(e) * 1e-4);  // 1/cm → 1/µm
    norm += w;
    e_acc += w * e;
  }
  if (!(norm > 0.0)) {
    throw ConfigError("no photon reaches the detector: the filters absorb the whole spectrum");
  }
  for (double& a : a_)
    a /= norm;
  mean_energy_kev_ = e_acc / norm;
}

ForwardModel ForwardModel::monochromatic(double mu_per_um) {
  ForwardModel m;
  m.a_ = {1.0};
  m.mu_ = {mu_per_um};
  return m;
}

double ForwardModel::transmission(double t) const {
  double r = 0.0;
  for (std::size_t k = 0; k < a_.size(); ++k)
    r += a_[k] * std::exp(-mu_[k] * t);
  return r;
}

double ForwardModel::dtransmission_dt(double t) const {
  double d = 0.0;
  for (std::size_t k = 0; k < a_.size(); ++k)
    d -= a_[k] * mu_[k] * std::exp(-mu_[k] * t);
  return d;
}

double ForwardModel::local_attenuation_per_um(double t) const {
  return -dtransmission_dt(t) / transmission(t);
}

double ForwardModel::effective_attenuation_per_um(double t) const {
  if (t == 0.0) return local_attenuation_per_um(0.0);
  return -std::log(transmission(t)) / t;
}

struct DepthLut::Impl {
  gsl_interp* interp = nullptr;
  ~Impl() {
    if (interp) gsl_interp_free(interp);
  }
};

DepthLut::DepthLut(const ForwardModel& model, double step_um, double max_um) {
  if (!(step_um > 0.0) || !(max_um > step_um)) {
    throw ConfigError(
        fmt::format("inversion: depth_step_um = {} and depth_max_um = {}; expected "
                    "0 < step < max",
                    step_um, max_um));
  }
  const auto n = static_cast<std::size_t>(std::ceil(max_um / step_um)) + 1;
  t_.resize(n);
  l_.resize(n);
  slope_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    t_[i] = static_cast<double>(i) * step_um;
    l_[i] = -std::log(model.transmission(t_[i]));
    slope_[i] = model.local_attenuation_per_um(t_[i]);
    if (i > 0 && !(l_[i] > l_[i - 1])) {
      throw ConfigError(fmt::format(
          "inversion: T(d) stops decreasing at {} µm (T = {:.3g}); lower inversion.depth_max_um",
          t_[i], std::exp(-l_[i])));
    }
  }
  gsl_set_error_handler_off();
  impl_ = new Impl;
  impl_->interp = gsl_interp_alloc(gsl_interp_steffen, n);
  gsl_interp_init(impl_->interp, l_.data(), t_.data(), n);
}

DepthLut::~DepthLut() {
  delete impl_;
}

double DepthLut::depth_um(double transmission, bool* beyond) const {
  const double l = -std::log(transmission);
  if (beyond) *beyond = false;
  if (l <= 0.0) return l / slope_.front();  // R ≥ 1: extend with the slope at t = 0
  if (l >= l_.back()) {
    if (beyond) *beyond = true;
    return t_.back() + (l - l_.back()) / slope_.back();
  }
  return gsl_interp_eval(impl_->interp, l_.data(), t_.data(), l, nullptr);
}

double DepthLut::slope_per_um(double t) const {
  if (t <= 0.0) return slope_.front();
  if (t >= t_.back()) return slope_.back();
  const double step = t_[1] - t_[0];
  const auto i = static_cast<std::size_t>(t / step);
  const double f = t / step - static_cast<double>(i);
  return slope_[i] + f * (slope_[std::min(i + 1, slope_.size() - 1)] - slope_[i]);
}

}  // namespace layerscope::xray
