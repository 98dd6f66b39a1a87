add_library(layerscope_xray
  src/material.cpp
  src/spectrum.cpp
  src/detector.cpp
  src/forward_model.cpp
  src/config.cpp
  src/stack.cpp
  src/noise.cpp
  src/inversion.cpp
  src/synthesize.cpp)
add_library(layerscope::xray ALIAS layerscope_xray)
target_include_directories(layerscope_xray PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(layerscope_xray
  PUBLIC layerscope::core
  PRIVATE layerscope_warnings fmt::fmt PkgConfig::XRL GSL::gsl TIFF::TIFF PkgConfig::TOMLPP
          OpenMP::OpenMP_CXX)
