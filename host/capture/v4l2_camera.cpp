// V4L2 backend: plain ioctls from <linux/videodev2.h> on a /dev/video* node — QUERYCAP,
// S_FMT, G_PARM, the fixed controls (v4l2_controls.h), REQBUFS (mmap), QBUF/DQBUF,
// STREAMON/OFF — with poll() for the timeout.  Frames are converted to 16-bit RGB by
// v4l2_formats.h.  Every error names the device path.  Built only with IMPASTO_WITH_V4L2.
//
// The fresh-frame contract (capture.h), two ways:
//   timestamps  Every buffer dequeued is judged by JudgeFreshness (v4l2_timing.h) from its
//               CLOCK_MONOTONIC timestamp: stale ones are requeued and counted, the first
//               fresh one is returned.  Used while the driver's timestamps are usable.
//   requeue     No usable timestamp: wait until not_before, requeue every buffer already
//               done, then also the next kFramesInFlight completions (frames that were being
//               exposed or read out at that moment), and return the one after.  A sequence
//               gap cannot break this: a dropped frame only puts more time in between.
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
#include <chrono>
#include <cstdio>
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <utility>

#include "capture/v4l2_controls.h"
#include "capture/v4l2_formats.h"
#include "capture/v4l2_options.h"
#include "capture/v4l2_timing.h"

namespace impasto::capture {
namespace {

using v4l2::FourccName;

using v4l2::Xioctl;

Error DeviceError(const std::string& path, const std::string& what) {
  return MakeError(ErrorCode::kDevice, what + ": " + std::strerror(errno), path);
}

std::vector<uint32_t> EnumFourccs(int fd) {
  std::vector<uint32_t> out;
  v4l2_fmtdesc desc{};
  desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  for (desc.index = 0; Xioctl(fd, VIDIOC_ENUM_FMT, &desc) == 0; ++desc.index) {
    out.push_back(desc.pixelformat);
  }
  return out;
}

std::vector<std::string> EnumFormats(int fd) {
  std::vector<std::string> out;
  for (uint32_t f : EnumFourccs(fd)) out.push_back(FourccName(f));
  return out;
}

std::string Joined(const std::vector<std::string>& items) {
  std::string s;
  for (const std::string& i : items) s += (s.empty() ? "" : " ") + i;
  return s.empty() ? "nothing" : s;
}

int64_t TimevalUs(const timeval& tv) {
  return static_cast<int64_t>(tv.tv_sec) * 1000000 + tv.tv_usec;
}

// Frames that may already be exposing or reading out when the requeue fallback starts
// waiting: the one being read out and, on sensors that overlap exposure with readout (most
// rolling-shutter CMOS), the next one.
constexpr int kFramesInFlight = 2;

class V4l2Camera final : public Camera {
 public:
  V4l2Camera(std::string path, StreamRequest request, v4l2::Options options)
      : path_(std::move(path)), request_(request), options_(std::move(options)) {}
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
    if (fd_ < 0) {
      return MakeError(ErrorCode::kInvalidArgument, "open the camera before describing it", path_);
    }
    CameraInfo info;
    info.backend = "v4l2";
    info.id = path_;
    info.model = card_;
    info.sensor_width_px = width_;
    info.sensor_height_px = height_;
    info.formats = EnumFormats(fd_);
    info.notes = controls_.notes;
    return info;
  }

  Result<Frame> Capture(const FrameRequest& request) override {
    if (fd_ < 0) return MakeError(ErrorCode::kInvalidArgument, "camera is not open", path_);
    const int64_t call_us = SteadyNowUs();
    Call call;
    call.not_before_us = request.not_before_us < 0 ? call_us : request.not_before_us;
    call.deadline_us = call_us + static_cast<int64_t>(std::max(request.timeout_ms, 0)) * 1000;
    call.timeout_ms = request.timeout_ms;
    if (timestamps_trusted_) {
      Result<std::optional<Frame>> by_time = CaptureByTimestamp(call);
      if (!by_time.ok()) return by_time.error();
      if (*by_time) return std::move(**by_time);
    }
    return CaptureByRequeue(call);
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
  struct Dequeued {
    v4l2_buffer buf{};
    int64_t dequeued_at_us = 0;
  };
  // One Capture() call: its bounds and what it discarded so far.
  struct Call {
    int64_t not_before_us = 0;
    int64_t deadline_us = 0;
    int timeout_ms = 0;
    int stale = 0;
    int gaps = 0;
  };
  static constexpr unsigned kBufferCount = 4;  // enough to stream without dropping at 30 fps

  // --- Open -------------------------------------------------------------------------------
  Status Start() {
    v4l2_capability cap{};
    if (Xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) {
      return DeviceError(path_, "VIDIOC_QUERYCAP failed (not a V4L2 device?)");
    }
    const uint32_t caps =
        (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING)) {
      return MakeError(ErrorCode::kUnsupported,
                       "device has no single-planar streaming video capture", path_);
    }
    card_ = reinterpret_cast<const char*>(cap.card);
    IMPASTO_RETURN_IF_ERROR(SetFormat());
    ReadFrameInterval();
    IMPASTO_ASSIGN_OR_RETURN(controls_, v4l2::FixControls(fd_, path_, request_.settings));
    // The log: what is fixed but unknown, once per Open (also in Describe().notes).
    for (const std::string& note : controls_.notes) {
      std::fprintf(stderr, "impasto capture: %s: %s\n", path_.c_str(), note.c_str());
    }
    IMPASTO_RETURN_IF_ERROR(MapAndQueueBuffers());
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd_, VIDIOC_STREAMON, &type) < 0) {
      return DeviceError(path_, "VIDIOC_STREAMON failed");
    }
    streaming_ = true;
    timestamps_trusted_ = options_.trust_timestamps;
    last_sequence_ = -1;
    last_timestamp_us_ = -1;
    measured_interval_us_ = 0;
    return OkStatus();
  }

  Status MapAndQueueBuffers() {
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
      void* start =
          ::mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, buf.m.offset);
      if (start == MAP_FAILED) return DeviceError(path_, "mmap of a capture buffer failed");
      buffers_.push_back({start, buf.length});
      if (Xioctl(fd_, VIDIOC_QBUF, &buf) < 0) return DeviceError(path_, "VIDIOC_QBUF failed");
    }
    return OkStatus();
  }

  // The first format of the preference order that the device offers and keeps through S_FMT.
  Status SetFormat() {
    const std::vector<uint32_t> offered = EnumFourccs(fd_);
    std::vector<const v4l2::PixelFormat*> wanted;
    if (options_.formats.empty()) {
      wanted = v4l2::PreferenceOrder(request_.settings.prefer_raw);
    } else {
      for (uint32_t fourcc : options_.formats) {
        const v4l2::PixelFormat* f = v4l2::FindPixelFormat(fourcc);
        if (!f) {
          return MakeError(ErrorCode::kUnsupported,
                           "pixel format " + FourccName(fourcc) +
                               " is not one the booth reads (raw Bayer 8/10/12/16-bit, RGB24, "
                               "BGR24, YUYV)",
                           path_);
        }
        wanted.push_back(f);
      }
    }
    for (const v4l2::PixelFormat* f : wanted) {
      if (std::find(offered.begin(), offered.end(), f->fourcc) == offered.end()) continue;
      v4l2_format fmt{};
      fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (Xioctl(fd_, VIDIOC_G_FMT, &fmt) < 0) return DeviceError(path_, "VIDIOC_G_FMT failed");
      if (request_.width_px > 0) fmt.fmt.pix.width = static_cast<uint32_t>(request_.width_px);
      if (request_.height_px > 0) fmt.fmt.pix.height = static_cast<uint32_t>(request_.height_px);
      fmt.fmt.pix.pixelformat = f->fourcc;
      fmt.fmt.pix.field = V4L2_FIELD_NONE;
      if (Xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) return DeviceError(path_, "VIDIOC_S_FMT failed");
      // S_FMT adjusts rather than fails: accept only if the driver kept the format and gave
      // progressive frames (an interlaced field would be half a picture).
      if (fmt.fmt.pix.pixelformat != f->fourcc || fmt.fmt.pix.field != V4L2_FIELD_NONE) continue;
      format_ = f;
      width_ = static_cast<int>(fmt.fmt.pix.width);
      height_ = static_cast<int>(fmt.fmt.pix.height);
      const size_t min_stride = static_cast<size_t>(width_) * f->bytes_per_pixel;
      stride_ = std::max<size_t>(fmt.fmt.pix.bytesperline, min_stride);
      return OkStatus();
    }
    std::vector<std::string> wanted_names;
    for (const v4l2::PixelFormat* f : wanted) wanted_names.push_back(f->name);
    return MakeError(ErrorCode::kUnsupported,
                     "device offers none of the formats asked for (" + Joined(wanted_names) +
                         "); it offers " + Joined(EnumFormats(fd_)),
                     path_);
  }

  // The nominal frame interval (VIDIOC_G_PARM); 0 when the driver does not say.
  void ReadFrameInterval() {
    nominal_interval_us_ = 0;
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd_, VIDIOC_G_PARM, &parm) < 0) return;
    const v4l2_fract& t = parm.parm.capture.timeperframe;
    if (t.numerator > 0 && t.denominator > 0) {
      nominal_interval_us_ = static_cast<int64_t>(1e6 * t.numerator / t.denominator + 0.5);
    }
  }

  // --- Capture ----------------------------------------------------------------------------
  Result<std::optional<Frame>> CaptureByTimestamp(Call& call) {
    while (true) {
      IMPASTO_ASSIGN_OR_RETURN(Dequeued d, WaitDequeue(call));
      const int64_t ts_us = TimevalUs(d.buf.timestamp);
      const v4l2::FreshnessVerdict v =
          v4l2::JudgeFreshness(d.buf.flags, ts_us, Timing(), d.dequeued_at_us, call.not_before_us);
      if (v.freshness == v4l2::Freshness::kUnusable) {
        std::fprintf(stderr, "impasto capture: %s: %s; using the requeue fallback from now on\n",
                     path_.c_str(), v.why.c_str());
        timestamps_trusted_ = false;
        ++call.stale;
        IMPASTO_RETURN_IF_ERROR(Requeue(d.buf));
        return std::optional<Frame>();
      }
      if (v.freshness == v4l2::Freshness::kStale) {
        ++call.stale;
        IMPASTO_RETURN_IF_ERROR(Requeue(d.buf));
        continue;
      }
      IMPASTO_ASSIGN_OR_RETURN(Frame f, Deliver(d, call));
      f.meta.exposure_start_us = v.exposure_start_us;
      f.meta.start_source = v.start_source;
      return std::optional<Frame>(std::move(f));
    }
  }

  Result<Frame> CaptureByRequeue(Call& call) {
    // Frames that started before not_before are still coming out: wait for it first.
    const int64_t wait_us = std::min(call.not_before_us, call.deadline_us) - SteadyNowUs();
    if (wait_us > 0) std::this_thread::sleep_for(std::chrono::microseconds(wait_us));
    while (true) {  // everything already done was exposed earlier
      IMPASTO_ASSIGN_OR_RETURN(std::optional<Dequeued> done, TryDequeue());
      if (!done) break;
      Account(done->buf, call);
      ++call.stale;
      IMPASTO_RETURN_IF_ERROR(Requeue(done->buf));
    }
    for (int in_flight = 0; in_flight < kFramesInFlight; ++in_flight) {
      IMPASTO_ASSIGN_OR_RETURN(Dequeued d, WaitDequeue(call));
      ++call.stale;
      IMPASTO_RETURN_IF_ERROR(Requeue(d.buf));
    }
    IMPASTO_ASSIGN_OR_RETURN(Dequeued d, WaitDequeue(call));
    IMPASTO_ASSIGN_OR_RETURN(Frame f, Deliver(d, call));
    f.meta.exposure_start_us = -1;
    f.meta.start_source = "requeue";
    return f;
  }

  // Converts, requeues and fills the metadata common to both ways.
  Result<Frame> Deliver(Dequeued& d, const Call& call) {
    const auto* base = static_cast<const uint8_t*>(buffers_[d.buf.index].start);
    std::span<const uint8_t> bytes(base,
                                   std::min<size_t>(d.buf.bytesused, buffers_[d.buf.index].length));
    Result<imaging::ImageU16> image =
        v4l2::ConvertFrame(*format_, bytes, width_, height_, stride_, path_);
    Frame f;
    // Read the buffer's metadata before QBUF, which overwrites the struct (sequence and
    // timestamp come back cleared).
    f.meta.sequence = d.buf.sequence;
    const bool monotonic =
        (d.buf.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    f.meta.timestamp_us = monotonic ? TimevalUs(d.buf.timestamp) : -1;
    // Hand the buffer back before returning, whatever the conversion said.
    IMPASTO_RETURN_IF_ERROR(Requeue(d.buf));
    if (!image.ok()) return image.error();
    f.image = std::move(*image);
    f.meta.exposure_us = controls_.exposure_us;
    f.meta.analogue_gain = controls_.analogue_gain;
    f.meta.pixel_format = format_->name;
    f.meta.stale_discarded = call.stale;
    f.meta.sequence_gap = call.gaps;
    return f;
  }

  v4l2::StreamTiming Timing() const {
    v4l2::StreamTiming t;
    t.exposure_us = controls_.exposure_us;
    t.frame_interval_us = std::max(nominal_interval_us_, measured_interval_us_);
    return t;
  }

  // Sequence gaps and the measured frame interval, from every buffer dequeued.
  void Account(const v4l2_buffer& buf, Call& call) {
    const int gap = v4l2::SequenceGap(last_sequence_, buf.sequence);
    call.gaps += gap;
    const int64_t ts_us = TimevalUs(buf.timestamp);
    if (last_sequence_ >= 0 && last_timestamp_us_ > 0 && ts_us > last_timestamp_us_) {
      measured_interval_us_ = (ts_us - last_timestamp_us_) / (gap + 1);
    }
    last_sequence_ = buf.sequence;
    last_timestamp_us_ = ts_us;
  }

  // One done buffer without waiting, or nullopt when none is done.  Corrupt frames
  // (V4L2_BUF_FLAG_ERROR) are requeued here and never seen by the callers.
  Result<std::optional<Dequeued>> TryDequeue() {
    while (true) {
      Dequeued d;
      d.buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      d.buf.memory = V4L2_MEMORY_MMAP;
      if (Xioctl(fd_, VIDIOC_DQBUF, &d.buf) < 0) {
        if (errno == EAGAIN) return std::optional<Dequeued>();
        return DeviceError(path_, "VIDIOC_DQBUF failed");
      }
      d.dequeued_at_us = SteadyNowUs();
      if (d.buf.index >= buffers_.size()) {
        return MakeError(ErrorCode::kDevice, "driver returned unknown buffer index", path_);
      }
      if (d.buf.flags & V4L2_BUF_FLAG_ERROR) {
        ++corrupt_total_;
        IMPASTO_RETURN_IF_ERROR(Requeue(d.buf));
        continue;
      }
      return std::optional<Dequeued>(d);
    }
  }

  // The next done buffer, waiting until the call's deadline; kTimeout names the device and
  // what was discarded.
  Result<Dequeued> WaitDequeue(Call& call) {
    while (true) {
      IMPASTO_ASSIGN_OR_RETURN(std::optional<Dequeued> d, TryDequeue());
      if (d) {
        Account(d->buf, call);
        return *d;
      }
      const int64_t left_us = call.deadline_us - SteadyNowUs();
      if (left_us <= 0) {
        return MakeError(ErrorCode::kTimeout,
                         "no fresh frame within " + std::to_string(call.timeout_ms) + " ms (" +
                             std::to_string(call.stale) + " stale frames discarded, " +
                             std::to_string(call.gaps) + " dropped by the driver, " +
                             std::to_string(corrupt_total_) + " corrupt since Open)",
                         path_);
      }
      pollfd pfd{fd_, POLLIN, 0};
      const int r = ::poll(&pfd, 1, static_cast<int>((left_us + 999) / 1000));
      if (r < 0 && errno != EINTR) return DeviceError(path_, "poll failed");
    }
  }

  Status Requeue(v4l2_buffer& buf) {
    if (Xioctl(fd_, VIDIOC_QBUF, &buf) < 0) return DeviceError(path_, "VIDIOC_QBUF failed");
    return OkStatus();
  }

  std::string path_;
  StreamRequest request_;
  v4l2::Options options_;
  int fd_ = -1;
  bool streaming_ = false;
  std::string card_;
  const v4l2::PixelFormat* format_ = nullptr;
  int width_ = 0;
  int height_ = 0;
  size_t stride_ = 0;
  std::vector<Mapping> buffers_;
  v4l2::FixedControls controls_;
  bool timestamps_trusted_ = true;
  int64_t nominal_interval_us_ = 0;
  int64_t measured_interval_us_ = 0;
  int64_t last_sequence_ = -1;
  int64_t last_timestamp_us_ = -1;
  int64_t corrupt_total_ = 0;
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
      const uint32_t caps =
          (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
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

namespace v4l2 {
std::unique_ptr<Camera> MakeCamera(std::string device_path, StreamRequest request,
                                   Options options) {
  return std::make_unique<V4l2Camera>(std::move(device_path), request, std::move(options));
}
}  // namespace v4l2

std::unique_ptr<Camera> MakeV4l2Camera(std::string device_path, StreamRequest request) {
  return v4l2::MakeCamera(std::move(device_path), request, {});
}

bool HaveV4l2Backend() { return true; }

}  // namespace impasto::capture

#else  // !IMPASTO_WITH_V4L2

#include "capture/unavailable_camera.h"
#include "capture/v4l2_options.h"

namespace impasto::capture {

Result<std::vector<CameraInfo>> ListV4l2Cameras() {
  return MakeError(ErrorCode::kUnsupported, "built without V4L2 (IMPASTO_WITH_V4L2=OFF)");
}
namespace v4l2 {
std::unique_ptr<Camera> MakeCamera(std::string device_path, StreamRequest, Options) {
  return std::make_unique<internal::UnavailableCamera>(
      std::move(device_path), "built without V4L2 (IMPASTO_WITH_V4L2=OFF)");
}
}  // namespace v4l2
std::unique_ptr<Camera> MakeV4l2Camera(std::string device_path, StreamRequest request) {
  return v4l2::MakeCamera(std::move(device_path), request, {});
}
bool HaveV4l2Backend() { return false; }

}  // namespace impasto::capture

#endif
