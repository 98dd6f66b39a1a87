# fuzz: libFuzzer harnesses of every reader of outside data (LAYERSCOPE_FUZZ=ON with clang; the
# libraries are then built with -fsanitize=fuzzer-no-link,address,undefined). fuzz/run.sh runs
# them on seed corpora from fixtures/. It may include every room.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "LAYERSCOPE_FUZZ needs clang (CXX=clang++ CC=clang cmake ...)")
endif()
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/harnesses.txt _harnesses REGEX "^[a-z0-9_]+$")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/harnesses.txt)
foreach(_h IN LISTS _harnesses)
  add_executable(fuzz_${_h} fuzz_${_h}.cpp)
  target_link_libraries(fuzz_${_h} PRIVATE layerscope::core layerscope::xray layerscope::dem
                        layerscope::reports layerscope::studies layerscope_warnings)
  target_link_options(fuzz_${_h} PRIVATE -fsanitize=fuzzer)
endforeach()
