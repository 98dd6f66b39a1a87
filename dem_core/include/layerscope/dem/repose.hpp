#pragma once
/// Angle of repose (docs/dem.md "Angle of repose"): the dose settled in the heap box (as for
/// spreading: x ∈ [0, heap_length], walls at both ends, periodic in y) is released by removing
/// both walls at once (the 2-D analogue of the lifted-cylinder test, lifted instantly) and
/// collapses onto the plate into a ridge along y; once at rest ([settle] criteria) its angle is
/// measured from the surface profile; the "azimuths" are the ridge's two flanks in each y strip.
///   profile: in each of `strips` y strips and x bins of width `bin` over `span` centred on the
///            axis (the box's centre), h = the highest sphere top z + r of the spheres centred
///            in the bin (0 in an empty bin);
///   band:    per flank, the bins from the strip-averaged profile's peak outwards where that
///            profile lies between 20 % and 80 % of its peak (for a cone of radius R, the band
///            0.2 R … 0.8 R of the distance from the axis);
///   angle:   per flank and strip, atan(−slope) of the least-squares line of the strip's h
///            against the distance from the axis over the band; a band of fewer than three bins
///            (a steep flank): the 80 %-to-20 % fall of the peak over the band (at least one
///            bin); the heap's angle is their mean, its spread their sample std.
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "layerscope/dem/particles.hpp"
#include "layerscope/dem/spread.hpp"

namespace layerscope::dem {

struct ReposeMeasurement {
  double angle_deg = 0, spread_deg = 0;
  std::vector<double> angles_deg;  ///< per flank and strip: left flank strips, then right
  double height_m = 0, radius_left_m = 0, radius_right_m = 0, axis_x_m = 0, bin_m = 0;
  std::size_t strips = 0, particles = 0;
  std::vector<double> profile_x_m, profile_h_m;  ///< the strip-averaged profile, bin centres
};

/// The measurement above (AnalysisError when a strip is empty).
ReposeMeasurement measure_repose(const Particles& heap, double axis_x_m, double span_m,
                                 double period_y_m, double bin_m, std::size_t strips);

/// The test's configuration from a spreading one: scenario heap (the box: heap_length, the
/// dose; bed_length is the span measured).
SpreadConfig repose_config(SpreadConfig c);

struct ReposeRun {
  Particles heap;
  ReposeMeasurement angle;
  SpreadConfig config;  ///< resolved
  bool at_rest = true;  ///< the collapse came to rest within settle.max_time_ms
};

/// The box's settling options: settle_only into `heap`, checkpoint at `checkpoint` (resumable).
SpreadOptions pour_options(Particles& heap, const std::string& checkpoint, bool resume);

/// Collapses a settled heap of the resolved repose_config `config` on the plate and measures it
/// (strips about four median diameters wide, bins of one median diameter).
ReposeRun measure_pour(const SpreadConfig& config, Particles heap);

/// Writes a test (the collapsed particles, profile, angles, resolved config, seed, version)
/// atomically.
void write_repose(const std::string& path, const ReposeRun& run, bool force,
                  const std::map<std::string, std::string>& provenance);

/// The scalars write_repose stored (angle, spread, height, feet, axis, bin, strips; the vectors
/// left empty) and whether the collapse came to rest. InputError naming the file when it is not
/// a repose file.
ReposeMeasurement read_repose(const std::string& path, bool* at_rest = nullptr);

}  // namespace layerscope::dem
