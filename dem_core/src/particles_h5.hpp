#pragma once
// A particle state as an HDF5 group (internal to dem_core; spread.cpp, repose.cpp).
#include <hdf5.h>

#include <map>
#include <string>

#include "layerscope/dem/particles.hpp"

namespace layerscope::dem {

/// Group `name` under loc: x y z vx vy vz wx wy wz radius mass inertia id (SI, full double
/// precision, units attributes) and `attrs` as attributes.
void write_particles_group(hid_t loc, const char* name, const Particles& p,
                           const std::map<std::string, double>& attrs);

}  // namespace layerscope::dem
