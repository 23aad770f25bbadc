// Colour output and writers against closed forms: the D65 white is RGB (1,1,1) in every
// display space, adaptation maps a tungsten white there too while colorimetric output keeps
// it orange, exposure doubles per EV, sRGB quantisation of 0.5, and files read back with
// their values and colour tags; NaN never reaches a file.
#include <filesystem>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include "imaging/image_io.h"
#include "render/colour_out.h"
#include "render/render_io.h"
#include "spectral/colour.h"
#include "spectral/library.h"

namespace impasto::render {
namespace {

namespace fs = std::filesystem;

TEST(ColourOutTest, D65WhiteIsUnitRgbInEveryDisplaySpace) {
  for (OutputSpace s : {OutputSpace::kSrgb, OutputSpace::kDisplayP3, OutputSpace::kLinearRec709}) {
    auto m = OutputMatrix({s, Adaptation::kNone, 0.0}, spectral::WhiteD65());
    ASSERT_TRUE(m.ok());
    const Eigen::Vector3d rgb = *m * spectral::WhiteD65();
    // The spaces' matrices are built from x,y = 0.3127, 0.3290 while CIE's D65 is 0.31272,
    // 0.32903: ~1e-4 apart.
    EXPECT_NEAR(rgb[0], 1.0, 1e-3);
    EXPECT_NEAR(rgb[1], 1.0, 1e-3);
    EXPECT_NEAR(rgb[2], 1.0, 1e-3);
  }
}

TEST(ColourOutTest, AdaptationNeutralisesTungstenColorimetricKeepsItWarm) {
  auto cmfs = spectral::LoadObserver();
  auto a = spectral::LoadIlluminant("A");
  ASSERT_TRUE(cmfs.ok() && a.ok());
  const Eigen::Vector3d white_a = spectral::WhitePoint(*a, *cmfs);
  auto none = OutputMatrix({OutputSpace::kLinearRec709, Adaptation::kNone, 0.0}, white_a);
  ASSERT_TRUE(none.ok());
  const Eigen::Vector3d warm = *none * white_a;
  EXPECT_GT(warm[0], 1.5 * warm[2]);  // illuminant A (2856 K) is strongly red versus blue
  for (Adaptation ad : {Adaptation::kBradford, Adaptation::kCat16}) {
    auto m = OutputMatrix({OutputSpace::kLinearRec709, ad, 0.0}, white_a);
    ASSERT_TRUE(m.ok());
    const Eigen::Vector3d rgb = *m * white_a;
    // Full von Kries adaptation maps the source white exactly onto D65 (then 1e-3 as above).
    EXPECT_NEAR(rgb[0], 1.0, 2e-3);
    EXPECT_NEAR(rgb[1], 1.0, 2e-3);
    EXPECT_NEAR(rgb[2], 1.0, 2e-3);
  }
  EXPECT_FALSE(OutputMatrix({OutputSpace::kSrgb, Adaptation::kBradford, 0.0},
                            Eigen::Vector3d::Zero()).ok());
}

TEST(ColourOutTest, ExposureScalesByPowersOfTwo) {
  auto m0 = OutputMatrix({OutputSpace::kXyz, Adaptation::kNone, 0.0}, spectral::WhiteD65());
  auto m1 = OutputMatrix({OutputSpace::kXyz, Adaptation::kNone, 1.5}, spectral::WhiteD65());
  ASSERT_TRUE(m0.ok() && m1.ok());
  EXPECT_TRUE(m0->isApprox(Eigen::Matrix3d::Identity(), 1e-15));
  EXPECT_TRUE(m1->isApprox(std::pow(2.0, 1.5) * Eigen::Matrix3d::Identity(), 1e-15));
  EXPECT_FALSE(OutputMatrix({OutputSpace::kXyz, Adaptation::kNone, NAN}, {1, 1, 1}).ok());
}

TEST(ColourOutTest, QuantisationFollowsTheSrgbTransfer) {
  imaging::ImageF img(1, 1, 3);
  img.at(0, 0, 0) = 0.5f;
  img.at(0, 0, 1) = 1.5f;   // clamped
  img.at(0, 0, 2) = -0.1f;  // clamped
  // 1.055 · 0.5^(1/2.4) − 0.055 = 0.735357 (IEC 61966-2-1) → 187.52 → 188.
  const auto q = Quantise(img, OutputSpace::kSrgb, 8);
  EXPECT_EQ(q[0], 188);
  EXPECT_EQ(q[1], 255);
  EXPECT_EQ(q[2], 0);
  EXPECT_EQ(Quantise(img, OutputSpace::kLinearRec709, 16)[0], 32768);  // 0.5 · 65535
}

class WriterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("impasto_render_writer_" +
                                        std::string(::testing::UnitTest::GetInstance()
                                                        ->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    img_ = imaging::ImageF(5, 4, 3);
    for (size_t i = 0; i < img_.sample_count(); ++i) img_.data()[i] = 0.05f * (i % 20);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
  imaging::ImageF img_;
};

TEST_F(WriterTest, FilesReadBackWithTheirValuesAndTags) {
  struct Case {
    const char* name;
    OutputSpace space;
    int bits;
    // Half a code in the encoded domain, mapped to linear by the sRGB decoding's steepest
    // slope, 2.4/1.055 · 1.055^1.4 ≈ 2.3 at code 1.0.
    double tolerance;
  } cases[] = {{"a.png", OutputSpace::kSrgb, 8, 0.5 / 255 * 2.3},
               {"b.png", OutputSpace::kSrgb, 16, 0.5 / 65535 * 2.3},
               {"c.tif", OutputSpace::kLinearRec709, 16, 0.5 / 65535},
               {"d.exr", OutputSpace::kDisplayP3, 0, 0.0}};
  for (const Case& c : cases) {
    const fs::path p = dir_ / c.name;
    ASSERT_TRUE(WriteRender(img_, p, {c.space, c.bits == 16 ? 16 : 8}).ok()) << c.name;
    auto back = imaging::ReadImageF(p, {UsesSrgbTransfer(c.space) && c.bits > 0});
    ASSERT_TRUE(back.ok()) << back.error().ToString();
    for (size_t i = 0; i < img_.sample_count(); ++i) {
      EXPECT_NEAR(back->data()[i], img_.data()[i], c.tolerance + 1e-7) << c.name << " " << i;
    }
  }
  auto info = imaging::ReadImageInfo(dir_ / "a.png");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->color_space, "sRGB");
  EXPECT_EQ(info->bits_per_sample, 8);
  auto in = OIIO::ImageInput::open((dir_ / "d.exr").string());
  ASSERT_TRUE(in);
  const OIIO::ParamValue* chroma = in->spec().find_attribute("chromaticities");
  ASSERT_NE(chroma, nullptr);
  EXPECT_NEAR(static_cast<const float*>(chroma->data())[0], 0.680f, 1e-6);  // P3 red x
}

TEST_F(WriterTest, NanIsRefusedAndNoFileIsLeft) {
  img_.at(2, 2, 1) = NAN;
  const fs::path p = dir_ / "nan.png";
  EXPECT_FALSE(WriteRender(img_, p, {}).ok());
  EXPECT_TRUE(fs::is_empty(dir_));
}

}  // namespace
}  // namespace impasto::render
