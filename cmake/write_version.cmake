# Writes the version header OUT from SRC's git revision and VERSION (cmake -P, at every build, and
# at configure time). configure_file leaves OUT untouched when its text is the same, so only a new
# revision recompiles the sources that include it.
execute_process(COMMAND git describe --always --dirty --abbrev=12
                WORKING_DIRECTORY ${SRC}
                OUTPUT_VARIABLE LAYERSCOPE_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET RESULT_VARIABLE _git_rc)
if(NOT _git_rc EQUAL 0 OR LAYERSCOPE_GIT_REVISION STREQUAL "")
  set(LAYERSCOPE_GIT_REVISION "unknown")
endif()
set(PROJECT_VERSION ${VERSION})
set(CMAKE_SOURCE_DIR ${SRC})
configure_file(${SRC}/cmake/version.hpp.in ${OUT} @ONLY)
