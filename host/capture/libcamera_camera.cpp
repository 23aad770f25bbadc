// libcamera backend (libcamera 0.0.3 C++ API, Debian 12), written for a Raspberry Pi HQ
// camera (Sony imx477) on the Raspberry Pi pipeline handler.
//
// NOT EXERCISED ON A CAMERA: the machine this was written on has no libcamera camera, so
// this file is only compiled and its enumeration run (ListLibcameraCameras returns zero
// cameras).  Every decision it makes -- stream format, fixed controls, freshness, read-back
// tolerances, CSI-2 unpacking -- lives in libcamera_controls.{h,cpp} and is unit tested there;
// this file only copies facts out of libcamera types and acts on the answers.
//
// Open(): acquire; choose the stream (libcamera_logic::ChooseStreamFormat over the formats of
// a StreamRole::Raw and a StreamRole::StillCapture configuration: with prefer_raw an
// SRGGB/SGRBG/SGBRG/SBGGR 8/10/12/16 format, CSI-2 packed or not, demosaiced on the host);
// configure; resolve the fixed controls against the ControlInfoMap as it stands after
// configure() (the Pi's ExposureTime limits depend on the sensor mode), refusing a camera
// without ExposureTime/AnalogueGain/AeEnable (and AwbEnable/ColourGains for a processed
// stream); allocate and map buffers; start with the fixed controls and queue one request per
// buffer, each carrying the same fixed controls.
//
// Capture(request), the fresh-frame contract of capture.h: completed requests are taken in
// libcamera's order; each one whose exposure may have begun before request.not_before_us is
// requeued and counted in stale_discarded (JudgeFreshness: SensorTimestamp minus exposure
// where the pipeline reports SensorTimestamp, "driver"; else the request's queue time minus a
// guard, "requeue").  The first fresh one has its ExposureTime/AnalogueGain/ColourGains
// metadata checked against what was sent (CheckReadback), is converted, and is requeued.
// A driver sequence gap (FrameMetadata::sequence) is counted in FrameMeta::sequence_gap and is
// never an error here: each frame's freshness is judged from its own timestamp or queue time,
// so a dropped frame cannot make a later one pass as fresh.
//
// Threads: the requestCompleted callback runs on libcamera's thread and only pushes the
// request onto a mutex-guarded queue and notifies (never blocks, converts or requeues);
// everything else runs on the caller's thread.  Built only with IMPASTO_WITH_LIBCAMERA.
#include "capture/capture.h"

#if IMPASTO_WITH_LIBCAMERA

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <utility>

#include <libcamera/libcamera.h>

#include "capture/libcamera_controls.h"
#include "capture/pixel_convert.h"

namespace impasto::capture {
namespace {

namespace lc = libcamera;
namespace logic = libcamera_logic;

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

// A scalar numeric ControlValue as a double; nullopt for none, arrays and other types.
std::optional<double> NumberOf(const lc::ControlValue& v) {
  if (v.isNone() || v.isArray()) return std::nullopt;
  switch (v.type()) {
    case lc::ControlTypeByte: return v.get<uint8_t>();
    case lc::ControlTypeInteger32: return v.get<int32_t>();
    case lc::ControlTypeInteger64: return static_cast<double>(v.get<int64_t>());
    case lc::ControlTypeFloat: return v.get<float>();
    default: return std::nullopt;
  }
}

std::vector<logic::OfferedControl> OfferedControls(const lc::ControlInfoMap& map) {
  std::vector<logic::OfferedControl> out;
  for (const auto& [id, info] : map) {
    out.push_back({id->name(), NumberOf(info.min()), NumberOf(info.max()), NumberOf(info.def())});
  }
  return out;
}

std::vector<std::string> FormatNames(const lc::CameraConfiguration* config) {
  std::vector<std::string> names;
  if (config == nullptr || config->empty()) return names;
  for (const lc::PixelFormat& f : config->at(0).formats().pixelformats()) {
    names.push_back(f.toString());
  }
  return names;
}

// The same fixed controls go into Camera::start() and into every request, so no request
// ever leaves a control to the pipeline's algorithms.
void ApplyFixed(const logic::FixedControls& fixed, lc::ControlList& list) {
  list.set(lc::controls::AeEnable, false);
  list.set(lc::controls::ExposureTime, fixed.exposure_us);
  list.set(lc::controls::AnalogueGain, fixed.analogue_gain);
  if (fixed.send_awb_enable) list.set(lc::controls::AwbEnable, false);
  if (fixed.send_colour_gains) {
    const std::array<float, 2> gains = {fixed.colour_gain_red, fixed.colour_gain_blue};
    list.set(lc::controls::ColourGains, lc::Span<const float, 2>(gains));
  }
}

logic::CompletedFrame FactsOf(const lc::ControlList& metadata, const lc::FrameBuffer& buffer,
                              int64_t queued_at_us) {
  logic::CompletedFrame f;
  f.sensor_timestamp_ns = metadata.get(lc::controls::SensorTimestamp);
  f.exposure_us = metadata.get(lc::controls::ExposureTime);
  f.frame_duration_us = metadata.get(lc::controls::FrameDuration);
  f.queued_at_us = queued_at_us;
  f.sequence = buffer.metadata().sequence;
  return f;
}

logic::AppliedControls AppliedOf(const lc::ControlList& metadata) {
  logic::AppliedControls a;
  a.exposure_us = metadata.get(lc::controls::ExposureTime);
  a.analogue_gain = metadata.get(lc::controls::AnalogueGain);
  if (auto gains = metadata.get(lc::controls::ColourGains)) {
    a.colour_gains = std::array<float, 2>{(*gains)[0], (*gains)[1]};
  }
  return a;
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
    if (!started_) return MakeError(ErrorCode::kInvalidArgument, "camera is not open", id_);
    const int64_t not_before_us =
        request.not_before_us >= 0 ? request.not_before_us : SteadyNowUs();
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::milliseconds(request.timeout_ms);
    int stale = 0;
    int gap = 0;
    while (lc::Request* done = WaitCompleted(deadline)) {
      const lc::FrameBuffer* buffer = done->findBuffer(stream_);
      if (buffer == nullptr) {
        return MakeError(ErrorCode::kInternal, "completed request carries no buffer", id_);
      }
      const logic::CompletedFrame facts = FactsOf(done->metadata(), *buffer, queued_at_us_[done]);
      gap += logic::SequenceGap(last_sequence_, facts.sequence);
      last_sequence_ = facts.sequence;
      const int32_t exposure_us = std::max(fixed_.exposure_us, facts.exposure_us.value_or(0));
      const logic::FreshnessVerdict verdict = logic::JudgeFreshness(
          facts, not_before_us, fixed_.exposure_us,
          logic::RequeueGuardUs(exposure_us, facts.frame_duration_us));
      if (!verdict.fresh) {
        ++stale;
        IMPASTO_RETURN_IF_ERROR(Requeue(done));
        continue;
      }
      Result<Frame> frame = Deliver(*done, *buffer, facts, verdict, stale, gap);
      IMPASTO_RETURN_IF_ERROR(Requeue(done));  // converted (or refused) before the requeue
      return frame;
    }
    return MakeError(ErrorCode::kTimeout,
                     "no frame exposed from the requested time on within " +
                         std::to_string(request.timeout_ms) + " ms (" + std::to_string(stale) +
                         " stale frame(s) discarded, " + std::to_string(gap) +
                         " dropped by the driver)",
                     id_);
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
    queued_at_us_.clear();
    last_sequence_.reset();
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
    IMPASTO_RETURN_IF_ERROR(Configure());
    // After configure(): the pipeline updates the control limits to the chosen sensor mode.
    IMPASTO_ASSIGN_OR_RETURN(fixed_, logic::ResolveFixedControls(
                                         request_.settings, OfferedControls(camera_->controls()),
                                         raw_, id_));
    IMPASTO_RETURN_IF_ERROR(AllocateRequests());
    return StartStreaming();
  }

  Status Configure() {
    // Generate both so a camera without the preferred kind still gets the other.
    std::unique_ptr<lc::CameraConfiguration> raw_config =
        camera_->generateConfiguration({lc::StreamRole::Raw});
    std::unique_ptr<lc::CameraConfiguration> processed_config =
        camera_->generateConfiguration({lc::StreamRole::StillCapture});
    IMPASTO_ASSIGN_OR_RETURN(
        logic::StreamChoice choice,
        logic::ChooseStreamFormat(request_.settings.prefer_raw, FormatNames(raw_config.get()),
                                  FormatNames(processed_config.get()), id_));
    raw_ = choice.raw;
    config_ = std::move(choice.raw ? raw_config : processed_config);
    lc::StreamConfiguration& sc = config_->at(0);
    sc.pixelFormat = lc::PixelFormat::fromString(choice.format);
    if (request_.width_px > 0 && request_.height_px > 0) {
      sc.size = lc::Size(static_cast<unsigned>(request_.width_px),
                         static_cast<unsigned>(request_.height_px));
    }
    // Two buffers at least: one fills while the caller converts the other.
    sc.bufferCount = std::max(sc.bufferCount, 2u);
    if (config_->validate() == lc::CameraConfiguration::Invalid) {
      return MakeError(ErrorCode::kUnsupported, "camera rejected the stream configuration", id_);
    }
    if (sc.pixelFormat.toString() != choice.format) {
      return MakeError(ErrorCode::kUnsupported,
                       "camera replaced the chosen format " + choice.format + " by " +
                           sc.pixelFormat.toString(),
                       id_);
    }
    if (raw_) bayer_ = *logic::ParseBayerFormat(choice.format);
    if (camera_->configure(config_.get()) != 0) {
      return MakeError(ErrorCode::kDevice, "configure failed", id_);
    }
    stream_ = sc.stream();
    return OkStatus();
  }

  Status AllocateRequests() {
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
    return OkStatus();
  }

  Status StartStreaming() {
    camera_->requestCompleted.connect(this, &LibcameraCamera::OnRequestCompleted);
    lc::ControlList start_controls(camera_->controls());
    ApplyFixed(fixed_, start_controls);
    if (camera_->start(&start_controls) != 0) {
      return MakeError(ErrorCode::kDevice, "start failed", id_);
    }
    started_ = true;
    for (const auto& request : requests_) {
      ApplyFixed(fixed_, request->controls());
      queued_at_us_[request.get()] = SteadyNowUs();
      if (camera_->queueRequest(request.get()) != 0) {
        return MakeError(ErrorCode::kDevice, "queueRequest failed", id_);
      }
    }
    return OkStatus();
  }

  // The queue time is taken before queueRequest(): the pipeline sees the request no earlier,
  // so the "requeue" freshness bound built on it stays conservative.
  Status Requeue(lc::Request* request) {
    request->reuse(lc::Request::ReuseBuffers);  // also clears its controls: set them again
    ApplyFixed(fixed_, request->controls());
    queued_at_us_[request] = SteadyNowUs();
    if (int r = camera_->queueRequest(request); r != 0) {
      return MakeError(ErrorCode::kDevice, "queueRequest failed (error " + std::to_string(r) + ")",
                       id_);
    }
    return OkStatus();
  }

  // nullptr at the deadline.
  lc::Request* WaitCompleted(std::chrono::steady_clock::time_point deadline) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!ready_.wait_until(lock, deadline, [&] { return !completed_.empty(); })) return nullptr;
    lc::Request* request = completed_.front();
    completed_.pop_front();
    return request;
  }

  Result<Frame> Deliver(lc::Request& request, const lc::FrameBuffer& buffer,
                        const logic::CompletedFrame& facts,
                        const logic::FreshnessVerdict& verdict, int stale, int gap) {
    if (buffer.metadata().status != lc::FrameMetadata::FrameSuccess) {
      return MakeError(ErrorCode::kDevice, "frame " + std::to_string(facts.sequence) + " failed",
                       id_);
    }
    const lc::StreamConfiguration& sc = stream_->configuration();
    const logic::AppliedControls applied = AppliedOf(request.metadata());
    const double line_us =
        logic::LineTimeBoundUs(facts.frame_duration_us, static_cast<int>(sc.size.height));
    IMPASTO_RETURN_IF_ERROR(
        logic::CheckReadback(fixed_, applied, line_us, facts.sequence, id_));
    IMPASTO_ASSIGN_OR_RETURN(imaging::ImageU16 image, Convert(buffer));
    Frame frame;
    frame.image = std::move(image);
    FrameMeta& m = frame.meta;
    m.sequence = facts.sequence;
    m.exposure_start_us = verdict.exposure_start_us;
    m.timestamp_us = facts.sensor_timestamp_ns
                         ? *facts.sensor_timestamp_ns / 1000
                         : static_cast<int64_t>(buffer.metadata().timestamp / 1000);
    m.start_source = verdict.start_source;
    m.exposure_us = *applied.exposure_us;  // CheckReadback refused a frame without them
    m.analogue_gain = *applied.analogue_gain;
    m.pixel_format = sc.pixelFormat.toString();
    m.stale_discarded = stale;
    m.sequence_gap = gap;
    return frame;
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

  Result<imaging::ImageU16> Convert(const lc::FrameBuffer& buffer) const {
    auto it = maps_.find(&buffer);
    if (it == maps_.end()) {
      return MakeError(ErrorCode::kInternal, "completed request has no mapped buffer", id_);
    }
    const lc::StreamConfiguration& sc = stream_->configuration();
    std::span<const uint8_t> bytes(it->second.data, it->second.length);
    const int w = static_cast<int>(sc.size.width);
    const int h = static_cast<int>(sc.size.height);
    // Some pipeline handlers leave stride 0 for packed formats: fall back to the tight row.
    if (raw_) {
      const size_t stride = std::max<size_t>(sc.stride, logic::BayerRowBytes(bayer_, w));
      return logic::RawFrameToRgb16(bytes, w, h, stride, bayer_);
    }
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
  bool raw_ = false;
  logic::BayerFormat bayer_;         // when raw_
  logic::FixedControls fixed_;       // resolved at Open(), sent with every request
  std::vector<std::unique_ptr<lc::Request>> requests_;
  std::map<const lc::FrameBuffer*, MappedBuffer> maps_;
  std::map<const lc::Request*, int64_t> queued_at_us_;  // caller's thread only
  std::optional<int64_t> last_sequence_;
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
