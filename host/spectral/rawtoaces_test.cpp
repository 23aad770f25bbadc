// The exported camera and training tables against the rawtoaces-data JSON they came from
// (../shared/data/rawtoaces; the test skips when that folder is absent).
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/paths.h"
#include "spectral/library.h"

namespace impasto::spectral {
namespace {

std::optional<nlohmann::json> ReadJson(const std::filesystem::path& p) {
  std::ifstream in(p);
  if (!in) return std::nullopt;
  std::stringstream ss;
  ss << in.rdbuf();
  auto j = nlohmann::json::parse(ss.str(), nullptr, false);
  if (j.is_discarded()) return std::nullopt;
  return j;
}

// Exact equality at every canonical wavelength: the export writes repr() of the JSON's
// doubles and the loader point-samples 5 nm data, so no arithmetic touches the numbers.
TEST(RawToAcesExport, CamerasMatchTheirSourceJsonExactly) {
  const auto shared = SharedDataDir();
  if (!shared) GTEST_SKIP() << "../shared/data absent: nothing to compare the export against";
  for (const auto& [name, file] :
       {std::pair<const char*, const char*>{"Canon EOS 5D Mark II",
                                            "Canon_EOS_5D_Mark_II_380_780_5.json"},
        {"Nikon D5100", "Nikon_D5100_380_780_5.json"},
        {"Sony ILCE-7RM3", "Sony_ILCE-7RM3_380_780_5.json"}}) {
    const auto json = ReadJson(*shared / "rawtoaces" / "camera" / file);
    if (!json) GTEST_SKIP() << file << " not readable under " << shared->string();
    auto cam = LoadCamera(name);
    ASSERT_TRUE(cam.ok()) << cam.error().ToString();
    const auto& data = (*json)["spectral_data"]["data"]["main"];
    for (int i = 0; i < kNumSamples; ++i) {
      const std::string key = std::to_string(static_cast<int>(kCanonicalGrid.WavelengthNm(i)));
      ASSERT_TRUE(data.contains(key)) << file << " " << key;
      for (size_t c = 0; c < 3; ++c) {
        EXPECT_EQ(cam->rgb[c][i], data[key][c].get<double>()) << name << " " << key;
      }
    }
  }
}

TEST(RawToAcesExport, TrainingSpectraMatchTheirSourceJsonExactly) {
  const auto shared = SharedDataDir();
  if (!shared) GTEST_SKIP() << "../shared/data absent: nothing to compare the export against";
  const auto json = ReadJson(*shared / "rawtoaces" / "training" / "training_spectral.json");
  if (!json) GTEST_SKIP() << "training_spectral.json not readable";
  auto set = LoadReflectanceSet("rawtoaces190");
  ASSERT_TRUE(set.ok()) << set.error().ToString();
  const auto& index = (*json)["spectral_data"]["index"]["main"];
  const auto& data = (*json)["spectral_data"]["data"]["main"];
  ASSERT_EQ(index.size(), set->size());
  for (size_t s = 0; s < set->size(); ++s) {
    EXPECT_EQ(set->names()[s], index[s].get<std::string>());
    for (int i = 0; i < kNumSamples; i += 6) {
      const std::string key = std::to_string(static_cast<int>(kCanonicalGrid.WavelengthNm(i)));
      EXPECT_EQ(set->at(s)[i], data[key][s].get<double>()) << index[s] << " " << key;
    }
  }
}

}  // namespace
}  // namespace impasto::spectral
