#include "layerscope/reports/format.hpp"

#include <fmt/format.h>

#include <cmath>

#include "layerscope/version.hpp"

namespace layerscope::reports {

ordered_json version_json() {
  return {{"version", kVersion}, {"git_revision", kGitRevision}};
}

std::string csv_preamble(const ordered_json& config, const std::vector<LayerMap>& inputs,
                         const std::string& command_line) {
  std::string s = fmt::format("# layerscope {} ({})\n", kVersion, kGitRevision);
  s += fmt::format("# command: {}\n", command_line);
  s += fmt::format("# config: {}\n",
                   config.dump(-1, ' ', false, ordered_json::error_handler_t::replace));
  for (const auto& m : inputs) {
    auto f = m.info.provenance.find("input_file");
    auto h = m.info.provenance.find("input_sha256");
    if (f != m.info.provenance.end() && h != m.info.provenance.end()) {
      s += fmt::format("# input: {} {} layer={}\n", h->second, f->second, m.name);
    }
  }
  return s;
}

std::string format_number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{}", v);
}
std::string format_number(const std::optional<double>& v) {
  return v ? format_number(*v) : "";
}
std::string format_significant(double v, int digits) {
  if (!std::isfinite(v)) return format_number(v);
  return fmt::format("{:.{}g}", v, digits);
}
std::string format_significant(const std::optional<double>& v, int digits) {
  return v ? format_significant(*v, digits) : "-";
}

ordered_json json_number(double v) {
  return std::isfinite(v) ? ordered_json(v) : ordered_json(nullptr);
}
ordered_json json_number(const std::optional<double>& v) {
  return v ? json_number(*v) : ordered_json(nullptr);
}

ordered_json summary_json(const std::string& name, const Summary& s) {
  ordered_json p = ordered_json::object();
  for (const auto& q : s.percentiles)
    p[fmt::format("p{:g}", q.p)] = json_number(q.value_um);
  return {{"map", name},
          {"valid_pixels", s.valid_pixels},
          {"total_pixels", s.total_pixels},
          {"pixel_size_um", json_number(s.pixel_size_um)},
          {"mean_um", json_number(s.mean_um)},
          {"variance_um2", json_number(s.variance_um2)},
          {"sample_variance_um2", json_number(s.sample_variance_um2)},
          {"std_um", json_number(s.std_um)},
          {"skewness_g1", json_number(s.skewness_g1)},
          {"skewness_G1", json_number(s.skewness_G1)},
          {"min_um", json_number(s.min_um)},
          {"max_um", json_number(s.max_um)},
          {"percentiles_um", p},
          {"coverage", json_number(s.coverage)},
          {"coverage_threshold_um", json_number(s.coverage_threshold_um)},
          {"coverage_threshold_rule", s.coverage_threshold_rule},
          {"median_uncertainty_um", json_number(s.median_uncertainty_um)},
          {"mean_statistical_um", json_number(s.mean_statistical_um)},
          {"mean_systematic_um", json_number(s.mean_systematic_um)},
          {"nominal_thickness_um", json_number(s.nominal_thickness_um)},
          {"packing_fraction", json_number(s.packing_fraction)}};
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
  for (const char* c :
       {"coverage", "coverage_threshold_um", "coverage_threshold_rule", "median_uncertainty_um",
        "nominal_thickness_um", "packing_fraction", "mean_statistical_um", "mean_systematic_um"}) {
    h.emplace_back(c);
  }
  return h;
}

std::vector<std::string> summary_csv_row(const std::string& name, const Summary& s) {
  std::vector<std::string> r = {name,
                                std::to_string(s.valid_pixels),
                                std::to_string(s.total_pixels),
                                format_number(s.pixel_size_um),
                                format_number(s.mean_um),
                                format_number(s.variance_um2),
                                format_number(s.sample_variance_um2),
                                format_number(s.std_um),
                                format_number(s.skewness_g1),
                                format_number(s.skewness_G1),
                                format_number(s.min_um),
                                format_number(s.max_um)};
  for (const auto& q : s.percentiles)
    r.push_back(format_number(q.value_um));
  r.push_back(format_number(s.coverage));
  r.push_back(format_number(s.coverage_threshold_um));
  r.push_back(s.coverage_threshold_rule);
  r.push_back(format_number(s.median_uncertainty_um));
  r.push_back(format_number(s.nominal_thickness_um));
  r.push_back(format_number(s.packing_fraction));
  r.push_back(format_number(s.mean_statistical_um));
  r.push_back(format_number(s.mean_systematic_um));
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

std::string file_stem(const std::string& label) {
  std::string s;
  for (char c : label) {
    const bool keep = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                      c == '.' || c == '-' || c == '_';
    s += keep ? c : '_';
  }
  return s.empty() ? std::string("_") : s;
}

}  // namespace layerscope::reports
