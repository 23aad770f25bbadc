// Writes the stand-in images fake_image_io.cpp reads, for the stack reader fuzzers: every
// seed names its frames from kFakeImageNames, which exist beside the fuzzed file.
#pragma once

#include <filesystem>
#include <string>

#include "fuzz_util.h"

namespace impasto::fuzz {

inline constexpr const char* kFakeImageNames[] = {
    "img_001.jpg", "img_002.jpg", "img_003.jpg", "001.png", "002.png", "003.png",
    "frames/001.png", "frames/002.png", "white/001.png", "white/002.png", "dark.png"};

// Frames are 4x3 RGB; mask.png is 4x3 with one channel; small.png is 2x2 (a size mismatch).
inline void WriteFakeImages(const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir / "frames");
  std::filesystem::create_directories(dir / "white");
  for (const char* name : kFakeImageNames) WriteBytes(dir / name, "FAKEIMG 4 3 3 u16\n");
  WriteBytes(dir / "mask.png", "FAKEIMG 4 3 1 u16\n");
  WriteBytes(dir / "small.png", "FAKEIMG 2 2 3 u16\n");
  WriteBytes(dir / "not_an_image.png", "P6 4 3 255\n");
}

// An error of a stack reader names the file it read or a file beside it (a frame), or the
// frame's own path when the input named one absolutely (the readers join folder / name, so
// "/data/x.png" in a light file is read from there, and the error says so).
inline void CheckErrorInDir(const Error& e, const std::filesystem::path& dir) {
  if (e.where.rfind('/', 0) == 0 && e.where.find(dir.string()) == std::string::npos) {
    FUZZ_CHECK(!e.message.empty(), e.ToString());
    return;
  }
  CheckErrorNames(e, dir.string());
}

}  // namespace impasto::fuzz
