#include "layerscope/psd.hpp"

#include <fftw3.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <tuple>

#include "layerscope/error.hpp"

namespace layerscope {

const char* to_string(Detrend d) {
  return d == Detrend::plane ? "plane" : "mean";
}
const char* to_string(Window w) {
  return w == Window::hann ? "hann" : "none";
}
const char* to_string(SpreadingAxis a) {
  return a == SpreadingAxis::y ? "y" : "x";
}
const char* to_string(SpectrumRegion r) {
  switch (r) {
    case SpectrumRegion::radial:
      return "radial";
    case SpectrumRegion::spreading_wedge:
      return "spreading_wedge";
    case SpectrumRegion::transverse_wedge:
      return "transverse_wedge";
  }
  return "radial";
}

namespace {

/// A bin or estimate that has no data (NaN in the tables).
constexpr double kNoEstimate = std::numeric_limits<double>::quiet_NaN();

struct FftwFree {
  void operator()(void* p) const { fftw_free(p); }
};
template <class T>
using FftwBuffer = std::unique_ptr<T[], FftwFree>;

template <class T>
FftwBuffer<T> fftw_buffer(std::size_t n) {
  auto* p = static_cast<T*>(fftw_malloc(sizeof(T) * n));
  if (!p) throw std::bad_alloc();
  return FftwBuffer<T>(p);
}

/// Process-wide cache of real-to-complex 2-D plans. Planning is serialised (FFTW's planner is not
/// thread-safe); execution uses the new-array interface and may run concurrently. Buffers from
/// fftw_malloc share the planning buffers' alignment, as the new-array interface requires.
class PlanCache {
 public:
  static PlanCache& instance() {
    static PlanCache cache;
    return cache;
  }
  fftw_plan get(int ny, int nx, FftPlanning rigour) {
    const auto key = std::make_tuple(ny, nx, rigour == FftPlanning::measure);
    std::lock_guard<std::mutex> lock(mutex_);
    if (auto it = plans_.find(key); it != plans_.end()) return it->second;
    const auto n = static_cast<std::size_t>(ny) * static_cast<std::size_t>(nx);
    auto in = fftw_buffer<double>(n);
    auto out = fftw_buffer<fftw_complex>(static_cast<std::size_t>(ny) *
                                         static_cast<std::size_t>(nx / 2 + 1));
    const unsigned flags = rigour == FftPlanning::measure ? FFTW_MEASURE : FFTW_ESTIMATE;
    fftw_plan p = fftw_plan_dft_r2c_2d(ny, nx, in.get(), out.get(), flags);
    if (!p) throw AnalysisError(fmt::format("FFTW could not plan a {}×{} transform", ny, nx));
    plans_.emplace(key, p);
    return p;
  }
  ~PlanCache() {
    for (auto& [k, p] : plans_)
      fftw_destroy_plan(p);
  }
  PlanCache(const PlanCache&) = delete;
  PlanCache& operator=(const PlanCache&) = delete;

 private:
  PlanCache() = default;
  std::mutex mutex_;
  std::map<std::tuple<int, int, bool>, fftw_plan> plans_;
};

/// Per-thread transform buffers for the last shape used. Reusing them matters: the first transform
/// into freshly mapped pages costs about 5× a warm one (page faults on the strided writes).
struct Workspace {
  std::size_t n_in = 0, n_out = 0;
  FftwBuffer<double> in;
  FftwBuffer<fftw_complex> out;
  void ensure(std::size_t ni, std::size_t no) {
    if (ni != n_in) in = fftw_buffer<double>(ni), n_in = ni;
    if (no != n_out) out = fftw_buffer<fftw_complex>(no), n_out = no;
  }
};
Workspace& workspace() {
  thread_local Workspace ws;
  return ws;
}

struct Rect {
  Eigen::Index row = 0, col = 0, rows = 0, cols = 0;
};

/// Largest all-valid axis-aligned rectangle (histogram-stack method, O(N)).
Rect largest_valid_rect(const LayerMap& map) {
  const auto ny = map.rows(), nx = map.cols();
  if (map.valid.size() == 0 || (map.valid != 0).all()) return {0, 0, ny, nx};
  std::vector<Eigen::Index> height(static_cast<std::size_t>(nx), 0), stack;
  Rect best;
  for (Eigen::Index r = 0; r < ny; ++r) {
    for (Eigen::Index c = 0; c < nx; ++c) {
      auto& h = height[static_cast<std::size_t>(c)];
      h = map.valid(r, c) ? h + 1 : 0;
    }
    stack.clear();
    for (Eigen::Index c = 0; c <= nx; ++c) {
      const Eigen::Index h = c < nx ? height[static_cast<std::size_t>(c)] : 0;
      while (!stack.empty() && height[static_cast<std::size_t>(stack.back())] >= h) {
        const Eigen::Index top = height[static_cast<std::size_t>(stack.back())];
        stack.pop_back();
        const Eigen::Index left = stack.empty() ? 0 : stack.back() + 1;
        const Eigen::Index w = c - left;
        // Only rectangles of at least 4 × 4 qualify: the largest-area one may be a thin strip.
        if (top >= 4 && w >= 4 && top * w > best.rows * best.cols)
          best = {r - top + 1, left, top, w};
      }
      stack.push_back(c);
    }
  }
  return best;
}

/// Symmetric Hann taper of length n.
std::vector<double> hann(Eigen::Index n) {
  std::vector<double> w(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    w[static_cast<std::size_t>(i)] =
        0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) /
                             static_cast<double>(n - 1));
  }
  return w;
}

}  // namespace

double Psd2D::total_um2() const {
  double t = 0.0;
  const auto nh = half_cols();
  for (Eigen::Index k = 0; k < ny; ++k) {
    for (Eigen::Index l = 0; l < nh; ++l) {
      t += multiplicity(l) * half[static_cast<std::size_t>(k * nh + l)];
    }
  }
  return t;
}

DepthGrid Psd2D::full_shifted() const {
  DepthGrid g(ny, nx);
  const auto nh = half_cols();
  for (Eigen::Index k = 0; k < ny; ++k) {
    for (Eigen::Index l = 0; l < nx; ++l) {
      // P[k, l] = P[−k, −l] for the columns that the half plane does not hold.
      const bool direct = l < nh;
      const Eigen::Index kk = direct ? k : (ny - k) % ny;
      const Eigen::Index ll = direct ? l : nx - l;
      const double p = half[static_cast<std::size_t>(kk * nh + ll)];
      g((k + ny / 2) % ny, (l + nx / 2) % nx) = static_cast<float>(p);
    }
  }
  return g;
}

Psd2D psd_2d(const LayerMap& map, const PsdOptions& options) {
  const Rect rc = largest_valid_rect(map);
  if (rc.rows < 4 || rc.cols < 4) {
    throw AnalysisError(fmt::format(
        "map '{}': no all-valid rectangle of at least 4×4 pixels; the PSD needs one", map.name));
  }
  Psd2D psd;
  psd.ny = rc.rows;
  psd.nx = rc.cols;
  psd.crop_row = rc.row;
  psd.crop_col = rc.col;
  psd.pixel_size_um = map.pixel_size_um;
  psd.df_x_per_mm = 1.0 / (static_cast<double>(psd.nx) * map.pixel_size_um * 1e-3);
  psd.df_y_per_mm = 1.0 / (static_cast<double>(psd.ny) * map.pixel_size_um * 1e-3);
  psd.detrend = options.detrend;
  psd.window = options.window;
  psd.spreading_axis = options.spreading_axis;

  const auto ny = psd.ny, nx = psd.nx, nh = psd.half_cols();
  const auto n = static_cast<std::size_t>(ny * nx);
  const double nd = static_cast<double>(n);
  fftw_plan plan =
      PlanCache::instance().get(static_cast<int>(ny), static_cast<int>(nx), options.planning);
  Workspace& ws = workspace();
  ws.ensure(n, static_cast<std::size_t>(ny * nh));
  double* const u = ws.in.get();
  double sum = 0.0;
  for (Eigen::Index r = 0; r < ny; ++r) {
    const float* src = map.depth_um.data() + (rc.row + r) * map.cols() + rc.col;
    double* dst = u + r * nx;
    double rs = 0.0;
    for (Eigen::Index c = 0; c < nx; ++c)
      rs += (dst[c] = src[c]);
    sum += rs;
  }
  const double mean = sum / nd;
  // Plane: with centred coordinates x_c, y_c on a full rectangle, the least-squares slopes
  // decouple: b = Σ u x_c / Σ x_c², c = Σ u y_c / Σ y_c².
  double bx = 0.0, cy = 0.0;
  const double xc0 = 0.5 * static_cast<double>(nx - 1), yc0 = 0.5 * static_cast<double>(ny - 1);
  if (options.detrend == Detrend::plane) {
    double sux = 0.0, suy = 0.0;
    for (Eigen::Index r = 0; r < ny; ++r) {
      const double* row = u + r * nx;
      double rx = 0.0, rsum = 0.0;
      for (Eigen::Index c = 0; c < nx; ++c) {
        rx += (row[c] - mean) * (static_cast<double>(c) - xc0);
        rsum += row[c] - mean;
      }
      sux += rx;
      suy += rsum * (static_cast<double>(r) - yc0);
    }
    const double sxx = static_cast<double>(ny) * static_cast<double>(nx) *
                       (static_cast<double>(nx) * nx - 1.0) / 12.0;
    const double syy = static_cast<double>(nx) * static_cast<double>(ny) *
                       (static_cast<double>(ny) * ny - 1.0) / 12.0;
    bx = sux / sxx;
    cy = suy / syy;
  }
  double var = 0.0;
  for (Eigen::Index r = 0; r < ny; ++r) {
    double* row = u + r * nx;
    const double off = mean + cy * (static_cast<double>(r) - yc0);
    double rv = 0.0;
    for (Eigen::Index c = 0; c < nx; ++c) {
      const double v = row[c] - off - bx * (static_cast<double>(c) - xc0);
      row[c] = v;
      rv += v * v;
    }
    var += rv;
  }
  psd.variance_um2 = var / nd;
  if (options.window == Window::hann) {
    const auto wy = hann(ny), wx = hann(nx);
    double sy = 0.0, sx = 0.0;
    for (double w : wy)
      sy += w * w;
    for (double w : wx)
      sx += w * w;
    const double scale =
        1.0 / std::sqrt((sy / static_cast<double>(ny)) * (sx / static_cast<double>(nx)));
    for (Eigen::Index r = 0; r < ny; ++r) {
      double* row = u + r * nx;
      const double f = scale * wy[static_cast<std::size_t>(r)];
      for (Eigen::Index c = 0; c < nx; ++c)
        row[c] *= f * wx[static_cast<std::size_t>(c)];
    }
  }
  fftw_complex* const spec = ws.out.get();
  fftw_execute_dft_r2c(plan, u, spec);
  psd.half.resize(static_cast<std::size_t>(ny * nh));
  const double inv_n2 = 1.0 / (nd * nd);
  for (std::size_t i = 0; i < psd.half.size(); ++i) {
    psd.half[i] = (spec[i][0] * spec[i][0] + spec[i][1] * spec[i][1]) * inv_n2;
  }
  if (map.uncertainty_um) {
    double s2 = 0.0;
    for (Eigen::Index r = 0; r < ny; ++r) {
      for (Eigen::Index c = 0; c < nx; ++c) {
        const double s = (*map.uncertainty_um)(rc.row + r, rc.col + c);
        s2 += s * s;
      }
    }
    psd.noise_variance_um2 = s2 / nd;
  }
  return psd;
}

namespace {

double max_radius(const Psd2D& psd) {
  const double fx = static_cast<double>(psd.nx / 2) * psd.df_x_per_mm;
  const double fy = static_cast<double>(psd.ny / 2) * psd.df_y_per_mm;
  return std::sqrt(fx * fx + fy * fy);
}

}  // namespace

SpectrumBins log_bins(const Psd2D& psd, int per_decade) {
  if (per_decade < 1)
    throw ConfigError(fmt::format("bins per decade is {}; expected ≥ 1", per_decade));
  const double lo = std::min(psd.df_x_per_mm, psd.df_y_per_mm);  // 1 / max(L_x, L_y)
  const double hi = max_radius(psd) * (1.0 + 1e-9);
  SpectrumBins b;
  b.log_spaced = true;
  const double step = 1.0 / per_decade;
  const double decades = std::log10(hi / lo);
  const int n = std::max(1, static_cast<int>(std::ceil(decades / step - 1e-9)));
  for (int i = 0; i <= n; ++i)
    b.edges_per_mm.push_back(lo * std::pow(10.0, i * step));
  b.edges_per_mm.back() = std::max(b.edges_per_mm.back(), hi);
  return b;
}

SpectrumBins linear_bins(const Psd2D& psd, double width_per_mm) {
  if (!(width_per_mm > 0.0)) {
    throw ConfigError(fmt::format("bin width is {} mm^-1; expected > 0", width_per_mm));
  }
  const double hi = max_radius(psd) * (1.0 + 1e-9);
  SpectrumBins b;
  b.log_spaced = false;
  const auto n = static_cast<std::size_t>(std::ceil(hi / width_per_mm));
  if (n > 1000000) throw ConfigError("bin width gives more than 10^6 bins");
  for (std::size_t i = 0; i <= n; ++i)
    b.edges_per_mm.push_back(static_cast<double>(i) * width_per_mm);
  return b;
}

SpectrumBins explicit_bins(std::vector<double> edges, bool log_spaced) {
  if (edges.size() < 2) throw ConfigError("bin edges: expected at least two edges");
  for (std::size_t i = 0; i < edges.size(); ++i) {
    if (!std::isfinite(edges[i]) || edges[i] < 0.0 || (log_spaced && edges[i] <= 0.0)) {
      throw ConfigError(fmt::format("bin edge {} is {}; expected a finite value {} 0", i, edges[i],
                                    log_spaced ? ">" : "≥"));
    }
    if (i > 0 && !(edges[i] > edges[i - 1])) {
      throw ConfigError(fmt::format("bin edges must increase strictly: edge {} = {} follows {}", i,
                                    edges[i], edges[i - 1]));
    }
  }
  return {std::move(edges), log_spaced};
}

namespace {

struct Acc {
  std::vector<double> var;  // [region][bin + 2]: index 0 = below, nb + 1 = beyond
  std::vector<std::size_t> cells, nondc;
};

/// One pass over the half plane accumulating all requested regions. Rows are cut into fixed
/// blocks reduced in order, so the result does not depend on the thread count.
PsdSpectra accumulate(const Psd2D& psd, const SpectrumBins& bins, double half_angle_deg,
                      bool want_wedges) {
  if (bins.edges_per_mm.size() < 2) throw ConfigError("spectrum needs at least two bin edges");
  if (!(half_angle_deg > 0.0 && half_angle_deg <= 90.0)) {
    throw ConfigError(fmt::format("wedge half-angle is {}°; expected in (0, 90]", half_angle_deg));
  }
  const auto& e = bins.edges_per_mm;
  const std::size_t nb = e.size() - 1, stride = nb + 2;
  const int regions = want_wedges ? 3 : 1;
  const double sin_t = std::sin(half_angle_deg * std::numbers::pi / 180.0);
  const double cos_t =
      half_angle_deg >= 90.0 ? 0.0 : std::cos(half_angle_deg * std::numbers::pi / 180.0);
  const auto ny = psd.ny, nh = psd.half_cols();
  const bool sx = psd.spreading_axis == SpreadingAxis::x;
  constexpr Eigen::Index kRowsPerBlock = 32;
  const Eigen::Index nblocks = (ny + kRowsPerBlock - 1) / kRowsPerBlock;
  std::vector<Acc> parts(static_cast<std::size_t>(nblocks));
  std::vector<double> fx2(static_cast<std::size_t>(nh));
  for (Eigen::Index l = 0; l < nh; ++l)
    fx2[static_cast<std::size_t>(l)] = psd.fx_per_mm(l);

#pragma omp parallel for schedule(dynamic, 1)
  for (Eigen::Index b = 0; b < nblocks; ++b) {
    Acc& a = parts[static_cast<std::size_t>(b)];
    a.var.assign(stride * regions, 0.0);
    a.cells.assign(stride * regions, 0);
    a.nondc.assign(stride * regions, 0);
    const Eigen::Index k_end = std::min(ny, (b + 1) * kRowsPerBlock);
    for (Eigen::Index k = b * kRowsPerBlock; k < k_end; ++k) {
      const double fy = psd.fy_per_mm(k);
      const double* row = psd.half.data() + k * nh;
      for (Eigen::Index l = 0; l < nh; ++l) {
        const double fx = fx2[static_cast<std::size_t>(l)];
        const double fr = std::sqrt(fx * fx + fy * fy);
        const bool dc = (k == 0 && l == 0);
        std::size_t slot;
        if (dc || fr < e.front())  // DC always counts as "below", whatever the edges
          slot = 0;
        else if (fr >= e.back())
          slot = nb + 1;
        else
          slot = static_cast<std::size_t>(std::upper_bound(e.begin(), e.end(), fr) - e.begin());
        const int m = psd.multiplicity(l);
        const double p = m * row[l];
        a.var[slot] += p;
        a.cells[slot] += static_cast<std::size_t>(m);
        a.nondc[slot] += dc ? 0U : static_cast<std::size_t>(m);
        if (!want_wedges || dc) continue;
        const double fs = std::abs(sx ? fx : fy), ft = std::abs(sx ? fy : fx);
        if (ft * cos_t <= fs * sin_t) {  // within ±θ of the spreading axis (valid up to 90°)
          a.var[stride + slot] += p;
          a.cells[stride + slot] += static_cast<std::size_t>(m);
          a.nondc[stride + slot] += static_cast<std::size_t>(m);
        }
        if (fs * cos_t <= ft * sin_t) {
          a.var[2 * stride + slot] += p;
          a.cells[2 * stride + slot] += static_cast<std::size_t>(m);
          a.nondc[2 * stride + slot] += static_cast<std::size_t>(m);
        }
      }
    }
  }
  Acc t;
  t.var.assign(stride * regions, 0.0);
  t.cells.assign(stride * regions, 0);
  t.nondc.assign(stride * regions, 0);
  for (const auto& a : parts) {
    for (std::size_t i = 0; i < t.var.size(); ++i) {
      t.var[i] += a.var[i];
      t.cells[i] += a.cells[i];
      t.nondc[i] += a.nondc[i];
    }
  }
  const double nd = static_cast<double>(psd.ny * psd.nx);
  const double noise_cell = psd.noise_variance_um2 ? *psd.noise_variance_um2 / nd : kNoEstimate;
  auto build = [&](int region, SpectrumRegion kind) {
    Spectrum1D s;
    s.region = kind;
    s.half_angle_deg = kind == SpectrumRegion::radial ? 0.0 : half_angle_deg;
    const std::size_t o = stride * static_cast<std::size_t>(region);
    s.below_variance_um2 = t.var[o];
    s.below_cells = t.cells[o];
    s.beyond_variance_um2 = t.var[o + nb + 1];
    s.beyond_cells = t.cells[o + nb + 1];
    s.total_variance_um2 = 0.0;
    for (std::size_t i = 0; i < stride; ++i)
      s.total_variance_um2 += t.var[o + i];
    for (std::size_t i = 0; i < nb; ++i) {
      SpectrumBin bin;
      bin.f_lo_per_mm = e[i];
      bin.f_hi_per_mm = e[i + 1];
      bin.f_centre_per_mm = bins.log_spaced ? std::sqrt(e[i] * e[i + 1]) : 0.5 * (e[i] + e[i + 1]);
      bin.cells = t.cells[o + i + 1];
      bin.variance_um2 = bin.cells ? t.var[o + i + 1] : kNoEstimate;
      bin.density_um2_mm = bin.cells ? bin.variance_um2 / (e[i + 1] - e[i]) : kNoEstimate;
      bin.noise_variance_um2 =
          bin.cells ? static_cast<double>(t.nondc[o + i + 1]) * noise_cell : kNoEstimate;
      s.bins.push_back(bin);
    }
    return s;
  };
  PsdSpectra out;
  out.radial = build(0, SpectrumRegion::radial);
  if (want_wedges) {
    out.spreading = build(1, SpectrumRegion::spreading_wedge);
    out.transverse = build(2, SpectrumRegion::transverse_wedge);
  }
  // Detrending removes 1 (mean) or 3 (plane) degrees of freedom from the white noise.
  const double removed = psd.detrend == Detrend::plane ? 3.0 : 1.0;
  out.noise_total_um2 =
      psd.noise_variance_um2 ? *psd.noise_variance_um2 * (nd - removed) / nd : kNoEstimate;
  out.noise_corrected_variance_um2 = psd.variance_um2 - out.noise_total_um2;
  return out;
}

}  // namespace

Spectrum1D psd_radial_sum(const Psd2D& psd, const SpectrumBins& bins) {
  return accumulate(psd, bins, 15.0, false).radial;
}

Spectrum1D psd_wedge_sum(const Psd2D& psd, const SpectrumBins& bins, SpectrumRegion region,
                         double half_angle_deg) {
  if (region == SpectrumRegion::radial) return psd_radial_sum(psd, bins);
  auto s = accumulate(psd, bins, half_angle_deg, true);
  return region == SpectrumRegion::spreading_wedge ? s.spreading : s.transverse;
}

PsdSpectra psd_spectra(const Psd2D& psd, const SpectrumBins& bins, double half_angle_deg) {
  return accumulate(psd, bins, half_angle_deg, true);
}

}  // namespace layerscope
