# Reports (figures, study manifests). Not implemented yet: an empty target keeps the dependency
# graph of DESIGN.md; the CLI offers no `report` subcommand yet.
add_library(layerscope_reports INTERFACE)
add_library(layerscope::reports ALIAS layerscope_reports)
target_link_libraries(layerscope_reports INTERFACE layerscope::xray layerscope::dem layerscope::core)
