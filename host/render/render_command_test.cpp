// `impasto render` writes PNG/TIFF codes straight from the fused path (sweep.h
// RenderDisplayInto, fast_render.h RenderFrameInto), and EXR floats with the output matrix
// folded in (RenderDisplay).  Reference: the path they replaced, RenderInto, then
// ApplyMatrix, then render_io.h Quantise.  The two may differ by one code and no more: the fused path
// applies the output matrix in double to the per-lamp sums before rounding to float (the old
// path rounds to float, then applies a float matrix: ~1e-7 relative), and its sRGB table is
// within 4.2e-7 of the IEC 61966-2-1 formula (docs/renderer.md "Speed") — far below one 8-bit
// code (3.9e-3) or one 16-bit code (1.5e-5), so only values within ~1e-6 of a rounding
// boundary may land on the neighbouring code.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <vector>

#include <unistd.h>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include "archive/archive.h"
#include "render/render_command.h"
#include "render/render_io.h"
#include "render/sweep.h"
#include "render/test_scenes.h"
#include "spectral/library.h"

namespace impasto::render {
namespace {

namespace fs = std::filesystem;

// The codes of an integer file in its own depth (OIIO would rescale on a type change).
std::vector<uint16_t> ReadCodes(const fs::path& path, int bits, int* width, int* height) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) return {};
  const OIIO::ImageSpec& spec = in->spec();
  EXPECT_EQ(spec.format.size() * 8, static_cast<size_t>(bits)) << path;
  EXPECT_EQ(spec.nchannels, 3) << path;
  *width = spec.width;
  *height = spec.height;
  const size_t n = static_cast<size_t>(spec.width) * spec.height * 3;
  std::vector<uint16_t> codes(n);
  if (bits == 8) {
    std::vector<uint8_t> bytes(n);
    EXPECT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, bytes.data())) << path;
    std::copy(bytes.begin(), bytes.end(), codes.begin());
  } else {
    EXPECT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT16, codes.data())) << path;
  }
  return codes;
}

// The file's codes against the reference codes, sample by sample.
void ExpectWithinOneCode(const fs::path& file, const std::vector<uint16_t>& want, int bits,
                         int width, int height) {
  int w = 0, h = 0;
  const std::vector<uint16_t> got = ReadCodes(file, bits, &w, &h);
  ASSERT_EQ(w, width) << file;
  ASSERT_EQ(h, height) << file;
  ASSERT_EQ(got.size(), want.size()) << file;
  size_t equal = 0, lit = 0;
  const int max_code = bits == 8 ? 255 : 65535;
  for (size_t i = 0; i < got.size(); ++i) {
    ASSERT_LE(std::abs(int{got[i]} - int{want[i]}), 1)
        << file << " sample " << i << " (pixel " << i / 3 << "): fused " << got[i]
        << ", float path " << want[i];
    equal += got[i] == want[i];
    lit += want[i] > 0 && want[i] < max_code;
  }
  // Off-by-one only at rounding boundaries: a path that is systematically a code off (a
  // wrong rounding, a missing transfer, a gain of 0.4 %: checked) breaks this.  ≥ 99 % equal.
  EXPECT_GE(equal, got.size() * 99 / 100) << file << ": " << equal << " of " << got.size();
  // The comparison means something only if most samples are neither black nor clipped.
  EXPECT_GE(lit, got.size() / 2) << file;
}

struct Case {
  const char* space;
  const char* adapt;
  double exposure_ev;
  int bits;
  const char* ext;
  const char* view = "ortho";  // a pinhole view runs the pinhole kernel (fast_view.h)
  const char* path = "fast";   // the spectral path and supersampling run the per-pixel path
  int supersample = 1;
};
// Deterministic in CTest's names (the default prints the struct's bytes, pointers included).
void PrintTo(const Case& c, std::ostream* os) {
  *os << c.space << "," << c.adapt << ",EV" << c.exposure_ev << "," << c.bits << "bit" << c.ext << "," << c.view
      << "," << c.path << ",ss" << c.supersample;
}

class FusedCliFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    // ctest runs each case in its own process: the pid keeps parallel cases apart.
    dir_ = fs::temp_directory_path() / ("impasto_render_fused_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::mt19937_64 rng(7);
    archive::Archive a = testing::RandomArchive(48, 36, rng, 0.5);
    a.capture_illuminant = "A";
    a.specular = {true, 0.08, 20.0, 1.45, "test"};  // a visible lobe: bright, saturated codes
    archive_ = dir_ / "a.exr";
    ASSERT_TRUE(archive::WriteArchive(a, archive_).ok());
  }
  void TearDown() override { fs::remove_all(dir_); }

  // What RunRenderCommand builds from `cmd` (render_command.cpp), by the library calls.
  static void ReferenceRequest(const RenderCommand& cmd, DisplayRequest* req) {
    const SpdLoader loader = DefaultSpdLoader();
    const auto lamp = loader(cmd.illuminant);
    ASSERT_TRUE(lamp.ok());
    for (const std::string& spec : cmd.lights) {
      auto light = ParseLight(spec, *lamp, cmd.illuminant, loader);
      ASSERT_TRUE(light.ok());
      req->lighting.lights.push_back(*light);
    }
    const auto wh = ParseSize(cmd.size);
    ASSERT_TRUE(wh.ok());
    req->width_px = wh->x();
    req->height_px = wh->y();
    req->colour.space = *ParseOutputSpace(cmd.space);
    req->colour.adaptation = *ParseAdaptation(cmd.adapt);
    req->colour.exposure_ev = cmd.exposure_ev;
    const auto view = ParseView(cmd.view);
    ASSERT_TRUE(view.ok());
    req->view = *view;
    req->render.path = cmd.path == "spectral" ? RenderPath::kSpectral : RenderPath::kFast;
    req->render.supersample = cmd.supersample;
  }
  // The old path: the float frame, then the output matrix applied in float (three passes).
  Result<imaging::ImageF> RenderDisplayOf(const DisplayRequest& req) const {
    IMPASTO_ASSIGN_OR_RETURN(const spectral::Cmfs cmfs, spectral::LoadObserver());
    IMPASTO_ASSIGN_OR_RETURN(const archive::Archive archive, archive::ReadArchive(archive_));
    IMPASTO_ASSIGN_OR_RETURN(const Canvas canvas, Canvas::FromArchive(archive));
    IMPASTO_ASSIGN_OR_RETURN(const Camera camera,
                             Camera::Create(req.view, canvas.width_mm(), canvas.height_mm(),
                                            req.width_px, req.height_px));
    const ResponseSet xyz = CieXyzResponse(cmfs);
    IMPASTO_ASSIGN_OR_RETURN(const Eigen::Matrix3d m,
                             OutputMatrix(req.colour, SceneWhite(req.lighting, xyz)));
    imaging::ImageF frame;
    IMPASTO_RETURN_IF_ERROR(RenderInto(canvas, MaterialFromArchive(archive), req.lighting, camera,
                                       xyz, req.render, &frame));
    ApplyMatrix(m, &frame);
    return frame;
  }

  fs::path dir_, archive_;
};
class FusedCliTest : public FusedCliFixture, public ::testing::WithParamInterface<Case> {};
class FusedSweepTest : public FusedCliFixture {};

TEST_P(FusedCliTest, FileMatchesFloatFrameQuantisedWithinOneCode) {
  const Case c = GetParam();
  RenderCommand cmd;
  cmd.archive = archive_.string();
  cmd.out = (dir_ / (std::string("out") + c.ext)).string();
  cmd.illuminant = "A";  // far from D65, so adaptation moves every pixel
  cmd.lights = {"az=135,el=40", "az=20,el=60,i=0.5,spd=D65"};
  cmd.size = "100x70";  // not the archive's 48×36: the bilinear upsampling is exercised
  cmd.space = c.space;
  cmd.adapt = c.adapt;
  cmd.exposure_ev = c.exposure_ev;
  cmd.bits = c.bits;
  cmd.view = c.view;
  cmd.path = c.path;
  cmd.supersample = c.supersample;
  const Status s = RunRenderCommand(cmd);
  ASSERT_TRUE(s.ok()) << s.error().ToString();

  // The reference: the same request through the float path, as RunRenderCommand builds it.
  DisplayRequest req;
  ASSERT_NO_FATAL_FAILURE(ReferenceRequest(cmd, &req));
  const auto linear = RenderDisplayOf(req);
  ASSERT_TRUE(linear.ok());
  const std::vector<uint16_t> want = Quantise(*linear, req.colour.space, c.bits);

  ExpectWithinOneCode(cmd.out, want, c.bits, 100, 70);
}

INSTANTIATE_TEST_SUITE_P(
    SpacesAdaptationExposure, FusedCliTest,
    ::testing::Values(Case{"srgb", "none", 0.0, 8, ".png"}, Case{"p3", "none", 0.0, 8, ".png"},
                      Case{"srgb", "bradford", -0.5, 8, ".png"},
                      Case{"p3", "cat16", 0.7, 8, ".png"},
                      Case{"srgb", "cat16", -1.0, 16, ".png"},
                      Case{"p3", "bradford", 0.3, 16, ".tif"},
                      Case{"linear", "none", -1.0, 16, ".png"},
                      Case{"srgb", "none", 0.0, 8, ".png", "az=30,el=70,dist=30,fov=30"},
                      Case{"p3", "bradford", 0.2, 16, ".png", "ortho", "spectral", 2}),
    [](const ::testing::TestParamInfo<Case>& param_info) {
      const Case& c = param_info.param;
      return std::string(c.space) + "_" + c.adapt + (c.exposure_ev != 0.0 ? "_exposure_" : "_") +
             std::to_string(c.bits) + "bit_" + std::string(c.ext + 1) +
             (std::string(c.view) == "ortho" ? "" : "_pinhole") + "_" + c.path +
             (c.supersample > 1 ? "_supersampled" : "");
    });

// EXR keeps floats; the matrix folded into the lamps' operators (double, before the one
// rounding to float) against the float matrix applied afterwards: a few float ulps apart.
TEST_F(FusedSweepTest, ExrMatchesTheFloatPathToFloatRounding) {
  RenderCommand cmd;
  cmd.archive = archive_.string();
  cmd.out = (dir_ / "out.exr").string();
  cmd.illuminant = "A";
  cmd.lights = {"az=135,el=40"};
  cmd.size = "64x48";
  cmd.space = "p3";
  cmd.adapt = "cat16";
  cmd.exposure_ev = -0.7;
  ASSERT_TRUE(RunRenderCommand(cmd).ok());
  DisplayRequest req;
  ASSERT_NO_FATAL_FAILURE(ReferenceRequest(cmd, &req));
  const auto want = RenderDisplayOf(req);
  ASSERT_TRUE(want.ok());
  auto in = OIIO::ImageInput::open(cmd.out);
  ASSERT_TRUE(in);
  ASSERT_EQ(in->spec().width, 64);
  ASSERT_EQ(in->spec().nchannels, 3);
  std::vector<float> got(want->sample_count());
  ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::FLOAT, got.data()));
  double peak = 0.0;
  for (float v : want->samples()) peak = std::max(peak, std::abs(double{v}));
  ASSERT_GT(peak, 0.1);
  for (size_t i = 0; i < got.size(); ++i) {
    // 1e-6 of the frame's peak: ~8 float ulps (2^-23 = 1.2e-7) of the largest value, far
    // below any visible change, far above the float rounding of three 3-term sums.
    ASSERT_NEAR(got[i], want->data()[i], 1e-6 * peak) << "sample " << i;
  }
}

// Sweeps write their PNG frames from the fused path too; each frame matches the float path
// of its own SweepFrame request, and the GIF is written from the same 8-bit frames.
TEST_F(FusedSweepTest, SweepFramesMatchTheFloatPathWithinOneCode) {
  for (const int bits : {8, 16}) {
    RenderCommand cmd;
    cmd.archive = archive_.string();
    cmd.out = (dir_ / ("seq" + std::to_string(bits) + ".png")).string();
    cmd.illuminant = "A";
    cmd.lights = {"az=135,el=40"};
    cmd.size = "64x48";
    cmd.space = "p3";
    cmd.adapt = "bradford";
    cmd.exposure_ev = 0.5;
    cmd.bits = bits;
    cmd.sweep = "light:3";
    cmd.animate = (dir_ / ("seq" + std::to_string(bits) + ".gif")).string();
    const Status s = RunRenderCommand(cmd);
    ASSERT_TRUE(s.ok()) << s.error().ToString();
    EXPECT_TRUE(fs::exists(cmd.animate));
    DisplayRequest base;
    ASSERT_NO_FATAL_FAILURE(ReferenceRequest(cmd, &base));
    const Sweep sweep{SweepKind::kLight, 3};
    for (int i = 0; i < 3; ++i) {
      const auto linear = RenderDisplayOf(SweepFrame(base, sweep, i));
      ASSERT_TRUE(linear.ok());
      ExpectWithinOneCode(FramePath(cmd.out, i), Quantise(*linear, base.colour.space, bits), bits,
                          64, 48);
    }
  }
}

TEST(FusedWriterTest, CodesOfTheWrongDepthOrForExrAreRefusedAndNothingIsWritten) {
  const fs::path dir =
      fs::temp_directory_path() / ("impasto_render_fused_writer_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  imaging::ImageU8 eight(4, 3, 3);
  WriteOptions opt;
  opt.png_bits = 16;
  // A 16-bit PNG asked for, 8-bit codes given: refused (OIIO would write them as 8 bits).
  EXPECT_FALSE(WriteRender(eight, dir / "a.png", opt).ok());
  EXPECT_FALSE(WriteRender(eight, dir / "a.tif", opt).ok());  // TIFF is 16-bit
  EXPECT_FALSE(WriteRender(imaging::ImageU16(4, 3, 3), dir / "a.exr", opt).ok());
  EXPECT_TRUE(fs::is_empty(dir));
  opt.png_bits = 8;
  ASSERT_TRUE(WriteRender(eight, dir / "a.png", opt).ok());
  EXPECT_TRUE(fs::exists(dir / "a.png"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace impasto::render
