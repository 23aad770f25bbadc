// DiLiGenT ball from ../shared/data (skipped when absent): reading, the 9-light subset, and a
// check that the light directions and the ground-truth normals share one frame.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "common/paths.h"
#include "imaging/mat_v5.h"
#include "imaging/stack_io.h"
#include "imaging/test_util.h"

namespace impasto::imaging {
namespace {
namespace fs = std::filesystem;

std::optional<fs::path> BallDir() {
  const auto shared = SharedDataDir();
  if (!shared) return std::nullopt;
  const fs::path dir = *shared / "diligent" / "ballPNG";
  if (!fs::exists(dir / "light_directions.txt")) return std::nullopt;
  return dir;
}

#define REQUIRE_BALL(dir)                                                          \
  const auto dir##_opt = BallDir();                                                \
  if (!dir##_opt) GTEST_SKIP() << "../shared/data/diligent/ballPNG not present";  \
  const fs::path dir = *dir##_opt

// The booth-like subset of ../shared/data/README.md.
const std::vector<int> kNineLights = {52, 92, 80, 56, 32, 44, 25, 49, 73};

TEST(DiligentTest, NineLightSubsetPicksThoseRowsInOrder) {
  REQUIRE_BALL(dir);
  StackReadOptions opt;
  opt.lights = kNineLights;
  auto s = ReadStack(dir, opt);
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  EXPECT_EQ(s->format, "diligent");
  ASSERT_EQ(s->frames.size(), 9u);
  // Cropped ball: 150×150 (CROP.txt), 16-bit RGB.
  EXPECT_EQ(s->width(), 150);
  EXPECT_EQ(s->height(), 150);
  EXPECT_EQ(s->frames[0].image.channels(), 3);
  ASSERT_TRUE(s->mask.has_value());
  EXPECT_EQ(s->mask->channels(), 1);
  // Row k of the light files belongs to light k; compare against the text itself.
  std::ifstream dirs(dir / "light_directions.txt");
  std::ifstream ints(dir / "light_intensities.txt");
  std::vector<Eigen::Vector3d> d(96), e(96);
  for (int i = 0; i < 96; ++i) dirs >> d[i].x() >> d[i].y() >> d[i].z();
  for (int i = 0; i < 96; ++i) ints >> e[i].x() >> e[i].y() >> e[i].z();
  for (size_t k = 0; k < kNineLights.size(); ++k) {
    const int row = kNineLights[k] - 1;
    const Frame& f = s->frames[k];
    char name[16];
    std::snprintf(name, sizeof(name), "%03d.png", row + 1);
    EXPECT_EQ(f.file, name);
    // Normalised from 4-decimal text: within 1e-4 of the stored values.
    EXPECT_LT((f.lamp.direction - d[static_cast<size_t>(row)]).norm(), 1e-4) << name;
    for (int c = 0; c < 3; ++c) EXPECT_DOUBLE_EQ(f.lamp.rgb_intensity[c], e[row][c]) << name;
  }
  // Light 52 is the one near the view axis; the other 8 sit near 35° zenith (README).
  EXPECT_GT(s->frames[0].lamp.direction.z(), std::cos(10.0 * M_PI / 180.0));
  for (size_t k = 1; k < 9; ++k) {
    const double zenith_deg = std::acos(s->frames[k].lamp.direction.z()) * 180.0 / M_PI;
    EXPECT_NEAR(zenith_deg, 35.0, 10.0) << kNineLights[k];  // "about 35°"
  }
}

TEST(DiligentTest, GroundTruthNormalsAreUnitInsideTheMask) {
  REQUIRE_BALL(dir);
  auto n = ReadDiligentNormals(dir / "Normal_gt.mat");
  ASSERT_TRUE(n.ok()) << n.error().ToString();
  EXPECT_EQ(n->width(), 150);
  EXPECT_EQ(n->height(), 150);
  StackReadOptions opt;
  opt.lights = {1};
  auto s = ReadStack(dir, opt);
  ASSERT_TRUE(s.ok());
  int inside = 0;
  for (int y = 0; y < 150; ++y) {
    for (int x = 0; x < 150; ++x) {
      if (s->mask->at(x, y) == 0) continue;
      ++inside;
      const double len = std::hypot(n->at(x, y, 0), n->at(x, y, 1), n->at(x, y, 2));
      ASSERT_NEAR(len, 1.0, 1e-3) << x << "," << y;  // GT stored as unit doubles
      ASSERT_GE(n->at(x, y, 2), 0.0);               // visible side faces the camera
    }
  }
  EXPECT_GT(inside, 10000);  // the ball fills most of the 150×150 crop
  // The top of the image has normals pointing up (+y), the right side to the right (+x).
  EXPECT_GT(n->at(75, 12, 1), 0.8);
  EXPECT_GT(n->at(138, 75, 0), 0.8);
}

// The ball is glossy: under each light its brightest pixel is the highlight, where the GT
// normal is the half vector h = (l + v)/|l + v| with v = (0, 0, 1).  A flipped x or y in the
// light directions (or in the MAT reader) moves h to the mirrored side and fails this.
TEST(DiligentTest, HighlightNormalsAgreeWithLightDirections) {
  REQUIRE_BALL(dir);
  StackReadOptions opt;
  opt.lights = kNineLights;
  auto s = ReadStack(dir, opt);
  ASSERT_TRUE(s.ok());
  auto n = ReadDiligentNormals(dir / "Normal_gt.mat");
  ASSERT_TRUE(n.ok());
  for (const Frame& f : s->frames) {
    int bx = 0, by = 0;
    double best = -1.0;
    for (int y = 0; y < s->height(); ++y) {
      for (int x = 0; x < s->width(); ++x) {
        const double v = f.image.at(x, y, 0) + f.image.at(x, y, 1) + f.image.at(x, y, 2);
        if (v > best) best = v, bx = x, by = y;
      }
    }
    const Eigen::Vector3d h = (f.lamp.direction + Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d gt(n->at(bx, by, 0), n->at(bx, by, 1), n->at(bx, by, 2));
    const double err_deg = std::acos(std::clamp(h.dot(gt.normalized()), -1.0, 1.0)) * 180 / M_PI;
    // Measured 0.2°–0.8° on these 9 lights (the highlight's pixel quantisation).  With x or
    // y mirrored, every light off that axis errs by 22°–39° (measured), so 3° separates them.
    EXPECT_LT(err_deg, 3.0) << f.file;
  }
}

TEST(DiligentTest, BadLightSubsetsAreRefused) {
  REQUIRE_BALL(dir);
  StackReadOptions opt;
  opt.lights = {1, 97};
  auto r = ReadStack(dir, opt);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kOutOfRange);
  EXPECT_NE(r.error().message.find("97"), std::string::npos);
  opt.lights = {5, 5};
  EXPECT_FALSE(ReadStack(dir, opt).ok());
  opt.lights = {0};
  EXPECT_FALSE(ReadStack(dir, opt).ok());
}

TEST(DiligentTest, LightCountMismatchNamesTheFile) {
  REQUIRE_BALL(dir);
  testing_util::TempDir tmp("diligent_bad");
  for (const char* f : {"filenames.txt", "light_intensities.txt", "001.png"}) {
    fs::copy_file(dir / f, tmp.path() / f);
  }
  {
    std::ofstream out(tmp.path() / "light_directions.txt");
    out << "0 0 1\n";  // 1 row for 96 images
  }
  auto r = ReadDiligentStack(tmp.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().where.find("light_directions.txt"), std::string::npos);
  EXPECT_NE(r.error().message.find("96"), std::string::npos);
}

TEST(DiligentTest, ParseLightListAcceptsTheReadmeSubset) {
  auto l = ParseLightList("52,92,80,56,32,44,25,49,73");
  ASSERT_TRUE(l.ok());
  EXPECT_EQ(*l, kNineLights);
  EXPECT_EQ(*ParseLightList(" 3, 4 "), (std::vector<int>{3, 4}));
  auto bad = ParseLightList("3,x,4");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("'x'"), std::string::npos);
  EXPECT_FALSE(ParseLightList("").ok());
  EXPECT_FALSE(ParseLightList("3,,4").ok());
}

}  // namespace
}  // namespace impasto::imaging
