#pragma once
/// Detector TIFF stacks: multi-page TIFF (classic or BigTIFF; 16-bit unsigned, or 32-bit float),
/// or a folder / glob of single-frame TIFFs taken in natural order (frame2 before frame10). Frames
/// are read page by page, so memory is O(one frame) whatever the number of frames.
#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace layerscope::xray {

struct StackFormat {
  unsigned width = 0, height = 0;
  int bits = 0;  ///< 16 or 32
  bool is_float = false;
  bool operator==(const StackFormat&) const = default;
};

/// The files behind a stack spec, in natural order.
std::vector<std::string> stack_files(const std::string& spec);

struct AccumulateOptions {
  std::optional<std::array<int, 4>> crop;  ///< x0, y0, width, height
  int binning = 1;
  double saturation_dn = 65535;  ///< a raw pixel at or above this in any frame is saturated
  /// Temporal variance is accumulated over the first `variance_frames` frames only (sums of
  /// squares cost memory traffic; the sample stack needs none, the gain estimate needs few).
  std::size_t variance_frames = static_cast<std::size_t>(-1);
  /// Called after every frame with (frames done, frames total).
  std::function<void(std::size_t, std::size_t)> progress;
  /// The progress's total when the caller knows it (0: counted from the stack's page directories).
  std::size_t progress_total = 0;
  /// Also hash every file (xxh128_file's digest into StackSums::file_hashes). On the fast path
  /// (uncompressed 16-bit frames in file order) the hash is taken while summing: for each group of
  /// frames one thread hashes the file up to the group's end while the other adds the group's
  /// bands, then helps with the bands left.
  bool hash_files = false;
};

/// What a stack is to the inversion: dark frames (no beam), baseline (beam, no powder) or sample.
enum class StackRole { dark, baseline, sample };
/// "dark", "baseline" or "sample".
const char* role_name(StackRole role);

/// Per-pixel sums of one stack (after crop and binning), in double precision.
struct StackSums {
  std::string label;  ///< the stack in messages: its role, "dark[1]" for one of several blocks
  std::vector<std::string> files;
  StackFormat format;              ///< of the raw frames
  unsigned width = 0, height = 0;  ///< after crop and binning
  std::size_t frames = 0;
  std::vector<double> sum;          ///< over all frames
  std::vector<double> sum_sq;       ///< Σ v² over the first `variance_frames` frames
  std::vector<double> sum_for_sq;   ///< Σ v over the same frames (empty when they are all frames)
  std::size_t variance_frames = 0;  ///< frames behind sum_sq
  std::vector<std::uint8_t> saturated;   ///< 1 if any raw constituent pixel saturated in any frame
  std::string first_datetime;            ///< TIFF DateTime of the first frame, if any
  std::vector<std::string> file_hashes;  ///< per file (AccumulateOptions::hash_files)
  std::size_t saturated_pixels() const;
  double mean(std::size_t i) const { return sum[i] / static_cast<double>(frames); }
  /// Unbiased temporal variance of pixel i over the first variance_frames frames (0 if < 2).
  double variance(std::size_t i) const;
};

/// Reads and sums every frame of a stack. Throws InputError naming the file and frame for an empty
/// stack, a non-TIFF or truncated file, or frames of different sizes or bit depths.
/// `label` names the stack in messages ("dark", "baseline[1]" ...).
StackSums accumulate_stack(const std::string& spec, const std::string& label,
                           const AccumulateOptions& options);

/// One frame (index counted over the whole stack) after crop and binning, in DN.
std::vector<double> read_frame(const std::string& spec, const std::string& label, std::size_t index,
                               const AccumulateOptions& options, unsigned& width, unsigned& height);

/// The first frame's format (the first file's first page), without reading pixel data.
StackFormat first_frame_format(const std::string& spec, const std::string& label);

/// Number of frames in a stack without reading pixel data.
std::size_t count_frames(const std::string& spec, const std::string& label);

/// Writes frames (row-major, width × height, uint16) as one multi-page TIFF; BigTIFF when the
/// file would exceed 3.5 GB. `frame(i, buffer)` fills frame i.
void write_stack_u16(const std::string& path, unsigned width, unsigned height, std::size_t frames,
                     const std::function<void(std::size_t, std::vector<std::uint16_t>&)>& frame,
                     const std::string& description);

}  // namespace layerscope::xray
