// calib/bundle.cpp's writer reads light files through lights_io.cpp, which reaches two
// sphere-image functions of sphere.cpp/highlight.cpp (OpenCV).  LoadBundle, the fuzzed
// reader, calls neither; these definitions let the target link without OpenCV and trap if
// that ever changes, so the fuzzer cannot silently exercise a stand-in.
#include <cstdio>

#include "calib/sphere.h"

namespace impasto::calib {

imaging::ImageF Luminance(const imaging::ImageU16&, double) {
  std::fprintf(stderr, "fuzz_bundle: calib::Luminance reached; link sphere.cpp instead\n");
  __builtin_trap();
}

double ClipLuminance(const imaging::ImageU16&, double) {
  std::fprintf(stderr, "fuzz_bundle: calib::ClipLuminance reached; link highlight.cpp instead\n");
  __builtin_trap();
}

}  // namespace impasto::calib
