#pragma once
/// The contact kernel of the composed law with precomputed constants (docs/physics.md A.2–A.6),
/// inline so the simulation's pair and wall loops compile it in place (the per-contact call and the
/// construction of its argument structs then vanish). ContactLaw::compute calls the same code.
#include <algorithm>
#include <cmath>

#include "layerscope/dem/contact/law.hpp"

namespace layerscope::dem::kernel {

/// Rotates a history spring into the tangent plane of n, keeping its length (docs/physics.md A.4).
[[gnu::always_inline]] inline void rotate_keep_length(Vec3& xi, const Vec3& n) {
  const double along = dot(xi, n);
  if (along == 0.0) return;  // already tangent (e.g. a fresh spring): nothing to rotate
  const double old2 = dot(xi, xi);
  xi -= along * n;
  const double new2 = dot(xi, xi);
  if (new2 > 1e-28) xi = xi * std::sqrt(old2 / new2);  // one square root: |ξ| kept
}

/// LAMMPS's rotation of a history spring (linear_history): only when its normal part matters,
/// |ξ·n| k > 1e-10 cap; the length kept (ξ zeroed when nothing is left in the plane).
[[gnu::always_inline]] inline void rotate_lammps(Vec3& xi, const Vec3& n, double k, double cap) {
  const double along = dot(xi, n);
  if (!(std::abs(along) * k > 1e-10 * cap)) return;
  const double old_len = norm(xi);
  xi -= along * n;
  const double new_len = norm(xi);
  xi = new_len != 0.0 ? xi * (old_len / new_len) : Vec3{};
}

/// Spring–dashpot with a Coulomb cap and 4C's history update (A.4, reused by A.5): rotate the
/// spring into the tangent plane keeping its length, grow it by dt·v if it stuck last step, trial
/// force −k ξ − d v, and on slip cap it and reset the spring consistently. With `always`
/// (LAMMPS's linear_history) the spring is rotated by LAMMPS's rule and grown every step, and a
/// slip with no spring drops the force (LAMMPS's setup evaluation).
[[gnu::always_inline]] inline Vec3 capped_spring(Vec3& xi, bool& stick, const Vec3& n,
                                                 const Vec3& v, double k, double inv_k, double d,
                                                 double cap, double dt, bool always = false) {
  if (always) {
    rotate_lammps(xi, n, k, cap);
    xi += dt * v;
  } else {
    rotate_keep_length(xi, n);
    if (stick) xi += dt * v;
  }
  Vec3 f = -k * xi - d * v;
  const double fm2 = dot(f, f);
  if (fm2 > cap * cap) {
    const double fm = std::sqrt(fm2);
    if (always && dot(xi, xi) == 0.0) {
      f = Vec3{};
    } else {
      f = fm > 0.0 ? f * (cap / fm) : Vec3{};
      xi = -(f + d * v) * inv_k;  // 1/k precomputed: no division per contact
    }
    stick = false;
  } else {
    stick = true;
  }
  return f;
}

/// One contact: g.gap < c.range. Updates `h` with time step dt.
[[gnu::always_inline]] inline ContactContribution contact(const ContactGeometry& g,
                                                          const ContactKinematics& k,
                                                          ContactHistory& h, double dt,
                                                          const LawConstants& lc) {
  ContactContribution c;
  const Vec3& n = g.n;
  c.in_contact = g.gap < 0.0;
  c.gap = g.gap;

  // Adhesion (A.6): added separately; friction limits never see it.
  if (lc.adhesion && g.gap < lc.cutoff) {
    const double r_eff = g.wall ? g.r_i : g.r_i * g.r_j / (g.r_i + g.r_j);
    double f = lc.four_pi_gamma * r_eff;  // pull-off, in contact and (unshifted) up to g0
    if (g.gap >= 0.0) {
      if (lc.shifted) {
        f = lc.hamaker_over_6 * r_eff / ((g.gap + lc.g0) * (g.gap + lc.g0));
      } else if (g.gap >= lc.g0) {
        f = lc.hamaker_over_6 * r_eff / (g.gap * g.gap);
      }
    }
    c.adhesion_force = f;
    c.force_i += f * n;
  }
  if (!c.in_contact) {
    h = ContactHistory{};
    return c;
  }
  // Geometry: lever arms and relative velocity at the contact point (A.2). With
  // LeverArm::radius (LAMMPS) the velocity uses the radii, and the torques too at a wall; a
  // pair's torques keep the contact point, as LAMMPS's pair granular does.
  const Vec3 r_ci = (g.r_i + 0.5 * g.gap) * n;
  const Vec3 r_cj = -(g.r_j + 0.5 * g.gap) * n;
  const Vec3 a_i = lc.lever_radius ? g.r_i * n : r_ci;
  const Vec3 a_j = lc.lever_radius ? -g.r_j * n : r_cj;
  const Vec3 v_rel = (k.v_i + cross(k.w_i, a_i)) - (k.v_j + cross(k.w_j, a_j));
  const Vec3& t_i = lc.lever_radius && g.wall ? a_i : r_ci;
  const double v_n = dot(v_rel, n);
  const Vec3 v_t = v_rel - v_n * n;
  // Normal spring and damping (A.3).
  const double d_n = lc.damping_per_sqrt_m * std::sqrt(g.m_eff);
  double s_reg = 1.0;
  if (lc.damping_reg_factor > 0.0 && !g.wall) {
    const double lim = lc.damping_reg_factor * std::min(g.r_i, g.r_j);
    if (-g.gap < lim) s_reg = -g.gap / lim;
  }
  double f_n = lc.k_n * g.gap - d_n * v_n * s_reg;
  if (lc.tension_cutoff) f_n = std::min(f_n, 0.0);
  c.normal_force = f_n;
  c.force_i += f_n * n;
  const double limit_n = std::abs(f_n);

  // Tangential spring–dashpot with Coulomb cap (A.4).
  if (lc.mu_t > 0.0) {
    const Vec3 f_t =
        capped_spring(h.tangential_spring, h.tangential_stick, n, v_t, lc.k_t, lc.inv_k_t,
                      lc.damping_ratio_t * d_n, lc.mu_t * limit_n, dt, lc.history_always);
    c.force_i += f_t;
    c.torque_i += cross(t_i, f_t);
    c.torque_j += cross(f_t, r_cj);
  }

  // Rolling resistance (A.5).
  if (lc.rolling == RollingKind::coulomb) {
    const double r_r =
        g.wall ? g.r_i + g.gap
               : (g.r_i + 0.5 * g.gap) * (g.r_j + 0.5 * g.gap) / (g.r_i + g.r_j + g.gap);
    const Vec3 v_r = g.wall ? -r_r * cross(k.w_i, n) : r_r * cross(k.w_j - k.w_i, n);
    const Vec3 f_r = capped_spring(h.rolling_spring, h.rolling_stick, n, v_r, lc.k_r, lc.inv_k_r,
                                   d_n, lc.mu_r * limit_n, dt);
    const Vec3 m_r = r_r * cross(f_r, n);
    c.torque_i += m_r;
    c.torque_j -= m_r;
  } else if (lc.rolling == RollingKind::viscous) {
    const double r_r = g.wall ? g.r_i : g.r_i * g.r_j / (g.r_i + g.r_j);
    const Vec3 v_r = cross(k.w_i, n) + (g.wall ? Vec3{} : cross(n, k.w_j));
    const double d_r = lc.viscous_factor * std::pow(0.5 * r_r, -0.2);
    const Vec3 f_r = -d_r * f_n * v_r;
    const Vec3 m_r = r_r * cross(f_r, n);
    c.torque_i += m_r;
    c.torque_j -= m_r;
  }
  return c;
}

}  // namespace layerscope::dem::kernel
