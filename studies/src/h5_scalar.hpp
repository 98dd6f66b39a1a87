#pragma once
// A numeric scalar attribute read from an HDF5 object, for the files the studies read back
// (members' checkpoints, spread outputs).
#include <hdf5.h>

#include <optional>

namespace layerscope::studies {

/// The attribute `name` of `loc` as float64; empty when absent, not a number of 1–8 bytes, or
/// holding more than one element (which H5Aread would write past the one double).
inline std::optional<double> scalar_attr(hid_t loc, const char* name) {
  if (H5Aexists(loc, name) <= 0) return std::nullopt;
  const hid_t a = H5Aopen(loc, name, H5P_DEFAULT);
  if (a < 0) return std::nullopt;
  const hid_t t = H5Aget_type(a), sp = H5Aget_space(a);
  const H5T_class_t c = t < 0 ? H5T_NO_CLASS : H5Tget_class(t);
  const std::size_t size = t < 0 ? 0 : H5Tget_size(t);  // (at most 8 bytes: one double's room)
  const bool numeric = (c == H5T_FLOAT || c == H5T_INTEGER) && size >= 1 && size <= 8;
  const bool single = sp >= 0 && H5Sget_simple_extent_npoints(sp) == 1;
  double v = 0;
  const bool ok = numeric && single && H5Aread(a, H5T_NATIVE_DOUBLE, &v) >= 0;
  if (t >= 0) H5Tclose(t);
  if (sp >= 0) H5Sclose(sp);
  H5Aclose(a);
  return ok ? std::optional<double>(v) : std::nullopt;
}

}  // namespace layerscope::studies
