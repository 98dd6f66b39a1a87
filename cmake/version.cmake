# Version from project(); the git revision is read again at every build (target
# layerscope_version, which the core library depends on), so outputs never name a stale revision.
set(_version_hpp ${CMAKE_CURRENT_BINARY_DIR}/generated/layerscope/version.hpp)
set(_version_args -DSRC=${CMAKE_CURRENT_SOURCE_DIR} -DOUT=${_version_hpp}
                  -DVERSION=${PROJECT_VERSION} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/write_version.cmake)
execute_process(COMMAND ${CMAKE_COMMAND} ${_version_args})
add_custom_target(layerscope_version COMMAND ${CMAKE_COMMAND} ${_version_args}
                  BYPRODUCTS ${_version_hpp} COMMENT "layerscope version header" VERBATIM)
