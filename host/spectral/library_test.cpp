#include "spectral/library.h"

#include <algorithm>

#include <gtest/gtest.h>

#include "spectral/colour.h"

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
// table 300-830 nm; truncating to 400-700 nm moves it by under 0.2 % (measured 0.0009 in x/z).
TEST(LoadIlluminant, D65WhiteOnTheCanonicalGridIsNearTheCieWhite) {
  auto d65 = LoadIlluminant("D65");
  auto cmfs = LoadObserver();
  ASSERT_TRUE(d65.ok() && cmfs.ok());
  const Xyz w = WhitePoint(*d65, *cmfs);
  EXPECT_NEAR(w.y(), 1.0, 1e-12);
  EXPECT_NEAR(w.x(), 0.95047, 0.002);
  EXPECT_NEAR(w.z(), 1.08883, 0.002);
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

TEST(LoadCamera, UnknownNameIsAnErrorNamingTheDefault) {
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

}  // namespace
}  // namespace impasto::spectral
