# X-ray inversion (issue: "X-ray core"). Not implemented yet: the target exists so that the
# dependency graph of DESIGN.md (cli → reports → {xray, dem} → core) is in place; it has no sources
# and the CLI offers no `xray` subcommand until it does.
add_library(layerscope_xray INTERFACE)
add_library(layerscope::xray ALIAS layerscope_xray)
target_link_libraries(layerscope_xray INTERFACE layerscope::core)
