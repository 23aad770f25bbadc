// RTI .lp folders: RealRTI item6 from ../shared/data (skipped when absent) and synthetic
// malformed .lp files.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include <Eigen/Dense>

#include "common/paths.h"
#include "imaging/image_io.h"
#include "imaging/stack_io.h"
#include "imaging/test_util.h"

namespace impasto::imaging {
namespace {
namespace fs = std::filesystem;
using testing_util::TempDir;

std::optional<fs::path> Item6() {
  const auto shared = SharedDataDir();
  if (!shared || !fs::exists(*shared / "realrti" / "item6" / "dirs.lp")) return std::nullopt;
  return *shared / "realrti" / "item6";
}

TEST(RtiTest, Item6ReadsAllLightsAsLinearSixteenBit) {
  const auto dir = Item6();
  if (!dir) GTEST_SKIP() << "../shared/data/realrti/item6 not present";
  auto s = ReadStack(*dir);
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  EXPECT_EQ(s->format, "rti-lp");
  EXPECT_EQ(s->file_format, "jpeg");
  EXPECT_EQ(s->encoding, Encoding::kSrgb);
  ASSERT_EQ(s->frames.size(), 48u);
  EXPECT_EQ(s->frames[0].image.channels(), 3);
  // Directions: the .lp rows normalised (they are stored with |l| ≈ 0.97).
  std::ifstream lp(*dir / "dirs.lp");
  int count = 0;
  lp >> count;
  ASSERT_EQ(count, 48);
  for (int i = 0; i < count; ++i) {
    std::string name;
    Eigen::Vector3d d;
    lp >> name >> d.x() >> d.y() >> d.z();
    EXPECT_EQ(s->frames[static_cast<size_t>(i)].file, name);
    EXPECT_LT((s->frames[static_cast<size_t>(i)].lamp.direction - d.normalized()).norm(), 1e-12);
  }
  // Pixels: the JPEG's 8-bit code k becomes round(65535 · SrgbToLinear(k / 255)) exactly.
  auto raw = ReadImageU16(*dir / "image00.jpg");  // widened ×257, not decoded
  ASSERT_TRUE(raw.ok());
  for (size_t i = 0; i < raw->sample_count(); i += 97) {
    const int code = raw->samples()[i] / 257;
    const auto expect = std::lround(65535.0 * SrgbToLinear(code / 255.0));
    ASSERT_EQ(s->frames[0].image.samples()[i], expect) << i;
  }
}

TEST(RtiTest, Item6NineLightSubset) {
  const auto dir = Item6();
  if (!dir) GTEST_SKIP() << "../shared/data/realrti/item6 not present";
  StackReadOptions opt;
  opt.lights = {1, 7, 13, 19, 25, 31, 37, 43, 48};
  auto s = ReadStack(*dir / "dirs.lp", opt);
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  ASSERT_EQ(s->frames.size(), 9u);
  EXPECT_EQ(s->frames[0].file, "image00.jpg");
  EXPECT_EQ(s->frames[1].file, "image06.jpg");
  EXPECT_EQ(s->frames[8].file, "image47.jpg");
  opt.lights = {49};
  EXPECT_EQ(ReadStack(*dir, opt).error().code, ErrorCode::kOutOfRange);
}

// The .lp axes: normals solved by least squares (Lambertian, G channel) from the .lp
// directions must form an integrable field.  A height field z(x, y) with y up and rows r = -y
// has p = -n_x/n_z = dz/dx and q = -n_y/n_z = dz/dy, so dp/dr + dq/dx = 0; mirroring one axis
// of the lights mirrors the normals and turns it into dp/dr - dq/dx = 0 instead.  Measured on
// item6: Σ|dp/dr + dq/dx| / Σ|dp/dr - dq/dx| = 0.38 (item1: 0.79, DiLiGenT ball 0.75 with its
// verified frame).  This checks handedness, not a rotation by 180° about z.
TEST(RtiTest, Item6DirectionsGiveAnIntegrableNormalField) {
  const auto dir = Item6();
  if (!dir) GTEST_SKIP() << "../shared/data/realrti/item6 not present";
  auto s = ReadStack(*dir);
  ASSERT_TRUE(s.ok());
  const int m = static_cast<int>(s->frames.size()), w = s->width(), h = s->height();
  Eigen::MatrixXd l(m, 3);
  for (int j = 0; j < m; ++j) l.row(j) = s->frames[static_cast<size_t>(j)].lamp.direction.transpose();
  const Eigen::MatrixXd pinv = (l.transpose() * l).inverse() * l.transpose();
  std::vector<double> p(static_cast<size_t>(w) * h, 0.0), q(p.size(), 0.0);
  Eigen::VectorXd intensity(m);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      for (int j = 0; j < m; ++j) intensity[j] = s->frames[static_cast<size_t>(j)].image.at(x, y, 1);
      const Eigen::Vector3d n = pinv * intensity;
      if (n.z() <= 1e-6) continue;
      p[static_cast<size_t>(y) * w + x] = -n.x() / n.z();
      q[static_cast<size_t>(y) * w + x] = -n.y() / n.z();
    }
  }
  double same = 0.0, mirrored = 0.0;
  for (int y = 1; y + 1 < h; ++y) {
    for (int x = 1; x + 1 < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      const double dp_dr = (p[i + w] - p[i - w]) / 2, dq_dx = (q[i + 1] - q[i - 1]) / 2;
      same += std::abs(dp_dr + dq_dx);
      mirrored += std::abs(dp_dr - dq_dx);
    }
  }
  EXPECT_LT(same / mirrored, 0.6);  // measured 0.38; a mirrored axis gives 1/0.38 = 2.6
}

// A tiny RTI folder with two 4×4 JPEGs, and an .lp text of our choosing.
void MakeFolder(const TempDir& dir, const std::string& lp_text) {
  ImageWriteOptions wo;
  wo.bit_depth = 8;
  wo.color = ColorTag::kSrgb;
  ASSERT_TRUE(WriteImage(ImageU16(4, 4, 3, 30000), dir.path() / "a.png", wo).ok());
  ASSERT_TRUE(WriteImage(ImageU16(4, 4, 3, 40000), dir.path() / "b.png", wo).ok());
  std::ofstream(dir.path() / "x.lp") << lp_text;
}

TEST(RtiTest, SyntheticLpReadsAndDecodes) {
  TempDir dir("rti_ok");
  MakeFolder(dir, "2\na.png 0 0 1\r\nb.png 0.6 0 0.8\n");
  auto s = ReadStack(dir.path());
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  ASSERT_EQ(s->frames.size(), 2u);
  EXPECT_EQ(s->frames[1].lamp.name, "b");
  EXPECT_NEAR(s->frames[1].lamp.direction.x(), 0.6, 1e-15);
  // 30000 -> 8-bit round(30000/257) = 117 -> linear 65535·SrgbToLinear(117/255).
  EXPECT_EQ(s->frames[0].image.at(0, 0), std::lround(65535.0 * SrgbToLinear(117 / 255.0)));
}

TEST(RtiTest, MalformedLpFilesNameTheLine) {
  struct Case {
    std::string text, where;
  };
  const Case cases[] = {
      {"3\na.png 0 0 1\nb.png 0 0 1\n", "x.lp"},              // count says 3, 2 listed
      {"2\na.png 0 0 1\nb.png 0 zero 1\n", "x.lp:3"},         // not a number
      {"2\na.png 0 0 1\nb.png 0 0 0\n", "x.lp:3"},            // zero vector
      {"2\na.png 0 0 1\nb.png 0 0 1 5\n", "x.lp:3"},          // extra column
      {"two\na.png 0 0 1\n", "x.lp:1"},                       // no count
      {"", "x.lp"},                                           // empty
      {"2\na.png 0 0 1\nmissing.png 0 0 1\n", "missing.png"}, // image not there
  };
  for (const Case& c : cases) {
    TempDir dir("rti_bad");
    MakeFolder(dir, c.text);
    auto r = ReadStack(dir.path() / "x.lp");
    ASSERT_FALSE(r.ok()) << c.text;
    EXPECT_NE(r.error().where.find(c.where), std::string::npos)
        << c.text << " -> " << r.error().ToString();
  }
}

}  // namespace
}  // namespace impasto::imaging
