# cli: the `layerscope` executable, one file per command under commands/ (options, progress,
# printing). It may include every room; nothing includes it.
add_executable(layerscope
  main.cpp
  commands/common.cpp
  commands/metrics.cpp
  commands/psd.cpp
  commands/washboard.cpp
  commands/demo.cpp
  commands/xray.cpp
  commands/xray_budget.cpp
  commands/dem.cpp
  commands/dem_render.cpp
  commands/dem_export.cpp
  commands/dem_repose.cpp
  commands/report.cpp
  commands/sweep.cpp
  commands/compare.cpp
  commands/defects.cpp)
target_include_directories(layerscope PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(layerscope PRIVATE layerscope::core layerscope::xray layerscope::dem layerscope::reports layerscope::studies layerscope_warnings
                                         CLI11::CLI11 fmt::fmt spdlog::spdlog
                                         nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
install(TARGETS layerscope RUNTIME DESTINATION bin)
# Under ASan + UBSan the commands (option parsing and output, CLI11 and JSON templates) build at
# -O1: at -O2 they took 46 % of the sanitized tree's compile time, and the suite's run time is in
# the libraries, which keep the tree's flags.
if(LAYERSCOPE_SANITIZE)
  target_compile_options(layerscope PRIVATE -O1)
endif()
