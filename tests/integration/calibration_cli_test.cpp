// The calibration chain through the real `impasto` binary, as a technician runs it (calibration
// issue items 5 and 6): simulate the sphere, white-board and exposure-series captures,
// calibrate lights, white and linearity from them, assemble a bundle with the booth's basis,
// then simulate a small painting with the same rig and reconstruct it with the bundle.  The
// archive must name the bundle's version, its normals must stay close to the simulator's
// truth, and the bundle's version must follow its content.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "archive/archive.h"
#include "common/paths.h"

namespace impasto {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Runs the CLI with `args` in `dir`, stdout and stderr to `log` (kept for the failure message).
int Cli(const fs::path& dir, const std::string& args, const std::string& log) {
  const std::string cmd = "cd '" + dir.string() + "' && '" IMPASTO_CLI_PATH "' " + args + " > '" +
                          log + "' 2>&1";
  return std::system(cmd.c_str());
}

std::string ReadText(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

json ReadJson(const fs::path& p) { return json::parse(ReadText(p), nullptr, false); }

class CalibrationCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("impasto_calibration_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  // Runs a step; on failure the log's text is the assertion's message.
  ::testing::AssertionResult Step(const std::string& name, const std::string& args) {
    const std::string log = name + ".log";
    if (Cli(dir_, args, log) == 0) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure()
           << "impasto " << args << "\n" << ReadText(dir_ / log) << "(in " << dir_ << ")";
  }
  fs::path dir_;
};

// One field of the booth for every capture: 500 × 400 px at 0.5 mm (250 × 200 mm, the sphere
// scene's four balls near its corners, 80 px across), orthographic, booth9 lamps 1 m away.
constexpr const char* kField = "--size 500x400 --pitch 0.5 --clean no";

TEST_F(CalibrationCli, SimulatedCapturesToBundleToReconstructedPainting) {
  const std::string f = kField;
  ASSERT_TRUE(Step("sim_sphere", "simulate --scene sphere --out spheres " + f));
  ASSERT_TRUE(Step("lights", "calibrate lights --images spheres --out rig/lights.json "
                             "--sphere-diameter-mm 40"));
  ASSERT_TRUE(Step("sim_white", "simulate --scene white --out boards " + f));
  ASSERT_TRUE(Step("white", "calibrate white --frames boards --lights rig/lights.json "
                            "--white-level 16383"));
  ASSERT_TRUE(Step("sim_linearity", "simulate --scene linearity --out exposures --clean no"));
  ASSERT_TRUE(Step("linearity", "calibrate linearity --series exposures"));
  const fs::path basis = SourceDir() / "calibration" / "basis" / "default_basis.csv";
  ASSERT_TRUE(fs::exists(basis)) << basis;
  const std::string bundle_args = " --white boards/white_calibration --linearity "
                                  "exposures/linearity.json --basis '" + basis.string() +
                                  "' --lux TOP=1450 --out bundles";
  ASSERT_TRUE(Step("bundle", "calibrate bundle --lights rig/lights.json" + bundle_args));
  const std::string version = fs::read_symlink(dir_ / "bundles" / "current").filename().string();
  ASSERT_EQ(version.size(), 16u) << version;

  // The light file carries positions (four balls near the corners): each lamp within 1 % of
  // the rig's 1 m (the issue's bound; about 0.7 % at this 0.5 mm pitch).
  const json lights = ReadJson(dir_ / "rig" / "lights.json");
  ASSERT_TRUE(lights.is_object());
  ASSERT_EQ(lights["lamps"].size(), 9u);
  for (const json& l : lights["lamps"]) {
    ASSERT_TRUE(l["position_mm"].is_array()) << l["name"] << ": " << l.value("note", "");
    const double r = std::hypot(l["position_mm"][0].get<double>(), l["position_mm"][1].get<double>(),
                                l["position_mm"][2].get<double>());
    EXPECT_NEAR(r, 1000.0, 10.0) << l["name"];
  }

  // The same inputs keep the version; a lamp moved by 1 mm gives a new one.
  ASSERT_TRUE(Step("bundle_again", "calibrate bundle --lights rig/lights.json" + bundle_args));
  EXPECT_EQ(fs::read_symlink(dir_ / "bundles" / "current").filename().string(), version);
  json moved = lights;
  moved["lamps"][0]["position_mm"][2] = moved["lamps"][0]["position_mm"][2].get<double>() + 1.0;
  std::ofstream(dir_ / "rig" / "moved.json") << moved.dump(2);
  ASSERT_TRUE(Step("bundle_moved", "calibrate bundle --lights rig/moved.json" + bundle_args));
  const std::string moved_version =
      fs::read_symlink(dir_ / "bundles" / "current").filename().string();
  EXPECT_NE(moved_version, version);
  EXPECT_TRUE(fs::is_directory(dir_ / "bundles" / version)) << "old versions stay";

  // A painting under the same rig, reconstructed with the first bundle and without one.
  ASSERT_TRUE(Step("sim_painting", "simulate --out painting " + f));
  ASSERT_TRUE(Step("reconstruct", "reconstruct painting -o calibrated.exr --calibration bundles/" +
                                      version));
  ASSERT_TRUE(Step("reconstruct_plain", "reconstruct painting -o plain.exr"));
  auto archive = archive::ReadArchive(dir_ / "calibrated.exr");
  ASSERT_TRUE(archive.ok()) << archive.error().ToString();
  EXPECT_EQ(archive->calibration_version, version);  // impasto:calibration_version
  ASSERT_TRUE(Step("evaluate", "evaluate calibrated.exr --truth painting/truth"));
  ASSERT_TRUE(Step("evaluate_plain", "evaluate plain.exr --truth painting/truth"));
  const json cal = ReadJson(dir_ / "evaluate.log");
  const json plain = ReadJson(dir_ / "evaluate_plain.log");
  ASSERT_TRUE(cal.is_object() && plain.is_object()) << ReadText(dir_ / "evaluate.log");
  const double cal_deg = cal["normals"]["mean_deg"], plain_deg = plain["normals"]["mean_deg"];
  std::printf("normals: mean %.3f deg with the bundle, %.3f deg with the simulator's own lamps\n",
              cal_deg, plain_deg);
  // Measured 0.689° with the bundle against 0.684° with the true lamps (2026-12-13): the
  // bundle's lamps are 0.7 % off in position and about 0.05° in direction, which the normals
  // barely feel.  Bound: 0.1° above the true lamps' result.  A wrong pitch, distance or lamp
  // order costs degrees, and the bundle's white boards handed over dark-subtracted (the dark
  // then taken off twice) cost 0.4° — both fail here.
  EXPECT_LT(cal_deg, 1.0);
  EXPECT_LT(cal_deg - plain_deg, 0.1);
}

// The calibration issue, item 7, through the binary and real files: each bad capture fails
// (non-zero exit) with a message naming the frame.  Two highlights are covered in-process
// (CalibrateLights.TwoHighlightsNamesTheFrame): the simulator lights one lamp at a time.
TEST_F(CalibrationCli, BadCapturesGetErrorsNamingTheFrame) {
  const std::string small = "--size 200x160 --pitch 1.25 --clean no";
  // No sphere: the white boards given to calibrate lights.
  ASSERT_TRUE(Step("sim_white", "simulate --scene white --out boards " + small));
  EXPECT_FALSE(Step("lights", "calibrate lights --images boards --out rig/lights.json"));
  const std::string no_sphere = ReadText(dir_ / "lights.log");
  EXPECT_NE(no_sphere.find("no mirror sphere found"), std::string::npos) << no_sphere;
  EXPECT_NE(no_sphere.find("frames/001.tif"), std::string::npos) << no_sphere;
  // A saturated board: exposed to 150 % of full well (a scene file's sensor key).
  std::ofstream(dir_ / "bright.json") << R"({"scene": "white", "sensor": {"exposure_fraction": 1.5}})";
  ASSERT_TRUE(Step("sim_bright", "simulate --scene bright.json --out bright " + small));
  EXPECT_FALSE(Step("white", "calibrate white --frames bright --white-level 16383"));
  const std::string saturated = ReadText(dir_ / "white.log");
  EXPECT_NE(saturated.find("frames/001.tif: the board is saturated"), std::string::npos)
      << saturated;
  // An exposure series whose series.csv swaps two exposures: the longer one reads darker.
  ASSERT_TRUE(Step("sim_linearity", "simulate --scene linearity --out exposures --clean no"));
  const json truth = ReadJson(dir_ / "exposures" / "truth" / "truth.json");
  ASSERT_TRUE(truth.is_object());
  const json& exposures = truth["scene_truth"]["exposures"];
  fs::create_directories(dir_ / "series");
  std::ofstream csv(dir_ / "series" / "series.csv");
  csv << "file,exposure_ms\n";
  for (size_t k = 0; k < exposures.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "%03zu.tif", k + 1);
    fs::copy_file(dir_ / "exposures" / "frames" / name, dir_ / "series" / name);
    const size_t from = k == 5 ? 6 : k == 6 ? 5 : k;  // frames 006 and 007 swapped
    csv << name << "," << exposures[from]["relative_exposure"].get<double>() << "\n";
  }
  csv.close();
  EXPECT_FALSE(Step("linearity", "calibrate linearity --series series"));
  const std::string series = ReadText(dir_ / "linearity.log");
  EXPECT_NE(series.find("006.tif"), std::string::npos) << series;
  EXPECT_NE(series.find("not monotonic"), std::string::npos) << series;
}

}  // namespace
}  // namespace impasto
