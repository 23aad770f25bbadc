#include "archive/archive.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "archive/archive_header.h"
#include "imaging/image_io.h"
#include "imaging/test_util.h"

namespace impasto::archive {
namespace {
namespace fs = std::filesystem;
using imaging::testing_util::TempDir;

// A small archive whose every field differs from the defaults, so a field the writer or
// reader drops shows up as a mismatch.
Archive MakeArchive(int w, int h) {
  Archive a;
  a.normal_x = imaging::ImageF(w, h, 1);
  a.normal_y = imaging::ImageF(w, h, 1);
  for (auto& c : a.coefficients) c = imaging::ImageF(w, h, 1);
  a.confidence = imaging::ImageF(w, h, 1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      // A sphere-like field: tilt up to 60° (sin 60° = 0.866 < 1).
      const double az = 0.7 * x + 0.3 * y, tilt = 0.5 + 0.5 * std::sin(0.1 * (x + 2 * y));
      a.normal_x.at(x, y) = static_cast<float>(0.866 * tilt * std::cos(az));
      a.normal_y.at(x, y) = static_cast<float>(0.866 * tilt * std::sin(az));
      for (int k = 0; k < 3; ++k) a.coefficients[k].at(x, y) = static_cast<float>(0.1 * k - 0.01 * x + 0.003 * y);
      a.confidence.at(x, y) = static_cast<float>((x + y) % 5) / 4.0f;
    }
  }
  for (int k = 0; k < 3; ++k) {
    for (int i = 0; i < spectral::kNumSamples; ++i) a.basis[k][i] = std::cos(0.05 * i * (k + 1)) / 3.0;
  }
  for (int i = 0; i < spectral::kNumSamples; ++i) a.capture_illuminant_spd[i] = 10.0 + i / 7.0;
  a.basis_source = "PCA of rawtoaces190, no mean removal";
  a.camera = "Canon EOS 5D Mark II";
  a.capture_illuminant = "A";
  a.specular = {true, 0.070, 164.0, 1.45, "LM fit on 1234 highlight pixels"};  // paper §5.2
  a.canvas_width_mm = 200.0;
  a.canvas_height_mm = 250.123456789;  // not a float: checks a double attribute
  a.calibration_version = "booth-2026-12";
  a.estimator_json = R"({"w1":1.2,"w2":0.1,"lights":9})";
  return a;
}

TEST(ArchiveTest, RoundTripPreservesEveryFieldExactly) {
  TempDir dir("archive_rt");
  const Archive a = MakeArchive(13, 9);
  const fs::path file = dir.path() / "painting.exr";
  ASSERT_TRUE(WriteArchive(a, file).ok());
  auto r = ReadArchive(file);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const Archive& b = *r;
  EXPECT_EQ(b.format_version, kFormatVersion);
  ASSERT_EQ(b.width(), 13);
  ASSERT_EQ(b.height(), 9);
  // float32 channels with lossless zip, doubles through round-trip JSON: tolerance 0.
  const auto same = [](const imaging::ImageF& p, const imaging::ImageF& q) {
    return p.SameShape(q) && std::equal(p.samples().begin(), p.samples().end(), q.samples().begin());
  };
  EXPECT_TRUE(same(a.normal_x, b.normal_x));
  EXPECT_TRUE(same(a.normal_y, b.normal_y));
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(same(a.coefficients[k], b.coefficients[k])) << k;
  EXPECT_TRUE(same(a.confidence, b.confidence));
  for (int k = 0; k < 3; ++k) EXPECT_EQ(a.basis[k].values(), b.basis[k].values()) << k;
  EXPECT_EQ(a.capture_illuminant_spd.values(), b.capture_illuminant_spd.values());
  EXPECT_EQ(b.basis_source, a.basis_source);
  EXPECT_EQ(b.camera, a.camera);
  EXPECT_EQ(b.capture_illuminant, a.capture_illuminant);
  EXPECT_EQ(b.specular.present, true);
  EXPECT_EQ(b.specular.gamma_rad, 0.070);
  EXPECT_EQ(b.specular.beta, 164.0);
  EXPECT_EQ(b.specular.refractive_index, 1.45);
  EXPECT_EQ(b.specular.reason, a.specular.reason);
  EXPECT_EQ(b.canvas_width_mm, 200.0);
  EXPECT_EQ(b.canvas_height_mm, 250.123456789);
  EXPECT_EQ(b.calibration_version, a.calibration_version);
  EXPECT_EQ(b.estimator_json, a.estimator_json);
}

TEST(ArchiveTest, FileHoldsTheDocumentedChannelsAsFloat32) {
  TempDir dir("archive_ch");
  const fs::path file = dir.path() / "a.exr";
  ASSERT_TRUE(WriteArchive(MakeArchive(4, 3), file).ok());
  auto in = OIIO::ImageInput::open(file.string());
  ASSERT_TRUE(in);
  const OIIO::ImageSpec& spec = in->spec();
  EXPECT_STREQ(in->format_name(), "openexr");
  ASSERT_EQ(spec.nchannels, 6);
  for (const char* name : {"N.X", "N.Y", "S.0", "S.1", "S.2", "Q"}) {
    const int c = spec.channelindex(name);
    ASSERT_GE(c, 0) << name;
    EXPECT_EQ(spec.channelformat(c), OIIO::TypeDesc::FLOAT) << name;
  }
  EXPECT_EQ(spec.get_int_attribute("impasto:format_version"), kFormatVersion);
  EXPECT_EQ(spec.get_string_attribute("impasto:camera"), "Canon EOS 5D Mark II");
}

TEST(ArchiveTest, ForeignExrIsRejectedNamingTheMissingAttribute) {
  TempDir dir("archive_foreign");
  const fs::path file = dir.path() / "render.exr";
  ASSERT_TRUE(imaging::WriteImage(imaging::ImageF(4, 4, 3, 0.5f), file).ok());
  auto r = ReadArchive(file);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kParse);
  EXPECT_NE(r.error().where.find("render.exr"), std::string::npos);
  EXPECT_NE(r.error().where.find("impasto:format"), std::string::npos);
}

TEST(ArchiveTest, PngIsNotAnArchive) {
  TempDir dir("archive_png");
  const fs::path file = dir.path() / "frame.png";
  ASSERT_TRUE(imaging::WriteImage(imaging::ImageU16(4, 4, 3), file).ok());
  auto r = ReadArchive(file);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("not an OpenEXR"), std::string::npos);
}

// Writes an EXR with our header but a chosen version and channel set, as a future (or broken)
// writer would.
void ForgeArchive(const fs::path& file, int version, const std::vector<std::string>& channels) {
  Archive a = MakeArchive(3, 2);
  OIIO::ImageSpec spec(3, 2, static_cast<int>(channels.size()), OIIO::TypeDesc::FLOAT);
  spec.channelnames = channels;
  internal::EncodeHeader(a, spec);
  spec.attribute("impasto:format_version", version);
  std::vector<float> zeros(3 * 2 * channels.size(), 0.0f);
  auto out = OIIO::ImageOutput::create(file.string());
  ASSERT_TRUE(out && out->open(file.string(), spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, zeros.data()));
  ASSERT_TRUE(out->close());
}

TEST(ArchiveTest, NewerFormatVersionIsUnsupportedNamingTheField) {
  TempDir dir("archive_newer");
  const fs::path file = dir.path() / "future.exr";
  ForgeArchive(file, kFormatVersion + 1, {"N.X", "N.Y", "S.0", "S.1", "S.2", "Q"});
  auto r = ReadArchive(file);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kUnsupported);
  EXPECT_NE(r.error().where.find("future.exr: impasto:format_version"), std::string::npos);
  EXPECT_NE(r.error().message.find(std::to_string(kFormatVersion + 1)), std::string::npos);
}

TEST(ArchiveTest, MissingChannelIsNamed) {
  TempDir dir("archive_noq");
  const fs::path file = dir.path() / "noq.exr";
  ForgeArchive(file, kFormatVersion, {"N.X", "N.Y", "S.0", "S.1", "S.2"});
  auto r = ReadArchive(file);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("channel Q"), std::string::npos);
}

TEST(ArchiveTest, TruncatedFileIsAnErrorNamingIt) {
  TempDir dir("archive_cut");
  const fs::path file = dir.path() / "a.exr";
  ASSERT_TRUE(WriteArchive(MakeArchive(64, 48), file).ok());
  const uintmax_t size = fs::file_size(file);
  // Cut inside the pixel data, then inside the header: both must fail cleanly.
  for (const auto keep : {size - 16, size / 2, uintmax_t{100}}) {
    const fs::path cut = dir.path() / ("cut" + std::to_string(keep) + ".exr");
    fs::copy_file(file, cut);
    fs::resize_file(cut, keep);
    auto r = ReadArchive(cut);
    ASSERT_FALSE(r.ok()) << keep;
    EXPECT_NE(r.error().where.find(cut.filename().string()), std::string::npos) << keep;
  }
}

TEST(ArchiveTest, WriterRefusesBadPixelsAndLeavesNoFile) {
  TempDir dir("archive_bad");
  const fs::path file = dir.path() / "a.exr";
  Archive nan = MakeArchive(5, 5);
  nan.coefficients[1].at(2, 3) = std::nanf("");
  auto st = WriteArchive(nan, file);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("S.1"), std::string::npos);
  EXPECT_NE(st.error().message.find("(2, 3)"), std::string::npos);

  Archive long_normal = MakeArchive(5, 5);
  long_normal.normal_x.at(1, 1) = 0.8f;
  long_normal.normal_y.at(1, 1) = 0.7f;  // 0.64 + 0.49 = 1.13 > 1
  EXPECT_EQ(WriteArchive(long_normal, file).error().code, ErrorCode::kOutOfRange);

  Archive mismatched = MakeArchive(5, 5);
  mismatched.confidence = imaging::ImageF(5, 4, 1);
  EXPECT_EQ(WriteArchive(mismatched, file).error().code, ErrorCode::kInvalidArgument);

  Archive bad_json = MakeArchive(5, 5);
  bad_json.estimator_json = "{not json";
  EXPECT_FALSE(WriteArchive(bad_json, file).ok());

  EXPECT_FALSE(WriteArchive(Archive{}, file).ok());  // empty
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(ArchiveTest, FailedOverwriteKeepsThePreviousArchive) {
  TempDir dir("archive_keep");
  const fs::path file = dir.path() / "a.exr";
  ASSERT_TRUE(WriteArchive(MakeArchive(6, 4), file).ok());
  Archive bad = MakeArchive(6, 4);
  bad.confidence.at(0, 0) = 2.0f;  // Q outside [0, 1]
  ASSERT_FALSE(WriteArchive(bad, file).ok());
  auto r = ReadArchive(file);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->width(), 6);
}

TEST(ArchiveTest, MissingFileIsNotFound) {
  auto r = ReadArchive("/nonexistent/painting.exr");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kNotFound);
  EXPECT_NE(r.error().where.find("painting.exr"), std::string::npos);
}

}  // namespace
}  // namespace impasto::archive
