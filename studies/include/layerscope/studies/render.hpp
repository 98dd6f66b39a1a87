#pragma once
/// DEM particles drawn as discs, as the seed's particle figures: a top view coloured by height
/// above the substrate, or a side view of the heap in front of the roller with the roller's
/// outline at that time (docs/dem.md, "Renders").
#include "layerscope/reports/figure.hpp"
#include "layerscope/reports/study.hpp"

namespace layerscope::studies {

/// Loads the particles `spec` names (a spread output's final state or its snapshot at
/// spec.time_ms, a heap, a LAMMPS dump or a CSV) and lays them out:
///  - top view: (x, y), discs drawn lowest centre first, so the top of the layer is seen;
///  - side view: (x, z), seen from −y, the farthest (largest y) drawn first;
///  - a disc is drawn when its centre lies in the window [x0, x1) × [y0, y1) (or z);
///  - default window: top, the file's analysis window (else the particles' extent) by the
///    period (else the extent in y); side, from one roller radius behind the roller's lowest
///    point to 4 mm ahead of it (else the particles' extent), z from 0 to 1.2 × the highest
///    particle top;
///  - colour: height = centre height above the substrate z (µm), speed = |v| (mm/s), radius (µm),
///    on the range of the drawn discs.
/// Errors: an option out of range, an empty window or a time with no snapshot are ConfigErrors
/// naming the option; unreadable files are InputErrors naming the file.
reports::DiscFigure particle_figure(const reports::RenderSpec& spec);

}  // namespace layerscope::studies
