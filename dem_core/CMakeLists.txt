# Embedded DEM engine and the spreading scenario (docs/physics.md A, B): particles, size distributions,
# composed contact law, walls (plane, tessellated roller, blade), cell lists with a Verlet skin,
# velocity Verlet, checkpoints, VTK output, effective-depth ray casting, particle readers, spreading.
# It may include lib only.
add_library(layerscope_dem
  src/law.cpp
  src/particles.cpp
  src/size_distribution.cpp
  src/roller.cpp
  src/walls.cpp
  src/simulation.cpp
  src/neighbour_list.cpp
  src/force_plan.cpp
  src/pair_phase.cpp
  src/wall_phase.cpp
  src/integration.cpp
  src/pair_batch.cpp
  src/cell_pairs.cpp
  src/checkpoint.cpp
  src/vtk.cpp
  src/depth.cpp
  src/dump.cpp
  src/lammps_data.cpp
  src/lammps_deck.cpp
  src/spread_config.cpp
  src/spread.cpp
  src/hopper.cpp
  src/repose.cpp)
add_library(layerscope::dem ALIAS layerscope_dem)
target_include_directories(layerscope_dem
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(layerscope_dem
  PUBLIC layerscope::core
  PRIVATE $<BUILD_INTERFACE:layerscope_warnings> $<BUILD_INTERFACE:layerscope_config_reader>
          $<BUILD_INTERFACE:layerscope_h5_util> PkgConfig::TOMLPP fmt::fmt GSL::gsl hdf5::hdf5 ZLIB::ZLIB spdlog::spdlog OpenMP::OpenMP_CXX)
layerscope_install_library(layerscope_dem dem)
# The vectorised pair kernel: conditional square roots and divisions may be vectorised, and no
# multiply–add contraction, so every instruction-set clone rounds exactly as the scalar kernel.
# (-mtune-ctrl is GCC's: the clang build of fuzz/ goes without it.)
set_source_files_properties(src/pair_batch.cpp PROPERTIES COMPILE_OPTIONS
  "-fno-math-errno;-fno-trapping-math;-ffp-contract=off;-fopenmp-simd;$<$<CXX_COMPILER_ID:GNU>:-mtune-ctrl=use_gather>")
# The neighbour build's candidate test: its AVX-512 form rounds as the scalar one.
set_source_files_properties(src/cell_pairs.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
# The simulation's phases round as written (the skin check as the drift's lanes in pair_batch.cpp;
# the gathers and wall sums as the scalar kernel).
set_source_files_properties(src/simulation.cpp src/neighbour_list.cpp src/force_plan.cpp
  src/pair_phase.cpp src/wall_phase.cpp src/integration.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
# In the ASan + UBSan tree (GCC) the kernel keeps AddressSanitizer on every access and UBSan's
# value checks (integer overflow, shifts, conversions, bool and enum loads), without UBSan's
# pointer checks (bounds, object size, alignment, pointer overflow), whose out-of-bounds cases
# ASan catches there as well: they doubled the file's compile time (130 against 65 s; the whole
# tree compiles in about 890 s of CPU).
if(LAYERSCOPE_SANITIZE AND NOT LAYERSCOPE_FUZZ)
  set_property(SOURCE src/pair_batch.cpp APPEND PROPERTY COMPILE_OPTIONS
    -fno-sanitize=pointer-overflow,alignment,object-size,bounds,vptr)
endif()
# The fuzz tree (clang) builds the kernel without sanitizers or coverage: no harness reaches it
# (they call the readers), and instrumented it took 260–340 s to compile, the tree's longest file
# by far (12 s without).
if(LAYERSCOPE_FUZZ)
  set_property(SOURCE src/pair_batch.cpp APPEND PROPERTY COMPILE_OPTIONS -fno-sanitize=all)
  # (On its own in a unity build: its options must not reach the files batched with it.)
  set_property(SOURCE src/pair_batch.cpp PROPERTY SKIP_UNITY_BUILD_INCLUSION ON)
endif()
