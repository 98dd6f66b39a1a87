# OpenCV's core and imgproc modules (Debian libopencv-core-dev, libopencv-imgproc-dev: the two
# parts of libopencv-dev that layerscope links; the rest of libopencv-dev pulls in ~140 packages).
# Those two packages ship no CMake or pkg-config file, so the headers and libraries are found
# directly and wrapped in the imported target layerscope_opencv::imgproc. Included by the build
# and by the installed package configuration.
if(NOT TARGET layerscope_opencv::imgproc)
  find_path(LAYERSCOPE_OPENCV_INCLUDE_DIR opencv2/imgproc.hpp PATH_SUFFIXES opencv4)
  find_path(LAYERSCOPE_OPENCV_CONFIG_DIR opencv2/cvconfig.h
            PATHS /usr/include/${CMAKE_LIBRARY_ARCHITECTURE} PATH_SUFFIXES opencv4)
  find_library(LAYERSCOPE_OPENCV_CORE opencv_core)
  find_library(LAYERSCOPE_OPENCV_IMGPROC opencv_imgproc)
  if(LAYERSCOPE_OPENCV_INCLUDE_DIR AND LAYERSCOPE_OPENCV_CORE AND LAYERSCOPE_OPENCV_IMGPROC)
    add_library(layerscope_opencv::imgproc INTERFACE IMPORTED)
    set(_layerscope_cv_dirs ${LAYERSCOPE_OPENCV_INCLUDE_DIR})
    if(LAYERSCOPE_OPENCV_CONFIG_DIR)
      list(APPEND _layerscope_cv_dirs ${LAYERSCOPE_OPENCV_CONFIG_DIR})
    endif()
    set_target_properties(layerscope_opencv::imgproc PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${_layerscope_cv_dirs}"
      INTERFACE_LINK_LIBRARIES "${LAYERSCOPE_OPENCV_IMGPROC};${LAYERSCOPE_OPENCV_CORE}")
    unset(_layerscope_cv_dirs)
  endif()
endif()
if(TARGET layerscope_opencv::imgproc)
  set(LAYERSCOPE_OPENCV_FOUND TRUE)
else()
  set(LAYERSCOPE_OPENCV_FOUND FALSE)
endif()
