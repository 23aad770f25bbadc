#include "calib/lp_file.h"

#include <gtest/gtest.h>

#include "common/paths.h"

namespace impasto::calib {
namespace {

// Round trip through text: directions survive to the 6 decimals written (5e-7 per component).
TEST(LpFile, RoundTripKeepsNamesAndDirections) {
  std::vector<LpEntry> in = {{"TOP.png", Eigen::Vector3d(0.01, 0.2, 0.98).normalized()},
                             {"my frame 2.tif", Eigen::Vector3d(-0.7, 0.0, 0.7).normalized()}};
  auto out = ParseLp(LpText(in), "mem");
  ASSERT_TRUE(out.ok()) << out.error().ToString();
  ASSERT_EQ(out->size(), 2u);
  EXPECT_EQ((*out)[1].file, "my frame 2.tif");  // a name with spaces
  for (size_t i = 0; i < 2; ++i) EXPECT_LT(((*out)[i].direction - in[i].direction).norm(), 2e-6);
}

// Malformed files: the error names the line.
TEST(LpFile, ErrorsNameTheLine) {
  auto bad_coord = ParseLp("2\na.png 0 0 1\nb.png 0 x 1\n", "f.lp");
  ASSERT_FALSE(bad_coord.ok());
  EXPECT_EQ(bad_coord.error().where, "f.lp:3");
  auto short_file = ParseLp("3\na.png 0 0 1\n", "f.lp");
  ASSERT_FALSE(short_file.ok());
  EXPECT_NE(short_file.error().message.find("announces 3"), std::string::npos);
  auto zero = ParseLp("1\na.png 0 0 0\n", "f.lp");
  ASSERT_FALSE(zero.ok());
  EXPECT_EQ(zero.error().where, "f.lp:2");
}

// Regression (found by tests/fuzz/fuzz_lp_file): the tokens split at '\r' and other
// whitespace but the name was trimmed at ' ' and '\t' only, so a line whose name and
// numbers were separated by a '\r' left an empty name and std::out_of_range escaped.
TEST(LpFile, NameSeparatedByCarriageReturnIsKept) {
  auto lp = ParseLp("1\na.jpg\r\r0 0 1\n", "f.lp");
  ASSERT_TRUE(lp.ok()) << lp.error().ToString();
  ASSERT_EQ(lp->size(), 1u);
  EXPECT_EQ((*lp)[0].file, "a.jpg");
  auto vtab = ParseLp("1\nmy photo\v0 0 1\n", "f.lp");
  ASSERT_TRUE(vtab.ok()) << vtab.error().ToString();
  EXPECT_EQ((*vtab)[0].file, "my photo");
}

// Regression (found by tests/fuzz/fuzz_lp_file): a count beyond long's range was cast to
// long (undefined behaviour); counts above 10000 are refused, naming line 1.
TEST(LpFile, HugeCountIsRefused) {
  auto lp = ParseLp("1e300\na.jpg 0 0 1\n", "f.lp");
  ASSERT_FALSE(lp.ok());
  EXPECT_EQ(lp.error().where, "f.lp:1");
}

// A real .lp written by RTI tools (RealRTI item6, 48 lights): parsed whole, the count on
// line 1 honoured, every direction in the upper hemisphere (lamps above the object).
TEST(LpFile, ReadsRealRtiFile) {
  auto shared = SharedDataDir();
  if (!shared) GTEST_SKIP() << "shared test data absent (../shared/data)";
  auto lp = ReadLpFile(*shared / "realrti" / "item6" / "dirs.lp");
  ASSERT_TRUE(lp.ok()) << lp.error().ToString();
  EXPECT_EQ(lp->size(), 48u);
  for (const auto& e : *lp) {
    EXPECT_GT(e.direction.z(), 0.0) << e.file;
    EXPECT_EQ(e.file.substr(0, 5), "image");
  }
}

}  // namespace
}  // namespace impasto::calib
