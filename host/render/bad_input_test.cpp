// Issue item 9: every bad input gives a clear error naming what is wrong, and no output
// file.  Each case goes through RunRenderCommand, the library behind `impasto render`.
#include <filesystem>
#include <fstream>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include "archive/archive.h"
#include "imaging/image_io.h"
#include "render/render_command.h"
#include "render/test_scenes.h"

namespace impasto::render {
namespace {

namespace fs = std::filesystem;

class BadInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("impasto_render_bad_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    archive::Archive a = testing::MakeArchive(8, 6, 40, 30, [](int x, int y) {
      testing::Texel t;
      t.nx = 0.05 * x - 0.2;
      t.ny = 0.03 * y;
      return t;
    });
    a.capture_illuminant = "A";
    a.specular = {true, 0.1, 10.0, 1.45, "test"};
    good_ = dir_ / "good.exr";
    const Status s = archive::WriteArchive(a, good_);
    ASSERT_TRUE(s.ok()) << s.error().ToString();
    cmd_.archive = good_.string();
    cmd_.out = (dir_ / "out.png").string();
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs the command, expects an error whose text holds `needle`, and no output file.
  void ExpectRefused(const RenderCommand& cmd, const std::string& needle) {
    const Status s = RunRenderCommand(cmd);
    ASSERT_FALSE(s.ok()) << "accepted: expected an error about '" << needle << "'";
    const std::string text = s.error().ToString();
    EXPECT_NE(text.find(needle), std::string::npos) << text;
    EXPECT_FALSE(fs::exists(cmd.out)) << "an output file was left behind";
    for (const auto& e : fs::directory_iterator(dir_)) {
      EXPECT_EQ(e.path().extension() == ".png", false) << e.path();
    }
  }

  fs::path dir_, good_;
  RenderCommand cmd_;
};

TEST_F(BadInputTest, TheGoodArchiveRenders) {
  ASSERT_TRUE(RunRenderCommand(cmd_).ok());
  EXPECT_TRUE(fs::exists(cmd_.out));
}

TEST_F(BadInputTest, UnknownIlluminantName) {
  RenderCommand c = cmd_;
  c.illuminant = "D99";
  ExpectRefused(c, "D99");
  c = cmd_;
  c.lights = {"az=0,el=40,spd=NOPE"};
  ExpectRefused(c, "NOPE");
}

TEST_F(BadInputTest, SpdFileNotCovering400To700) {
  const fs::path csv = dir_ / "short.csv";
  std::ofstream(csv) << "wavelength_nm,spd\n450,1\n500,1\n600,1\n700,1\n";
  RenderCommand c = cmd_;
  c.illuminant = csv.string();
  ExpectRefused(c, "short.csv");
}

TEST_F(BadInputTest, LightBelowTheCanvasPlane) {
  RenderCommand c = cmd_;
  c.lights = {"az=30,el=-10"};
  ExpectRefused(c, "below the canvas plane");
  c.lights = {"x=10,y=0,z=-5"};
  ExpectRefused(c, "below the canvas plane");
  c.lights = {"az=30,el=0"};
  ExpectRefused(c, "below the canvas plane");
}

TEST_F(BadInputTest, ViewFromBehindTheCanvas) {
  RenderCommand c = cmd_;
  c.view = "az=0,el=-30";
  ExpectRefused(c, "from behind");
}

TEST_F(BadInputTest, ZeroOrHugeSize) {
  RenderCommand c = cmd_;
  c.size = "0x100";
  ExpectRefused(c, "--size");
  c.size = "100000x100000";
  ExpectRefused(c, "--size");
  c.size = "20000x20000";  // each side allowed, 400 MP in all is not
  ExpectRefused(c, "2^28");
}

TEST_F(BadInputTest, TruncatedExr) {
  const fs::path cut = dir_ / "truncated.exr";
  const auto size = fs::file_size(good_);
  std::ifstream in(good_, std::ios::binary);
  std::string bytes(size / 2, '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  std::ofstream(cut, std::ios::binary) << bytes;
  RenderCommand c = cmd_;
  c.archive = cut.string();
  ExpectRefused(c, "truncated.exr");
}

TEST_F(BadInputTest, ForeignExr) {
  const fs::path foreign = dir_ / "photo.exr";
  ASSERT_TRUE(imaging::WriteImage(imaging::ImageF(8, 6, 3, 0.5f), foreign).ok());
  RenderCommand c = cmd_;
  c.archive = foreign.string();
  ExpectRefused(c, "photo.exr");
}

TEST_F(BadInputTest, ArchiveOfANewerFormatVersion) {
  // Rewrite the good archive with its version attribute bumped, pixels unchanged.
  const fs::path newer = dir_ / "newer.exr";
  auto in = OIIO::ImageInput::open(good_.string());
  ASSERT_TRUE(in);
  OIIO::ImageSpec spec = in->spec();
  std::vector<float> pixels(spec.image_pixels() * spec.nchannels);
  ASSERT_TRUE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels.data()));
  in->close();
  spec.attribute("impasto:format_version", archive::kFormatVersion + 1);
  auto out = OIIO::ImageOutput::create(newer.string());
  ASSERT_TRUE(out && out->open(newer.string(), spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, pixels.data()));
  out->close();
  RenderCommand c = cmd_;
  c.archive = newer.string();
  ExpectRefused(c, "version");
}

TEST_F(BadInputTest, OtherMistakesNameTheirOption) {
  RenderCommand c = cmd_;
  c.space = "cmyk";
  ExpectRefused(c, "--space");
  c = cmd_;
  c.adapt = "vonkries";
  ExpectRefused(c, "--adapt");
  c = cmd_;
  c.out = (dir_ / "out.jpg").string();
  ExpectRefused(c, ".jpg");
  c = cmd_;
  c.sweep = "light:1";
  ExpectRefused(c, "--sweep");
  c = cmd_;
  c.ambient = "D65";
  ExpectRefused(c, "--ambient");
}

}  // namespace
}  // namespace impasto::render
