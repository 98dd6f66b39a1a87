#include "layerscope/reports/tables.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace layerscope::reports {

namespace {

struct Row {
  std::string label, unit;
  std::vector<std::string> cells;
};

std::string render(const std::vector<std::string>& names, const std::vector<Row>& rows) {
  std::size_t w0 = 8, w1 = 4;
  for (const auto& r : rows)
    w0 = std::max(w0, r.label.size()), w1 = std::max(w1, r.unit.size());
  std::vector<std::size_t> wc(names.size(), 10);
  for (std::size_t j = 0; j < names.size(); ++j) {
    wc[j] = std::max(wc[j], names[j].size());
    for (const auto& r : rows)
      wc[j] = std::max(wc[j], r.cells[j].size());
  }
  auto line = [&](const std::string& a, const std::string& b, const std::vector<std::string>& c) {
    std::string s = fmt::format("{:<{}}  {:<{}}", a, w0, b, w1);
    for (std::size_t j = 0; j < c.size(); ++j)
      s += fmt::format("  {:>{}}", c[j], wc[j]);
    return s + "\n";
  };
  std::string out = line("quantity", "unit", names);
  std::size_t total = w0 + 2 + w1;
  for (auto w : wc)
    total += 2 + w;
  out += std::string(total, '-') + "\n";
  for (const auto& r : rows)
    out += line(r.label, r.unit, r.cells);
  return out;
}

}  // namespace

std::string summary_table(const std::vector<std::string>& names, const std::vector<Summary>& s,
                          const LayerSetStats* set) {
  std::vector<Row> rows;
  auto add = [&](std::string label, std::string unit, auto get) {
    Row r{std::move(label), std::move(unit), {}};
    for (const auto& x : s)
      r.cells.push_back(get(x));
    rows.push_back(std::move(r));
  };
  add("valid pixels", "-",
      [](const Summary& x) { return fmt::format("{}/{}", x.valid_pixels, x.total_pixels); });
  add("pixel size", "um", [](const Summary& x) { return format_significant(x.pixel_size_um, 4); });
  add("mean", "um", [](const Summary& x) { return format_significant(x.mean_um, 5); });
  add("variance (population)", "um^2",
      [](const Summary& x) { return format_significant(x.variance_um2, 5); });
  add("variance (sample, N-1)", "um^2",
      [](const Summary& x) { return format_significant(x.sample_variance_um2, 5); });
  add("std deviation", "um", [](const Summary& x) { return format_significant(x.std_um, 5); });
  add("skewness g1 (biased)", "-",
      [](const Summary& x) { return format_significant(x.skewness_g1, 4); });
  add("skewness G1 (adjusted)", "-",
      [](const Summary& x) { return format_significant(x.skewness_G1, 4); });
  add("min", "um", [](const Summary& x) { return format_significant(x.min_um, 5); });
  add("max", "um", [](const Summary& x) { return format_significant(x.max_um, 5); });
  if (!s.empty()) {
    for (std::size_t i = 0; i < s[0].percentiles.size(); ++i) {
      add(fmt::format("percentile {:g}", s[0].percentiles[i].p), "um",
          [i](const Summary& x) { return format_significant(x.percentiles[i].value_um, 5); });
    }
  }
  add("coverage", "-", [](const Summary& x) { return format_significant(x.coverage, 4); });
  add("coverage threshold", "um", [](const Summary& x) {
    return fmt::format("{} ({})", format_significant(x.coverage_threshold_um, 3),
                       x.coverage_threshold_rule);
  });
  add("median uncertainty", "um",
      [](const Summary& x) { return format_significant(x.median_uncertainty_um, 4); });
  add("mean: statistical sd", "um",
      [](const Summary& x) { return format_significant(x.mean_statistical_um, 3); });
  add("mean: systematic bound", "um",
      [](const Summary& x) { return format_significant(x.mean_systematic_um, 3); });
  add("nominal thickness", "um",
      [](const Summary& x) { return format_significant(x.nominal_thickness_um, 4); });
  add("packing fraction", "-",
      [](const Summary& x) { return format_significant(x.packing_fraction, 4); });
  std::string out = render(names, rows);
  if (set) {
    out += fmt::format(
        "\nlayer set: J = {} layers\n"
        "  mean of means      {} um   (sample sd across layers {} um)\n"
        "  mean of variances  {} um^2 (sample sd across layers {} um^2)\n"
        "  CDF band: mean +/- {:g} sd across layers, pointwise on {} points from {} um in steps "
        "of {} um{}\n",
        set->layer_count, format_significant(set->mean_of_means_um, 5),
        format_significant(set->sd_of_means_um, 3),
        format_significant(set->mean_of_variances_um2, 5),
        format_significant(set->sd_of_variances_um2, 3), set->band_sigma, set->grid.count,
        format_significant(set->grid.start_um, 4), format_significant(set->grid.step_um, 4),
        set->layer_count < 6 ? " (few layers: the band itself is uncertain)" : "");
  }
  return out;
}

std::string summary_csv(const std::vector<std::string>& names, const std::vector<Summary>& s,
                        const LayerSetStats* set) {
  if (s.empty()) return "";
  std::string out = join_csv(summary_csv_header(s[0]));
  for (std::size_t i = 0; i < s.size(); ++i)
    out += join_csv(summary_csv_row(names[i], s[i]));
  if (set && s.size() > 0) {
    // Mean and sample sd across layers of every numeric column.
    const auto header = summary_csv_header(s[0]);
    std::vector<std::vector<std::string>> rows;
    for (std::size_t i = 0; i < s.size(); ++i)
      rows.push_back(summary_csv_row(names[i], s[i]));
    std::vector<std::string> mean_row = {"set_mean"}, sd_row = {"set_sd"};
    for (std::size_t c = 1; c < header.size(); ++c) {
      double sum = 0.0, ss = 0.0;
      bool numeric = true;
      std::vector<double> v;
      for (const auto& r : rows) {
        try {
          std::size_t used = 0;
          v.push_back(std::stod(r[c], &used));
          if (used != r[c].size()) numeric = false;
        } catch (...) {
          numeric = false;
        }
      }
      if (!numeric) {
        mean_row.emplace_back("");
        sd_row.emplace_back("");
        continue;
      }
      for (double x : v)
        sum += x;
      const double mu = sum / static_cast<double>(v.size());
      for (double x : v)
        ss += (x - mu) * (x - mu);
      mean_row.push_back(format_number(mu));
      sd_row.push_back(
          v.size() > 1 ? format_number(std::sqrt(ss / static_cast<double>(v.size() - 1))) : "0");
    }
    out += join_csv(mean_row) + join_csv(sd_row);
  }
  return out;
}

ordered_json set_json(const LayerSetStats& set) {
  ordered_json cdf = ordered_json::array();
  for (std::size_t g = 0; g < set.grid.count; ++g) {
    cdf.push_back({{"t_um", set.grid.at(g)},
                   {"mean", set.cdf_mean[g]},
                   {"sd", set.cdf_sd[g]},
                   {"lower", set.cdf_lower[g]},
                   {"upper", set.cdf_upper[g]}});
  }
  return {{"layer_count", set.layer_count},
          {"mean_of_means_um", json_number(set.mean_of_means_um)},
          {"sd_of_means_um", json_number(set.sd_of_means_um)},
          {"mean_of_variances_um2", json_number(set.mean_of_variances_um2)},
          {"sd_of_variances_um2", json_number(set.sd_of_variances_um2)},
          {"cdf_band",
           {{"construction",
             "pointwise mean +/- band_sigma * sample sd (J-1) across layers, "
             "clipped to [0, 1]"},
            {"band_sigma", set.band_sigma},
            {"grid",
             {{"start_um", set.grid.start_um},
              {"step_um", set.grid.step_um},
              {"count", set.grid.count}}},
            {"points", cdf}}}};
}

std::string cdf_csv(const LayerSetStats& set, const std::vector<LayerMap>& maps,
                    const std::vector<std::string>& names) {
  std::vector<std::vector<double>> per;
  for (const auto& m : maps)
    per.push_back(empirical_cdf(m, set.grid));
  std::vector<std::string> h = {"t_um", "cdf_mean", "cdf_sd", "cdf_lower", "cdf_upper"};
  for (const auto& n : names)
    h.push_back("cdf:" + n);
  std::string out = join_csv(h);
  for (std::size_t g = 0; g < set.grid.count; ++g) {
    std::vector<std::string> r = {format_number(set.grid.at(g)), format_number(set.cdf_mean[g]),
                                  format_number(set.cdf_sd[g]), format_number(set.cdf_lower[g]),
                                  format_number(set.cdf_upper[g])};
    for (const auto& c : per)
      r.push_back(format_number(c[g]));
    out += join_csv(r);
  }
  return out;
}

std::string spectra_csv_header() {
  return join_csv({"layer", "region", "bin", "half_angle_deg", "f_lo_per_mm", "f_hi_per_mm",
                   "f_centre_per_mm", "cells", "variance_um2", "density_um2_mm",
                   "noise_variance_um2"});
}

std::string spectra_csv_rows(const std::string& layer, const PsdSpectra& sp) {
  std::string out;
  for (const Spectrum1D* s : {&sp.radial, &sp.spreading, &sp.transverse}) {
    const std::string region = to_string(s->region);
    const std::string ha = format_number(s->half_angle_deg);
    const double lo = s->bins.empty() ? 0.0 : s->bins.front().f_lo_per_mm;
    const double hi = s->bins.empty() ? 0.0 : s->bins.back().f_hi_per_mm;
    out += join_csv({layer, region, "below", ha, "0", format_number(lo), "",
                     std::to_string(s->below_cells), format_number(s->below_variance_um2), "", ""});
    for (const auto& b : s->bins) {
      out += join_csv({layer, region, "band", ha, format_number(b.f_lo_per_mm),
                       format_number(b.f_hi_per_mm), format_number(b.f_centre_per_mm),
                       std::to_string(b.cells), format_number(b.variance_um2),
                       format_number(b.density_um2_mm), format_number(b.noise_variance_um2)});
    }
    out +=
        join_csv({layer, region, "beyond", ha, format_number(hi), "inf", "",
                  std::to_string(s->beyond_cells), format_number(s->beyond_variance_um2), "", ""});
  }
  return out;
}

std::string washboard_text(const WashboardInput& in, const WashboardPrediction& p) {
  std::string h;
  for (std::size_t i = 0; i < p.harmonics_per_mm.size(); ++i) {
    h += fmt::format("{}{:.4g}", i ? ", " : "", p.harmonics_per_mm[i]);
  }
  return fmt::format(
      "washboard prediction (traverse {:g} mm/s, {:g} rpm, runout {:g} um TIR, packing fraction "
      "{:g})\n"
      "  frequency f0        {:.4g} mm^-1\n"
      "  period              {:.4g} mm\n"
      "  harmonics           {} mm^-1\n"
      "  gap amplitude       {:.4g} um   (TIR / 2)\n"
      "  depth amplitude A   {:.4g} um   (packing fraction x TIR / 2)\n"
      "  variance A^2/2      {:.4g} um^2\n",
      in.traverse_mm_s, in.rpm, in.runout_um, in.packing_fraction, p.frequency_per_mm, p.period_mm,
      h, p.gap_amplitude_um, p.depth_amplitude_um, p.variance_um2);
}

std::string detection_text(const WashboardDetection& d) {
  if (!d.resolvable) return fmt::format("washboard detection: not resolvable: {}\n", d.note);
  return fmt::format(
      "washboard detection (spreading wedge, map {:.4g} mm long)\n"
      "  band                {:.4g} .. {:.4g} mm^-1 ({} cells)\n"
      "  measured variance   {:.4g} um^2 (white-noise share {:.3g} um^2)\n"
      "  predicted variance  {:.4g} um^2 (measured / predicted = {:.3g})\n"
      "  implied amplitude   {:.4g} um, implied runout {:.4g} um TIR\n{}",
      d.map_length_mm, d.band_lo_per_mm, d.band_hi_per_mm, d.band_cells, d.band_variance_um2,
      d.band_noise_variance_um2, d.predicted_variance_um2, d.ratio_measured_to_predicted,
      d.implied_amplitude_um, d.implied_runout_um,
      d.note.empty() ? "" : fmt::format("  note: {}\n", d.note));
}

ordered_json washboard_json(const WashboardInput& in, const WashboardPrediction& p) {
  return {{"input",
           {{"traverse_mm_s", in.traverse_mm_s},
            {"rpm", in.rpm},
            {"runout_um", in.runout_um},
            {"packing_fraction", in.packing_fraction},
            {"harmonics", in.harmonics}}},
          {"frequency_per_mm", p.frequency_per_mm},
          {"period_mm", p.period_mm},
          {"harmonics_per_mm", p.harmonics_per_mm},
          {"gap_amplitude_um", p.gap_amplitude_um},
          {"depth_amplitude_um", p.depth_amplitude_um},
          {"variance_um2", p.variance_um2}};
}

ordered_json detection_json(const WashboardDetection& d) {
  return {{"resolvable", d.resolvable},
          {"note", d.note},
          {"map_length_mm", json_number(d.map_length_mm)},
          {"band_lo_per_mm", json_number(d.band_lo_per_mm)},
          {"band_hi_per_mm", json_number(d.band_hi_per_mm)},
          {"band_cells", d.band_cells},
          {"band_variance_um2", json_number(d.band_variance_um2)},
          {"band_noise_variance_um2", json_number(d.band_noise_variance_um2)},
          {"predicted_variance_um2", json_number(d.predicted_variance_um2)},
          {"ratio_measured_to_predicted", json_number(d.ratio_measured_to_predicted)},
          {"implied_amplitude_um", json_number(d.implied_amplitude_um)},
          {"implied_runout_um", json_number(d.implied_runout_um)}};
}

}  // namespace layerscope::reports
