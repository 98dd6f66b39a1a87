#include "layerscope/reports/format.hpp"

#include <fmt/format.h>

#include <cmath>

namespace layerscope::reports {

std::string num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{}", v);
}
std::string num(const std::optional<double>& v) {
  return v ? num(*v) : "";
}
std::string sig(double v, int digits) {
  if (!std::isfinite(v)) return num(v);
  return fmt::format("{:.{}g}", v, digits);
}
std::string sig(const std::optional<double>& v, int digits) {
  return v ? sig(*v, digits) : "-";
}

ordered_json jnum(double v) {
  return std::isfinite(v) ? ordered_json(v) : ordered_json(nullptr);
}
ordered_json jnum(const std::optional<double>& v) {
  return v ? jnum(*v) : ordered_json(nullptr);
}

ordered_json summary_json(const std::string& name, const Summary& s) {
  ordered_json p = ordered_json::object();
  for (const auto& q : s.percentiles)
    p[fmt::format("p{:g}", q.p)] = jnum(q.value_um);
  return {{"map", name},
          {"valid_pixels", s.valid_pixels},
          {"total_pixels", s.total_pixels},
          {"pixel_size_um", jnum(s.pixel_size_um)},
          {"mean_um", jnum(s.mean_um)},
          {"variance_um2", jnum(s.variance_um2)},
          {"sample_variance_um2", jnum(s.sample_variance_um2)},
          {"std_um", jnum(s.std_um)},
          {"skewness_g1", jnum(s.skewness_g1)},
          {"skewness_G1", jnum(s.skewness_G1)},
          {"min_um", jnum(s.min_um)},
          {"max_um", jnum(s.max_um)},
          {"percentiles_um", p},
          {"coverage", jnum(s.coverage)},
          {"coverage_threshold_um", jnum(s.coverage_threshold_um)},
          {"coverage_threshold_rule", s.coverage_threshold_rule},
          {"median_uncertainty_um", jnum(s.median_uncertainty_um)},
          {"nominal_thickness_um", jnum(s.nominal_thickness_um)},
          {"packing_fraction", jnum(s.packing_fraction)}};
}

std::vector<std::string> summary_csv_header(const Summary& example) {
  std::vector<std::string> h = {"map",
                                "valid_pixels",
                                "total_pixels",
                                "pixel_size_um",
                                "mean_um",
                                "variance_um2",
                                "sample_variance_um2",
                                "std_um",
                                "skewness_g1",
                                "skewness_G1",
                                "min_um",
                                "max_um"};
  for (const auto& q : example.percentiles)
    h.push_back(fmt::format("p{:g}_um", q.p));
  for (const char* c : {"coverage", "coverage_threshold_um", "coverage_threshold_rule",
                        "median_uncertainty_um", "nominal_thickness_um", "packing_fraction"}) {
    h.emplace_back(c);
  }
  return h;
}

std::vector<std::string> summary_csv_row(const std::string& name, const Summary& s) {
  std::vector<std::string> r = {name,
                                std::to_string(s.valid_pixels),
                                std::to_string(s.total_pixels),
                                num(s.pixel_size_um),
                                num(s.mean_um),
                                num(s.variance_um2),
                                num(s.sample_variance_um2),
                                num(s.std_um),
                                num(s.skewness_g1),
                                num(s.skewness_G1),
                                num(s.min_um),
                                num(s.max_um)};
  for (const auto& q : s.percentiles)
    r.push_back(num(q.value_um));
  r.push_back(num(s.coverage));
  r.push_back(num(s.coverage_threshold_um));
  r.push_back(s.coverage_threshold_rule);
  r.push_back(num(s.median_uncertainty_um));
  r.push_back(num(s.nominal_thickness_um));
  r.push_back(num(s.packing_fraction));
  return r;
}

std::string join_csv(const std::vector<std::string>& cells) {
  std::string s;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (i) s += ',';
    const auto& c = cells[i];
    if (c.find_first_of(",\"\n") != std::string::npos) {
      s += '"';
      for (char ch : c)
        s += ch == '"' ? std::string("\"\"") : std::string(1, ch);
      s += '"';
    } else {
      s += c;
    }
  }
  return s + "\n";
}

}  // namespace layerscope::reports
