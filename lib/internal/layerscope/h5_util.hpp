#pragma once
// Small HDF5 (C API) helpers shared by the readers and writers of HDF5 files (layer stores, DEM
// checkpoints, spread outputs, particle states, sweep members): an owning handle, the element
// types a reader accepts, scalar attributes (float64, UTF-8 strings), the names a group or an
// object holds, and 1-D float64 datasets.
#include <fmt/format.h>
#include <hdf5.h>

#include <optional>
#include <string>
#include <vector>

#include "layerscope/error.hpp"
#include "layerscope/memory_budget.hpp"

namespace layerscope::h5 {

struct Handle {
  hid_t id;
  herr_t (*close)(hid_t);
  ~Handle() {
    if (id >= 0) close(id);
  }
  Handle(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  Handle(Handle&& o) noexcept : id(o.id), close(o.close) { o.id = -1; }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle& operator=(Handle&&) = delete;
};

inline Handle utf8_string_type() {
  Handle t{H5Tcopy(H5T_C_S1), H5Tclose};
  H5Tset_size(t.id, H5T_VARIABLE);
  H5Tset_cset(t.id, H5T_CSET_UTF8);
  return t;
}

inline void write_attr(hid_t loc, const char* name, double v) {
  Handle sp{H5Screate(H5S_SCALAR), H5Sclose};
  Handle a{H5Acreate2(loc, name, H5T_IEEE_F64LE, sp.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
  if (a.id < 0 || H5Awrite(a.id, H5T_NATIVE_DOUBLE, &v) < 0)
    throw OutputError(fmt::format("writing attribute {} failed", name));
}

inline void write_attr(hid_t loc, const char* name, const std::string& v) {
  const Handle t = utf8_string_type();
  Handle sp{H5Screate(H5S_SCALAR), H5Sclose};
  Handle a{H5Acreate2(loc, name, t.id, sp.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
  const char* p = v.c_str();
  if (a.id < 0 || H5Awrite(a.id, t.id, &p) < 0)
    throw OutputError(fmt::format("writing attribute {} failed", name));
}

/// True when `type` is an integer or a float of 1–8 bytes, the numbers the readers accept: one
/// fits the double it is read into, and HDF5 sizes its conversion buffer from the stored element
/// size, which a damaged file can make gigabytes.
inline bool is_number_type(hid_t type) {
  if (type < 0) return false;
  const H5T_class_t c = H5Tget_class(type);
  const std::size_t size = H5Tget_size(type);
  return (c == H5T_FLOAT || c == H5T_INTEGER) && size >= 1 && size <= 8;
}

/// True when attribute `a` holds exactly one element of type class `cls` (a scalar or a
/// one-element array): a number as is_number_type (any `cls` but H5T_STRING), or a
/// variable-length string. The reads below write one value, so an attribute of several elements,
/// which H5Aread would write past that value, is treated as absent.
inline bool is_single(hid_t a, H5T_class_t cls) {
  const Handle t{H5Aget_type(a), H5Tclose};
  const Handle sp{H5Aget_space(a), H5Sclose};
  if (t.id < 0 || sp.id < 0 || H5Sget_simple_extent_npoints(sp.id) != 1) return false;
  if (cls == H5T_STRING) return H5Tget_class(t.id) == H5T_STRING && H5Tis_variable_str(t.id) > 0;
  return is_number_type(t.id);
}

/// True when dataset `ds` holds numbers as is_number_type.
inline bool is_plain_number(hid_t ds) {
  const Handle t{H5Dget_type(ds), H5Tclose};
  return is_number_type(t.id);
}

/// The names of the links group `g` holds, in the order of `index` (H5_INDEX_NAME or, where the
/// file tracks it, H5_INDEX_CRT_ORDER); none when `g` cannot be iterated in that order. The
/// iteration is bounded by the links the group holds, whatever count a damaged header claims;
/// the names are collected first and used after it, as nothing may throw through HDF5's C frames.
inline std::optional<std::vector<std::string>> link_names(hid_t g,
                                                          H5_index_t index = H5_INDEX_NAME) {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->push_back(name);
    return 0;
  };
  hsize_t idx = 0;
  if (H5Literate(g, index, H5_ITER_INC, &idx, collect, &names) < 0) return std::nullopt;
  return names;
}

/// The names of the attributes of object `loc`, in name order, collected as link_names.
inline std::vector<std::string> attribute_names(hid_t loc) {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5A_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->push_back(name);
    return 0;
  };
  hsize_t idx = 0;
  H5Aiterate2(loc, H5_INDEX_NAME, H5_ITER_INC, &idx, collect, &names);
  return names;
}

/// A variable-length string attribute, or empty when absent or of another kind.
inline std::optional<std::string> read_text_attr(hid_t loc, const char* name) {
  if (H5Aexists(loc, name) <= 0) return std::nullopt;
  Handle a{H5Aopen(loc, name, H5P_DEFAULT), H5Aclose};
  if (a.id < 0 || !is_single(a.id, H5T_STRING)) return std::nullopt;
  const Handle t = utf8_string_type();
  char* p = nullptr;
  const herr_t rc = H5Aread(a.id, t.id, &p);
  std::optional<std::string> s;
  if (rc >= 0 && p) s = std::string(p);
  if (p) H5free_memory(p);
  return s;
}

/// A numeric scalar attribute as float64, or empty when absent or of another kind.
inline std::optional<double> read_double_attr(hid_t loc, const char* name) {
  if (H5Aexists(loc, name) <= 0) return std::nullopt;
  Handle a{H5Aopen(loc, name, H5P_DEFAULT), H5Aclose};
  if (a.id < 0 || !is_single(a.id, H5T_FLOAT)) return std::nullopt;
  double v = 0;
  if (H5Aread(a.id, H5T_NATIVE_DOUBLE, &v) < 0) return std::nullopt;
  return v;
}

/// 1-D float64 dataset with an optional "units" attribute.
inline void write_vector(hid_t loc, const std::string& name, const std::vector<double>& v,
                         const char* units = nullptr) {
  const hsize_t dims[1] = {v.size()};
  Handle sp{H5Screate_simple(1, dims, nullptr), H5Sclose};
  Handle ds{
      H5Dcreate2(loc, name.c_str(), H5T_IEEE_F64LE, sp.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
      H5Dclose};
  if (ds.id < 0 || (!v.empty() && H5Dwrite(ds.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                           v.data()) < 0))
    throw OutputError(fmt::format("writing dataset {} failed", name));
  if (units) write_attr(ds.id, "units", std::string(units));
}

/// A 1-D dataset read as float64; InputError naming file, group and dataset.
inline std::vector<double> read_vector(hid_t g, const char* name, const std::string& file,
                                       const char* group) {
  Handle ds{H5Dopen2(g, name, H5P_DEFAULT), H5Dclose};
  if (ds.id < 0) throw InputError(fmt::format("{}: {} has no dataset '{}'", file, group, name));
  Handle sp{H5Dget_space(ds.id), H5Sclose};
  if (H5Sget_simple_extent_ndims(sp.id) != 1)
    throw InputError(fmt::format("{}: {}/{} is not one-dimensional", file, group, name));
  hsize_t n = 0;
  H5Sget_simple_extent_dims(sp.id, &n, nullptr);
  if (!is_plain_number(ds.id))
    throw InputError(fmt::format("{}: {}/{} is not numeric (integers or floats of at most 8 bytes)",
                                 file, group, name));
  check_memory_budget(static_cast<double>(n) * sizeof(double),
                      fmt::format("{}: {}/{}", file, group, name), fmt::format("{} values", n));
  std::vector<double> v(n);
  if (n && H5Dread(ds.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    throw InputError(fmt::format("{}: {}/{} unreadable", file, group, name));
  return v;
}

}  // namespace layerscope::h5
