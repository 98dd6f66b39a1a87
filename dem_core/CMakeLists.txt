# Embedded DEM engine (issue "Embedded DEM engine"): particles, size distributions, composed
# contact law, plane walls, cell lists with a Verlet skin, velocity-Verlet loop. Not yet: the
# tessellated roller, blade and side walls, particle re-sorting, checkpoints, VTK output and the
# spreading scenario; the CLI offers no `dem` subcommand until they exist.
add_library(layerscope_dem
  src/law.cpp
  src/particles.cpp
  src/size_distribution.cpp
  src/roller.cpp
  src/walls.cpp
  src/simulation.cpp
  src/checkpoint.cpp
  src/vtk.cpp)
add_library(layerscope::dem ALIAS layerscope_dem)
target_include_directories(layerscope_dem PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(layerscope_dem
  PUBLIC layerscope::core
  PRIVATE layerscope_warnings fmt::fmt GSL::gsl hdf5::hdf5 OpenMP::OpenMP_CXX)
