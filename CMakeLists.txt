cmake_minimum_required(VERSION 3.25)
project(layerscope VERSION 0.1.0 DESCRIPTION "Thin powder-layer workbench for powder-bed AM"
        LANGUAGES C CXX)

option(LAYERSCOPE_BUILD_TESTS "Build the GoogleTest suites" ON)
option(LAYERSCOPE_BUILD_BENCH "Build the Google Benchmark targets in bench/" ON)
option(LAYERSCOPE_WERROR "Treat warnings in our code as errors" ON)
option(LAYERSCOPE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
set(LAYERSCOPE_PYTHON AUTO CACHE STRING "Build the Python module: AUTO (when pybind11 is found), ON, OFF")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# The static libraries also go into the Python module (a shared object): position-independent
# code, without semantic interposition so that calls inside a library still inline as in -fPIE.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fno-semantic-interposition>)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(warnings)
include(dependencies)
include(version)
include(packaging)

add_subdirectory(lib)
add_subdirectory(xray_core)
add_subdirectory(dem_core)
add_subdirectory(reports)
add_subdirectory(studies)
add_subdirectory(cli)
if(NOT LAYERSCOPE_PYTHON STREQUAL "OFF")
  add_subdirectory(python)
endif()

# The CMake package of the libraries that called layerscope_install_library (cmake/packaging.cmake).
layerscope_install_package()

if(LAYERSCOPE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(LAYERSCOPE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
