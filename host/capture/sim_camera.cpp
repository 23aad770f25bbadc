// The simulated camera, in two modes (capture.h): in-order replay of a stack directory, and a
// closed loop in which each frame is what the lamps the controller simulator has lit would
// show.  A fake where no device can exist (CI, the demo); it goes through the same Camera
// interface as the real backends so the daemon's capture loop is tested end to end without
// hardware.  Replay cannot catch a sequencing bug (a job that lit AZ045 got a frame labelled
// AZ090 and passed); the closed loop can, because the frame follows the lit lamps.  Its
// triggered variant (`&trigger=controller`) is a camera whose trigger input is wired to the
// controller: a capture waits for the next trigger edge and shows the lamps lit at that edge.
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "capture/capture.h"
#include "imaging/stack_io.h"

namespace impasto::capture {
namespace {

constexpr const char* kControlKey = "?control=";
// The controller's reply deadline when CaptureFrame() is given no timeout of its own.
constexpr int kDefaultReplyTimeoutMs = 1000;
constexpr size_t kMaxReplyBytes = 4096;  // a `get` line is ~300 bytes
// How often a triggered camera reads the trigger count while it waits: a step's settle and
// trigger pulse last far longer, and one `get` costs ~0.1 ms of the simulator's loop.
constexpr auto kTriggerPollPeriod = std::chrono::milliseconds(1);

std::string MaskText(uint32_t mask) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%03X", static_cast<unsigned>(mask));
  return buf;
}

// --- The controller's control socket ---------------------------------------------------

// One `get` on its own connection, closed again at once: impasto-fw-sim serves a few control
// connections at a time (past that a new one replaces the oldest), so holding one open would
// take a slot from the tests and tools that also query it.
Result<std::string> AskGet(const std::filesystem::path& socket_path, int timeout_ms) {
  const std::string where = socket_path.string();
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (where.size() >= sizeof addr.sun_path) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "control socket path is longer than " +
                         std::to_string(sizeof addr.sun_path - 1) + " bytes",
                     where);
  }
  std::memcpy(addr.sun_path, where.c_str(), where.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return MakeError(ErrorCode::kIo, std::string("socket: ") + std::strerror(errno), where);
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    return MakeError(ErrorCode::kDevice,
                     std::string("cannot reach the lamp controller's control socket: ") +
                         std::strerror(errno),
                     where);
  }
  const char request[] = "get\n";
  if (::send(fd, request, sizeof request - 1, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof request - 1)) {
    return MakeError(ErrorCode::kDevice,
                     std::string("cannot send `get` to the lamp controller: ") + std::strerror(errno),
                     where);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  std::string line;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    pollfd p{fd, POLLIN, 0};
    const int ready = left.count() > 0 ? ::poll(&p, 1, static_cast<int>(left.count())) : 0;
    if (ready < 0 && errno == EINTR) continue;
    if (ready == 0) {
      return MakeError(ErrorCode::kTimeout,
                       "the lamp controller did not answer `get` within " +
                           std::to_string(timeout_ms) + " ms",
                       where);
    }
    char buf[512];
    const ssize_t got = ready < 0 ? -1 : ::recv(fd, buf, sizeof buf, 0);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) {
      return MakeError(ErrorCode::kDevice,
                       got == 0 ? "the lamp controller closed the control socket before answering `get`"
                                : std::string("reading the lamp controller's answer: ") + std::strerror(errno),
                       where);
    }
    line.append(buf, static_cast<size_t>(got));
    if (const size_t nl = line.find('\n'); nl != std::string::npos) return line.substr(0, nl);
    if (line.size() > kMaxReplyBytes) {
      return MakeError(ErrorCode::kProtocol, "the answer to `get` has no end of line", where);
    }
  }
}

// A `get` line's NAME=VALUE fields; an "error: ..." answer is kDevice.
Result<std::map<std::string, std::string>> GetFields(const std::string& line, const std::string& where) {
  if (line.rfind("error", 0) == 0) {
    return MakeError(ErrorCode::kDevice, "the lamp controller refused `get`: " + line, where);
  }
  std::map<std::string, std::string> fields;
  std::istringstream in(line);
  for (std::string field; in >> field;) {
    const size_t eq = field.find('=');
    if (eq != std::string::npos) fields[field.substr(0, eq)] = field.substr(eq + 1);
  }
  return fields;
}

// An unsigned 32-bit field ("0x..." or decimal); kProtocol naming it when absent or malformed.
Result<uint32_t> U32Field(const std::map<std::string, std::string>& fields, const std::string& name,
                          const std::string& line, const std::string& where) {
  const auto it = fields.find(name);
  if (it == fields.end()) {
    return MakeError(ErrorCode::kProtocol, "the answer to `get` has no " + name + "=: \"" + line + "\"", where);
  }
  const std::string& value = it->second;
  errno = 0;
  char* end = nullptr;
  const unsigned long v = std::strtoul(value.c_str(), &end, 0);
  if (value.empty() || *end != '\0' || errno != 0 || v > 0xFFFFFFFFul || value[0] == '-') {
    return MakeError(ErrorCode::kProtocol, name + "=" + value + " is not a 32-bit number", where);
  }
  return static_cast<uint32_t>(v);
}

// The lit mask from a `get` line: `lit=` (physically lit), else `lamps=` (commanded) from a
// simulator too old to report `lit`.
Result<uint32_t> LitMask(const std::string& line, const std::string& where) {
  IMPASTO_ASSIGN_OR_RETURN(const auto fields, GetFields(line, where));
  const char* name = fields.count("lit") ? "lit" : fields.count("lamps") ? "lamps" : nullptr;
  if (name == nullptr) {
    return MakeError(ErrorCode::kProtocol, "the answer to `get` has neither lit= nor lamps=: \"" + line + "\"",
                     where);
  }
  auto mask = U32Field(fields, name, line, where);
  if (!mask.ok()) {
    return MakeError(ErrorCode::kProtocol,
                     std::string(name) + "=" + fields.at(name) + " is not a lamp mask", where);
  }
  return *mask;
}

// The controller's trigger output as a camera on it sees it: how many rising edges so far,
// the lamps lit at the last one and its tick (`pulses=`, `trig_lit=`, `trig_ticks=`).
struct TriggerState {
  uint32_t pulses = 0;
  uint32_t lit_mask = 0;
  uint32_t edge_ticks = 0;
  int64_t read_us = 0;  // host steady clock when the answer arrived
};

Result<TriggerState> ReadTrigger(const std::filesystem::path& socket_path, int timeout_ms) {
  const std::string where = socket_path.string();
  IMPASTO_ASSIGN_OR_RETURN(const std::string line, AskGet(socket_path, timeout_ms));
  TriggerState t;
  t.read_us = SteadyNowUs();
  IMPASTO_ASSIGN_OR_RETURN(const auto fields, GetFields(line, where));
  if (!fields.count("trig_lit")) {
    return MakeError(ErrorCode::kProtocol,
                     "the lamp controller does not report trig_lit= (a simulator older than the "
                     "triggered camera): \"" + line + "\"",
                     where);
  }
  IMPASTO_ASSIGN_OR_RETURN(t.pulses, U32Field(fields, "pulses", line, where));
  IMPASTO_ASSIGN_OR_RETURN(t.lit_mask, U32Field(fields, "trig_lit", line, where));
  IMPASTO_ASSIGN_OR_RETURN(t.edge_ticks, U32Field(fields, "trig_ticks", line, where));
  return t;
}

// The host time of a simulator tick: impasto-fw-sim's ticks are CLOCK_MONOTONIC
// microseconds cut to 32 bits, the clock of SteadyNowUs() on Linux (capture.h), and it runs
// on this machine, so the tick's age is the low 32 bits' difference.
int64_t SimTicksToHostUs(uint32_t ticks, int64_t now_us) {
  return now_us - static_cast<int64_t>(static_cast<uint32_t>(static_cast<uint64_t>(now_us)) - ticks);
}

// --- The two cameras -------------------------------------------------------------------

CameraInfo SimInfo(const std::filesystem::path& dir, const imaging::ImageU16* shape) {
  CameraInfo info;
  info.backend = "sim";
  info.id = dir.string();
  info.model = "impasto-sim";
  if (shape != nullptr) {
    info.sensor_width_px = shape->width();
    info.sensor_height_px = shape->height();
    info.formats.push_back(shape->channels() == 1 ? "Y16" : "RGB48");
  }
  return info;
}

Error StackError(Error e, const std::filesystem::path& dir) {
  e.message = "sim camera cannot read its stack: " + e.message;
  if (e.where.empty()) e.where = dir.string();
  return e;
}

class ReplayCamera final : public Camera {
 public:
  explicit ReplayCamera(std::filesystem::path dir) : dir_(std::move(dir)) {}

  Status Open() override {
    if (open_) return OkStatus();
    imaging::StackReadOptions options;
    options.load_white = false;  // a camera delivers frames only; white is its own capture
    options.load_dark = false;
    auto stack = imaging::ReadStack(dir_, options);
    if (!stack.ok()) return StackError(stack.error(), dir_);
    stack_ = std::move(stack).value();
    next_ = 0;
    open_ = true;
    return OkStatus();
  }

  Result<CameraInfo> Describe() const override {
    return SimInfo(dir_, open_ && !stack_.frames.empty() ? &stack_.frames.front().image : nullptr);
  }

  Result<Frame> Capture(const FrameRequest& request) override {
    IMPASTO_ASSIGN_OR_RETURN(imaging::ImageU16 image, NextImage(request.timeout_ms));
    Frame f;
    f.image = std::move(image);
    return f;
  }

  Result<imaging::ImageU16> NextImage(int /*timeout_ms*/) {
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

class ClosedLoopCamera final : public Camera {
 public:
  explicit ClosedLoopCamera(SimCameraSpec spec) : spec_(std::move(spec)) {}

  // Reads the first frame (for the shape) and the dark frame; the others on first use.
  Status Open() override {
    if (open_) return OkStatus();
    imaging::StackReadOptions options;
    options.lights = {1};
    options.load_white = false;
    auto stack = imaging::ReadStack(spec_.stack_dir, options);
    if (!stack.ok()) return StackError(stack.error(), spec_.stack_dir);
    imaging::ImageU16 first = std::move(stack->frames.front().image);
    if (stack->dark) {
      dark_ = std::move(*stack->dark);
      if (dark_.channels() != first.channels()) {
        if (dark_.channels() != 1) {
          return MakeError(ErrorCode::kParse,
                           "sim camera: the dark frame has " + std::to_string(dark_.channels()) +
                               " channels, the frames " + std::to_string(first.channels()),
                           spec_.stack_dir.string());
        }
        dark_ = Replicate(dark_, first.channels());  // a grey dark for a colour stack
      }
    } else {
      // No dark frame: the sensor's no-light code.
      const double black = std::clamp(std::round(stack->black_level), 0.0, 65535.0);
      dark_ = imaging::ImageU16(first.width(), first.height(), first.channels(),
                                static_cast<uint16_t>(black));
    }
    frames_.clear();
    frames_.emplace(0, std::move(first));
    open_ = true;
    return OkStatus();
  }

  Result<CameraInfo> Describe() const override {
    return SimInfo(spec_.stack_dir, open_ ? &dark_ : nullptr);
  }

  // Free-running: the lamps lit at the moment of the `get` decide the frame.  Triggered: the
  // lamps lit at the first trigger edge after the call.
  Result<Frame> Capture(const FrameRequest& request) override {
    if (!open_) {
      return MakeError(ErrorCode::kInvalidArgument, "camera is not open", spec_.stack_dir.string());
    }
    const int timeout_ms = request.timeout_ms > 0 ? request.timeout_ms : kDefaultReplyTimeoutMs;
    if (spec_.triggered) return CaptureAtTrigger(request, timeout_ms);
    IMPASTO_ASSIGN_OR_RETURN(const std::string line, AskGet(spec_.control_socket, timeout_ms));
    Frame f;
    f.meta.exposure_start_us = SteadyNowUs();
    f.meta.timestamp_us = f.meta.exposure_start_us;
    f.meta.start_source = "render";
    IMPASTO_ASSIGN_OR_RETURN(const uint32_t mask, LitMask(line, spec_.control_socket.string()));
    IMPASTO_ASSIGN_OR_RETURN(f.image, Render(mask));
    f.meta.sequence = static_cast<int64_t>(captures_++);
    f.meta.pixel_format = f.image.channels() == 1 ? "Y16" : "RGB48";
    return f;
  }

  void Close() override {
    open_ = false;
    frames_.clear();
    dark_ = {};
  }

 private:
  // Waits for the trigger count to move past its value at the call, as a camera armed for
  // an external trigger waits for the edge.  An edge before request.not_before_us does not
  // count (discarded as stale).  More than one edge between two reads is an error: the
  // simulator keeps only the last edge's lamps, and the first edge's are what the frame saw.
  Result<Frame> CaptureAtTrigger(const FrameRequest& request, int timeout_ms) {
    const std::string where = spec_.control_socket.string();
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    IMPASTO_ASSIGN_OR_RETURN(TriggerState armed, ReadTrigger(spec_.control_socket, timeout_ms));
    int stale = 0;
    for (;;) {
      std::this_thread::sleep_for(kTriggerPollPeriod);
      if (std::chrono::steady_clock::now() >= deadline) {
        return MakeError(ErrorCode::kTimeout,
                         "no trigger pulse within " + std::to_string(timeout_ms) +
                             " ms (the trigger count stayed at " + std::to_string(armed.pulses) +
                             "; " + std::to_string(stale) + " stale edge(s) discarded)",
                         where);
      }
      // Each read has the controller's own reply deadline: a read cut short by the capture's
      // deadline would report a mute controller instead of a missing trigger.
      IMPASTO_ASSIGN_OR_RETURN(const TriggerState now,
                               ReadTrigger(spec_.control_socket, std::min(timeout_ms, kDefaultReplyTimeoutMs)));
      const uint32_t edges = now.pulses - armed.pulses;
      if (edges == 0) continue;
      if (edges > 1) {
        return MakeError(ErrorCode::kDevice,
                         std::to_string(edges) + " trigger pulses between two reads " +
                             std::to_string(now.read_us - armed.read_us) +
                             " us apart: the lamps of the first are unknown",
                         where);
      }
      const int64_t edge_us = SimTicksToHostUs(now.edge_ticks, now.read_us);
      if (request.not_before_us >= 0 && edge_us < request.not_before_us) {
        ++stale;  // an edge the request says is too early for this frame
        armed = now;
        continue;
      }
      Frame f;
      IMPASTO_ASSIGN_OR_RETURN(f.image, Render(now.lit_mask));
      f.meta.sequence = now.pulses;
      f.meta.exposure_start_us = edge_us;
      f.meta.timestamp_us = now.read_us;
      f.meta.start_source = "trigger";
      f.meta.stale_discarded = stale;
      f.meta.pixel_format = f.image.channels() == 1 ? "Y16" : "RGB48";
      return f;
    }
  }

  // The frame the lamps in `mask` give.
  Result<imaging::ImageU16> Render(uint32_t mask) {
    if (mask == 0) return dark_;
    std::vector<const imaging::ImageU16*> lit;
    for (int bit = 0; bit < 32; ++bit) {
      if (((mask >> bit) & 1u) == 0) continue;
      IMPASTO_ASSIGN_OR_RETURN(const imaging::ImageU16* frame, LampFrame(bit, mask));
      lit.push_back(frame);
    }
    if (lit.size() == 1) return *lit.front();
    // Light adds: each lit frame is dark + signal, so n frames hold n darks and the sum
    // keeps one.  Clamped as a sensor clips (and at 0 where noise would go below).
    imaging::ImageU16 out = dark_;
    const int64_t extra_darks = static_cast<int64_t>(lit.size()) - 1;
    for (size_t i = 0; i < out.sample_count(); ++i) {
      int64_t sum = -extra_darks * dark_.data()[i];
      for (const imaging::ImageU16* f : lit) sum += f->data()[i];
      out.data()[i] = static_cast<uint16_t>(std::clamp<int64_t>(sum, 0, 65535));
    }
    return out;
  }

  static imaging::ImageU16 Replicate(const imaging::ImageU16& grey, int channels) {
    imaging::ImageU16 out(grey.width(), grey.height(), channels);
    for (size_t p = 0; p < grey.pixel_count(); ++p)
      for (int c = 0; c < channels; ++c) out.data()[p * channels + c] = grey.data()[p];
    return out;
  }

  // Stack frame `bit` (0-based), read once.
  Result<const imaging::ImageU16*> LampFrame(int bit, uint32_t mask) {
    if (auto it = frames_.find(bit); it != frames_.end()) return &it->second;
    const std::string what = "controller lamp bit " + std::to_string(bit) + " is lit (mask " +
                             MaskText(mask) + ")";
    imaging::StackReadOptions options;
    options.lights = {bit + 1};
    options.load_white = false;
    options.load_dark = false;
    auto stack = imaging::ReadStack(spec_.stack_dir, options);
    if (!stack.ok()) {
      Error e = stack.error();
      // The reader's "light N does not exist": the stack has fewer lamps than the bit.
      const bool missing = e.code == ErrorCode::kOutOfRange;
      e.code = missing ? ErrorCode::kNotFound : e.code;
      e.message = what + (missing ? " but the stack has no frame for it (" : " but its frame cannot be read (") +
                  e.ToString() + ")";
      e.where = spec_.stack_dir.string();
      return e;
    }
    imaging::ImageU16 image = std::move(stack->frames.front().image);
    if (!image.SameShape(dark_)) {
      return MakeError(ErrorCode::kParse,
                       what + " but its frame is " + std::to_string(image.width()) + "x" +
                           std::to_string(image.height()) + "x" + std::to_string(image.channels()) +
                           ", the stack's first " + std::to_string(dark_.width()) + "x" +
                           std::to_string(dark_.height()) + "x" + std::to_string(dark_.channels()),
                       spec_.stack_dir.string());
    }
    return &frames_.emplace(bit, std::move(image)).first->second;
  }

  SimCameraSpec spec_;
  imaging::ImageU16 dark_;  // the stack's dark, or its black level; the shape of every frame
  std::map<int, imaging::ImageU16> frames_;  // by controller lamp bit, read on first use
  uint64_t captures_ = 0;
  bool open_ = false;
};

// A spec ParseSimCameraSpec refused: every call reports why.
class BadSpecCamera final : public Camera {
 public:
  explicit BadSpecCamera(Error error) : error_(std::move(error)) {}
  Status Open() override { return error_; }
  Result<CameraInfo> Describe() const override { return error_; }
  Result<Frame> Capture(const FrameRequest&) override { return error_; }
  void Close() override {}

 private:
  Error error_;
};

}  // namespace

Result<SimCameraSpec> ParseSimCameraSpec(const std::string& arg) {
  SimCameraSpec spec;
  const size_t q = arg.rfind(kControlKey);
  spec.stack_dir = arg.substr(0, q);
  if (q != std::string::npos) {
    // control=SOCKET, then &KEY=VALUE options (the socket's path cannot hold a '&').
    std::string rest = arg.substr(q + std::strlen(kControlKey));
    const size_t amp = rest.find('&');
    spec.control_socket = rest.substr(0, amp);
    if (spec.control_socket.empty()) {
      return MakeError(ErrorCode::kInvalidArgument, "\"?control=\" names no control socket", arg);
    }
    rest = amp == std::string::npos ? "" : rest.substr(amp + 1);
    for (std::string option; !rest.empty();) {
      const size_t next = rest.find('&');
      option = rest.substr(0, next);
      rest = next == std::string::npos ? "" : rest.substr(next + 1);
      if (option == "trigger=controller") spec.triggered = true;
      else if (option == "trigger=none") spec.triggered = false;
      else {
        return MakeError(ErrorCode::kInvalidArgument,
                         "unknown sim camera option \"" + option + "\" (trigger=controller or trigger=none)",
                         arg);
      }
    }
  }
  if (spec.stack_dir.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "sim camera names no stack directory", arg);
  }
  return spec;
}

Result<std::vector<CameraInfo>> ListSimCameras(const std::filesystem::path& stack_dir) {
  std::error_code ec;
  if (!std::filesystem::exists(stack_dir, ec)) {
    return MakeError(ErrorCode::kNotFound, "no such stack directory", stack_dir.string());
  }
  ReplayCamera camera(stack_dir);
  IMPASTO_RETURN_IF_ERROR(camera.Open());
  IMPASTO_ASSIGN_OR_RETURN(CameraInfo info, camera.Describe());
  return std::vector<CameraInfo>{std::move(info)};
}

std::unique_ptr<Camera> MakeSimCamera(const std::string& arg) {
  auto spec = ParseSimCameraSpec(arg);
  if (!spec.ok()) return std::make_unique<BadSpecCamera>(spec.error());
  if (spec->control_socket.empty()) return std::make_unique<ReplayCamera>(std::move(spec->stack_dir));
  return std::make_unique<ClosedLoopCamera>(std::move(spec).value());
}

}  // namespace impasto::capture
