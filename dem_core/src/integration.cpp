/// Integration and guard: the velocity-Verlet kicks' arrays, the particle records the AVX2 and
/// AVX-512 lanes read, and the guard's message for a wall overlap beyond the limit.
#include <fmt/format.h>

#include <string>

#include "layerscope/dem/simulation.hpp"
#include "pair_batch.hpp"

namespace layerscope::dem {

bool Simulation::uses_records() const {
  return settings_.vectorised_pairs && batch::supports(constants_) && !narrow_ &&
         batch::best_isa() != batch::Isa::baseline;
}

void Simulation::refresh_records() {
  const std::size_t n = p_.size();
  double* pos4 = batch::aligned_records(records_, n);
  const batch::ParticleArrays pa{p_.x.data(),  p_.y.data(),      p_.z.data(),    p_.vx.data(),
                                 p_.vy.data(), p_.vz.data(),     p_.wx.data(),   p_.wy.data(),
                                 p_.wz.data(), p_.radius.data(), p_.mass.data(), 0.0};
  batch::write_records(pa, 0, n, pos4, pos4 + batch::mot8_offset(n));
  records_valid_ = true;
}

batch::ParticleArrays Simulation::particle_arrays() {
  const std::size_t n = p_.size();
  double* const pos4 = uses_records() ? batch::aligned_records(records_, n) : nullptr;
  return {p_.x.data(),    p_.y.data(),
          p_.z.data(),    p_.vx.data(),
          p_.vy.data(),   p_.vz.data(),
          p_.wx.data(),   p_.wy.data(),
          p_.wz.data(),   p_.radius.data(),
          p_.mass.data(), domain_.period_y_m,
          pos4,           pos4 ? pos4 + batch::mot8_offset(n) : nullptr};
}

batch::KickArrays Simulation::kick_arrays(bool drift) {
  const std::size_t n = p_.size();
  double* pos4 = drift && uses_records() ? batch::aligned_records(records_, n) : nullptr;
  return {p_.x.data(),
          p_.y.data(),
          p_.z.data(),
          p_.vx.data(),
          p_.vy.data(),
          p_.vz.data(),
          p_.wx.data(),
          p_.wy.data(),
          p_.wz.data(),
          p_.fx.data(),
          p_.fy.data(),
          p_.fz.data(),
          p_.tx.data(),
          p_.ty.data(),
          p_.tz.data(),
          p_.mass.data(),
          p_.inertia.data(),
          p_.radius.data(),
          x0_.data(),
          y0_.data(),
          z0_.data(),
          half_skin_.data(),
          domain_.period_y_m,
          pos4,
          pos4 ? pos4 + batch::mot8_offset(n) : nullptr};
}

std::string Simulation::wall_overlap_message() const {
  const WallOverlap& b = bad_wall_;
  static constexpr const char* kWhat[] = {"",       "",
                                          "roller", "roller (its centre is inside the roller)",
                                          "blade",  "blade (its centre is inside the blade)"};
  static_assert(WallOverlap::blade_inside == 5);  // (kWhat follows the kinds' order)
  const std::string what =
      b.kind == WallOverlap::plane
          ? fmt::format("wall '{}'", walls_[static_cast<std::size_t>(b.wall)].name)
          : kWhat[b.kind];
  // (As found with the forces of the step: the kicks after them moved the particle.)
  return fmt::format(
      "DEM step {} (t = {:.6g} s): particle {} overlaps the {} by {:.3g} m, more than {} of its "
      "radius; reduce the time step or check the stiffness and the walls' motion",
      step_ + 1, force_time_, p_.id[b.i], what, b.overlap, settings_.overlap_limit_fraction);
}

}  // namespace layerscope::dem
