#pragma once
/// Checks of a TIFF page's claimed size before its pixels are allocated (tiff_map.cpp, the X-ray
/// stack reader): the memory budget, and what the file can hold.
#include <tiffio.h>

#include <cstdint>
#include <string>

namespace layerscope {

/// InputError naming `where` (file and page) when the current directory's pixels would exceed
/// the memory budget, a strip or tile lies beyond the file's `file_size` bytes, an uncompressed
/// page stores fewer bytes than its width × height claim, or a compressed one claims more than
/// 4096 × what it stores (more than any TIFF codec packs).
void check_tiff_page(TIFF* t, std::uint64_t file_size, const std::string& where);

}  // namespace layerscope
