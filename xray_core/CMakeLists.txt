# xray_core (layerscope::xray): tube spectrum, attenuation (xraylib), detector, forward model T(d),
# stack reading, noise and gain, the inversion to effective depth, synthetic stacks
# (docs/physics.md C). It may include lib only.
add_library(layerscope_xray
  src/material.cpp
  src/spectrum.cpp
  src/detector.cpp
  src/forward_model.cpp
  src/config.cpp
  src/stack.cpp
  src/noise.cpp
  src/inversion.cpp
  src/synthesize.cpp
  src/budget.cpp
  src/calibrate.cpp)
add_library(layerscope::xray ALIAS layerscope_xray)
target_include_directories(layerscope_xray
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(layerscope_xray
  PUBLIC layerscope::core
  PRIVATE $<BUILD_INTERFACE:layerscope_warnings> $<BUILD_INTERFACE:layerscope_config_reader>
          PkgConfig::TOMLPP fmt::fmt PkgConfig::XRL PkgConfig::XXHASH GSL::gsl TIFF::TIFF
          OpenMP::OpenMP_CXX)
layerscope_install_library(layerscope_xray xray)
