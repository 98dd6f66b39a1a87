# Reports: tables (CSV and text), figures (PLplot: PNG, SVG, PDF through its cairo drivers) and
# study manifests (TOML) turned into a directory of tables, figures and an index. It may include
# lib only.
pkg_check_modules(PLPLOTCXX QUIET IMPORTED_TARGET plplot-c++ plplot)
layerscope_require(PLPLOTCXX_FOUND "libplplot-dev plplot-driver-cairo")
pkg_check_modules(CAIRO QUIET IMPORTED_TARGET cairo)
layerscope_require(CAIRO_FOUND libcairo2-dev)

add_library(layerscope_reports
  src/figure.cpp
  src/compare.cpp
  src/defects.cpp
  src/format.cpp
  src/index_page.cpp
  src/study.cpp
  src/study_sections.cpp
  src/tables.cpp)
add_library(layerscope::reports ALIAS layerscope_reports)
target_include_directories(layerscope_reports
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# Reports use core only (no xray or dem header); nlohmann_json is in format.hpp.
target_link_libraries(layerscope_reports
  PUBLIC layerscope::core nlohmann_json::nlohmann_json
  PRIVATE $<BUILD_INTERFACE:layerscope_warnings> $<BUILD_INTERFACE:layerscope_config_reader>
          PkgConfig::TOMLPP fmt::fmt PkgConfig::PLPLOTCXX PkgConfig::CAIRO)
layerscope_install_library(layerscope_reports reports)
