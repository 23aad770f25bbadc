// V4L2 backend: plain ioctls from <linux/videodev2.h> on a /dev/video* node — QUERYCAP,
// S_FMT, REQBUFS (mmap), QUERYBUF, QBUF/DQBUF, STREAMON/OFF — with poll() for the timeout.
// YUYV and RGB24/BGR24 frames are converted to 16-bit RGB (pixel_convert.h).  Every error
// names the device path.  Built only with IMPASTO_WITH_V4L2.
#include "capture/capture.h"

#if IMPASTO_WITH_V4L2

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <span>
#include <string>
#include <utility>

#include "capture/pixel_convert.h"

namespace impasto::capture {
namespace {

// ioctl retried on EINTR (a signal during a blocking call is not a device failure).
int Xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

Error DeviceError(const std::string& path, const std::string& what) {
  return MakeError(ErrorCode::kDevice, what + ": " + std::strerror(errno), path);
}

std::string FourccName(uint32_t fourcc) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>((fourcc >> (8 * i)) & 0xff);
  return s;
}

std::vector<std::string> EnumFormats(int fd) {
  std::vector<std::string> out;
  v4l2_fmtdesc desc{};
  desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  for (desc.index = 0; Xioctl(fd, VIDIOC_ENUM_FMT, &desc) == 0; ++desc.index) {
    out.push_back(FourccName(desc.pixelformat));
  }
  return out;
}

class V4l2Camera final : public Camera {
 public:
  V4l2Camera(std::string path, StreamRequest request)
      : path_(std::move(path)), request_(request) {}
  ~V4l2Camera() override { Close(); }

  Status Open() override {
    if (fd_ >= 0) return OkStatus();
    fd_ = ::open(path_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) return DeviceError(path_, "cannot open V4L2 device");
    Status s = Start();
    if (!s.ok()) Close();
    return s;
  }

  Result<CameraInfo> Describe() const override {
    CameraInfo info;
    info.backend = "v4l2";
    info.id = path_;
    if (fd_ < 0) {
      return MakeError(ErrorCode::kInvalidArgument, "open the camera before describing it",
                       path_);
    }
    info.model = card_;
    info.sensor_width_px = width_;
    info.sensor_height_px = height_;
    info.formats = EnumFormats(fd_);
    return info;
  }

  Result<Frame> Capture(const FrameRequest& request) override {
    IMPASTO_ASSIGN_OR_RETURN(imaging::ImageU16 image, NextImage(request.timeout_ms));
    Frame f;
    f.image = std::move(image);
    return f;
  }

  Result<imaging::ImageU16> NextImage(int timeout_ms) {
    if (fd_ < 0) return MakeError(ErrorCode::kInvalidArgument, "camera is not open", path_);
    pollfd pfd{fd_, POLLIN, 0};
    int r;
    do {
      r = ::poll(&pfd, 1, timeout_ms);
    } while (r == -1 && errno == EINTR);
    if (r < 0) return DeviceError(path_, "poll failed");
    if (r == 0) {
      return MakeError(ErrorCode::kTimeout,
                       "no frame within " + std::to_string(timeout_ms) + " ms", path_);
    }
    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    if (Xioctl(fd_, VIDIOC_DQBUF, &buf) < 0) return DeviceError(path_, "VIDIOC_DQBUF failed");
    if (buf.index >= buffers_.size()) {
      return MakeError(ErrorCode::kDevice, "driver returned unknown buffer index", path_);
    }
    const auto* base = static_cast<const uint8_t*>(buffers_[buf.index].start);
    std::span<const uint8_t> bytes(base, std::min<size_t>(buf.bytesused,
                                                          buffers_[buf.index].length));
    Result<imaging::ImageU16> image =
        MakeError(ErrorCode::kUnsupported, "pixel format " + FourccName(pixfmt_), path_);
    if (buf.flags & V4L2_BUF_FLAG_ERROR) {
      image = MakeError(ErrorCode::kDevice, "driver flagged the frame as corrupt", path_);
    } else if (pixfmt_ == V4L2_PIX_FMT_YUYV) {
      image = YuyvToRgb16(bytes, width_, height_, stride_);
    } else if (pixfmt_ == V4L2_PIX_FMT_RGB24 || pixfmt_ == V4L2_PIX_FMT_BGR24) {
      image = Rgb24ToRgb16(bytes, width_, height_, stride_, pixfmt_ == V4L2_PIX_FMT_BGR24);
    }
    // Hand the buffer back before returning, whatever the conversion said.
    if (Xioctl(fd_, VIDIOC_QBUF, &buf) < 0) return DeviceError(path_, "VIDIOC_QBUF failed");
    if (!image.ok() && image.error().where.empty()) {
      Error e = image.error();
      e.where = path_;
      return e;
    }
    return image;
  }

  void Close() override {
    if (fd_ < 0) return;
    if (streaming_) {
      v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      Xioctl(fd_, VIDIOC_STREAMOFF, &type);
      streaming_ = false;
    }
    for (const Mapping& m : buffers_) ::munmap(m.start, m.length);
    buffers_.clear();
    ::close(fd_);
    fd_ = -1;
  }

 private:
  struct Mapping {
    void* start = nullptr;
    size_t length = 0;
  };
  static constexpr unsigned kBufferCount = 4;  // enough to stream without dropping at 30 fps

  Status Start() {
    v4l2_capability cap{};
    if (Xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) {
      return DeviceError(path_, "VIDIOC_QUERYCAP failed (not a V4L2 device?)");
    }
    const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps
                                                                     : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING)) {
      return MakeError(ErrorCode::kUnsupported,
                       "device has no single-planar streaming video capture", path_);
    }
    card_ = reinterpret_cast<const char*>(cap.card);
    IMPASTO_RETURN_IF_ERROR(SetFormat());
    v4l2_requestbuffers req{};
    req.count = kBufferCount;
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (Xioctl(fd_, VIDIOC_REQBUFS, &req) < 0) return DeviceError(path_, "VIDIOC_REQBUFS failed");
    if (req.count < 2) {
      return MakeError(ErrorCode::kDevice, "driver granted fewer than 2 buffers", path_);
    }
    for (unsigned i = 0; i < req.count; ++i) {
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      buf.index = i;
      if (Xioctl(fd_, VIDIOC_QUERYBUF, &buf) < 0) {
        return DeviceError(path_, "VIDIOC_QUERYBUF failed");
      }
      void* start = ::mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_,
                           buf.m.offset);
      if (start == MAP_FAILED) return DeviceError(path_, "mmap of a capture buffer failed");
      buffers_.push_back({start, buf.length});
      if (Xioctl(fd_, VIDIOC_QBUF, &buf) < 0) return DeviceError(path_, "VIDIOC_QBUF failed");
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd_, VIDIOC_STREAMON, &type) < 0) {
      return DeviceError(path_, "VIDIOC_STREAMON failed");
    }
    streaming_ = true;
    return OkStatus();
  }

  // Asks for RGB24 first (no chroma subsampling), then YUYV, which every UVC camera offers.
  Status SetFormat() {
    for (uint32_t wanted : {V4L2_PIX_FMT_RGB24, V4L2_PIX_FMT_BGR24, V4L2_PIX_FMT_YUYV}) {
      v4l2_format fmt{};
      fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (Xioctl(fd_, VIDIOC_G_FMT, &fmt) < 0) return DeviceError(path_, "VIDIOC_G_FMT failed");
      if (request_.width_px > 0) fmt.fmt.pix.width = static_cast<uint32_t>(request_.width_px);
      if (request_.height_px > 0) fmt.fmt.pix.height = static_cast<uint32_t>(request_.height_px);
      fmt.fmt.pix.pixelformat = wanted;
      fmt.fmt.pix.field = V4L2_FIELD_NONE;
      if (Xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) return DeviceError(path_, "VIDIOC_S_FMT failed");
      // S_FMT adjusts rather than fails: accept only if the driver kept the format.
      if (fmt.fmt.pix.pixelformat != wanted) continue;
      pixfmt_ = wanted;
      width_ = static_cast<int>(fmt.fmt.pix.width);
      height_ = static_cast<int>(fmt.fmt.pix.height);
      const size_t min_stride = static_cast<size_t>(width_) * (wanted == V4L2_PIX_FMT_YUYV ? 2 : 3);
      stride_ = std::max<size_t>(fmt.fmt.pix.bytesperline, min_stride);
      return OkStatus();
    }
    return MakeError(ErrorCode::kUnsupported,
                     "device offers none of RGB24, BGR24, YUYV (offers: " + [&] {
                       std::string list;
                       for (const std::string& f : EnumFormats(fd_)) list += f + " ";
                       return list;
                     }() + ")",
                     path_);
  }

  std::string path_;
  StreamRequest request_;
  int fd_ = -1;
  bool streaming_ = false;
  std::string card_;
  uint32_t pixfmt_ = 0;
  int width_ = 0;
  int height_ = 0;
  size_t stride_ = 0;
  std::vector<Mapping> buffers_;
};

}  // namespace

Result<std::vector<CameraInfo>> ListV4l2Cameras() {
  std::vector<CameraInfo> out;
  std::error_code ec;
  std::vector<std::string> nodes;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("video", 0) == 0) nodes.push_back(entry.path().string());
  }
  std::sort(nodes.begin(), nodes.end());
  for (const std::string& node : nodes) {
    const int fd = ::open(node.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) continue;  // busy or not ours: not a camera we can use now
    v4l2_capability cap{};
    if (Xioctl(fd, VIDIOC_QUERYCAP, &cap) == 0) {
      const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps
                                                                       : cap.capabilities;
      // UVC cameras expose a second node for metadata; only capture nodes are cameras.
      if (caps & V4L2_CAP_VIDEO_CAPTURE) {
        CameraInfo info;
        info.backend = "v4l2";
        info.id = node;
        info.model = reinterpret_cast<const char*>(cap.card);
        info.formats = EnumFormats(fd);
        out.push_back(std::move(info));
      }
    }
    ::close(fd);
  }
  return out;
}

std::unique_ptr<Camera> MakeV4l2Camera(std::string device_path, StreamRequest request) {
  return std::make_unique<V4l2Camera>(std::move(device_path), request);
}

bool HaveV4l2Backend() { return true; }

}  // namespace impasto::capture

#else  // !IMPASTO_WITH_V4L2

#include "capture/unavailable_camera.h"

namespace impasto::capture {

Result<std::vector<CameraInfo>> ListV4l2Cameras() {
  return MakeError(ErrorCode::kUnsupported, "built without V4L2 (IMPASTO_WITH_V4L2=OFF)");
}
std::unique_ptr<Camera> MakeV4l2Camera(std::string device_path, StreamRequest) {
  return std::make_unique<internal::UnavailableCamera>(
      std::move(device_path), "built without V4L2 (IMPASTO_WITH_V4L2=OFF)");
}
bool HaveV4l2Backend() { return false; }

}  // namespace impasto::capture

#endif
