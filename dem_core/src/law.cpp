#include "layerscope/dem/contact/law.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "layerscope/dem/contact/kernel.hpp"
#include "layerscope/error.hpp"

namespace layerscope::dem {

namespace {
constexpr double kPi = std::numbers::pi;

void require(bool ok, const char* slot, const char* model, const char* key, double value,
             const char* expected) {
  if (!ok) {
    throw ConfigError(
        fmt::format("contact.{} ({}): {} = {}; expected {}", slot, model, key, value, expected));
  }
}
}  // namespace

double NormalLinear::damping(double m_eff) const {
  if (restitution <= 0.0) return 2.0 * std::sqrt(stiffness_n_m * m_eff);
  const double le = std::log(restitution);
  return 2.0 * std::abs(le) * std::sqrt(stiffness_n_m * m_eff / (le * le + kPi * kPi));
}

double AdhesionVdWDMT::pull_off_n(double r_eff) const {
  return 4.0 * kPi * surface_energy_j_m2 * r_eff;
}

double AdhesionVdWDMT::g0_m(double r_eff) const {
  return std::sqrt(hamaker_j * r_eff / (6.0 * pull_off_n(r_eff)));
}

double AdhesionVdWDMT::force_n(double g, double r_eff) const {
  if (g >= cutoff_m || surface_energy_j_m2 <= 0.0) return 0.0;
  const double fpo = pull_off_n(r_eff);
  if (g < 0.0) return fpo;
  const double g0 = g0_m(r_eff);
  if (shifted) return hamaker_j * r_eff / (6.0 * (g + g0) * (g + g0));
  if (g < g0) return fpo;
  return hamaker_j * r_eff / (6.0 * g * g);
}

void ContactLaw::validate() const {
  require(normal.stiffness_n_m > 0, "normal", "linear", "stiffness_n_m", normal.stiffness_n_m,
          "> 0");
  require(normal.restitution >= 0 && normal.restitution <= 1, "normal", "linear", "restitution",
          normal.restitution, "in [0, 1]");
  require(normal.damping_reg_factor >= 0, "normal", "linear", "damping_reg_factor",
          normal.damping_reg_factor, ">= 0");
  require(tangential.poisson_ratio > -1 && tangential.poisson_ratio <= 0.5, "tangential", "linear",
          "poisson_ratio", tangential.poisson_ratio, "in (-1, 0.5]");
  require(tangential.damping_ratio >= 0 && tangential.damping_ratio <= 100, "tangential", "linear",
          "damping_ratio", tangential.damping_ratio, "in [0, 100]");
  require(tangential.friction >= 0, "tangential", "linear", "friction", tangential.friction,
          ">= 0");
  if (const auto* r = std::get_if<RollingCoulomb>(&rolling)) {
    require(r->friction >= 0, "rolling", "coulomb", "friction", r->friction, ">= 0");
  }
  if (const auto* r = std::get_if<RollingViscous>(&rolling)) {
    require(r->friction >= 0, "rolling", "viscous", "friction", r->friction, ">= 0");
    require(r->young_modulus_pa > 0, "rolling", "viscous", "young_modulus_pa", r->young_modulus_pa,
            "> 0");
    require(r->max_velocity_m_s > 0, "rolling", "viscous", "max_velocity_m_s", r->max_velocity_m_s,
            "> 0");
  }
  if (const auto* a = std::get_if<AdhesionVdWDMT>(&adhesion)) {
    require(a->surface_energy_j_m2 >= 0, "adhesion", "vdw_dmt", "surface_energy_j_m2",
            a->surface_energy_j_m2, ">= 0");
    require(a->hamaker_j > 0, "adhesion", "vdw_dmt", "hamaker_j", a->hamaker_j, "> 0");
    require(a->cutoff_m >= 0, "adhesion", "vdw_dmt", "cutoff_m", a->cutoff_m, ">= 0");
  }
}

double ContactLaw::interaction_range_m() const {
  // (γ = 0: no force at any gap, so no range; the pairs across a gap would be listed for nothing,
  // and the lanes would give way to the scalar kernel.)
  if (const auto* a = std::get_if<AdhesionVdWDMT>(&adhesion); a && a->surface_energy_j_m2 > 0)
    return a->cutoff_m;
  return 0.0;
}

LawConstants ContactLaw::constants() const {
  LawConstants c;
  c.k_n = normal.stiffness_n_m;
  c.damping_per_sqrt_m = normal.damping(1.0);
  c.damping_reg_factor = normal.damping_reg_factor;
  c.tension_cutoff = normal.tension_cutoff;
  c.mu_t = tangential.friction;
  c.damping_ratio_t = tangential.damping_ratio;
  c.history_always = tangential.history_always;
  c.lever_radius = lever_arm == LeverArm::radius;
  c.k_t = tangential.kappa() * normal.stiffness_n_m;
  c.k_r = c.k_t;
  c.inv_k_t = 1.0 / c.k_t, c.inv_k_r = 1.0 / c.k_r;
  if (const auto* rc = std::get_if<RollingCoulomb>(&rolling); rc && rc->friction > 0.0) {
    c.rolling = RollingKind::coulomb, c.mu_r = rc->friction;
  } else if (const auto* rv = std::get_if<RollingViscous>(&rolling); rv && rv->friction > 0.0) {
    const double nu = tangential.poisson_ratio;
    c.rolling = RollingKind::viscous, c.mu_r = rv->friction;
    c.viscous_factor = rv->friction * (1.0 - normal.restitution) /
                       (1.15344 * std::pow(rv->young_modulus_pa / (1.0 - nu * nu), 0.4) *
                        std::pow(rv->max_velocity_m_s, 0.2));
  }
  if (const auto* a = std::get_if<AdhesionVdWDMT>(&adhesion); a && a->surface_energy_j_m2 > 0) {
    c.adhesion = true;
    c.shifted = a->shifted;
    c.four_pi_gamma = 4.0 * kPi * a->surface_energy_j_m2;
    c.hamaker_over_6 = a->hamaker_j / 6.0;
    c.g0 = a->g0_m(1.0);  // sqrt(A / (24 π γ)), independent of R*
    c.cutoff = a->cutoff_m;
  }
  c.range = interaction_range_m();
  return c;
}

ContactContribution ContactLaw::compute(const ContactGeometry& g, const ContactKinematics& k,
                                        ContactHistory& h, double dt) const {
  return compute(g, k, h, dt, constants());
}

ContactContribution ContactLaw::compute(const ContactGeometry& g, const ContactKinematics& k,
                                        ContactHistory& h, double dt,
                                        const LawConstants& lc) const {
  return kernel::contact(g, k, h, dt, lc);
}

double critical_time_step(const ContactLaw& law, double min_mass_kg) {
  const double f = law.tangential.friction > 0.0 ? 0.22 : 0.34;
  return 0.75 * f * std::sqrt(min_mass_kg / law.normal.stiffness_n_m);
}

double stiffness_for_contact_time(double tc, double e, double m_eff) {
  const double le = e > 0 ? std::log(e) : 0.0;
  return m_eff * (kPi * kPi + le * le) / (tc * tc);
}

double contact_time(const NormalLinear& n, double m_eff) {
  const double w0 = std::sqrt(n.stiffness_n_m / m_eff);
  const double zeta = n.damping(m_eff) / (2.0 * std::sqrt(n.stiffness_n_m * m_eff));
  return kPi / (w0 * std::sqrt(1.0 - zeta * zeta));
}

}  // namespace layerscope::dem
