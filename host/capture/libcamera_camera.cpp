// libcamera backend (libcamera 0.0.3 C++ API).  Enumeration starts a CameraManager, lists
// cameras and stops it.  Capture follows libcamera's `cam`: acquire, configure one
// StillCapture stream, allocate buffers with a FrameBufferAllocator, queue one Request per
// buffer and start.  The requestCompleted callback runs on libcamera's thread and only
// pushes the Request onto a mutex-guarded queue and notifies (never blocks, never converts);
// CaptureFrame() waits on that queue, converts the mapped buffer, and re-queues the request.
// Built only with IMPASTO_WITH_LIBCAMERA.
#include "capture/capture.h"

#if IMPASTO_WITH_LIBCAMERA

#include <sys/mman.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <span>
#include <string>
#include <utility>

#include <libcamera/libcamera.h>

#include "capture/pixel_convert.h"

namespace impasto::capture {
namespace {

namespace lc = libcamera;

// libcamera allows one CameraManager per process (a second one is a fatal error), so the
// enumerator and every open camera share one, started on first use and stopped when the
// last user lets go.  This is the only process-wide state in the library.
Result<std::shared_ptr<lc::CameraManager>> AcquireManager() {
  static std::mutex mutex;
  static std::weak_ptr<lc::CameraManager> shared;
  std::lock_guard<std::mutex> lock(mutex);
  if (auto existing = shared.lock()) return existing;
  auto manager = std::shared_ptr<lc::CameraManager>(new lc::CameraManager(),
                                                    [](lc::CameraManager* m) {
                                                      m->stop();
                                                      delete m;
                                                    });
  if (int r = manager->start(); r != 0) {
    return MakeError(ErrorCode::kDevice,
                     "libcamera CameraManager failed to start (error " + std::to_string(r) + ")",
                     "libcamera");
  }
  shared = manager;
  return manager;
}

CameraInfo InfoOf(const lc::Camera& camera) {
  CameraInfo info;
  info.backend = "libcamera";
  info.id = camera.id();
  const lc::ControlList& props = camera.properties();
  info.model = props.get(lc::properties::Model).value_or("unknown");
  if (auto size = props.get(lc::properties::PixelArraySize)) {
    info.sensor_width_px = static_cast<int>(size->width);
    info.sensor_height_px = static_cast<int>(size->height);
  }
  return info;
}

struct MappedBuffer {
  void* map = nullptr;
  size_t map_length = 0;
  const uint8_t* data = nullptr;  // map + plane offset
  size_t length = 0;
};

class LibcameraCamera final : public Camera {
 public:
  LibcameraCamera(std::string id, StreamRequest request)
      : id_(std::move(id)), request_(request) {}
  ~LibcameraCamera() override { Close(); }

  Status Open() override {
    if (started_) return OkStatus();
    Status s = Start();
    if (!s.ok()) Close();
    return s;
  }

  Result<CameraInfo> Describe() const override {
    if (!camera_) return MakeError(ErrorCode::kInvalidArgument, "camera is not open", id_);
    CameraInfo info = InfoOf(*camera_);
    if (stream_) info.formats.push_back(stream_->configuration().pixelFormat.toString());
    return info;
  }

  Result<Frame> Capture(const FrameRequest& request) override {
    IMPASTO_ASSIGN_OR_RETURN(imaging::ImageU16 image, NextImage(request.timeout_ms));
    Frame f;
    f.image = std::move(image);
    return f;
  }

  Result<imaging::ImageU16> NextImage(int timeout_ms) {
    if (!started_) return MakeError(ErrorCode::kInvalidArgument, "camera is not open", id_);
    lc::Request* request = nullptr;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (!ready_.wait_for(lock, std::chrono::milliseconds(timeout_ms),
                           [&] { return !completed_.empty(); })) {
        return MakeError(ErrorCode::kTimeout,
                         "no frame within " + std::to_string(timeout_ms) + " ms", id_);
      }
      request = completed_.front();
      completed_.pop_front();
    }
    Result<imaging::ImageU16> image = Convert(*request);
    request->reuse(lc::Request::ReuseBuffers);
    if (int r = camera_->queueRequest(request); r != 0) {
      return MakeError(ErrorCode::kDevice, "queueRequest failed (error " + std::to_string(r) + ")",
                       id_);
    }
    return image;
  }

  void Close() override {
    if (camera_) {
      if (started_) camera_->stop();  // completes outstanding requests as cancelled
      started_ = false;
      camera_->requestCompleted.disconnect(this);
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      completed_.clear();
    }
    requests_.clear();
    for (auto& [buffer, m] : maps_) ::munmap(m.map, m.map_length);
    maps_.clear();
    allocator_.reset();
    if (camera_ && acquired_) camera_->release();
    acquired_ = false;
    stream_ = nullptr;
    config_.reset();
    camera_.reset();
    manager_.reset();
  }

 private:
  Status Start() {
    IMPASTO_ASSIGN_OR_RETURN(manager_, AcquireManager());
    camera_ = manager_->get(id_);
    if (!camera_) return MakeError(ErrorCode::kNotFound, "no libcamera camera with this id", id_);
    if (camera_->acquire() != 0) {
      return MakeError(ErrorCode::kDevice, "camera is in use by another process", id_);
    }
    acquired_ = true;
    config_ = camera_->generateConfiguration({lc::StreamRole::StillCapture});
    if (!config_ || config_->empty()) {
      return MakeError(ErrorCode::kUnsupported, "camera offers no still-capture stream", id_);
    }
    lc::StreamConfiguration& sc = config_->at(0);
    // BGR888 is R,G,B in memory (DRM fourcc names are little-endian words).
    sc.pixelFormat = lc::formats::BGR888;
    if (request_.width_px > 0 && request_.height_px > 0) {
      sc.size = lc::Size(static_cast<unsigned>(request_.width_px),
                         static_cast<unsigned>(request_.height_px));
    }
    if (config_->validate() == lc::CameraConfiguration::Invalid) {
      return MakeError(ErrorCode::kUnsupported, "camera rejected the stream configuration", id_);
    }
    const lc::PixelFormat f = sc.pixelFormat;
    if (f != lc::formats::BGR888 && f != lc::formats::RGB888 && f != lc::formats::YUYV) {
      return MakeError(ErrorCode::kUnsupported,
                       "camera offers " + f.toString() + ", not BGR888/RGB888/YUYV", id_);
    }
    if (camera_->configure(config_.get()) != 0) {
      return MakeError(ErrorCode::kDevice, "configure failed", id_);
    }
    stream_ = sc.stream();
    allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
    if (allocator_->allocate(stream_) < 0) {
      return MakeError(ErrorCode::kDevice, "cannot allocate frame buffers", id_);
    }
    for (const std::unique_ptr<lc::FrameBuffer>& buffer : allocator_->buffers(stream_)) {
      IMPASTO_RETURN_IF_ERROR(Map(*buffer));
      std::unique_ptr<lc::Request> request = camera_->createRequest();
      if (!request || request->addBuffer(stream_, buffer.get()) != 0) {
        return MakeError(ErrorCode::kDevice, "cannot create a capture request", id_);
      }
      requests_.push_back(std::move(request));
    }
    camera_->requestCompleted.connect(this, &LibcameraCamera::OnRequestCompleted);
    if (camera_->start() != 0) return MakeError(ErrorCode::kDevice, "start failed", id_);
    started_ = true;
    for (const auto& request : requests_) {
      if (camera_->queueRequest(request.get()) != 0) {
        return MakeError(ErrorCode::kDevice, "queueRequest failed", id_);
      }
    }
    return OkStatus();
  }

  // Packed formats have one plane; map it once for the life of the stream.
  Status Map(const lc::FrameBuffer& buffer) {
    const lc::FrameBuffer::Plane& plane = buffer.planes().front();
    const size_t map_length = static_cast<size_t>(plane.offset) + plane.length;
    void* map = ::mmap(nullptr, map_length, PROT_READ, MAP_SHARED, plane.fd.get(), 0);
    if (map == MAP_FAILED) return MakeError(ErrorCode::kDevice, "cannot map a frame buffer", id_);
    maps_[&buffer] = {map, map_length, static_cast<const uint8_t*>(map) + plane.offset,
                      plane.length};
    return OkStatus();
  }

  // Runs on libcamera's thread: queue and notify only.
  void OnRequestCompleted(lc::Request* request) {
    if (request->status() == lc::Request::RequestCancelled) return;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      completed_.push_back(request);
    }
    ready_.notify_one();
  }

  Result<imaging::ImageU16> Convert(const lc::Request& request) const {
    const lc::FrameBuffer* buffer = request.findBuffer(stream_);
    auto it = maps_.find(buffer);
    if (buffer == nullptr || it == maps_.end()) {
      return MakeError(ErrorCode::kInternal, "completed request has no mapped buffer", id_);
    }
    if (buffer->metadata().status != lc::FrameMetadata::FrameSuccess) {
      return MakeError(ErrorCode::kDevice, "frame " +
                           std::to_string(buffer->metadata().sequence) + " failed", id_);
    }
    const lc::StreamConfiguration& sc = stream_->configuration();
    std::span<const uint8_t> bytes(it->second.data, it->second.length);
    const int w = static_cast<int>(sc.size.width);
    const int h = static_cast<int>(sc.size.height);
    // Some pipeline handlers leave stride 0 for packed formats: fall back to the tight row.
    const bool yuyv = sc.pixelFormat == lc::formats::YUYV;
    const size_t stride = std::max<size_t>(sc.stride, static_cast<size_t>(w) * (yuyv ? 2 : 3));
    if (yuyv) return YuyvToRgb16(bytes, w, h, stride);
    return Rgb24ToRgb16(bytes, w, h, stride, sc.pixelFormat == lc::formats::RGB888);
  }

  std::string id_;
  StreamRequest request_;
  std::shared_ptr<lc::CameraManager> manager_;
  std::shared_ptr<lc::Camera> camera_;
  std::unique_ptr<lc::CameraConfiguration> config_;
  std::unique_ptr<lc::FrameBufferAllocator> allocator_;
  lc::Stream* stream_ = nullptr;
  std::vector<std::unique_ptr<lc::Request>> requests_;
  std::map<const lc::FrameBuffer*, MappedBuffer> maps_;
  bool acquired_ = false;
  bool started_ = false;
  std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<lc::Request*> completed_;
};

}  // namespace

Result<std::vector<CameraInfo>> ListLibcameraCameras() {
  IMPASTO_ASSIGN_OR_RETURN(auto manager, AcquireManager());
  std::vector<CameraInfo> out;
  for (const std::shared_ptr<lc::Camera>& camera : manager->cameras()) {
    out.push_back(InfoOf(*camera));
  }
  return out;
}

std::unique_ptr<Camera> MakeLibcameraCamera(std::string camera_id, StreamRequest request) {
  return std::make_unique<LibcameraCamera>(std::move(camera_id), request);
}

bool HaveLibcameraBackend() { return true; }

}  // namespace impasto::capture

#else  // !IMPASTO_WITH_LIBCAMERA

#include "capture/unavailable_camera.h"

namespace impasto::capture {

Result<std::vector<CameraInfo>> ListLibcameraCameras() {
  return MakeError(ErrorCode::kUnsupported,
                   "built without libcamera (IMPASTO_WITH_LIBCAMERA=OFF)");
}
std::unique_ptr<Camera> MakeLibcameraCamera(std::string camera_id, StreamRequest) {
  return std::make_unique<internal::UnavailableCamera>(
      std::move(camera_id), "built without libcamera (IMPASTO_WITH_LIBCAMERA=OFF)");
}
bool HaveLibcameraBackend() { return false; }

}  // namespace impasto::capture

#endif
