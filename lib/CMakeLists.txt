# lib (layerscope::core): the layer map and its I/O (HDF5, TIFF), summary statistics, CDF bands,
# the PSD and the washboard, defects (OpenCV core + imgproc), atomic writes. It includes Debian
# libraries only; every other room builds on it.
add_library(layerscope_core
  src/layer_map.cpp
  src/stats.cpp
  src/compare.cpp
  src/defects.cpp
  src/psd.cpp
  src/washboard.cpp
  src/store_h5.cpp
  src/tiff_map.cpp
  src/io_util.cpp
  src/memory_budget.cpp
  src/heap.cpp
  src/output_lock.cpp)
add_library(layerscope::core ALIAS layerscope_core)
# The generated version header (build tree only: no public header includes it) is used by the
# sources of core, xray, dem and the CLI.
target_include_directories(layerscope_core
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
         $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(layerscope_core
  PUBLIC Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:layerscope_warnings> fmt::fmt PkgConfig::FFTW3 hdf5::hdf5 TIFF::TIFF
          PkgConfig::NETTLE PkgConfig::XXHASH PkgConfig::LIBDEFLATE OpenMP::OpenMP_CXX
          layerscope_opencv::imgproc)
target_include_directories(layerscope_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/internal)  # h5_util.hpp
add_dependencies(layerscope_core layerscope_version)
layerscope_install_library(layerscope_core core)

# The TOML configuration reader (internal/layerscope/config_reader.hpp, header-only, needs toml++)
# shared by xray, dem and reports; not installed. Link it PRIVATE as
#   $<BUILD_INTERFACE:layerscope_config_reader> PkgConfig::TOMLPP
# (toml++ is a compiled library here: the explicit PkgConfig::TOMLPP keeps it in the export's
# link-only dependencies of the static libraries).
add_library(layerscope_config_reader INTERFACE)
target_include_directories(layerscope_config_reader
  INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/internal>)
target_link_libraries(layerscope_config_reader INTERFACE PkgConfig::TOMLPP fmt::fmt layerscope_core)

# The HDF5 helpers (internal/layerscope/h5_util.hpp, header-only) shared by the layer store here,
# dem and studies; not installed. Link it PRIVATE as $<BUILD_INTERFACE:layerscope_h5_util>
# hdf5::hdf5.
add_library(layerscope_h5_util INTERFACE)
target_include_directories(layerscope_h5_util
  INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/internal>)
target_link_libraries(layerscope_h5_util INTERFACE hdf5::hdf5 fmt::fmt layerscope_core)
