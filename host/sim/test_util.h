// Helpers shared by the simulator's tests: small scenes and flat patches.
#pragma once

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "sim/painting.h"
#include "sim/scene.h"
#include "sim/simulate.h"

namespace impasto::sim::testing {

// A small default scene (64×64 at the default pitch) without noise unless asked.
inline SceneConfig SmallScene(int size = 64) {
  SceneConfig c;
  c.width = size;
  c.height = size;
  c.write_clean = true;
  return c;
}

// A flat, level patch of region 0 everywhere (normal +z, height 0).
inline Painting FlatPainting(int w, int h) {
  Painting p;
  p.height_mm = imaging::ImageF(w, h, 1, 0.0f);
  p.region = imaging::Image<uint16_t>(w, h, 1, 0);
  p.normals = imaging::ImageF(w, h, 3, 0.0f);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) p.normals.at(x, y, 2) = 1.0f;
  }
  return p;
}

// One lamp at infinity at `incidence_deg` (azimuth 0), or at `distance_mm` when > 0.
inline Rig OneLamp(double incidence_deg, double distance_mm = 0.0) {
  Rig rig;
  rig.name = "one";
  LampSpec l;
  l.name = "L";
  l.incidence_deg = incidence_deg;
  if (distance_mm > 0.0) l.distance_mm = distance_mm;
  rig.lamps.push_back(l);
  return rig;
}

// A fresh empty directory under the test temp dir.
inline std::filesystem::path TempDir(const std::string& name) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::filesystem::path p = std::filesystem::temp_directory_path() /
                            ("impasto_sim_" + std::string(info->name()) + "_" + name);
  std::filesystem::remove_all(p);
  return p;
}

}  // namespace impasto::sim::testing
