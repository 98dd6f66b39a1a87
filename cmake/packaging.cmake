# Installation and the CMake package: find_package(layerscope) gives layerscope::core,
# layerscope::xray, layerscope::dem, layerscope::reports (tests/consumer checks it).
#
# A library joins the package with layerscope_install_library(<target> <export-name>) in its own
# CMakeLists.txt (it then installs its include/ tree and is exported as layerscope::<export-name>);
# layerscope_install_package() at the end of the top-level CMakeLists.txt writes the export set
# and the config files. New dependencies of an exported library must also be found in
# cmake/layerscopeConfig.cmake.in (public ones always; private ones for static libraries, whose
# private dependencies appear as $<LINK_ONLY:...> in the export). Build-only targets
# (layerscope_warnings, layerscope_config_reader) are linked as $<BUILD_INTERFACE:...>.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(LAYERSCOPE_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/layerscope)

function(layerscope_install_library target export_name)
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name})
  install(TARGETS ${target} EXPORT layerscopeTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()

function(layerscope_install_package)
  install(EXPORT layerscopeTargets NAMESPACE layerscope:: FILE layerscopeTargets.cmake
          DESTINATION ${LAYERSCOPE_INSTALL_CMAKEDIR})
  # The private dependencies are only needed by consumers of static libraries.
  if(BUILD_SHARED_LIBS)
    set(LAYERSCOPE_PACKAGE_STATIC OFF)
  else()
    set(LAYERSCOPE_PACKAGE_STATIC ON)
  endif()
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/layerscopeConfig.cmake.in
                                ${PROJECT_BINARY_DIR}/layerscopeConfig.cmake
                                INSTALL_DESTINATION ${LAYERSCOPE_INSTALL_CMAKEDIR})
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/layerscopeConfigVersion.cmake
                                   VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/layerscopeConfig.cmake
                ${PROJECT_BINARY_DIR}/layerscopeConfigVersion.cmake
          DESTINATION ${LAYERSCOPE_INSTALL_CMAKEDIR})
  install(FILES ${PROJECT_SOURCE_DIR}/cmake/opencv.cmake DESTINATION ${LAYERSCOPE_INSTALL_CMAKEDIR}
          RENAME layerscope_opencv.cmake)
endfunction()
