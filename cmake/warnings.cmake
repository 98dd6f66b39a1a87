# Private interface target carrying the project's warning flags; linked PRIVATE by our targets only,
# so third-party headers and consumers never see -Werror.
add_library(layerscope_warnings INTERFACE)
target_compile_options(layerscope_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                                                     -Wnon-virtual-dtor -Wold-style-cast)
if(LAYERSCOPE_WERROR)
  target_compile_options(layerscope_warnings INTERFACE -Werror)
endif()
if(LAYERSCOPE_SANITIZE)
  target_compile_options(layerscope_warnings INTERFACE -fsanitize=address,undefined
                                                       -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(layerscope_warnings INTERFACE -fsanitize=address,undefined)
endif()
if(LAYERSCOPE_FUZZ)
  # Coverage feedback for libFuzzer in every library the harnesses call.
  target_compile_options(layerscope_warnings INTERFACE -fsanitize=fuzzer-no-link)
endif()
