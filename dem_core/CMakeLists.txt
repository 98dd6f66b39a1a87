# Embedded DEM (issues: "Embedded DEM engine", "Roller spreading simulations"). Not implemented yet:
# an empty target keeps the dependency graph of DESIGN.md; the CLI offers no `dem` subcommand yet.
add_library(layerscope_dem INTERFACE)
add_library(layerscope::dem ALIAS layerscope_dem)
target_link_libraries(layerscope_dem INTERFACE layerscope::core)
