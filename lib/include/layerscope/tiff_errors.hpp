#pragma once
/// libtiff reports errors through one process-wide handler; every layerscope module that reads or
/// writes TIFF shares this one, which keeps the last message of the calling thread so that it can
/// be put into an InputError/OutputError instead of being printed to stderr.
#include <string>

namespace layerscope {

/// Installs the handler (idempotent) and clears the calling thread's last message.
void tiff_errors_reset();
/// The last libtiff error message of the calling thread ("" if none since the reset).
const std::string& tiff_last_error();

}  // namespace layerscope
