# Studies: workflows that span rooms (X-ray, DEM, reports): the demo, parameter sweeps and DEM
# renders. It may include reports, xray, dem and lib; only the CLI includes it.
add_library(layerscope_studies src/demo.cpp src/sweep_plan.cpp src/sweep_run.cpp src/sweep_collect.cpp
                               src/sweep_engines.cpp src/render.cpp)
add_library(layerscope::studies ALIAS layerscope_studies)
target_include_directories(layerscope_studies
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(layerscope_studies
  PUBLIC layerscope::dem layerscope::core layerscope::reports
  PRIVATE layerscope::xray $<BUILD_INTERFACE:layerscope_warnings>
          $<BUILD_INTERFACE:layerscope_config_reader>
          $<BUILD_INTERFACE:layerscope_h5_util> PkgConfig::TOMLPP fmt::fmt spdlog::spdlog
          nlohmann_json::nlohmann_json hdf5::hdf5)
