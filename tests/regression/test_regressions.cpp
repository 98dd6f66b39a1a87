// One test per fixed bug (tests/regression/); each names what went wrong.
#include <gtest/gtest.h>

#include "../lib/test_util.hpp"
#include "layerscope/stats.hpp"

namespace layerscope {
namespace {

TEST(Regression, PercentilesRepeatedAtTheSameRankDoNotReorderEarlierResults) {
  // Guard for the progressive nth_element in percentiles: equal and descending requests.
  auto m = test::make_map(4, 4);
  for (int i = 0; i < 16; ++i)
    m.depth_um.data()[i] = static_cast<float>(15 - i);
  const auto p = percentiles_linear(m, {50, 50, 0, 100});
  EXPECT_DOUBLE_EQ(p[0].value_um, 7.5);
  EXPECT_DOUBLE_EQ(p[1].value_um, 7.5);
  EXPECT_DOUBLE_EQ(p[2].value_um, 0.0);
  EXPECT_DOUBLE_EQ(p[3].value_um, 15.0);
}

}  // namespace
}  // namespace layerscope
