# Every dependency is a Debian 12 package installed by scripts/bootstrap.sh. Each lookup fails with
# a message naming the package to install.
find_package(PkgConfig QUIET)

function(layerscope_require found package)
  if(NOT ${found})
    message(FATAL_ERROR "layerscope: missing dependency - install the Debian package '${package}' "
                        "(or run: sudo scripts/bootstrap.sh)")
  endif()
endfunction()

layerscope_require(PKG_CONFIG_FOUND pkg-config)

find_package(Eigen3 3.3 QUIET NO_MODULE)
layerscope_require(Eigen3_FOUND libeigen3-dev)

pkg_check_modules(FFTW3 QUIET IMPORTED_TARGET fftw3)
layerscope_require(FFTW3_FOUND libfftw3-dev)

set(HDF5_PREFER_PARALLEL OFF)
find_package(HDF5 QUIET COMPONENTS C)
layerscope_require(HDF5_FOUND libhdf5-dev)

find_package(TIFF QUIET)
layerscope_require(TIFF_FOUND libtiff-dev)

find_package(GSL QUIET)
layerscope_require(GSL_FOUND libgsl-dev)

pkg_check_modules(XRL QUIET IMPORTED_TARGET libxrl)
layerscope_require(XRL_FOUND libxrl-dev)

find_package(ZLIB QUIET)
layerscope_require(ZLIB_FOUND zlib1g-dev)

pkg_check_modules(LIBDEFLATE QUIET IMPORTED_TARGET libdeflate)
layerscope_require(LIBDEFLATE_FOUND libdeflate-dev)

find_package(CLI11 QUIET CONFIG)
layerscope_require(CLI11_FOUND libcli11-dev)

pkg_check_modules(TOMLPP QUIET IMPORTED_TARGET tomlplusplus)
layerscope_require(TOMLPP_FOUND libtomlplusplus-dev)

find_package(fmt QUIET CONFIG)
layerscope_require(fmt_FOUND libfmt-dev)

find_package(spdlog QUIET CONFIG)
layerscope_require(spdlog_FOUND libspdlog-dev)

pkg_check_modules(NETTLE QUIET IMPORTED_TARGET nettle)
layerscope_require(NETTLE_FOUND nettle-dev)

pkg_check_modules(XXHASH QUIET IMPORTED_TARGET libxxhash)
layerscope_require(XXHASH_FOUND libxxhash-dev)

find_package(nlohmann_json QUIET CONFIG)
layerscope_require(nlohmann_json_FOUND nlohmann-json3-dev)

include(${CMAKE_CURRENT_LIST_DIR}/opencv.cmake)
layerscope_require(LAYERSCOPE_OPENCV_FOUND "libopencv-core-dev libopencv-imgproc-dev")

find_package(OpenMP QUIET COMPONENTS CXX)
layerscope_require(OpenMP_CXX_FOUND "g++ (libgomp)")

if(LAYERSCOPE_BUILD_TESTS)
  find_package(GTest QUIET)
  layerscope_require(GTest_FOUND "googletest libgtest-dev")
endif()
if(LAYERSCOPE_BUILD_BENCH)
  find_package(benchmark QUIET CONFIG)
  layerscope_require(benchmark_FOUND libbenchmark-dev)
endif()
