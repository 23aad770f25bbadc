// The parts of the Camera interface every backend shares.
#include <chrono>

#include "capture/capture.h"

namespace impasto::capture {

int64_t SteadyNowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

Result<imaging::ImageU16> Camera::CaptureFrame(int timeout_ms) {
  FrameRequest request;
  request.timeout_ms = timeout_ms;
  request.not_before_us = SteadyNowUs();
  IMPASTO_ASSIGN_OR_RETURN(Frame frame, Capture(request));
  return std::move(frame.image);
}

}  // namespace impasto::capture
