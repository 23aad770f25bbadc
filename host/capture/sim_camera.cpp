// The simulated camera: replays a stack directory's frames in order.  A fake where no device
// can exist (CI, the demo); it goes through the same Camera interface as the real backends so
// the daemon's capture loop is tested end to end without hardware.
#include <string>
#include <utility>

#include "capture/capture.h"
#include "imaging/stack_io.h"

namespace impasto::capture {
namespace {

class SimCamera final : public Camera {
 public:
  explicit SimCamera(std::filesystem::path dir) : dir_(std::move(dir)) {}

  Status Open() override {
    if (open_) return OkStatus();
    imaging::StackReadOptions options;
    options.load_white = false;  // a camera delivers frames only; white is its own capture
    options.load_dark = false;
    auto stack = imaging::ReadStack(dir_, options);
    if (!stack.ok()) {
      Error e = stack.error();
      e.message = "sim camera cannot read its stack: " + e.message;
      if (e.where.empty()) e.where = dir_.string();
      return e;
    }
    stack_ = std::move(stack).value();
    next_ = 0;
    open_ = true;
    return OkStatus();
  }

  Result<CameraInfo> Describe() const override {
    CameraInfo info;
    info.backend = "sim";
    info.id = dir_.string();
    info.model = "impasto-sim";
    if (open_) {
      info.sensor_width_px = stack_.width();
      info.sensor_height_px = stack_.height();
      const int channels = stack_.frames.empty() ? 0 : stack_.frames.front().image.channels();
      info.formats.push_back(channels == 1 ? "Y16" : "RGB48");
    }
    return info;
  }

  Result<imaging::ImageU16> CaptureFrame(int /*timeout_ms*/) override {
    if (!open_) {
      return MakeError(ErrorCode::kInvalidArgument, "camera is not open", dir_.string());
    }
    if (next_ >= stack_.frames.size()) {
      return MakeError(ErrorCode::kOutOfRange,
                       "no frame " + std::to_string(next_ + 1) + ": the stack holds " +
                           std::to_string(stack_.frames.size()) + " frames",
                       dir_.string());
    }
    // Copy rather than move: a caller may Close() and Open() again to replay the sequence.
    return stack_.frames[next_++].image;
  }

  void Close() override {
    open_ = false;
    stack_ = {};
    next_ = 0;
  }

 private:
  std::filesystem::path dir_;
  imaging::Stack stack_;
  size_t next_ = 0;
  bool open_ = false;
};

}  // namespace

Result<std::vector<CameraInfo>> ListSimCameras(const std::filesystem::path& stack_dir) {
  std::error_code ec;
  if (!std::filesystem::exists(stack_dir, ec)) {
    return MakeError(ErrorCode::kNotFound, "no such stack directory", stack_dir.string());
  }
  SimCamera camera(stack_dir);
  IMPASTO_RETURN_IF_ERROR(camera.Open());
  IMPASTO_ASSIGN_OR_RETURN(CameraInfo info, camera.Describe());
  return std::vector<CameraInfo>{std::move(info)};
}

std::unique_ptr<Camera> MakeSimCamera(std::filesystem::path stack_dir) {
  return std::make_unique<SimCamera>(std::move(stack_dir));
}

}  // namespace impasto::capture
