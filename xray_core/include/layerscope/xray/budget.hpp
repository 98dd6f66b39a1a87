#pragma once
/// Systematic-uncertainty budget of the forward model's assumed inputs (docs/xray.md, "Systematic
/// budget"), laid out as a GUM budget: one line per input with its range, sensitivity and
/// contribution.
///
/// Shift of input i at value v and depth d: the nominal model's transmission R₀(d) inverted with
/// the perturbed model, δ_i(v, d) = R_v⁻¹(R₀(d)) − d (solved by Newton's method on the perturbed
/// model, to 1e-9 µm): how far the true depth is from the nominal inversion's d if the instrument
/// is the perturbed one.
///   sensitivity  c_i(d) = (δ_i(hi, d) − δ_i(lo, d)) / (hi − lo);
///   standard     u_i(d) = |c_i(d)| (hi − lo)/√12   (a rectangular distribution over the range);
///   bound        b_i(d) = max(|δ_i(lo, d)|, |δ_i(hi, d)|);
///   combined     u_c = √Σ u_i², rss = √Σ b_i² (the one-at-a-time bound), and the worst |δ| of a
///                Latin-hypercube sample of every input over its range at once.
#include <cstdint>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"
#include "layerscope/xray/config.hpp"

namespace layerscope::xray {

/// One uncertain input: its config key, nominal value, range and where the range comes from.
struct BudgetInput {
  std::string key;  ///< e.g. "source.take_off_angle_deg", "powder.composition.O"
  double nominal = 0, lo = 0, hi = 0;
  std::string unit;
  std::string origin;  ///< "config [uncertainty]" or the default's reason
};

/// The value of a budget input in the configuration (0 for an absent element); ConfigError for a
/// key the budget cannot vary, naming it.
double config_value(const XrayConfig& c, const std::string& key);

/// The inputs of a budget: every [uncertainty] range of the configuration, and the documented
/// defaults for the [A] keys, the densities and the platform thickness where it gives none.
std::vector<BudgetInput> budget_inputs(const XrayConfig& c);

/// The configuration with one input at `value`. A composition value w for element E sets E's
/// mass fraction to w and scales every other element by (1 − w)/(1 − w₀), so the sum stays 1
/// (an absent element is added; w = 0 for an absent element leaves the material unchanged).
XrayConfig with_input(const XrayConfig& c, const std::string& key, double value);

struct BudgetLine {
  BudgetInput input;
  std::vector<double> shift_lo_um, shift_hi_um;  ///< δ at lo and hi, per depth
  std::vector<double> sensitivity_um_per_unit;   ///< c_i per depth
  std::vector<double> standard_um;               ///< u_i per depth
  std::vector<double> bound_um;                  ///< b_i per depth
};

struct Budget {
  std::vector<double> depths_um;
  std::vector<BudgetLine> lines;  ///< ranked by their largest bound over the depths, largest first
  std::vector<double> combined_standard_um;  ///< u_c per depth
  std::vector<double> rss_bound_um;          ///< √Σ b_i² per depth
  std::vector<double> lhs_worst_um;          ///< max |δ| over the Latin-hypercube sample
  std::size_t lhs_samples = 0;
  std::uint64_t seed = 0;
};

/// The budget at the given depths (each in [0, depth_max_um)). Throws ConfigError for an empty or
/// out-of-range depth list or fewer than 2 Latin-hypercube samples.
Budget systematic_budget(const XrayConfig& c, const std::vector<double>& depths_um,
                         std::size_t lhs_samples = 64, std::uint64_t seed = 1);

/// Stores the per-pixel systematic bound of an inverted map in `m.systematic_um`: the budget's
/// one-at-a-time RSS bound b(t) on `points` depths from 0 to the deepest valid pixel, linearly
/// interpolated at each pixel's |t|. Returns the budget used.
Budget add_systematic_grid(const XrayConfig& c, LayerMap& m, std::size_t points = 33);

/// δ of one perturbed configuration at each depth (the building block of the budget).
std::vector<double> depth_shifts(const XrayConfig& nominal, const XrayConfig& perturbed,
                                 const std::vector<double>& depths_um);

}  // namespace layerscope::xray
