#include "imaging/image_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "imaging/test_util.h"

namespace impasto::imaging {
namespace {
namespace fs = std::filesystem;

ImageU16 RandomU16(int w, int h, int c, unsigned seed) {
  ImageU16 img(w, h, c);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> dist(0, 65535);
  for (uint16_t& v : img.samples()) v = static_cast<uint16_t>(dist(rng));
  img.at(0, 0, 0) = 0;       // both ends of the range must survive
  img.at(1, 0, 0) = 65535;
  return img;
}

TEST(ImageIoTest, U16PngAndTiffRoundTripBitExact) {
  testing_util::TempDir dir("image_io_u16");
  const ImageU16 img = RandomU16(37, 23, 3, 1);
  for (const char* name : {"a.png", "a.tif", "a.tiff"}) {
    ASSERT_TRUE(WriteImage(img, dir.path() / name).ok()) << name;
    auto back = ReadImageU16(dir.path() / name);
    ASSERT_TRUE(back.ok()) << back.error().ToString();
    ASSERT_TRUE(back->SameShape(img));
    // Lossless formats: exact equality (tolerance 0).
    EXPECT_TRUE(std::equal(img.samples().begin(), img.samples().end(), back->samples().begin()))
        << name;
    auto info = ReadImageInfo(dir.path() / name);
    ASSERT_TRUE(info.ok());
    EXPECT_EQ(info->bits_per_sample, 16);
    EXPECT_EQ(info->channels, 3);
  }
  // PNG carries the linear tag as gAMA 1.0, which OIIO reads back as "Linear".
  auto png = ReadImageInfo(dir.path() / "a.png");
  ASSERT_TRUE(png.ok());
  EXPECT_EQ(png->color_space, "Linear");
}

TEST(ImageIoTest, SingleChannelRoundTrips) {
  testing_util::TempDir dir("image_io_gray");
  const ImageU16 img = RandomU16(8, 5, 1, 2);
  ASSERT_TRUE(WriteImage(img, dir.path() / "g.png").ok());
  auto back = ReadImageU16(dir.path() / "g.png");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->channels(), 1);
  EXPECT_EQ(back->at(3, 4), img.at(3, 4));
}

TEST(ImageIoTest, EightBitPngWidensByExactly257) {
  testing_util::TempDir dir("image_io_8");
  ImageU16 img(256, 1, 1);
  for (int v = 0; v < 256; ++v) img.at(v, 0) = static_cast<uint16_t>(v * 257 + (v % 3) * 50);
  ImageWriteOptions opt;
  opt.bit_depth = 8;
  ASSERT_TRUE(WriteImage(img, dir.path() / "p8.png", opt).ok());
  auto info = ReadImageInfo(dir.path() / "p8.png");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->bits_per_sample, 8);
  auto back = ReadImageU16(dir.path() / "p8.png");
  ASSERT_TRUE(back.ok());
  // Stored as round(v/257) (offsets ≤ 100 < 128.5 round back down), widened by 257:
  // 8-bit code k reads as k·257 exactly, 255 -> 65535.
  for (int v = 0; v < 256; ++v) ASSERT_EQ(back->at(v, 0), v * 257) << v;
}

TEST(ImageIoTest, SrgbTransferMatchesIecReferenceValues) {
  // IEC 61966-2-1 closed form; 8-bit code 128 decodes to 0.21586 (tabulated widely, e.g.
  // Poynton, "Digital Video and HD", sRGB table); tolerance 1e-5 covers the quoted digits.
  EXPECT_NEAR(SrgbToLinear(128.0 / 255.0), 0.21586, 1e-5);
  EXPECT_NEAR(SrgbToLinear(1.0), 1.0, 1e-15);
  // The two branches meet at the breakpoint within 1e-7 (the standard's constants are
  // rounded, so they are continuous only to about that level).
  const double below = 0.04045 / 12.92;
  const double above = std::pow((0.04045 + 0.055) / 1.055, 2.4);
  EXPECT_NEAR(below, above, 1e-7);
  for (double x = 0.0; x <= 1.0; x += 0.01) {
    EXPECT_NEAR(LinearToSrgb(SrgbToLinear(x)), x, 1e-12);  // exact inverse up to rounding
  }
}

TEST(ImageIoTest, SrgbDecodeOnReadLinearisesEightBitCodes) {
  testing_util::TempDir dir("image_io_srgb");
  ImageU16 img(3, 1, 1);
  img.at(0, 0) = 0;
  img.at(1, 0) = 128 * 257;
  img.at(2, 0) = 65535;
  ImageWriteOptions opt;
  opt.bit_depth = 8;
  opt.color = ColorTag::kSrgb;
  ASSERT_TRUE(WriteImage(img, dir.path() / "s.png", opt).ok());
  auto info = ReadImageInfo(dir.path() / "s.png");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->color_space, "sRGB");  // the PNG sRGB chunk came through
  ImageReadOptions ropt;
  ropt.srgb_decode = true;
  auto back = ReadImageU16(dir.path() / "s.png", ropt);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->at(0, 0), 0);
  // 0.21586 × 65535 = 14146.4...; quantisation to 16 bits: ±1 code.
  EXPECT_NEAR(back->at(1, 0), 14146.4, 1.0);
  EXPECT_EQ(back->at(2, 0), 65535);
}

TEST(ImageIoTest, FloatExrRoundTripIsExactAndTaggedLinear) {
  testing_util::TempDir dir("image_io_exr");
  ImageF img(9, 7, 3);
  float k = -3.5f;
  for (float& v : img.samples()) v = (k += 0.37f);  // negatives and >1 survive in EXR
  ASSERT_TRUE(WriteImage(img, dir.path() / "f.exr").ok());
  auto info = ReadImageInfo(dir.path() / "f.exr");
  ASSERT_TRUE(info.ok());
  EXPECT_TRUE(info->is_float);
  EXPECT_EQ(info->color_space, "Linear");
  auto back = ReadImageF(dir.path() / "f.exr");
  ASSERT_TRUE(back.ok());
  // 32-bit float, zip (lossless): exact.
  EXPECT_TRUE(std::equal(img.samples().begin(), img.samples().end(), back->samples().begin()));
}

TEST(ImageIoTest, FloatToSixteenBitTiffClampsAndRounds) {
  testing_util::TempDir dir("image_io_f16");
  ImageF img(4, 1, 1);
  img.at(0, 0) = -0.25f;  // clamps to 0
  img.at(1, 0) = 0.5f;    // round(32767.5) = 32768
  img.at(2, 0) = 1.0f;
  img.at(3, 0) = 7.0f;    // clamps to 65535
  ASSERT_TRUE(WriteImage(img, dir.path() / "f.tif").ok());
  auto back = ReadImageU16(dir.path() / "f.tif");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->at(0, 0), 0);
  EXPECT_EQ(back->at(1, 0), 32768);
  EXPECT_EQ(back->at(2, 0), 65535);
  EXPECT_EQ(back->at(3, 0), 65535);
  // Reading an integer file as float normalises by 65535.
  auto as_float = ReadImageF(dir.path() / "f.tif");
  ASSERT_TRUE(as_float.ok());
  EXPECT_NEAR(as_float->at(1, 0), 32768.0 / 65535.0, 1e-6);  // float rounding
}

TEST(ImageIoTest, NanIsRefusedAndNoFileIsLeft) {
  testing_util::TempDir dir("image_io_nan");
  ImageF img(2, 2, 1, 0.5f);
  img.at(1, 1) = std::nanf("");
  auto st = WriteImage(img, dir.path() / "n.exr");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().where.find("n.exr"), std::string::npos);
  EXPECT_TRUE(fs::is_empty(dir.path()));  // neither the target nor a temporary file
}

TEST(ImageIoTest, MissingFileIsNotFoundNamingIt) {
  auto r = ReadImageU16("/nonexistent/dir/frame_007.png");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kNotFound);
  EXPECT_NE(r.error().where.find("frame_007.png"), std::string::npos);
}

TEST(ImageIoTest, TruncatedAndForeignFilesAreParseErrors) {
  testing_util::TempDir dir("image_io_bad");
  ASSERT_TRUE(WriteImage(RandomU16(64, 64, 3, 3), dir.path() / "good.png").ok());
  const auto size = fs::file_size(dir.path() / "good.png");
  fs::copy_file(dir.path() / "good.png", dir.path() / "cut.png");
  fs::resize_file(dir.path() / "cut.png", size / 2);
  auto cut = ReadImageU16(dir.path() / "cut.png");
  ASSERT_FALSE(cut.ok());
  EXPECT_NE(cut.error().where.find("cut.png"), std::string::npos);

  std::ofstream(dir.path() / "text.png") << "this is not an image\n";
  auto text = ReadImageU16(dir.path() / "text.png");
  ASSERT_FALSE(text.ok());
  EXPECT_EQ(text.error().code, ErrorCode::kParse);
  EXPECT_NE(text.error().where.find("text.png"), std::string::npos);
}

TEST(ImageIoTest, UnsupportedExtensionOrDepthIsRefused) {
  testing_util::TempDir dir("image_io_ext");
  const ImageU16 img(2, 2, 3);
  EXPECT_EQ(WriteImage(img, dir.path() / "x.bmp").error().code, ErrorCode::kInvalidArgument);
  EXPECT_FALSE(WriteImage(img, dir.path() / "x.exr").ok());  // U16 EXR: not a frame format
  ImageWriteOptions opt;
  opt.bit_depth = 8;
  EXPECT_FALSE(WriteImage(img, dir.path() / "x.tif", opt).ok());
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

}  // namespace
}  // namespace impasto::imaging
