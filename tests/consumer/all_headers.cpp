// Compiles every installed layerscope header and links one function of each library (not run:
// the check is that the build succeeds). Exit 0.
#include "installed_headers.hpp"

int main() {
  namespace ls = layerscope;
  auto* volatile core = &ls::valid_count;
  auto* volatile xray = &ls::xray::parse_xray_config;
  auto* volatile dem = &ls::dem::spread_preset;
  auto* volatile study = &ls::reports::load_study_manifest;
  auto* volatile figure = &ls::reports::render_line_figure;
  return core && xray && dem && study && figure ? 0 : 1;
}
