// Internal: the Camera a Make*Camera() returns when its backend was compiled out, so callers
// get a clear kUnsupported from Open() instead of a null pointer.
#pragma once

#include <string>
#include <utility>

#include "capture/capture.h"

namespace impasto::capture::internal {

class UnavailableCamera final : public Camera {
 public:
  UnavailableCamera(std::string id, std::string why) : id_(std::move(id)), why_(std::move(why)) {}
  Status Open() override { return MakeError(ErrorCode::kUnsupported, why_, id_); }
  Result<CameraInfo> Describe() const override {
    return MakeError(ErrorCode::kUnsupported, why_, id_);
  }
  Result<Frame> Capture(const FrameRequest&) override {
    return MakeError(ErrorCode::kUnsupported, why_, id_);
  }
  void Close() override {}

 private:
  std::string id_;
  std::string why_;
};

}  // namespace impasto::capture::internal
