#pragma once
/// Composed DEM contact law (docs/physics.md A.2–A.7; docs/architecture.md, "Adding a contact
/// sub-model"). One sub-model per slot, each with validated parameters and a pure kernel; the law
/// runs them in a fixed order:
///   geometry → normal (spring) → damping → adhesion → tangential (Coulomb cap with the contact
///   normal force passed explicitly) → rolling.
/// Sign convention of 4C: n points from i to j, gap g = d − R_i − R_j (< 0: overlap), the scalar
/// normal force f_n = k_N g − d_N v_n is ≤ 0 when repulsive and is applied as F_i += f_n n.
/// A wall is partner j with R_j = 0 at the contact point for the kinematics, R_j → ∞ for adhesion
/// (R* = R_i) and m* = m_i.
#include <optional>
#include <string>
#include <variant>

#include "layerscope/dem/vec.hpp"

namespace layerscope::dem {

/// Normal slot: linear spring ("penalty" k_N) with a dashpot from the coefficient of restitution:
/// d_N = 2 |ln e| sqrt(k_N m* / (ln² e + π²)) (e > 0), 2 sqrt(k_N m*) for e = 0.
struct NormalLinear {
  double stiffness_n_m = 0.34;    ///< k_N (N/m)
  double restitution = 0.4;       ///< e in [0, 1]
  bool tension_cutoff = true;     ///< f_n ← min(f_n, 0): the spring–dashpot never pulls
  double damping_reg_factor = 0;  ///< β > 0: damping ramps in over |g| < β min(R_i, R_j) (pairs)
  double damping(double m_eff) const;
};

/// Tangential slot: spring k_T = κ k_N with κ = 2(1 − ν)/(2 − ν), dashpot d_T = ratio · d_N,
/// Coulomb cap μ|f_n| (contact normal force only), history ξ rotated into the tangent plane
/// keeping its length, then grown by dt·v_t: only when the contact stuck in the previous step
/// (4C, "sticking") or every step before the Coulomb rescale (LAMMPS linear_history, "always").
struct TangentialLinear {
  double poisson_ratio = 0.342;
  double friction = 0.4;        ///< μ_T (0 switches the slot off)
  double damping_ratio = 1.0;   ///< d_T / d_N (4C: 1; LAMMPS linear_history's xgammat)
  bool history_always = false;  ///< grow ξ every step (LAMMPS) instead of only after sticking
  double kappa() const { return 2.0 * (1.0 - poisson_ratio) / (2.0 - poisson_ratio); }
};

/// The lever arm from a particle's centre to the contact: R_i + g/2 (the contact point, 4C) for
/// the relative velocity and the torques; or LAMMPS's choice, R_i for the relative velocity (pairs
/// and walls) and for the torque at a wall, R_i + g/2 for a pair's torque.
enum class LeverArm : int { contact_point, radius };

/// Rolling slot, Coulomb type (default): spring k_R = κ k_N, dashpot d_R = d_N, torque limit
/// μ_R |f_n| r_R, history like the tangential spring; r_R = (R_i + g/2)(R_j + g/2)/(R_i + R_j + g)
/// (pair), R_i + g (wall).
struct RollingCoulomb {
  double friction = 0.07;  ///< μ_R
};
/// Rolling slot, viscous option: f_R = −d_R f_n v_R with the 4C constant (needs E and v_max).
struct RollingViscous {
  double friction = 0.07;
  double young_modulus_pa = 1.0e8;
  double max_velocity_m_s = 0.3;
};
using RollingModel = std::variant<std::monostate, RollingCoulomb, RollingViscous>;

/// Adhesion slot: van der Waals with DMT pull-off F_po = 4π γ R*, regularised at
/// g0 = sqrt(A R*/(6 F_po)); shifted curve A R*/(6 (g + g0)²) for g ≥ 0 (default) or the plateau
/// F_po up to g0 then A R*/(6 g²) (unshifted); F_po in contact; zero beyond the cut-off gap.
struct AdhesionVdWDMT {
  double surface_energy_j_m2 = 0.1e-3;  ///< γ (0.1 mJ/m² calibrated for Ti-6Al-4V)
  double hamaker_j = 4e-19;             ///< A
  double cutoff_m = 2.5e-6;             ///< g_c
  bool shifted = true;
  double pull_off_n(double r_eff) const;             ///< 4π γ R*
  double g0_m(double r_eff) const;                   ///< sqrt(A R*/(6 F_po)) = sqrt(A/(24π γ))
  double force_n(double gap_m, double r_eff) const;  ///< ≥ 0, attractive
};
using AdhesionModel = std::variant<std::monostate, AdhesionVdWDMT>;

/// Per-contact state kept across steps (and across wall-facet edges).
struct ContactHistory {
  Vec3 tangential_spring;
  Vec3 rolling_spring;
  bool tangential_stick = true;
  bool rolling_stick = true;
};

/// What the kernels need about a contact.
struct ContactGeometry {
  Vec3 n;                   ///< unit normal from i to j (for a wall: from the particle to the wall)
  double gap = 0;           ///< g (m)
  double r_i = 0, r_j = 0;  ///< radii (r_j = 0 for a wall)
  double m_eff = 0;         ///< m*
  bool wall = false;
};
struct ContactKinematics {
  Vec3 v_i, w_i;  ///< particle i velocity and angular velocity
  Vec3 v_j, w_j;  ///< partner (wall: velocity of the wall at the contact point, w_j = 0)
};

/// Result for particle i; partner j gets −force and its own torque.
struct ContactContribution {
  Vec3 force_i;
  Vec3 torque_i, torque_j;
  double normal_force = 0;  ///< f_n (≤ 0 repulsive), before adhesion
  double adhesion_force = 0;
  double gap = 0;  ///< g of the evaluated contact
  bool in_contact = false;
};

/// The rolling-resistance sub-model the kernels evaluate (ContactLaw::rolling's alternative).
enum class RollingKind : int { none, coulomb, viscous };

/// Constants of the kernels derived once from a law's parameters (ContactLaw::constants()), so
/// the per-contact work has no logarithm, power or variant dispatch.
struct LawConstants {
  double k_n = 0, damping_per_sqrt_m = 0;  ///< d_N = damping_per_sqrt_m · sqrt(m*)
  double damping_reg_factor = 0;
  bool tension_cutoff = true;
  double k_t = 0, mu_t = 0;
  double damping_ratio_t = 1.0;  ///< d_T = damping_ratio_t · d_N
  bool history_always = false;   ///< TangentialLinear::history_always
  bool lever_radius = false;     ///< LeverArm::radius
  RollingKind rolling = RollingKind::none;
  double k_r = 0, mu_r = 0;
  double inv_k_t = 0, inv_k_r = 0;  ///< 1/k_T, 1/k_R (the slip update multiplies)
  double viscous_factor = 0;        ///< viscous: d_R = viscous_factor · (r_R / 2)^−0.2
  bool adhesion = false, shifted = true;
  double four_pi_gamma = 0, hamaker_over_6 = 0, g0 = 0, cutoff = 0;
  double range = 0;  ///< interaction_range_m()
};

struct ContactLaw {
  NormalLinear normal;
  TangentialLinear tangential;
  LeverArm lever_arm = LeverArm::contact_point;
  RollingModel rolling = RollingCoulomb{};
  AdhesionModel adhesion;  ///< none by default

  /// Throws ConfigError naming slot, model and key for out-of-range parameters.
  void validate() const;
  /// Largest gap at which the law acts (the adhesion cut-off; 0 without adhesion or with γ = 0).
  double interaction_range_m() const;
  /// Evaluates one contact (g < range). Updates `history` with time step dt.
  ContactContribution compute(const ContactGeometry& g, const ContactKinematics& k,
                              ContactHistory& history, double dt) const;
  /// The same with precomputed constants (the simulation's hot loop).
  ContactContribution compute(const ContactGeometry& g, const ContactKinematics& k,
                              ContactHistory& history, double dt, const LawConstants& c) const;
  LawConstants constants() const;
};

/// Critical time step (4C rule, docs/physics.md A.10): 0.75 f sqrt(m_min/k_N), f = 0.22 with
/// tangential contact, 0.34 without.
double critical_time_step(const ContactLaw& law, double min_mass_kg);

/// Stiffness and damping from a desired contact time t_c and restitution for mass m* (MercuryDPM
/// style helper): k = m* (π² + ln² e)/t_c².
double stiffness_for_contact_time(double contact_time_s, double restitution, double m_eff);
/// Contact duration of the undamped-cut-off oscillator: π / (ω0 sqrt(1 − ζ²)).
double contact_time(const NormalLinear& n, double m_eff);

}  // namespace layerscope::dem
