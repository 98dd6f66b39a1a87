add_library(layerscope_core
  src/layer_map.cpp
  src/stats.cpp
  src/psd.cpp
  src/washboard.cpp
  src/store_h5.cpp
  src/tiff_map.cpp
  src/io_util.cpp)
add_library(layerscope::core ALIAS layerscope_core)
target_include_directories(layerscope_core
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
         $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>)
target_link_libraries(layerscope_core
  PUBLIC Eigen3::Eigen
  PRIVATE layerscope_warnings fmt::fmt PkgConfig::FFTW3 hdf5::hdf5 TIFF::TIFF PkgConfig::NETTLE
          OpenMP::OpenMP_CXX)
add_dependencies(layerscope_core layerscope_version)
