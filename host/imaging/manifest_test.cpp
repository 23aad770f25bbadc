// The stack manifest: round trips through WriteStack/ReadStack and every bad input the
// estimator issue lists (empty manifest, missing files, mismatched frames, NaN, versions).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include "imaging/image_io.h"
#include "imaging/stack_io.h"
#include "imaging/test_util.h"

namespace impasto::imaging {
namespace {
namespace fs = std::filesystem;
using testing_util::TempDir;

ImageU16 Noise(int w, int h, int c, unsigned seed) {
  ImageU16 img(w, h, c);
  std::mt19937 rng(seed);
  for (uint16_t& v : img.samples()) v = static_cast<uint16_t>(rng() & 0xffff);
  return img;
}

Stack MakeStack(int frames = 3) {
  Stack s;
  for (int i = 0; i < frames; ++i) {
    Frame f;
    f.image = Noise(8, 6, 3, 10u + static_cast<unsigned>(i));
    f.lamp.name = "AZ" + std::to_string(45 * i);
    const double az = i * M_PI / 4, zen = M_PI / 4;
    f.lamp.direction = {std::sin(zen) * std::cos(az), std::sin(zen) * std::sin(az), std::cos(zen)};
    f.lamp.rgb_intensity = {1.0 + i, 2.0, 0.5};
    s.frames.push_back(std::move(f));
    s.white.push_back(Noise(8, 6, 3, 100u + static_cast<unsigned>(i)));
  }
  if (frames > 1) s.frames[1].lamp.position_mm = Eigen::Vector3d(350.0, -20.5, 600.0);
  s.dark = Noise(8, 6, 3, 7);
  s.mask = ImageU16(8, 6, 1, 65535);
  s.mask->at(0, 0) = 0;
  s.black_level = 256;
  s.white_level = 60000;
  s.bit_depth = 14;
  s.white_reflectance = 0.99;
  spectral::CameraSensitivities cam;
  cam.name = "Test Camera";
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < spectral::kNumSamples; ++k) cam.rgb[c][k] = std::exp(-0.001 * (k - 20 * c) * (k - 20 * c));
  s.camera = cam;
  spectral::Spectrum spd;
  for (int k = 0; k < spectral::kNumSamples; ++k) spd[k] = 20.0 + 1.7 * k;
  s.illuminant = spd;
  s.illuminant_name = "halogen";
  s.canvas_width_mm = 200;
  s.canvas_height_mm = 250;
  s.pixel_pitch_mm = 0.2;
  s.camera_distance_mm = 1500;
  return s;
}

bool SameSamples(const ImageU16& a, const ImageU16& b) {
  return a.SameShape(b) && std::equal(a.samples().begin(), a.samples().end(), b.samples().begin());
}

TEST(ManifestTest, RoundTripKeepsEveryFieldInPngAndTiff) {
  for (const char* format : {"png", "tiff"}) {
    TempDir dir("manifest_rt");
    const Stack s = MakeStack();
    StackWriteOptions wo;
    wo.frame_format = format;
    ASSERT_TRUE(WriteStack(s, dir.path(), wo).ok()) << format;
    auto r = ReadStack(dir.path());
    ASSERT_TRUE(r.ok()) << r.error().ToString();
    EXPECT_EQ(r->format, "impasto-manifest");
    EXPECT_EQ(r->file_format, std::string(format));
    ASSERT_EQ(r->frames.size(), 3u);
    for (size_t i = 0; i < 3; ++i) {
      EXPECT_TRUE(SameSamples(r->frames[i].image, s.frames[i].image)) << i;  // lossless
      EXPECT_TRUE(SameSamples(r->white[i], s.white[i])) << i;
      EXPECT_EQ(r->frames[i].lamp.name, s.frames[i].lamp.name);
      // JSON doubles round-trip; renormalising a unit vector moves it by ≤ 1 ulp.
      EXPECT_LT((r->frames[i].lamp.direction - s.frames[i].lamp.direction).norm(), 1e-15);
      EXPECT_EQ(r->frames[i].lamp.rgb_intensity, s.frames[i].lamp.rgb_intensity);
      EXPECT_EQ(r->frames[i].lamp.position_mm.has_value(), i == 1);
    }
    EXPECT_EQ(*r->frames[1].lamp.position_mm, *s.frames[1].lamp.position_mm);
    EXPECT_TRUE(SameSamples(*r->dark, *s.dark));
    EXPECT_TRUE(SameSamples(*r->mask, *s.mask));
    EXPECT_EQ(r->black_level, 256);
    EXPECT_EQ(r->white_level, 60000);
    EXPECT_EQ(r->bit_depth, 14);
    EXPECT_EQ(r->white_reflectance, 0.99);
    EXPECT_EQ(r->canvas_width_mm, 200);
    EXPECT_EQ(r->canvas_height_mm, 250);
    EXPECT_EQ(r->pixel_pitch_mm, 0.2);
    EXPECT_EQ(r->camera_distance_mm, 1500);
    ASSERT_TRUE(r->camera.has_value());
    EXPECT_EQ(r->camera->name, "Test Camera");
    ASSERT_TRUE(r->illuminant.has_value());
    EXPECT_EQ(r->illuminant_name, "halogen");
    for (int k = 0; k < spectral::kNumSamples; ++k) {
      // CSV in shortest round-trip form, resampled onto the same grid: 1e-12 relative.
      EXPECT_NEAR((*r->illuminant)[k], (*s.illuminant)[k], 1e-12 * (*s.illuminant)[k]);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(r->camera->rgb[c][k], s.camera->rgb[c][k], 1e-12);
    }
  }
}

TEST(ManifestTest, LightSubsetSelectsFramesAndTheirWhiteFrames) {
  TempDir dir("manifest_subset");
  const Stack s = MakeStack();
  ASSERT_TRUE(WriteStack(s, dir.path()).ok());
  StackReadOptions ro;
  ro.lights = {3, 1};
  ro.load_dark = false;
  auto r = ReadStack(dir.path() / "manifest.json", ro);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->frames.size(), 2u);
  EXPECT_EQ(r->frames[0].lamp.name, s.frames[2].lamp.name);
  EXPECT_EQ(r->frames[1].lamp.name, s.frames[0].lamp.name);
  EXPECT_TRUE(SameSamples(r->white[0], s.white[2]));
  EXPECT_TRUE(SameSamples(r->white[1], s.white[0]));
  EXPECT_FALSE(r->dark.has_value());
  ro.load_white = false;
  auto nw = ReadStack(dir.path(), ro);
  ASSERT_TRUE(nw.ok());
  EXPECT_TRUE(nw->white.empty());
}

TEST(ManifestTest, SrgbStackRoundTripsWithinTwoCodes) {
  TempDir dir("manifest_srgb");
  Stack s = MakeStack(1);
  s.white.clear();
  s.dark.reset();
  s.encoding = Encoding::kSrgb;
  ASSERT_TRUE(WriteStack(s, dir.path()).ok());
  auto r = ReadStack(dir.path());
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->encoding, Encoding::kSrgb);
  // Encode, quantise, decode, quantise: the decode slope is ≤ 2.28 (at full scale), so half
  // a code of encoded rounding is ≤ 1.14 linear codes, plus 0.5 of the final rounding.
  for (size_t i = 0; i < s.frames[0].image.sample_count(); ++i) {
    ASSERT_NEAR(r->frames[0].image.samples()[i], s.frames[0].image.samples()[i], 2.0) << i;
  }
}

// Writes a valid stack, then applies `edit` to the manifest text and reads it again.
Result<Stack> ReadEdited(const TempDir& dir, const std::string& from, const std::string& to) {
  std::ifstream in(dir.path() / "manifest.json");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  std::ofstream(dir.path() / "manifest.json") << text;
  return ReadStack(dir.path());
}

TEST(ManifestTest, BadManifestsGiveErrorsNamingTheField) {
  struct Case {
    std::string from, to, where;
  };
  const Case cases[] = {
      {"\"format_version\": 1", "\"format_version\": 2", "format_version"},
      // Neither is JSON (nlohmann refuses out-of-range numbers): the error gives the line.
      {"\"black_level\": 256.0", "\"black_level\": 1e999", "invalid JSON"},
      {"\"black_level\": 256.0", "\"black_level\": NaN", "invalid JSON"},
      {"\"white_reflectance\": 0.99", "\"white_reflectance\": \"x\"", "white_reflectance"},
      {"\"file\": \"frames/002.png\"", "\"file\": \"frames/nope.png\"", "nope.png"},
      {"\"white/003.png\"", "\"white/003.png\", \"white/001.png\"", "white"},
      {"\"pixel_pitch_mm\": 0.2", "\"pixel_pitch_mm\": -0.2", "pixel_pitch_mm"},
      {"\"encoding\": \"linear\"", "\"encoding\": \"gamma\"", "encoding"},
  };
  for (const Case& c : cases) {
    TempDir dir("manifest_bad");
    ASSERT_TRUE(WriteStack(MakeStack(), dir.path()).ok());
    auto r = ReadEdited(dir, c.from, c.to);
    ASSERT_FALSE(r.ok()) << c.to;
    EXPECT_NE(r.error().ToString().find(c.where), std::string::npos)
        << c.to << " -> " << r.error().ToString();
  }
}

TEST(ManifestTest, BadLampDirectionIsNamed) {
  TempDir dir("manifest_dir");
  Stack s = MakeStack();
  s.frames[2].lamp.direction = {0, 0, 1};
  ASSERT_TRUE(WriteStack(s, dir.path()).ok());
  auto r = ReadEdited(dir, "1.0\n        ]", "2.0\n        ]");  // |(0,0,2)| = 2
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().where.find("frames[2].lamp.direction"), std::string::npos)
      << r.error().ToString();
}

// Two lamps of one name would pair a frame with another lamp's white board and calibration;
// two frames of one lamp (an exposure series) keep its name.
TEST(ManifestTest, TwoLampsOfOneNameAreRefusedNamingBoth) {
  TempDir dir("manifest_dup");
  Stack s = MakeStack();
  s.frames[2].lamp.name = s.frames[0].lamp.name;
  ASSERT_TRUE(WriteStack(s, dir.path()).ok());
  auto r = ReadStack(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().where.find("frames[2].lamp.name"), std::string::npos) << r.error().ToString();
  EXPECT_NE(r.error().message.find("frames[0]"), std::string::npos) << r.error().ToString();
  // The same lamp twice is fine.
  TempDir series("manifest_series");
  Stack t = MakeStack();
  t.frames[2].lamp = t.frames[0].lamp;
  ASSERT_TRUE(WriteStack(t, series.path()).ok());
  auto ok = ReadStack(series.path());
  EXPECT_TRUE(ok.ok()) << ok.error().ToString();
}

TEST(ManifestTest, EmptyAndFramelessManifestsAreRefused) {
  TempDir dir("manifest_empty");
  std::ofstream(dir.path() / "manifest.json") << "  \n";
  auto empty = ReadStack(dir.path());
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.error().message.find("empty"), std::string::npos);
  std::ofstream(dir.path() / "manifest.json") << R"({"format_version": 1, "frames": []})";
  auto none = ReadStack(dir.path());
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().where.find("frames"), std::string::npos);
  std::ofstream(dir.path() / "manifest.json") << "{}";
  EXPECT_NE(ReadStack(dir.path()).error().where.find("format_version"), std::string::npos);
}

TEST(ManifestTest, MismatchedFrameSizeOrChannelsNamesTheFrame) {
  for (const ImageU16& odd : {Noise(7, 6, 3, 1), Noise(8, 6, 1, 1)}) {
    TempDir dir("manifest_size");
    ASSERT_TRUE(WriteStack(MakeStack(), dir.path()).ok());
    ASSERT_TRUE(WriteImage(odd, dir.path() / "frames" / "002.png").ok());
    auto r = ReadStack(dir.path());
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().where.find("frames/002.png"), std::string::npos) << r.error().ToString();
  }
}

TEST(ManifestTest, WriterRefusesAnInvalidStackAndWritesNoManifest) {
  TempDir dir("manifest_wbad");
  Stack s = MakeStack();
  s.white.pop_back();  // 2 white frames for 3 frames
  auto st = WriteStack(s, dir.path() / "out");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("2 white frames for 3"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir.path() / "out" / "manifest.json"));
  EXPECT_FALSE(WriteStack(Stack{}, dir.path() / "out").ok());
  StackWriteOptions wo;
  wo.frame_format = "bmp";
  EXPECT_FALSE(WriteStack(MakeStack(), dir.path() / "out", wo).ok());
}

TEST(ManifestTest, UnknownLayoutIsANamedError) {
  TempDir dir("manifest_none");
  auto r = ReadStack(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("manifest.json"), std::string::npos);
  EXPECT_EQ(ReadStack(dir.path() / "absent").error().code, ErrorCode::kNotFound);
}

}  // namespace
}  // namespace impasto::imaging
