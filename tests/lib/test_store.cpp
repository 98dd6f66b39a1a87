#include <gtest/gtest.h>
#include <hdf5.h>
#include <tiffio.h>

#include <fstream>

#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "test_util.hpp"
#include "tiff_test_util.hpp"

namespace layerscope {
namespace {

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("layerscope-test-" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "-" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::size_t entries() const {
    return static_cast<std::size_t>(
        std::distance(fs::directory_iterator(dir_), fs::directory_iterator()));
  }
  fs::path dir_;
};

LayerMap rich_map(const std::string& name, unsigned seed) {
  auto m = test::white_noise(17, 23, seed);
  m.name = name;
  m.pixel_size_um = 15.5;
  m.uncertainty_um = DepthGrid::Constant(17, 23, 1.25f);
  m.valid(3, 4) = 0;
  m.depth_um(0, 0) = -1.5f;  // negative depths from noise are data, not errors
  m.info.source = LayerSource::xray;
  m.info.material = "Al-10Si-Mg";
  m.info.nominal_thickness_um = 100.0;
  m.info.traverse_mm_s = 5.0;
  m.info.roller_rpm = -250.0;
  m.info.roller_diameter_mm = 20.0;
  m.info.provenance["config"] = "[xray]\nkv = 50\n";
  m.info.provenance["seed"] = "42";
  return m;
}

using Hdf5Store = TempDir;

TEST_F(Hdf5Store, RoundTripOfSeveralLayersIsExact) {
  const std::vector<LayerMap> maps = {rich_map("b_first", 1), rich_map("a_second", 2)};
  const auto f = dir_ / "set.h5";
  write_layers_h5(f, maps, false);
  EXPECT_EQ(entries(), 1U);  // no temporary left behind
  const auto names = list_layers_h5(f);
  ASSERT_EQ(names, (std::vector<std::string>{"b_first", "a_second"}));  // creation order kept
  for (std::size_t i = 0; i < maps.size(); ++i) {
    const auto r = read_layer_h5(f, names[i]);
    const auto& m = maps[i];
    EXPECT_TRUE((r.depth_um == m.depth_um).all());
    ASSERT_TRUE(r.uncertainty_um.has_value());
    EXPECT_TRUE((*r.uncertainty_um == *m.uncertainty_um).all());
    EXPECT_TRUE((r.valid == m.valid).all());
    EXPECT_EQ(r.pixel_size_um, m.pixel_size_um);
    EXPECT_EQ(r.info.source, LayerSource::xray);
    EXPECT_EQ(r.info.material, "Al-10Si-Mg");
    EXPECT_EQ(r.info.nominal_thickness_um, 100.0);
    EXPECT_EQ(r.info.roller_rpm, -250.0);
    EXPECT_FALSE(r.info.runout_um.has_value());  // unknown stays unknown
    EXPECT_EQ(r.info.provenance.at("config"), m.info.provenance.at("config"));
    EXPECT_EQ(r.info.provenance.at("seed"), "42");
  }
}

// A map of many chunks (edge chunks padded) goes through the parallel shuffle + deflate writer;
// HDF5's own filters (zlib's inflate) read it back, and the file declares both filters.
TEST_F(Hdf5Store, ManyChunkMapsCompressedInParallelReadBackExactlyThroughHdf5sFilters) {
  LayerMap m = test::white_noise(600, 700, 7);
  m.name = "big";
  m.uncertainty_um = DepthGrid::Constant(600, 700, 0.5f);
  m.valid(599, 699) = 0;
  const auto f = dir_ / "big.h5";
  write_layers_h5(f, {m}, false);
  const auto r = read_layer_h5(f, "big");
  EXPECT_TRUE((r.depth_um == m.depth_um).all());
  ASSERT_TRUE(r.uncertainty_um.has_value());
  EXPECT_TRUE((*r.uncertainty_um == *m.uncertainty_um).all());
  EXPECT_TRUE((r.valid == m.valid).all());
  const hid_t file = H5Fopen(f.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  for (const char* name : {"/layers/big/depth", "/layers/big/uncertainty"}) {
    const hid_t ds = H5Dopen2(file, name, H5P_DEFAULT);
    ASSERT_GE(ds, 0) << name;
    const hid_t dcpl = H5Dget_create_plist(ds);
    EXPECT_EQ(H5Pget_nfilters(dcpl), 2) << name;
    unsigned flags = 0;
    EXPECT_GE(H5Pget_filter_by_id2(dcpl, H5Z_FILTER_SHUFFLE, &flags, nullptr, nullptr, 0, nullptr,
                                   nullptr),
              0);
    EXPECT_GE(H5Pget_filter_by_id2(dcpl, H5Z_FILTER_DEFLATE, &flags, nullptr, nullptr, 0, nullptr,
                                   nullptr),
              0);
    // The constant map compresses to almost nothing; the noise map still stores fewer bytes.
    EXPECT_LT(H5Dget_storage_size(ds), 600u * 700u * 4u) << name;
    H5Pclose(dcpl);
    H5Dclose(ds);
  }
  H5Fclose(file);
}

TEST_F(Hdf5Store, RefusesToOverwriteWithoutForce) {
  const auto f = dir_ / "a.h5";
  write_layers_h5(f, {rich_map("l", 1)}, false);
  const auto before = fs::file_size(f);
  EXPECT_THROW(write_layers_h5(f, {rich_map("l", 2)}, false), OutputError);
  EXPECT_EQ(fs::file_size(f), before);
  write_layers_h5(f, {rich_map("l", 2), rich_map("m", 3)}, true);
  EXPECT_EQ(list_layers_h5(f).size(), 2U);
  EXPECT_EQ(entries(), 1U);
}

TEST_F(Hdf5Store, FailedWriteLeavesNothing) {
  auto bad = rich_map("ok", 1);
  auto clash = rich_map("ok", 2);  // duplicate name: rejected before anything is written
  EXPECT_THROW(write_layers_h5(dir_ / "x.h5", {bad, clash}, false), InputError);
  auto slash = rich_map("a/b", 3);
  EXPECT_THROW(write_layers_h5(dir_ / "y.h5", {rich_map("fine", 1), slash}, false), InputError);
  EXPECT_EQ(entries(), 0U);
}

TEST_F(Hdf5Store, FixtureWrittenByH5pyReadsLikeTheTiffWrittenByTifffile) {
  const std::string fx = LAYERSCOPE_FIXTURES;
  const auto h5 = read_layer_h5(fx + "/maps/ti64_set.h5", "layer_1");
  const auto tif = read_map_tiff(fx + "/maps/ti64_layer_1.tif");
  EXPECT_NEAR(tif.pixel_size_um, 15.5, 1e-5);  // 1/15.5 px per µm, stored as a TIFF rational
  EXPECT_NEAR(h5.pixel_size_um, 15.5, 1e-12);
  EXPECT_TRUE((h5.depth_um == tif.depth_um).all());
  EXPECT_EQ(h5.info.material, "Ti-6Al-4V");
  EXPECT_EQ(h5.info.traverse_mm_s, 50.0);
}

TEST_F(Hdf5Store, MissingDatasetOrGroupIsAnInputErrorNamingTheFile) {
  const auto f = dir_ / "l.h5";
  write_layers_h5(f, {rich_map("l", 1)}, false);
  try {
    read_layer_h5(f, "nope");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("l.h5"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("nope"), std::string::npos);
  }
  std::ofstream(dir_ / "text.h5") << "not hdf5";
  EXPECT_THROW(list_layers_h5(dir_ / "text.h5"), InputError);
  EXPECT_THROW(list_layers_h5(dir_ / "absent.h5"), InputError);
}

TEST_F(Hdf5Store, SpectraAreAddedAtomicallyAndNotReplacedWithoutForce) {
  const auto f = dir_ / "s.h5";
  const auto m = test::plane_wave(32, 64, 4, 0, 2.0);
  auto mm = m;
  mm.name = "wave";
  write_layers_h5(f, {mm}, false);
  const auto psd = psd_2d(mm);
  const auto sp = psd_spectra(psd, log_bins(psd));
  store_spectra_h5(f, {{"wave", sp}}, {{"window", "none"}}, false);
  EXPECT_THROW(store_spectra_h5(f, {{"wave", sp}}, {}, false), OutputError);
  store_spectra_h5(f, {{"wave", sp}}, {}, true);
  EXPECT_EQ(entries(), 1U);
  const auto back = read_layer_h5(f, "wave");  // the layer itself is untouched
  EXPECT_TRUE((back.depth_um == mm.depth_um).all());
}

using TiffStore = TempDir;

TEST_F(TiffStore, Float32RoundTripKeepsValuesAndPixelSize) {
  auto m = rich_map("t", 5);
  m.pixel_size_um = 12.25;
  const auto f = dir_ / "m.tif";
  write_map_tiff(f, m, false);
  const auto r = read_map_tiff(f);
  for (Eigen::Index i = 0; i < m.depth_um.size(); ++i) {
    if (m.valid.data()[i]) {
      EXPECT_EQ(r.depth_um.data()[i], m.depth_um.data()[i]);
    } else {
      EXPECT_TRUE(std::isnan(r.depth_um.data()[i]));  // the mask travels as NaN
    }
  }
  EXPECT_NEAR(r.pixel_size_um, 12.25, 1e-5);
  EXPECT_THROW(write_map_tiff(f, m, false), OutputError);
  EXPECT_NEAR(read_map_tiff(f, 20.0).pixel_size_um, 20.0, 0.0);  // explicit override
}

TEST_F(TiffStore, SixteenBitTiffIsRejectedWithWhatWasExpected) {
  const auto f = dir_ / "u16.tif";
  test::write_test_tiff(f.string(), {8, 8, 16, 1, 0, 100, {}, RESUNIT_NONE, "w"});
  try {
    read_map_tiff(f, 15.5);
    FAIL();
  } catch (const InputError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("u16.tif"), std::string::npos);
    EXPECT_NE(w.find("16-bit unsigned"), std::string::npos);
    EXPECT_NE(w.find("32-bit float"), std::string::npos);
  }
}

TEST_F(TiffStore, TruncatedTiffIsAnInputError) {
  auto m = rich_map("t", 6);
  const auto f = dir_ / "m.tif";
  write_map_tiff(f, m, false);
  fs::resize_file(f, fs::file_size(f) / 2);
  EXPECT_THROW(load_maps(f.string()), InputError);
}

TEST_F(TiffStore, NonFiniteAndTinyMapsAreRejectedUnlessMasked) {
  auto m = rich_map("t", 7);
  m.depth_um(2, 2) = std::numeric_limits<float>::quiet_NaN();
  m.depth_um(5, 1) = std::numeric_limits<float>::infinity();
  write_map_tiff(dir_ / "nan.tif", m, false);
  EXPECT_THROW(load_maps((dir_ / "nan.tif").string()), InputError);
  LoadOptions o;
  o.check.mask_nonfinite = true;
  const auto got = load_maps((dir_ / "nan.tif").string(), o);
  EXPECT_EQ(valid_count(got[0]), 17U * 23U - 3U);  // NaN, Inf, and the masked pixel (as NaN)
  auto tiny = test::make_map(3, 10);
  write_map_tiff(dir_ / "tiny.tif", tiny, false);
  EXPECT_THROW(load_maps((dir_ / "tiny.tif").string()), InputError);
}

TEST(Checksum, Sha256OfAKnownString) {
  const auto f = fs::temp_directory_path() / "layerscope-sha-test.txt";
  std::ofstream(f, std::ios::binary) << "abc";
  // FIPS 180-2 test vector.
  EXPECT_EQ(sha256_file(f),
            "sha256:ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  fs::remove(f);
}

}  // namespace
}  // namespace layerscope
