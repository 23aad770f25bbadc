// Knobs of the V4L2 backend that are not part of the Camera interface: used by the vivid
// integration test (tests/vivid/) to drive the code paths a real camera chooses for itself.
// Internal to host/capture and its tests.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "capture/capture.h"

namespace impasto::capture::v4l2 {

struct Options {
  // false: ignore driver timestamps and always use the "requeue" fallback, as for a driver
  // whose timestamps are unusable.
  bool trust_timestamps = true;
  // Non-empty: ask only for these fourccs, in this order (a fourcc the booth cannot read is
  // refused at Open() naming it).  Empty: PreferenceOrder(settings.prefer_raw).
  std::vector<uint32_t> formats;
};

std::unique_ptr<Camera> MakeCamera(std::string device_path, StreamRequest request, Options options);

}  // namespace impasto::capture::v4l2
