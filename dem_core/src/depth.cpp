#include "layerscope/dem/depth.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "layerscope/error.hpp"

namespace layerscope::dem {

namespace {
long whole(double length, double pixel) {
  // A window that is a whole number of pixels up to rounding keeps its last pixel.
  return static_cast<long>(std::floor(length / pixel + 1e-9));
}
}  // namespace

long DepthGridSpec::pixels_x() const {
  return whole(length_x_m, pixel_m);
}
long DepthGridSpec::pixels_y() const {
  return whole(length_y_m, pixel_m);
}

void DepthGridSpec::validate() const {
  if (!(pixel_m > 0))
    throw ConfigError(fmt::format("depth: pixel size {} m; expected > 0", pixel_m));
  if (subsample < 1 || subsample > 256) {
    throw ConfigError(fmt::format("depth: subsample {}; expected 1..256", subsample));
  }
  if (pixels_x() < 1 || pixels_y() < 1) {
    throw ConfigError(fmt::format("depth: window {:.6g} × {:.6g} mm holds no whole {:.6g} µm pixel",
                                  length_x_m * 1e3, length_y_m * 1e3, pixel_m * 1e6));
  }
  if (!std::isfinite(x0_m) || !std::isfinite(y0_m)) {
    throw ConfigError("depth: window corner is not finite");
  }
  if (period_y_m < 0) throw ConfigError("depth: period_y must be ≥ 0");
  if (period_y_m > 0 && pixels_y() * pixel_m > period_y_m * (1 + 1e-9)) {
    throw ConfigError(
        fmt::format("depth: window width {:.6g} mm exceeds the periodic width {:.6g} mm",
                    pixels_y() * pixel_m * 1e3, period_y_m * 1e3));
  }
}

LayerMap effective_depth_map(const SphereSet& s, const DepthGridSpec& spec) {
  spec.validate();
  const long nx = spec.pixels_x(), ny = spec.pixels_y();
  const long n = spec.subsample;
  const long fx = nx * n;
  const double h = spec.pixel_m / static_cast<double>(n);
  const double L = spec.period_y_m;
  // Bucket every sphere image by the pixel rows it reaches (counting sort, in sphere order).
  struct Image {
    std::uint32_t k;
    double y;
  };
  std::vector<Image> images;
  std::vector<std::size_t> start(static_cast<std::size_t>(ny) + 1, 0);
  std::vector<std::pair<long, long>> span;  // pixel-row range of each image
  images.reserve(s.size());
  for (std::size_t k = 0; k < s.size(); ++k) {
    const double r = s.r[k];
    if (!(r > 0) || !std::isfinite(s.x[k] + s.y[k] + r)) {
      throw InputError(
          fmt::format("depth: sphere {} has radius {} or a non-finite position", k, r));
    }
    double yk = s.y[k];
    if (L > 0) yk -= L * std::floor((yk - spec.y0_m) / L);
    for (int im = -1; im <= 1; ++im) {
      if (im != 0 && !(L > 0)) continue;
      const double y = yk + im * L;
      const long jlo = std::max(0L, static_cast<long>(std::ceil((y - r - spec.y0_m) / h - 0.5)));
      const long jhi =
          std::min(ny * n - 1, static_cast<long>(std::floor((y + r - spec.y0_m) / h - 0.5)));
      const double xlo = (s.x[k] - r - spec.x0_m) / h - 0.5,
                   xhi = (s.x[k] + r - spec.x0_m) / h - 0.5;
      if (jlo > jhi || xhi < 0 || xlo > static_cast<double>(fx - 1)) continue;
      images.push_back({static_cast<std::uint32_t>(k), y});
      span.emplace_back(jlo / n, jhi / n);
      for (long J = jlo / n; J <= jhi / n; ++J)
        ++start[static_cast<std::size_t>(J) + 1];
    }
  }
  for (long J = 0; J < ny; ++J)
    start[static_cast<std::size_t>(J) + 1] += start[static_cast<std::size_t>(J)];
  std::vector<std::uint32_t> bucket(start.back());
  {
    std::vector<std::size_t> fill(start.begin(), start.end() - 1);
    for (std::size_t m = 0; m < images.size(); ++m)
      for (long J = span[m].first; J <= span[m].second; ++J)
        bucket[fill[static_cast<std::size_t>(J)]++] = static_cast<std::uint32_t>(m);
  }
  LayerMap map;
  map.depth_um.resize(ny, nx);
  map.pixel_size_um = spec.pixel_m * 1e6;
  map.valid = MaskGrid::Ones(ny, nx);
  map.info.source = LayerSource::dem;
  const double scale = 1e6 / static_cast<double>(n * n);  // m → µm, block mean
#pragma omp parallel
  {
    std::vector<double> fine(static_cast<std::size_t>(n * fx));
#pragma omp for schedule(dynamic, 1)
    for (long J = 0; J < ny; ++J) {
      std::fill(fine.begin(), fine.end(), 0.0);
      for (std::size_t b = start[static_cast<std::size_t>(J)];
           b < start[static_cast<std::size_t>(J) + 1]; ++b) {
        const auto& img = images[bucket[b]];
        const double xc = s.x[img.k], r = s.r[img.k], r2 = r * r;
        for (long jj = 0; jj < n; ++jj) {
          const double yc = spec.y0_m + (static_cast<double>(J * n + jj) + 0.5) * h;
          const double dy = yc - img.y, w2 = r2 - dy * dy;
          if (w2 <= 0) continue;
          const double w = std::sqrt(w2);
          const long ilo =
              std::max(0L, static_cast<long>(std::ceil((xc - w - spec.x0_m) / h - 0.5)));
          const long ihi =
              std::min(fx - 1, static_cast<long>(std::floor((xc + w - spec.x0_m) / h - 0.5)));
          double* row = fine.data() + jj * fx;
          for (long i = ilo; i <= ihi; ++i) {
            const double dx = spec.x0_m + (static_cast<double>(i) + 0.5) * h - xc;
            const double c2 = w2 - dx * dx;
            if (c2 > 0) row[i] += 2.0 * std::sqrt(c2);
          }
        }
      }
      for (long I = 0; I < nx; ++I) {
        double sum = 0;
        for (long jj = 0; jj < n; ++jj)
          for (long ii = 0; ii < n; ++ii)
            sum += fine[static_cast<std::size_t>(jj * fx + I * n + ii)];
        map.depth_um(J, I) = static_cast<float>(sum * scale);
      }
    }
  }
  return map;
}

}  // namespace layerscope::dem
