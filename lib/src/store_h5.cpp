// HDF5 result store (C API: the fully documented one, and the one h5py wraps; the C++ wrapper
// adds nothing this store needs).
#include <fmt/format.h>
#include <hdf5.h>
#include <libdeflate.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "layerscope/error.hpp"
#include "layerscope/h5_util.hpp"
#include "layerscope/memory_budget.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"

namespace layerscope {
namespace {

constexpr const char* kFormat = "layerscope-layers/1";
constexpr const char* kProvPrefix = "provenance_";
constexpr const char* kParamPrefix = "sweep_";

/// Owning HDF5 identifier.
class H5 {
 public:
  using Closer = herr_t (*)(hid_t);
  H5() = default;
  H5(hid_t id, Closer close) : id_(id), close_(close) {}
  H5(H5&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = H5I_INVALID_HID; }
  H5& operator=(H5&& o) noexcept {
    std::swap(id_, o.id_);
    std::swap(close_, o.close_);
    return *this;
  }
  H5(const H5&) = delete;
  H5& operator=(const H5&) = delete;
  ~H5() {
    if (id_ >= 0 && close_) close_(id_);
  }
  hid_t get() const { return id_; }
  explicit operator bool() const { return id_ >= 0; }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer close_ = nullptr;
};

struct Quiet {  // HDF5 prints its error stack by default; we report our own messages instead.
  Quiet() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }
};
void quiet() {
  static Quiet q;
}

void check(herr_t rc, const std::string& what) {
  if (rc < 0) throw OutputError(fmt::format("HDF5: {} failed", what));
}
H5 checked(hid_t id, H5::Closer close, const std::string& what) {
  if (id < 0) throw OutputError(fmt::format("HDF5: {} failed", what));
  return H5(id, close);
}

H5 vlen_string_type() {
  H5 t = checked(H5Tcopy(H5T_C_S1), H5Tclose, "string type");
  H5Tset_size(t.get(), H5T_VARIABLE);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  return t;
}

void put_string(hid_t obj, const char* name, const std::string& value) {
  H5 type = vlen_string_type();
  H5 space = checked(H5Screate(H5S_SCALAR), H5Sclose, "dataspace");
  H5 a = checked(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                 fmt::format("attribute {}", name));
  const char* p = value.c_str();
  check(H5Awrite(a.get(), type.get(), &p), fmt::format("writing attribute {}", name));
}

void put_strings(hid_t obj, const char* name, const std::vector<std::string>& values) {
  H5 type = vlen_string_type();
  const hsize_t n = values.size();
  H5 space = checked(H5Screate_simple(1, &n, nullptr), H5Sclose, "dataspace");
  H5 a = checked(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                 fmt::format("attribute {}", name));
  std::vector<const char*> ptrs;
  for (const auto& v : values)
    ptrs.push_back(v.c_str());
  check(H5Awrite(a.get(), type.get(), ptrs.data()), fmt::format("writing attribute {}", name));
}

void put_double(hid_t obj, const char* name, double value) {
  H5 space = checked(H5Screate(H5S_SCALAR), H5Sclose, "dataspace");
  H5 a = checked(H5Acreate2(obj, name, H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                 H5Aclose, fmt::format("attribute {}", name));
  check(H5Awrite(a.get(), H5T_NATIVE_DOUBLE, &value), fmt::format("writing attribute {}", name));
}

void put_optional(hid_t obj, const char* name, const std::optional<double>& v) {
  if (v) put_double(obj, name, *v);
}

/// Writes every chunk of a chunked 2-D dataset (shuffle + deflate level 1 declared) itself:
/// each chunk, padded to the whole chunk as HDF5 stores edge chunks, byte-shuffled and
/// compressed at level 1 into a zlib stream (what HDF5's shuffle and deflate filters do), in
/// parallel, then handed to H5Dwrite_chunk in order; HDF5 would run its filters on one core.
/// libdeflate writes the same zlib format as zlib's compress2, 2.4× faster on these maps.
void write_chunks_parallel(hid_t ds, const unsigned char* data, std::size_t es,
                           const std::vector<hsize_t>& dims, const std::vector<hsize_t>& chunk,
                           const std::string& name) {
  const hsize_t rows = dims[0], cols = dims[1], ch = chunk[0], cw = chunk[1];
  const hsize_t ny = (rows + ch - 1) / ch, nx = (cols + cw - 1) / cw;
  const auto n = static_cast<long>(ny * nx);
  const std::size_t elems = ch * cw, bytes = elems * es;
  std::vector<std::vector<unsigned char>> out(static_cast<std::size_t>(n));
  bool ok = true;
#pragma omp parallel
  {
    std::vector<unsigned char> raw(bytes), shuffled(bytes);
    const std::unique_ptr<libdeflate_compressor, void (*)(libdeflate_compressor*)> z(
        libdeflate_alloc_compressor(1), libdeflate_free_compressor);
#pragma omp for schedule(dynamic)
    for (long k = 0; k < n; ++k) {
      const hsize_t y0 = static_cast<hsize_t>(k) / nx * ch, x0 = static_cast<hsize_t>(k) % nx * cw;
      std::fill(raw.begin(), raw.end(), 0);
      const hsize_t h = std::min(ch, rows - y0), w = std::min(cw, cols - x0);
      for (hsize_t y = 0; y < h; ++y)
        std::memcpy(raw.data() + y * cw * es, data + ((y0 + y) * cols + x0) * es, w * es);
      for (std::size_t j = 0; j < elems; ++j)
        for (std::size_t b = 0; b < es; ++b)
          shuffled[b * elems + j] = raw[j * es + b];
      auto& o = out[static_cast<std::size_t>(k)];
      std::size_t size = 0;
      if (z) {
        o.resize(libdeflate_zlib_compress_bound(z.get(), bytes));
        size = libdeflate_zlib_compress(z.get(), shuffled.data(), bytes, o.data(), o.size());
      }
      if (size == 0) {
#pragma omp critical
        ok = false;
      }
      o.resize(size);
    }
  }
  if (!ok) throw OutputError(fmt::format("compressing dataset {} failed", name));
  for (long k = 0; k < n; ++k) {
    const hsize_t offset[2] = {static_cast<hsize_t>(k) / nx * ch,
                               static_cast<hsize_t>(k) % nx * cw};
    const auto& o = out[static_cast<std::size_t>(k)];
    check(H5Dwrite_chunk(ds, H5P_DEFAULT, 0, offset, o.size(), o.data()),
          fmt::format("writing dataset {}", name));
  }
}

/// 1-D or 2-D dataset, deflate + shuffle when large enough to chunk (a 2-D one of several chunks
/// compressed in parallel: write_chunks_parallel).
void put_dataset(hid_t loc, const char* name, hid_t file_type, hid_t mem_type, const void* data,
                 std::vector<hsize_t> dims, const char* units) {
  H5 space = checked(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                     H5Sclose, "dataspace");
  H5 dcpl = checked(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "property list");
  hsize_t total = 1;
  for (auto d : dims)
    total *= d;
  if (total >= 64) {
    std::vector<hsize_t> chunk(dims);
    for (auto& c : chunk)
      c = std::min<hsize_t>(c, dims.size() == 2 ? 256 : 65536);
    check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), "chunking");
    check(H5Pset_shuffle(dcpl.get()), "shuffle filter");
    check(H5Pset_deflate(dcpl.get(), 1), "deflate filter");
  }
  H5 ds =
      checked(H5Dcreate2(loc, name, file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
              H5Dclose, fmt::format("dataset {}", name));
  const std::size_t es = H5Tget_size(mem_type);
  const bool many_chunks = dims.size() == 2 && total >= 64 && (dims[0] > 256 || dims[1] > 256);
  // The memory type must be the file type's bytes (little-endian here, as x86-64 is).
  if (many_chunks && es == H5Tget_size(file_type) && H5Tget_order(file_type) == H5T_ORDER_LE &&
      (H5Tget_order(mem_type) == H5T_ORDER_LE || H5Tget_order(mem_type) == H5T_ORDER_NONE)) {
    std::vector<hsize_t> chunk(dims);
    for (auto& c : chunk)
      c = std::min<hsize_t>(c, 256);
    write_chunks_parallel(ds.get(), static_cast<const unsigned char*>(data), es, dims, chunk, name);
  } else {
    check(H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
          fmt::format("writing dataset {}", name));
  }
  if (units) put_string(ds.get(), "units", units);
}

H5 create_group(hid_t loc, const char* name, bool track_order) {
  H5 gcpl = checked(H5Pcreate(H5P_GROUP_CREATE), H5Pclose, "property list");
  if (track_order) {
    check(H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
          "creation order");
  }
  return checked(H5Gcreate2(loc, name, H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose,
                 fmt::format("group {}", name));
}

void check_layer_name(const std::string& n) {
  if (n.empty() || n == "." || n.find('/') != std::string::npos) {
    throw InputError(fmt::format("layer name '{}' is not usable as an HDF5 group name", n));
  }
}

void write_layer(hid_t layers, const LayerMap& m) {
  check_layer_name(m.name);
  if (m.rows() <= 0 || m.cols() <= 0) throw InputError(fmt::format("layer '{}' is empty", m.name));
  H5 g = create_group(layers, m.name.c_str(), false);
  put_string(g.get(), "NX_class", "NXdata");
  put_string(g.get(), "signal", "depth");
  put_strings(g.get(), "axes", {"y", "x"});
  put_double(g.get(), "pixel_size_um", m.pixel_size_um);
  put_string(g.get(), "source", to_string(m.info.source));
  put_string(g.get(), "material", m.info.material);
  put_optional(g.get(), "nominal_thickness_um", m.info.nominal_thickness_um);
  put_optional(g.get(), "traverse_mm_s", m.info.traverse_mm_s);
  put_optional(g.get(), "roller_rpm", m.info.roller_rpm);
  put_optional(g.get(), "roller_diameter_mm", m.info.roller_diameter_mm);
  put_optional(g.get(), "runout_um", m.info.runout_um);
  for (const auto& [k, v] : m.info.provenance) {
    put_string(g.get(), (std::string(kProvPrefix) + k).c_str(), v);
  }
  for (const auto& [k, v] : m.info.parameters)
    put_double(g.get(), (std::string(kParamPrefix) + k).c_str(), v);
  const std::vector<hsize_t> dims = {static_cast<hsize_t>(m.rows()),
                                     static_cast<hsize_t>(m.cols())};
  put_dataset(g.get(), "depth", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, m.depth_um.data(), dims, "um");
  if (m.uncertainty_um) {
    put_dataset(g.get(), "uncertainty", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, m.uncertainty_um->data(),
                dims, "um");
  }
  if (m.systematic_um) {
    put_dataset(g.get(), "systematic", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, m.systematic_um->data(),
                dims, "um");
  }
  MaskGrid valid = m.valid.size() ? m.valid : MaskGrid::Ones(m.rows(), m.cols());
  put_dataset(g.get(), "valid", H5T_STD_U8LE, H5T_NATIVE_UINT8, valid.data(), dims, nullptr);
  std::vector<double> x(static_cast<std::size_t>(m.cols())), y(static_cast<std::size_t>(m.rows()));
  for (std::size_t i = 0; i < x.size(); ++i)
    x[i] = (static_cast<double>(i) + 0.5) * m.pixel_size_um * 1e-3;
  for (std::size_t i = 0; i < y.size(); ++i)
    y[i] = (static_cast<double>(i) + 0.5) * m.pixel_size_um * 1e-3;
  put_dataset(g.get(), "x", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, x.data(), {dims[1]}, "mm");
  put_dataset(g.get(), "y", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, y.data(), {dims[0]}, "mm");
}

// Reading -----------------------------------------------------------------------------------

H5 open_file_ro(const fs::path& path) {
  quiet();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw InputError(fmt::format("{}: no such file", path.string()));
  }
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    throw InputError(fmt::format("{}: not an HDF5 file", path.string()));
  }
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) throw InputError(fmt::format("{}: cannot open as HDF5", path.string()));
  return H5(f, H5Fclose);
}

bool has_link(hid_t loc, const char* name) {
  return H5Lexists(loc, name, H5P_DEFAULT) > 0;
}

std::optional<std::string> get_string(hid_t obj, const char* name) {
  if (H5Aexists(obj, name) <= 0) return std::nullopt;
  H5 a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
  if (!a) return std::nullopt;
  H5 ft(H5Aget_type(a.get()), H5Tclose);
  if (H5Tget_class(ft.get()) != H5T_STRING) return std::nullopt;
  H5 space(H5Aget_space(a.get()), H5Sclose);
  if (H5Sget_simple_extent_npoints(space.get()) != 1) return std::nullopt;
  if (H5Tis_variable_str(ft.get()) > 0) {
    H5 mt = vlen_string_type();
    char* p = nullptr;
    const herr_t rc = H5Aread(a.get(), mt.get(), &p);
    std::optional<std::string> s;
    if (rc >= 0) s = p ? p : "";
    if (p) H5free_memory(p);
    return s;
  }
  const std::size_t n = H5Tget_size(ft.get());
  check_memory_budget(static_cast<double>(n), fmt::format("attribute '{}'", name),
                      fmt::format("a string of {} bytes", n));
  std::string s(n, '\0');
  H5 mt(H5Tcopy(ft.get()), H5Tclose);  // same character set as stored (ASCII or UTF-8)
  H5Tset_strpad(mt.get(), H5T_STR_NULLPAD);
  if (H5Aread(a.get(), mt.get(), s.data()) < 0) return std::nullopt;
  s.resize(std::strlen(s.c_str()));
  return s;
}

template <class Grid>
Grid read_grid(hid_t g, const char* name, hid_t mem_type, const std::string& what,
               H5T_class_t want_class) {
  H5 ds(H5Dopen2(g, name, H5P_DEFAULT), H5Dclose);
  if (!ds) throw InputError(fmt::format("{}: dataset '{}' cannot be opened", what, name));
  H5 space(H5Dget_space(ds.get()), H5Sclose);
  H5 ft(H5Dget_type(ds.get()), H5Tclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank != 2) {
    throw InputError(
        fmt::format("{}: dataset '{}' has rank {}; expected a 2-D [y][x] array", what, name, rank));
  }
  const auto cls = H5Tget_class(ft.get());
  // (at most 8 bytes an element: HDF5 sizes its conversion buffer from the stored size)
  const std::size_t esize = H5Tget_size(ft.get());
  if ((cls != want_class && !(want_class == H5T_INTEGER && cls == H5T_ENUM)) || esize < 1 ||
      esize > 8) {
    throw InputError(fmt::format("{}: dataset '{}' has the wrong element type; expected {}", what,
                                 name, want_class == H5T_FLOAT ? "floating point" : "integer"));
  }
  hsize_t dims[2];
  H5Sget_simple_extent_dims(space.get(), dims, nullptr);
  // Sizes the file claims are checked before the grid is allocated: the budget, and data that
  // was never written (a dataset with no storage reads as its fill value).
  const double bytes = static_cast<double>(dims[0]) * static_cast<double>(dims[1]) *
                       static_cast<double>(sizeof(typename Grid::Scalar));
  check_memory_budget(bytes, fmt::format("{}: dataset '{}'", what, name),
                      fmt::format("{} × {} values", dims[0], dims[1]));
  if (dims[0] * dims[1] > 0 && H5Dget_storage_size(ds.get()) == 0) {
    throw InputError(fmt::format("{}: dataset '{}' ({} × {}) holds no data (never written)", what,
                                 name, dims[0], dims[1]));
  }
  Grid grid(static_cast<Eigen::Index>(dims[0]), static_cast<Eigen::Index>(dims[1]));
  if (H5Dread(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, grid.data()) < 0) {
    throw InputError(fmt::format("{}: dataset '{}' cannot be read (corrupt file?)", what, name));
  }
  return grid;
}

H5 open_layers_group(hid_t file, const fs::path& path) {
  if (!has_link(file, "layers")) {
    throw InputError(fmt::format(
        "{}: no group '/layers'; expected a layerscope layer file (/layers/<name>/depth)",
        path.string()));
  }
  H5 g(H5Gopen2(file, "layers", H5P_DEFAULT), H5Gclose);
  if (!g) throw InputError(fmt::format("{}: '/layers' is not a group", path.string()));
  return g;
}

}  // namespace

void write_layers_h5(const fs::path& path, const std::vector<LayerMap>& maps, bool force) {
  quiet();
  if (maps.empty()) throw InputError(fmt::format("{}: no layer to write", path.string()));
  for (std::size_t i = 0; i < maps.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (maps[i].name == maps[j].name) {
        throw InputError(fmt::format("{}: two layers are named '{}'", path.string(), maps[i].name));
      }
    }
  }
  write_atomically(path, force, [&](const fs::path& tmp) {
    H5 fcpl = checked(H5Pcreate(H5P_FILE_CREATE), H5Pclose, "property list");
    H5 f = checked(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl.get(), H5P_DEFAULT), H5Fclose,
                   fmt::format("creating {}", tmp.string()));
    put_string(f.get(), "format", kFormat);
    put_string(f.get(), "layerscope_version", kVersion);
    put_string(f.get(), "layerscope_git_revision", kGitRevision);
    H5 layers = create_group(f.get(), "layers", true);
    for (const auto& m : maps)
      write_layer(layers.get(), m);
    check(H5Fflush(f.get(), H5F_SCOPE_GLOBAL), "flush");
  });
}

std::vector<std::string> list_layers_h5(const fs::path& path) {
  H5 f = open_file_ro(path);
  H5 g = open_layers_group(f.get(), path);
  // In creation order where the file tracks it (ours do), else by name.
  auto names = h5::link_names(g.get(), H5_INDEX_CRT_ORDER);
  if (!names) names = h5::link_names(g.get(), H5_INDEX_NAME);
  if (!names || names->empty())
    throw InputError(fmt::format("{}: '/layers' holds no layer", path.string()));
  return *names;
}

LayerMap read_layer_h5(const fs::path& path, const std::string& layer) {
  H5 f = open_file_ro(path);
  H5 layers = open_layers_group(f.get(), path);
  const std::string what = fmt::format("{}:{}", path.string(), layer);
  if (!has_link(layers.get(), layer.c_str())) {
    throw InputError(fmt::format("{}: no layer '{}' under /layers", path.string(), layer));
  }
  H5 g(H5Gopen2(layers.get(), layer.c_str(), H5P_DEFAULT), H5Gclose);
  if (!g) throw InputError(fmt::format("{}: /layers/{} is not a group", path.string(), layer));
  if (!has_link(g.get(), "depth")) {
    throw InputError(fmt::format("{}: no dataset 'depth' (expected /layers/{}/depth, float, µm)",
                                 path.string(), layer));
  }
  LayerMap m;
  m.name = layer;
  m.depth_um = read_grid<DepthGrid>(g.get(), "depth", H5T_NATIVE_FLOAT, what, H5T_FLOAT);
  if (has_link(g.get(), "uncertainty")) {
    m.uncertainty_um =
        read_grid<DepthGrid>(g.get(), "uncertainty", H5T_NATIVE_FLOAT, what, H5T_FLOAT);
  }
  if (has_link(g.get(), "systematic")) {
    m.systematic_um =
        read_grid<DepthGrid>(g.get(), "systematic", H5T_NATIVE_FLOAT, what, H5T_FLOAT);
  }
  if (has_link(g.get(), "valid")) {
    m.valid = read_grid<MaskGrid>(g.get(), "valid", H5T_NATIVE_UINT8, what, H5T_INTEGER);
  }
  const auto px = h5::read_double_attr(g.get(), "pixel_size_um");
  if (!px) {
    throw InputError(
        fmt::format("{}: attribute 'pixel_size_um' missing on /layers/{}", path.string(), layer));
  }
  m.pixel_size_um = *px;
  if (auto s = get_string(g.get(), "source")) m.info.source = layer_source_from_string(*s);
  if (auto s = get_string(g.get(), "material")) m.info.material = *s;
  m.info.nominal_thickness_um = h5::read_double_attr(g.get(), "nominal_thickness_um");
  m.info.traverse_mm_s = h5::read_double_attr(g.get(), "traverse_mm_s");
  m.info.roller_rpm = h5::read_double_attr(g.get(), "roller_rpm");
  m.info.roller_diameter_mm = h5::read_double_attr(g.get(), "roller_diameter_mm");
  m.info.runout_um = h5::read_double_attr(g.get(), "runout_um");
  // The provenance and sweep attributes, by their names' prefixes.
  const std::size_t n = std::strlen(kProvPrefix), np = std::strlen(kParamPrefix);
  for (const std::string& name : h5::attribute_names(g.get())) {
    if (name.compare(0, n, kProvPrefix) == 0) {
      if (auto s = get_string(g.get(), name.c_str())) m.info.provenance[name.substr(n)] = *s;
    } else if (name.compare(0, np, kParamPrefix) == 0) {
      if (auto v = h5::read_double_attr(g.get(), name.c_str()))
        m.info.parameters[name.substr(np)] = *v;
    }
  }
  return m;
}

std::vector<LayerMap> read_layers_h5(const fs::path& path) {
  std::vector<LayerMap> out;
  for (const auto& n : list_layers_h5(path))
    out.push_back(read_layer_h5(path, n));
  return out;
}

void store_spectra_h5(const fs::path& path,
                      const std::vector<std::pair<std::string, PsdSpectra>>& all,
                      const std::map<std::string, std::string>& attrs, bool force) {
  (void)list_layers_h5(path);  // validates the file before anything is copied
  write_atomically(path, true, [&](const fs::path& tmp) {
    std::error_code ec;
    fs::copy_file(path, tmp, fs::copy_options::overwrite_existing, ec);
    if (ec)
      throw OutputError(
          fmt::format("{}: cannot copy for updating: {}", path.string(), ec.message()));
    H5 f = checked(H5Fopen(tmp.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose,
                   fmt::format("opening {} for writing", path.string()));
    H5 layers(H5Gopen2(f.get(), "layers", H5P_DEFAULT), H5Gclose);
    for (const auto& [layer, spectra] : all) {
      if (!layers || !has_link(layers.get(), layer.c_str())) {
        throw InputError(fmt::format("{}: no layer '{}' under /layers", path.string(), layer));
      }
      H5 g0(H5Gopen2(layers.get(), layer.c_str(), H5P_DEFAULT), H5Gclose);
      if (has_link(g0.get(), "psd") && !force) {
        throw OutputError(
            fmt::format("{}: /layers/{}/psd exists; refusing to replace it (use --force)",
                        path.string(), layer));
      }
    }
    for (const auto& [layer, spectra] : all) {
      H5 g(H5Gopen2(layers.get(), layer.c_str(), H5P_DEFAULT), H5Gclose);
      if (has_link(g.get(), "psd"))
        check(H5Ldelete(g.get(), "psd", H5P_DEFAULT), "removing the old psd group");
      H5 psd = create_group(g.get(), "psd", true);
      for (const auto& [k, v] : attrs)
        put_string(psd.get(), k.c_str(), v);
      put_double(psd.get(), "noise_total_um2", spectra.noise_total_um2);
      put_double(psd.get(), "noise_corrected_variance_um2", spectra.noise_corrected_variance_um2);
      for (const Spectrum1D* s : {&spectra.radial, &spectra.spreading, &spectra.transverse}) {
        H5 r = create_group(psd.get(), to_string(s->region), true);
        const std::size_t n = s->bins.size();
        std::vector<double> lo(n), hi(n), c(n), v(n), d(n), nv(n);
        std::vector<std::uint64_t> cells(n);
        for (std::size_t i = 0; i < n; ++i) {
          const auto& b = s->bins[i];
          lo[i] = b.f_lo_per_mm, hi[i] = b.f_hi_per_mm, c[i] = b.f_centre_per_mm;
          v[i] = b.variance_um2, d[i] = b.density_um2_mm, nv[i] = b.noise_variance_um2;
          cells[i] = b.cells;
        }
        const std::vector<hsize_t> dims = {n};
        put_dataset(r.get(), "f_lo", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, lo.data(), dims, "1/mm");
        put_dataset(r.get(), "f_hi", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, hi.data(), dims, "1/mm");
        put_dataset(r.get(), "f_centre", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, c.data(), dims, "1/mm");
        put_dataset(r.get(), "cells", H5T_STD_U64LE, H5T_NATIVE_UINT64, cells.data(), dims,
                    nullptr);
        put_dataset(r.get(), "variance", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, v.data(), dims, "um^2");
        put_dataset(r.get(), "density", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, d.data(), dims,
                    "um^2 mm");
        put_dataset(r.get(), "noise_variance", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, nv.data(), dims,
                    "um^2");
        put_double(r.get(), "half_angle_deg", s->half_angle_deg);
        put_double(r.get(), "below_variance_um2", s->below_variance_um2);
        put_double(r.get(), "below_cells", static_cast<double>(s->below_cells));
        put_double(r.get(), "beyond_variance_um2", s->beyond_variance_um2);
        put_double(r.get(), "beyond_cells", static_cast<double>(s->beyond_cells));
        put_double(r.get(), "total_variance_um2", s->total_variance_um2);
      }
    }
    check(H5Fflush(f.get(), H5F_SCOPE_GLOBAL), "flush");
  });
}

}  // namespace layerscope
