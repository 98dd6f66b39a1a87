# CTest consumer.find_package (cmake -P): installs the layerscope build BUILD_DIR into a temporary
# prefix, configures tests/consumer (CONSUMER_SOURCE_DIR) against it with CMAKE_PREFIX_PATH, builds
# it, runs its metric check, and removes the temporary directories. Any failing step fails the test.
#   -DBUILD_DIR=... -DCONSUMER_SOURCE_DIR=... -DWORK_DIR=<parent of the temporary directories>
#   [-DCONFIG=<build type>] [-DGENERATOR=...] [-DCXX_COMPILER=...]
foreach(_var IN ITEMS BUILD_DIR CONSUMER_SOURCE_DIR WORK_DIR)
  if(NOT DEFINED ${_var})
    message(FATAL_ERROR "run.cmake: -D${_var}=... is required")
  endif()
endforeach()

string(RANDOM LENGTH 8 _tag)
set(_tmp ${WORK_DIR}/consumer-${_tag})
set(_prefix ${_tmp}/prefix)
set(_build ${_tmp}/build)
file(REMOVE_RECURSE ${_tmp})
file(MAKE_DIRECTORY ${_tmp})

# Runs one step; on failure removes the temporary directories and fails.
function(step what)
  message(STATUS "consumer: ${what}: ${ARGN}")
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE _rc)
  if(NOT _rc STREQUAL "0")
    file(REMOVE_RECURSE ${_tmp})
    message(FATAL_ERROR "consumer: ${what} failed (${_rc})")
  endif()
endfunction()

set(_config_args)
set(_configure_args)
if(CONFIG)
  list(APPEND _config_args --config ${CONFIG})
  list(APPEND _configure_args -DCMAKE_BUILD_TYPE=${CONFIG})
endif()
if(GENERATOR)
  list(APPEND _configure_args -G ${GENERATOR})
endif()
if(CXX_COMPILER)
  list(APPEND _configure_args -DCMAKE_CXX_COMPILER=${CXX_COMPILER})
endif()

step("install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${_prefix} ${_config_args})
step("configure" ${CMAKE_COMMAND} -S ${CONSUMER_SOURCE_DIR} -B ${_build} ${_configure_args}
     -DCMAKE_PREFIX_PATH=${_prefix} -DLAYERSCOPE_EXPECTED_PREFIX=${_prefix}
     -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
step("build" ${CMAKE_COMMAND} --build ${_build} ${_config_args})
# The executable's location under a multi-config generator depends on the configuration.
set(_exe ${_build}/consumer_stats)
if(NOT EXISTS ${_exe} AND CONFIG)
  set(_exe ${_build}/${CONFIG}/consumer_stats)
endif()
step("run" ${_exe})

file(REMOVE_RECURSE ${_tmp})
message(STATUS "consumer: find_package(layerscope) and the metric check passed")
