#include "spectral/library.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

#include "common/paths.h"
#include "spectral/camera_response.h"
#include "spectral/colour.h"
#include "spectral/test_util.h"

namespace impasto::spectral {
namespace {

// CIE 15:2004 Table T.4 (1931 2°) at 555 nm: x̄ = 0.5121, ȳ = 1.0000, z̄ = 0.0057500 (printed
// digits; the file holds the same numbers, so 1e-12 only absorbs the decimal parse).
TEST(LoadObserver, Cie1931MatchesPublishedValuesAt555nm) {
  auto cmfs = LoadObserver(Observer::kCie1931_2deg);
  ASSERT_TRUE(cmfs.ok()) << cmfs.error().ToString();
  const int i555 = 31;
  EXPECT_NEAR(cmfs->x[i555], 0.512050, 1e-6);
  EXPECT_NEAR(cmfs->y[i555], 1.000000, 1e-12);
  EXPECT_NEAR(cmfs->z[i555], 0.005750, 1e-6);
}

// CIE 15:2004 Table T.5 (1964 10°) at 550 nm: x̄10 = 0.529826, ȳ10 = 0.991761,
// z̄10 = 0.003988 (tolerance 1e-6: the table's last printed digit).
TEST(LoadObserver, Cie1964MatchesPublishedValuesAt550nm) {
  auto cmfs = LoadObserver(Observer::kCie1964_10deg);
  ASSERT_TRUE(cmfs.ok()) << cmfs.error().ToString();
  EXPECT_NEAR(cmfs->x[30], 0.529826, 1e-6);
  EXPECT_NEAR(cmfs->y[30], 0.991761, 1e-6);
  EXPECT_NEAR(cmfs->z[30], 0.003988, 1e-6);
}

// Every named illuminant loads, finite and positive somewhere; A, D50, D65 and E are on the
// CIE scale of 100 at 560 nm (exact in the tables).  FL and LED tables keep CIE's own scale.
TEST(LoadIlluminant, EveryNameLoadsAndStandardOnesAre100At560nm) {
  for (const std::string& name : IlluminantNames()) {
    auto s = LoadIlluminant(name);
    ASSERT_TRUE(s.ok()) << name << ": " << s.error().ToString();
    EXPECT_TRUE(s->AllFinite()) << name;
    EXPECT_GE(s->Min(), 0.0) << name;
    EXPECT_GT(s->Max(), 0.0) << name;
    if (name == "A" || name == "D50" || name == "D65" || name == "E") {
      EXPECT_DOUBLE_EQ((*s)[32], 100.0) << name;
    }
  }
}

TEST(LoadIlluminant, IsCaseInsensitiveAndUnknownNamesListWhatExists) {
  EXPECT_TRUE(LoadIlluminant("d65").ok());
  auto bad = LoadIlluminant("D66");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("FL11"), std::string::npos) << bad.error().message;
}

// CIE 15:2004 Table T.3: the 2° white of D65 is (95.047, 100, 108.883) from the full 5 nm
// table 300-830 nm; truncating to 400-700 nm moves it by under 0.2 % (measured with
// colour-science on the same grid: X -0.00108, Z -0.00177).  Tolerance 0.002.
TEST(LoadIlluminant, D65WhiteOnTheCanonicalGridIsNearTheCieWhite) {
  auto d65 = LoadIlluminant("D65");
  auto cmfs = LoadObserver();
  ASSERT_TRUE(d65.ok() && cmfs.ok());
  const Xyz w = WhitePoint(*d65, *cmfs);
  EXPECT_NEAR(w.y(), 1.0, 1e-12);
  EXPECT_NEAR(w.x(), 0.95047, 0.002);
  EXPECT_NEAR(w.z(), 1.08883, 0.002);
}

std::string FlatCsv(const std::string& header, const std::string& row_values) {
  std::string text = header + "\n";
  for (int wl = 400; wl <= 700; wl += 10) text += std::to_string(wl) + "," + row_values + "\n";
  return text;
}

// User files: an illuminant CSV must hold exactly one spectrum; a camera CSV needs r, g, b
// (case-insensitive); a reflectance CSV may hold any number.  Values are constants, so the
// Sprague interpolation between 10 nm samples must return them exactly (tolerance 1e-12).
TEST(LoadByPath, UserFilesLoadAndAreChecked) {
  auto lamp = LoadIlluminant(testing::WriteTemp("lamp.csv",
                                                FlatCsv("wavelength_nm,lamp", "42")).string());
  ASSERT_TRUE(lamp.ok()) << lamp.error().ToString();
  EXPECT_NEAR((*lamp)[7], 42.0, 1e-12);
  const auto two = testing::WriteTemp("two.csv", FlatCsv("wavelength_nm,a,b", "1,2"));
  auto bad = LoadIlluminant(two.string());
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().where, two.string());

  auto cam = LoadCamera(testing::WriteTemp("cam.csv", FlatCsv("wavelength_nm,R,G,B", "1,2,3"))
                            .string());
  ASSERT_TRUE(cam.ok()) << cam.error().ToString();
  EXPECT_EQ(cam->name, "cam");
  EXPECT_NEAR(cam->rgb[2][30], 3.0, 1e-12);
  EXPECT_FALSE(LoadCamera(two.string()).ok());  // no r, g, b columns

  auto set = LoadReflectanceSet(two.string());
  ASSERT_TRUE(set.ok());
  EXPECT_EQ(set->size(), 2u);
}

// A library table must carry its sidecar, and a table edited after export fails its checksum:
// both are errors naming the file, never a silent load.  IMPASTO_DATA_DIR points the library
// at a scratch copy (restored afterwards).
TEST(LoadLibraryTable, RefusesMissingSidecarAndEditedTable) {
  const std::filesystem::path real = CalibrationDataDir();
  const auto lamp = testing::WriteTemp("illuminants/D65.csv", FlatCsv("wavelength_nm,D65", "1"));
  const std::filesystem::path scratch = lamp.parent_path().parent_path();
  ASSERT_EQ(setenv("IMPASTO_DATA_DIR", scratch.c_str(), 1), 0);
  auto no_sidecar = LoadIlluminant("D65");
  std::filesystem::copy_file(real / "illuminants/D65.csv.json", lamp.string() + ".json");
  auto edited = LoadIlluminant("D65");
  unsetenv("IMPASTO_DATA_DIR");
  ASSERT_FALSE(no_sidecar.ok());
  EXPECT_NE(no_sidecar.error().message.find("sidecar"), std::string::npos);
  EXPECT_EQ(no_sidecar.error().where, lamp.string());
  ASSERT_FALSE(edited.ok());
  EXPECT_NE(edited.error().message.find("sha256"), std::string::npos);
  EXPECT_EQ(edited.error().where, lamp.string() + ".json");
  EXPECT_TRUE(LoadIlluminant("D65").ok());  // back on the real data
}

TEST(LoadCamera, RequiredCamerasAreListedAndLoad) {
  const auto names = CameraNames();
  for (const char* want : {"Canon EOS 5D Mark II", "Nikon D5100", "Sony ILCE-7RM3",
                           "Nikon 5100 (NPL)"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), want), names.end()) << want;
    auto cam = LoadCamera(want);
    ASSERT_TRUE(cam.ok()) << want << ": " << cam.error().ToString();
    EXPECT_EQ(cam->name, want);
    for (const Spectrum& s : cam->rgb) {
      EXPECT_TRUE(s.AllFinite());
      EXPECT_GT(s.Max(), 0.0);
    }
  }
}

// A Bayer camera's R peaks in the red (> 570 nm), G in the green, B in the blue (< 500 nm):
// a swapped channel order in the export would break this.
TEST(LoadCamera, DefaultCameraChannelsPeakWhereRgbShould) {
  auto cam = LoadCamera(kDefaultCamera);
  ASSERT_TRUE(cam.ok()) << cam.error().ToString();
  auto peak_nm = [](const Spectrum& s) {
    int best = 0;
    for (int i = 0; i < kNumSamples; ++i) best = s[i] > s[best] ? i : best;
    return kCanonicalGrid.WavelengthNm(best);
  };
  EXPECT_GT(peak_nm(cam->rgb[0]), 570.0);
  EXPECT_GT(peak_nm(cam->rgb[1]), 500.0);
  EXPECT_LT(peak_nm(cam->rgb[1]), 570.0);
  EXPECT_LT(peak_nm(cam->rgb[2]), 500.0);
}

TEST(LoadCamera, UnknownNameIsAnErrorListingTheKnownOnes) {
  auto cam = LoadCamera("Kodak Brownie");
  ASSERT_FALSE(cam.ok());
  EXPECT_NE(cam.error().message.find(std::string(kDefaultCamera)), std::string::npos);
}

TEST(LoadReflectanceSet, SetsHaveTheirPublishedSizes) {
  for (const auto& [name, count] : {std::pair<const char*, size_t>{"colorchecker", 24},
                                    {"cie2017", 99},
                                    {"rawtoaces190", 190}}) {
    auto set = LoadReflectanceSet(name);
    ASSERT_TRUE(set.ok()) << name << ": " << set.error().ToString();
    EXPECT_EQ(set->size(), count) << name;
    EXPECT_FALSE(set->provenance().source.empty()) << name;
    for (const Spectrum& s : set->spectra()) {
      EXPECT_TRUE(s.AllFinite()) << name;
      EXPECT_GE(s.Min(), 0.0) << name;
      EXPECT_LE(s.Max(), 1.5) << name;  // fluorescent samples may exceed 1 a little
    }
  }
}

// A box camera: R on 600-700 nm, G on 500-595 nm, B on 400-495 nm, each 1.
CameraSensitivities BoxCamera() {
  CameraSensitivities cam;
  cam.name = "box";
  for (int i = 0; i < kNumSamples; ++i) {
    const double wl = kCanonicalGrid.WavelengthNm(i);
    cam.rgb[0][i] = wl >= 600 ? 1.0 : 0.0;
    cam.rgb[1][i] = wl >= 500 && wl < 600 ? 1.0 : 0.0;
    cam.rgb[2][i] = wl < 500 ? 1.0 : 0.0;
  }
  return cam;
}

// Closed form of eq. 1: reflectance 0.5 under E = 100 gives 0.5·100·(samples in band)·5 nm:
// R has 21 samples (600..700), G 20, B 20.  Tolerance 1e-12 relative (exact small sums).
TEST(CameraResponse, BoxCameraUnderEqualEnergyIsTheBandWidth) {
  const Eigen::Vector3d rho =
      CameraResponse(Spectrum::Constant(0.5), Spectrum::Constant(100.0), BoxCamera());
  EXPECT_NEAR(rho[0], 0.5 * 100 * 21 * 5, 1e-9);
  EXPECT_NEAR(rho[1], 0.5 * 100 * 20 * 5, 1e-9);
  EXPECT_NEAR(rho[2], 0.5 * 100 * 20 * 5, 1e-9);
}

// Eq. 7 is eq. 1 applied to a linear model (eq. 5): ρ(Σ σ_j S_j) = H σ, for a real camera and
// lamp.  Tolerance 1e-12 relative: the same sums in another order.
TEST(ResponseMatrix, ReproducesTheResponseOfALinearCombination) {
  auto cam = LoadCamera(kDefaultCamera);
  auto lamp = LoadIlluminant("A");
  ASSERT_TRUE(cam.ok() && lamp.ok());
  std::array<Spectrum, 3> basis;
  for (int i = 0; i < kNumSamples; ++i) {
    const double x = (kCanonicalGrid.WavelengthNm(i) - 550.0) / 150.0;
    basis[0][i] = 0.5;
    basis[1][i] = x;
    basis[2][i] = x * x - 0.3;
  }
  const Eigen::Vector3d sigma(0.8, -0.2, 0.1);
  const Spectrum s = sigma[0] * basis[0] + sigma[1] * basis[1] + sigma[2] * basis[2];
  const Eigen::Vector3d direct = CameraResponse(s, *lamp, *cam);
  const Eigen::Vector3d via_h = ResponseMatrix(basis, *lamp, *cam) * sigma;
  EXPECT_NEAR((direct - via_h).norm(), 0.0, 1e-12 * direct.norm());
}

}  // namespace
}  // namespace impasto::spectral
