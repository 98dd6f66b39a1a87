# python: the `layerscope` Python module (pybind11) over core, xray, dem and reports. Built when
# pybind11 and Python's development files are found (LAYERSCOPE_PYTHON=AUTO), always with ON.
# Debian's interpreter (/usr/bin/python3, which has numpy) is preferred over others on the PATH.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3 AND NOT SKBUILD)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python COMPONENTS Interpreter Development.Module QUIET)
find_package(pybind11 CONFIG QUIET)
if(NOT (Python_FOUND AND pybind11_FOUND))
  if(LAYERSCOPE_PYTHON STREQUAL "ON")
    message(FATAL_ERROR "LAYERSCOPE_PYTHON=ON needs pybind11 and Python's headers "
                        "(Debian: pybind11-dev python3-dev)")
  endif()
  message(STATUS "layerscope: Python module not built (pybind11-dev or python3-dev missing)")
  return()
endif()
pybind11_add_module(layerscope_python MODULE src/module.cpp)
set_target_properties(layerscope_python PROPERTIES OUTPUT_NAME layerscope)
target_link_libraries(layerscope_python PRIVATE layerscope::core layerscope::xray layerscope::dem
                      layerscope::reports layerscope_warnings PkgConfig::TOMLPP)
set(LAYERSCOPE_PYTHON_MODULE_DIR ${CMAKE_CURRENT_BINARY_DIR} PARENT_SCOPE)
set(LAYERSCOPE_PYTHON_EXECUTABLE ${Python_EXECUTABLE} PARENT_SCOPE)
if(SKBUILD)
  install(TARGETS layerscope_python LIBRARY DESTINATION . COMPONENT python)
endif()
