// impasto-vivid-check: the V4L2 backend against vivid, the kernel's virtual video test
// driver, run inside the QEMU VM that run_vivid_vm.sh boots (or on any machine with vivid
// loaded: `impasto-vivid-check /dev/video0`).  One line per check on stdout,
//   VIVID-CHECK ok|FAIL <name>: <detail>
// then the figures and one summary line the CTest wrapper parses:
//   VIVID-FIGURES frames=<n> stale_discarded=<n> sequence_gaps=<n>
//   VIVID-RESULT PASS|FAIL <passed>/<total>
// vivid's own controls (Documentation/admin-guide/media/vivid.rst) drive the cases a real
// camera chooses for itself: "Timestamp Source" (End of Frame / Start of Exposure) and
// "Percentage of Dropped Buffers".  They are found by name, not by vivid's private ids.
#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <optional>
#include <string>
#include <thread>

#include "capture/capture.h"
#include "capture/v4l2_options.h"
#include "capture/v4l2_timing.h"

namespace impasto::capture {
namespace {

struct Tally {
  int passed = 0;
  int total = 0;
  int frames = 0;
  int stale = 0;
  int gaps = 0;
};
Tally tally;

bool Check(bool ok, const std::string& name, const std::string& detail) {
  ++tally.total;
  if (ok) ++tally.passed;
  std::printf("VIVID-CHECK %s %s: %s\n", ok ? "ok" : "FAIL", name.c_str(), detail.c_str());
  std::fflush(stdout);
  return ok;
}

// A vivid control by its name ("Timestamp Source"), walking the whole control list.
std::optional<uint32_t> FindControl(int fd, const char* name) {
  v4l2_queryctrl q{};
  q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
  while (ioctl(fd, VIDIOC_QUERYCTRL, &q) == 0) {
    if (std::strcmp(reinterpret_cast<const char*>(q.name), name) == 0) return q.id;
    q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
  }
  return std::nullopt;
}

bool SetControl(int fd, uint32_t id, int32_t value) {
  v4l2_control c{id, value};
  return ioctl(fd, VIDIOC_S_CTRL, &c) == 0;
}

std::optional<int32_t> GetControl(int fd, uint32_t id) {
  v4l2_control c{id, 0};
  if (ioctl(fd, VIDIOC_G_CTRL, &c) != 0) return std::nullopt;
  return c.value;
}

void SleepMs(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

StreamRequest Small() {
  StreamRequest r;
  r.width_px = 320;  // one of vivid's webcam sizes; small, since the VM emulates the CPU
  r.height_px = 180;
  r.settings.prefer_raw = false;
  return r;
}

// Captures `n` frames with not_before = the call; checks freshness and rising sequence.
// Returns the summed stale count.
void CaptureRun(Camera& cam, const std::string& name, int n, const std::string& source) {
  int64_t last_sequence = -1;
  int stale = 0, gaps = 0, fresh = 0, rising = 0;
  std::string first_error;
  for (int i = 0; i < n; ++i) {
    FrameRequest req;
    req.timeout_ms = 5000;
    req.not_before_us = SteadyNowUs();
    Result<Frame> f = cam.Capture(req);
    if (!f.ok()) {
      if (first_error.empty()) first_error = f.error().ToString();
      continue;
    }
    ++tally.frames;
    stale += f->meta.stale_discarded;
    gaps += f->meta.sequence_gap;
    if (v4l2::CheckFreshFrame(f->meta, req.not_before_us, "vivid").ok() &&
        f->meta.start_source == source)
      ++fresh;
    else if (first_error.empty())
      first_error = "frame " + std::to_string(f->meta.sequence) + " source " +
                    f->meta.start_source + " start " + std::to_string(f->meta.exposure_start_us) +
                    " not_before " + std::to_string(req.not_before_us);
    if (f->meta.sequence > last_sequence) ++rising;
    last_sequence = f->meta.sequence;
  }
  tally.stale += stale;
  tally.gaps += gaps;
  Check(fresh == n && first_error.empty(), name + "-fresh",
        std::to_string(fresh) + "/" + std::to_string(n) + " fresh (" + source + "), " +
            std::to_string(stale) + " stale discarded, " + std::to_string(gaps) + " gaps" +
            (first_error.empty() ? "" : "; " + first_error));
  Check(rising == n, name + "-sequence",
        std::to_string(rising) + "/" + std::to_string(n) +
            " frames with a higher sequence than the last");
}

// After a pause every queued buffer is old: the frame returned must still be fresh, and the
// old ones must have been discarded (that is what the pause is for).
void DelayedCapture(Camera& cam, const std::string& name, const std::string& source) {
  SleepMs(400);  // ≥ 4 buffers' worth at vivid's 30 fps: the queue is full of old frames
  FrameRequest req;
  req.not_before_us = SteadyNowUs();
  req.timeout_ms = 5000;
  Result<Frame> f = cam.Capture(req);
  if (!Check(f.ok(), name + "-delayed", f.ok() ? "captured" : f.error().ToString())) return;
  ++tally.frames;
  tally.stale += f->meta.stale_discarded;
  tally.gaps += f->meta.sequence_gap;
  Status fresh = v4l2::CheckFreshFrame(f->meta, req.not_before_us, "vivid");
  // In requeue mode the start is unknown by design: the driver timestamp, which vivid does
  // give, shows whether the fallback really skipped every old frame.
  const bool proven = source == "requeue" ? f->meta.timestamp_us >= req.not_before_us : fresh.ok();
  Check(proven && f->meta.start_source == source && f->meta.stale_discarded >= 1,
        name + "-delayed-fresh",
        "source " + f->meta.start_source + ", start " + std::to_string(f->meta.exposure_start_us) +
            " us, stamp " + std::to_string(f->meta.timestamp_us) + " us, not_before " +
            std::to_string(req.not_before_us) + " us, " + std::to_string(f->meta.stale_discarded) +
            " stale discarded" + (fresh.ok() ? "" : "; " + fresh.error().message));
}

void LampOnInTheFuture(Camera& cam) {
  FrameRequest req;
  req.not_before_us = SteadyNowUs() + 150'000;  // "the lamp comes on in 150 ms"
  req.timeout_ms = 5000;
  Result<Frame> f = cam.Capture(req);
  if (!Check(f.ok(), "lamp-on-later", f.ok() ? "captured" : f.error().ToString())) return;
  ++tally.frames;
  tally.stale += f->meta.stale_discarded;
  Check(f->meta.exposure_start_us >= req.not_before_us, "lamp-on-later-fresh",
        "start " + std::to_string(f->meta.exposure_start_us - req.not_before_us) +
            " us after lamp-on, " + std::to_string(f->meta.stale_discarded) + " stale discarded");
}

void TimeoutNamesTheDevice(Camera& cam, const std::string& device) {
  FrameRequest req;
  req.not_before_us = SteadyNowUs() + 60'000'000;  // a lamp that never comes on in time
  req.timeout_ms = 300;
  Result<Frame> f = cam.Capture(req);
  const bool ok = !f.ok() && f.error().code == ErrorCode::kTimeout && f.error().where == device &&
                  f.error().message.find("stale frames discarded") != std::string::npos;
  Check(ok, "timeout", f.ok() ? "returned a frame" : f.error().ToString());
}

void TimestampCases(const std::string& device, int fd, uint32_t tstamp_src) {
  for (int soe = 1; soe >= 0; --soe) {
    const std::string mode = soe ? "soe" : "eof";
    SetControl(fd, tstamp_src, soe);
    StreamRequest r = Small();
    r.settings.analogue_gain = 80;  // vivid "Gain" runs 0..255, auto by default
    auto cam = MakeV4l2Camera(device, r);
    Status s = cam->Open();
    if (!Check(s.ok(), mode + "-open", s.ok() ? "opened" : s.error().ToString())) continue;
    if (soe) {
      auto info = cam->Describe();
      const std::string notes = info.ok() && !info->notes.empty() ? info->notes[0] : "";
      Check(notes.find("V4L2_CID_EXPOSURE_ABSOLUTE") != std::string::npos, "exposure-unknown-noted",
            notes.empty() ? "no note" : notes);
      const auto autogain = GetControl(fd, V4L2_CID_AUTOGAIN);
      const auto gain = GetControl(fd, V4L2_CID_GAIN);
      Check(autogain == 0 && gain == 80, "gain-fixed",
            "autogain " + std::to_string(autogain.value_or(-1)) + ", gain " +
                std::to_string(gain.value_or(-1)));
    }
    const std::string source = soe ? "driver" : "driver-eof";
    CaptureRun(*cam, mode, 8, source);
    DelayedCapture(*cam, mode, source);
    if (soe) {
      LampOnInTheFuture(*cam);
      TimeoutNamesTheDevice(*cam, device);
      Result<Frame> f = cam->Capture({});
      Check(f.ok() && f->meta.analogue_gain == 80 && f->meta.exposure_us == 0 &&
                f->meta.pixel_format == "RGB3" && f->image.width() == 320,
            "meta",
            f.ok() ? "gain " + std::to_string(f->meta.analogue_gain) + ", exposure " +
                         std::to_string(f->meta.exposure_us) + " us, format " +
                         f->meta.pixel_format + ", " + std::to_string(f->image.width()) + "x" +
                         std::to_string(f->image.height())
                   : f.error().ToString());
    }
  }
}

void DroppedFrames(const std::string& device, int fd, uint32_t perc_dropped) {
  SetControl(fd, perc_dropped, 50);
  auto cam = MakeV4l2Camera(device, Small());
  Status s = cam->Open();
  if (Check(s.ok(), "drops-open", s.ok() ? "opened" : s.error().ToString())) {
    int gaps = 0, fresh = 0;
    const int n = 12;
    for (int i = 0; i < n; ++i) {
      FrameRequest req;
      req.not_before_us = SteadyNowUs();
      Result<Frame> f = cam->Capture(req);
      if (!f.ok()) continue;
      ++tally.frames;
      tally.stale += f->meta.stale_discarded;
      gaps += f->meta.sequence_gap;
      if (v4l2::CheckFreshFrame(f->meta, req.not_before_us, "vivid").ok()) ++fresh;
    }
    tally.gaps += gaps;
    // 50 % drops over 12 frames: the chance of no gap at all is below 0.5^12.
    Check(gaps > 0 && fresh == n, "drops-counted",
          std::to_string(gaps) + " frames dropped by vivid counted, " + std::to_string(fresh) +
              "/" + std::to_string(n) + " fresh");
  }
  SetControl(fd, perc_dropped, 0);
}

void RequeueFallback(const std::string& device, int fd, uint32_t tstamp_src) {
  SetControl(fd, tstamp_src, 1);  // SOE stamps, ignored by the camera, used as the referee
  v4l2::Options o;
  o.trust_timestamps = false;
  auto cam = v4l2::MakeCamera(device, Small(), o);
  Status s = cam->Open();
  if (!Check(s.ok(), "requeue-open", s.ok() ? "opened" : s.error().ToString())) return;
  DelayedCapture(*cam, "requeue", "requeue");
  DelayedCapture(*cam, "requeue2", "requeue");
}

void RawFormats(const std::string& device) {
  const std::pair<uint32_t, const char*> raw[] = {{V4L2_PIX_FMT_SRGGB8, "SRGGB8"},
                                                  {V4L2_PIX_FMT_SGRBG10, "SGRBG10"},
                                                  {V4L2_PIX_FMT_SBGGR12, "SBGGR12"},
                                                  {V4L2_PIX_FMT_SGBRG16, "SGBRG16"}};
  for (const auto& [fourcc, name] : raw) {
    v4l2::Options o;
    o.formats = {fourcc};
    auto cam = v4l2::MakeCamera(device, Small(), o);
    Status s = cam->Open();
    if (!s.ok()) {
      // vivid's format list depends on the kernel version: say so, do not fail.
      std::printf("VIVID-NOTE %s not offered here: %s\n", name, s.error().ToString().c_str());
      continue;
    }
    Result<Frame> f = cam->Capture({});
    bool ok = f.ok() && f->meta.pixel_format == name && f->image.channels() == 3 &&
              f->image.width() == 320 && f->image.height() == 180;
    if (ok) ++tally.frames;
    Check(ok, std::string("raw-") + name,
          f.ok() ? f->meta.pixel_format + " " + std::to_string(f->image.width()) + "x" +
                       std::to_string(f->image.height()) + " demosaiced"
                 : f.error().ToString());
  }
  // prefer_raw with no format forced: the deepest Bayer vivid offers.
  StreamRequest r = Small();
  r.settings.prefer_raw = true;
  auto cam = MakeV4l2Camera(device, r);
  Status s = cam->Open();
  Result<Frame> f = s.ok() ? cam->Capture({}) : Result<Frame>(s.error());
  Check(f.ok() && f->meta.pixel_format[0] == 'S', "prefer-raw",
        f.ok() ? "chose " + f->meta.pixel_format : f.error().ToString());
}

void Refusals(const std::string& device) {
  v4l2::Options o;
  o.formats = {V4L2_PIX_FMT_MJPEG};
  auto cam = v4l2::MakeCamera(device, Small(), o);
  Status s = cam->Open();
  Check(!s.ok() && s.error().code == ErrorCode::kUnsupported && s.error().where == device &&
            s.error().message.find("MJPG") != std::string::npos,
        "bad-format-refused", s.ok() ? "opened" : s.error().ToString());
  StreamRequest r = Small();
  r.settings.exposure_us = 10000;  // vivid has no exposure control to hold it
  auto cam2 = MakeV4l2Camera(device, r);
  Status s2 = cam2->Open();
  Check(!s2.ok() && s2.error().code == ErrorCode::kUnsupported &&
            s2.error().message.find("V4L2_CID_EXPOSURE_ABSOLUTE") != std::string::npos,
        "unsettable-exposure-refused", s2.ok() ? "opened" : s2.error().ToString());
  StreamRequest r3 = Small();
  r3.settings.analogue_gain = 1000;  // above vivid's 0..255
  auto cam3 = MakeV4l2Camera(device, r3);
  Status s3 = cam3->Open();
  Check(!s3.ok() && s3.error().code == ErrorCode::kOutOfRange, "gain-out-of-range-refused",
        s3.ok() ? "opened" : s3.error().ToString());
}

int Run(const std::string& device) {
  const int fd = open(device.c_str(), O_RDWR | O_NONBLOCK);
  if (!Check(fd >= 0, "device",
             device + (fd >= 0 ? " opened" : ": " + std::string(std::strerror(errno)))))
    return 1;
  const auto tstamp_src = FindControl(fd, "Timestamp Source");
  const auto perc_dropped = FindControl(fd, "Percentage of Dropped Buffers");
  Check(tstamp_src && perc_dropped, "vivid-controls",
        std::string("Timestamp Source ") + (tstamp_src ? "found" : "missing") +
            ", Percentage of Dropped Buffers " + (perc_dropped ? "found" : "missing"));
  if (tstamp_src) TimestampCases(device, fd, *tstamp_src);
  if (perc_dropped) DroppedFrames(device, fd, *perc_dropped);
  if (tstamp_src) RequeueFallback(device, fd, *tstamp_src);
  RawFormats(device);
  Refusals(device);
  close(fd);
  std::printf("VIVID-FIGURES frames=%d stale_discarded=%d sequence_gaps=%d\n", tally.frames,
              tally.stale, tally.gaps);
  const bool pass = tally.passed == tally.total;
  std::printf("VIVID-RESULT %s %d/%d\n", pass ? "PASS" : "FAIL", tally.passed, tally.total);
  return pass ? 0 : 1;
}

}  // namespace
}  // namespace impasto::capture

int main(int argc, char** argv) {
  return impasto::capture::Run(argc > 1 ? argv[1] : "/dev/video0");
}
