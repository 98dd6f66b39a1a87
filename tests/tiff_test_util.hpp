#pragma once
// Writes small hand-made TIFF files for tests (frames of one constant value) directly with
// libtiff, independently of layerscope's own writers.
#include <tiffio.h>

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace layerscope::test {

struct TestTiff {
  unsigned width = 8, height = 8;
  int bits = 16;  ///< 16 (unsigned) or 32 (float)
  unsigned frames = 1;
  unsigned rows_per_strip = 0;  ///< 0: libtiff's default
  double value = 0;
  std::optional<float> resolution;  ///< XResolution = YResolution
  uint16_t resolution_unit = RESUNIT_NONE;
  const char* mode = "w";  ///< "w8" for BigTIFF
};

inline void write_test_tiff(const std::string& path, const TestTiff& s) {
  TIFF* t = TIFFOpen(path.c_str(), s.mode);
  if (!t) throw std::runtime_error("cannot create " + path);
  std::vector<uint16_t> row16(s.width, static_cast<uint16_t>(s.value));
  std::vector<float> row32(s.width, static_cast<float>(s.value));
  for (unsigned f = 0; f < s.frames; ++f) {
    TIFFSetField(t, TIFFTAG_IMAGEWIDTH, s.width);
    TIFFSetField(t, TIFFTAG_IMAGELENGTH, s.height);
    TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, s.bits);
    if (s.bits == 32) TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_IEEEFP);
    TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, 1);
    TIFFSetField(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
    if (s.rows_per_strip) TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, s.rows_per_strip);
    if (s.resolution) {
      TIFFSetField(t, TIFFTAG_XRESOLUTION, *s.resolution);
      TIFFSetField(t, TIFFTAG_YRESOLUTION, *s.resolution);
      TIFFSetField(t, TIFFTAG_RESOLUTIONUNIT, s.resolution_unit);
    }
    for (uint32_t r = 0; r < s.height; ++r) {
      TIFFWriteScanline(t, s.bits == 32 ? static_cast<void*>(row32.data()) : row16.data(), r, 0);
    }
    if (s.frames > 1) TIFFWriteDirectory(t);
  }
  TIFFClose(t);
}

}  // namespace layerscope::test
