// The closed-loop simulated camera ("sim:DIR?control=SOCKET"): the frame follows the lamps the
// controller reports lit, against a fake control socket that answers `get` with a chosen
// line.  Every frame test is built so that in-order replay (the old behaviour, which let a
// job label AZ045's frame AZ090 and pass) fails it: the first frame replay would give is
// never the expected one.
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>

#include "capture/capture.h"
#include "imaging/stack_io.h"
#include "imaging/test_util.h"

namespace impasto::capture {
namespace {

namespace fs = std::filesystem;
using imaging::ImageU16;

// A stand-in for impasto-fw-sim's control socket: one `get` per connection, answered with
// reply() (or not at all when silent), as the simulator answers one line per command.
class FakeController {
 public:
  explicit FakeController(fs::path path) : path_(std::move(path)) {
    listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path_.c_str());
    listening_ = ::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                 ::listen(listen_fd_, 8) == 0;
    thread_ = std::thread([this] { Serve(); });
  }
  ~FakeController() {
    stop_ = true;
    thread_.join();
    ::close(listen_fd_);
  }

  bool listening() const { return listening_; }
  const fs::path& path() const { return path_; }
  void SetReply(std::string line) {
    std::lock_guard<std::mutex> lock(mu_);
    reply_ = std::move(line);
  }
  void SetSilent(bool silent) { silent_ = silent; }
  int gets() const { return gets_; }

 private:
  void Serve() {
    while (!stop_) {
      pollfd p{listen_fd_, POLLIN, 0};
      if (::poll(&p, 1, 10) <= 0) continue;
      const int fd = ::accept(listen_fd_, nullptr, nullptr);
      if (fd < 0) continue;
      std::string line;
      char ch;
      while (!stop_) {
        pollfd q{fd, POLLIN, 0};
        if (::poll(&q, 1, 10) <= 0) continue;
        if (::read(fd, &ch, 1) != 1 || ch == '\n') break;
        line += ch;
      }
      if (line == "get") {
        ++gets_;
        std::string reply;
        {
          std::lock_guard<std::mutex> lock(mu_);
          reply = reply_ + "\n";
        }
        if (!silent_) (void)::send(fd, reply.data(), reply.size(), MSG_NOSIGNAL);
        // Silent: hold the connection until the client gives up.
        while (silent_ && !stop_) {
          pollfd q{fd, POLLIN, 0};
          if (::poll(&q, 1, 10) > 0 && ::read(fd, &ch, 1) <= 0) break;
        }
      }
      ::close(fd);
    }
  }

  fs::path path_;
  int listen_fd_ = -1;
  bool listening_ = false;
  std::thread thread_;
  std::mutex mu_;
  std::string reply_ = "lamps=0x000 lit=0x000";
  std::atomic<bool> silent_{false};
  std::atomic<bool> stop_{false};
  std::atomic<int> gets_{0};
};

// A `get` line as impasto-fw-sim prints it, with the given commanded and lit masks.
std::string GetLine(unsigned lamps, unsigned lit) {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "lamps=0x%03X trigger=0 door=0 state=2 reason=0 pulses=0 writes=3 relay=1 "
                "current=6250 stuck=0x000 hung=0 drop=0 dup=0 reorder=0 corrupt=0 lit=0x%03X "
                "power=1 tx_dropped=0",
                lamps, lit);
  return buf;
}

// Five lamp frames and a dark, 4x3 RGB.  Sample (x, y, c) of lamp frame i is
// dark + 1000 (i + 1) + 100 c + 10 y + x and the dark is 50 + 3x + y, so every frame, and
// a dark added or subtracted once too often, differs everywhere.
uint16_t DarkValue(int x, int y) { return static_cast<uint16_t>(50 + 3 * x + y); }
imaging::Stack FiveLampStack(bool with_dark = true, double black_level = 0.0) {
  imaging::Stack s;
  for (int i = 0; i < 5; ++i) {
    imaging::Frame f;
    f.image = ImageU16(4, 3, 3);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 4; ++x)
        for (int c = 0; c < 3; ++c)
          f.image.at(x, y, c) = static_cast<uint16_t>(DarkValue(x, y) + 1000 * (i + 1) + 100 * c + 10 * y + x);
    f.lamp.name = "AZ" + std::to_string(45 * i);
    const double az = i * M_PI / 2.5, zen = M_PI / 4;
    f.lamp.direction = {std::sin(zen) * std::cos(az), std::sin(zen) * std::sin(az), std::cos(zen)};
    s.frames.push_back(std::move(f));
  }
  if (with_dark) {
    ImageU16 dark(4, 3, 3);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 4; ++x)
        for (int c = 0; c < 3; ++c) dark.at(x, y, c) = DarkValue(x, y);
    s.dark = dark;
  }
  s.black_level = black_level;
  return s;
}

// "frame differs at sample k" naming the first difference, or "" when equal.
std::string Diff(const ImageU16& got, const ImageU16& want) {
  if (!got.SameShape(want)) {
    return "shape " + std::to_string(got.width()) + "x" + std::to_string(got.height()) + "x" +
           std::to_string(got.channels()) + ", want " + std::to_string(want.width()) + "x" +
           std::to_string(want.height()) + "x" + std::to_string(want.channels());
  }
  for (size_t k = 0; k < got.sample_count(); ++k) {
    if (got.data()[k] != want.data()[k]) {
      return "sample " + std::to_string(k) + " is " + std::to_string(got.data()[k]) + ", want " +
             std::to_string(want.data()[k]);
    }
  }
  return "";
}

class ClosedLoopSimCamera : public ::testing::Test {
 protected:
  void SetUp() override { WriteTheStack(FiveLampStack()); }

  void WriteTheStack(const imaging::Stack& s) {
    stack_ = s;
    ASSERT_TRUE(imaging::WriteStack(stack_, stack_dir()).ok());
  }
  fs::path stack_dir() const { return dir_.path() / "stack"; }
  fs::path socket_path() const { return dir_.path() / "ctl.sock"; }
  std::string Spec() const { return stack_dir().string() + "?control=" + socket_path().string(); }

  // Opens a closed-loop camera on the fake controller answering `reply`.
  std::unique_ptr<Camera> OpenCamera(const std::string& reply) {
    controller_.SetReply(reply);
    auto cam = MakeSimCamera(Spec());
    Status s = cam->Open();
    EXPECT_TRUE(s.ok()) << s.error().ToString();
    return cam;
  }

  imaging::testing_util::TempDir dir_{"capture_closed_loop"};
  FakeController controller_{socket_path()};
  imaging::Stack stack_;
};

TEST_F(ClosedLoopSimCamera, LampThreeLitGivesStackFrameThreeExactly) {
  ASSERT_TRUE(controller_.listening());
  auto cam = OpenCamera(GetLine(0x008, 0x008));
  auto frame = cam->CaptureFrame(1000);
  ASSERT_TRUE(frame.ok()) << frame.error().ToString();
  EXPECT_EQ(Diff(*frame, stack_.frames[3].image), "");
  EXPECT_EQ(controller_.gets(), 1);
}

TEST_F(ClosedLoopSimCamera, NothingLitGivesTheDarkFrame) {
  auto cam = OpenCamera(GetLine(0x000, 0x000));
  auto frame = cam->CaptureFrame(1000);
  ASSERT_TRUE(frame.ok()) << frame.error().ToString();
  EXPECT_EQ(Diff(*frame, *stack_.dark), "");
}

TEST_F(ClosedLoopSimCamera, NothingLitWithoutADarkFrameGivesTheBlackLevel) {
  imaging::testing_util::TempDir other("capture_closed_loop_nodark");
  ASSERT_TRUE(imaging::WriteStack(FiveLampStack(/*with_dark=*/false, /*black_level=*/64.0), other.path()).ok());
  controller_.SetReply(GetLine(0, 0));
  auto cam = MakeSimCamera(other.path().string() + "?control=" + socket_path().string());
  ASSERT_TRUE(cam->Open().ok());
  auto frame = cam->CaptureFrame(1000);
  ASSERT_TRUE(frame.ok()) << frame.error().ToString();
  EXPECT_EQ(Diff(*frame, ImageU16(4, 3, 3, 64)), "");
}

TEST_F(ClosedLoopSimCamera, TwoLampsLitGiveTheirSumMinusOneDark) {
  auto cam = OpenCamera(GetLine(0x006, 0x006));
  auto frame = cam->CaptureFrame(1000);
  ASSERT_TRUE(frame.ok()) << frame.error().ToString();
  ImageU16 want(4, 3, 3);
  for (size_t k = 0; k < want.sample_count(); ++k) {
    want.data()[k] = static_cast<uint16_t>(stack_.frames[1].image.data()[k] + stack_.frames[2].image.data()[k] -
                                           stack_.dark->data()[k]);
  }
  EXPECT_EQ(Diff(*frame, want), "");
}

TEST_F(ClosedLoopSimCamera, ThreeBrightLampsSaturateAt65535) {
  imaging::Stack bright = FiveLampStack();
  for (auto& f : bright.frames)
    for (uint16_t& v : f.image.samples()) v = static_cast<uint16_t>(v + 30000);
  WriteTheStack(bright);
  auto cam = OpenCamera(GetLine(0x013, 0x013));
  auto frame = cam->CaptureFrame(1000);
  ASSERT_TRUE(frame.ok()) << frame.error().ToString();
  EXPECT_EQ(Diff(*frame, ImageU16(4, 3, 3, 65535)), "");
}

TEST_F(ClosedLoopSimCamera, LitBitWithoutAFrameIsNotFoundNamingTheBitAndTheStack) {
  auto cam = OpenCamera(GetLine(0x101, 0x101));  // lamp 8: the stack has lamps 0-4
  auto frame = cam->CaptureFrame(1000);
  ASSERT_FALSE(frame.ok()) << "a lamp the stack has no frame for must not give a frame";
  EXPECT_EQ(frame.error().code, ErrorCode::kNotFound);
  EXPECT_EQ(frame.error().where, stack_dir().string());
  EXPECT_NE(frame.error().message.find("lamp bit 8"), std::string::npos) << frame.error().message;
}

TEST_F(ClosedLoopSimCamera, UnreachableControllerIsADeviceErrorNamingTheSocket) {
  const fs::path nowhere = dir_.path() / "no-controller.sock";
  auto cam = MakeSimCamera(stack_dir().string() + "?control=" + nowhere.string());
  ASSERT_TRUE(cam->Open().ok());
  auto frame = cam->CaptureFrame(1000);
  ASSERT_FALSE(frame.ok()) << "with no controller to ask there is no frame to give";
  EXPECT_EQ(frame.error().code, ErrorCode::kDevice);
  EXPECT_EQ(frame.error().where, nowhere.string());
  EXPECT_NE(frame.error().ToString().find(nowhere.string()), std::string::npos);
}

TEST_F(ClosedLoopSimCamera, PhysicallyLitWinsOverCommanded) {
  // Lamp 0 commanded, lamp 3 stuck on: the camera sees both.
  auto cam = OpenCamera(GetLine(0x001, 0x009));
  auto frame = cam->CaptureFrame(1000);
  ASSERT_TRUE(frame.ok()) << frame.error().ToString();
  ImageU16 want(4, 3, 3);
  for (size_t k = 0; k < want.sample_count(); ++k) {
    want.data()[k] = static_cast<uint16_t>(stack_.frames[0].image.data()[k] + stack_.frames[3].image.data()[k] -
                                           stack_.dark->data()[k]);
  }
  EXPECT_EQ(Diff(*frame, want), "");
}

TEST_F(ClosedLoopSimCamera, CommandedLampsAreUsedWhenTheControllerReportsNoLit) {
  auto cam = OpenCamera("lamps=0x004 trigger=0 door=0");
  auto frame = cam->CaptureFrame(1000);
  ASSERT_TRUE(frame.ok()) << frame.error().ToString();
  EXPECT_EQ(Diff(*frame, stack_.frames[2].image), "");
}

TEST_F(ClosedLoopSimCamera, EachCaptureAsksTheControllerAndFollowsIt) {
  // Out of stack order, a repeat and a dark in between: what a sequencing bug would produce,
  // so each frame must come from the lamp lit at that capture.
  auto cam = OpenCamera(GetLine(0, 0));
  const unsigned bits[] = {4, 1, 99, 1, 0};  // 99: nothing lit
  for (size_t n = 0; n < std::size(bits); ++n) {
    const unsigned mask = bits[n] == 99 ? 0 : 1u << bits[n];
    controller_.SetReply(GetLine(mask, mask));
    auto frame = cam->CaptureFrame(1000);
    ASSERT_TRUE(frame.ok()) << frame.error().ToString();
    const ImageU16& want = bits[n] == 99 ? *stack_.dark : stack_.frames[bits[n]].image;
    EXPECT_EQ(Diff(*frame, want), "") << "capture " << n;
    EXPECT_EQ(controller_.gets(), static_cast<int>(n + 1));
  }
}

TEST_F(ClosedLoopSimCamera, ReadsAFrameOnlyWhenItsLampIsFirstLitAndKeepsIt) {
  // Frame 4 (lamp bit 3) gone before Open: Open reads only the first frame and the dark.
  fs::remove(stack_dir() / "frames" / "004.png");
  auto cam = OpenCamera(GetLine(0x002, 0x002));
  auto first = cam->CaptureFrame(1000);
  ASSERT_TRUE(first.ok()) << first.error().ToString();
  EXPECT_EQ(Diff(*first, stack_.frames[1].image), "");
  // Read once: lamp 1 again after its file is gone still gives its frame.
  fs::remove(stack_dir() / "frames" / "002.png");
  auto again = cam->CaptureFrame(1000);
  ASSERT_TRUE(again.ok()) << again.error().ToString();
  EXPECT_EQ(Diff(*again, stack_.frames[1].image), "");
  // The missing file shows when its lamp is lit, naming the bit and the file.
  controller_.SetReply(GetLine(0x008, 0x008));
  auto missing = cam->CaptureFrame(1000);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("lamp bit 3"), std::string::npos) << missing.error().message;
  EXPECT_NE(missing.error().message.find("004.png"), std::string::npos) << missing.error().message;
}

TEST_F(ClosedLoopSimCamera, ControllerThatNeverAnswersTimesOut) {
  auto cam = OpenCamera(GetLine(0x001, 0x001));
  controller_.SetSilent(true);
  auto frame = cam->CaptureFrame(50);
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.error().code, ErrorCode::kTimeout);
  EXPECT_EQ(frame.error().where, socket_path().string());
}

TEST_F(ClosedLoopSimCamera, AnswerWithoutALampMaskIsAProtocolError) {
  auto cam = OpenCamera("trigger=0 door=0");
  auto frame = cam->CaptureFrame(1000);
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.error().code, ErrorCode::kProtocol);
  controller_.SetReply("lamps=0x001 lit=banana");
  frame = cam->CaptureFrame(1000);
  ASSERT_FALSE(frame.ok());
  EXPECT_NE(frame.error().message.find("lit=banana"), std::string::npos) << frame.error().message;
}

// A `get` line of a simulator with a camera on its trigger output: `pulses` edges so far, the
// last with `trig_lit` lit at tick `trig_ticks`; `lit` is what is lit now.
std::string TriggerLine(unsigned lit, unsigned pulses, unsigned trig_lit, uint32_t trig_ticks) {
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "lamps=0x%03X trigger=0 door=0 state=2 reason=0 pulses=%u writes=3 relay=1 "
                "current=6250 stuck=0x000 hung=0 drop=0 dup=0 reorder=0 corrupt=0 lit=0x%03X "
                "power=1 tx_dropped=0 trig_lit=0x%03X trig_ticks=%u xsync_skip=0",
                lit, pulses, lit, trig_lit, trig_ticks);
  return buf;
}

uint32_t TicksAt(int64_t host_us) { return static_cast<uint32_t>(static_cast<uint64_t>(host_us)); }

class TriggeredSimCamera : public ClosedLoopSimCamera {
 protected:
  std::unique_ptr<Camera> OpenTriggered(const std::string& reply) {
    controller_.SetReply(reply);
    auto cam = MakeSimCamera(Spec() + "&trigger=controller");
    Status s = cam->Open();
    EXPECT_TRUE(s.ok()) << s.error().ToString();
    return cam;
  }
  // Polls until the camera has read the controller `n` times (it is waiting), 5 s at most.
  bool WaitForGets(int n) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (controller_.gets() < n) {
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return true;
  }
};

// Lamp bit 0 is lit at the call, bit 1 at the trigger edge, bit 3 when the camera reads the
// edge: only bit 1's frame is right.  A free-running closed loop would give bit 0's (or 3's),
// and an edge that had already fired before the call (pulses 7, bit 2) must not count.
TEST_F(TriggeredSimCamera, RendersTheLampsLitAtTheTriggerNotAtTheCall) {
  auto cam = OpenTriggered(TriggerLine(0x001, 7, 0x004, TicksAt(SteadyNowUs() - 50000)));
  const int64_t t_call = SteadyNowUs();
  Result<Frame> frame = MakeError(ErrorCode::kInternal, "not run");
  std::thread capture([&] {
    FrameRequest r;
    r.timeout_ms = 5000;
    frame = cam->Capture(r);
  });
  ASSERT_TRUE(WaitForGets(3)) << "the camera does not poll the trigger count";
  const int64_t t_edge = SteadyNowUs();
  controller_.SetReply(TriggerLine(0x008, 8, 0x002, TicksAt(t_edge)));
  capture.join();
  ASSERT_TRUE(frame.ok()) << frame.error().ToString();
  EXPECT_EQ(Diff(frame->image, stack_.frames[1].image), "");
  EXPECT_EQ(frame->meta.sequence, 8);
  EXPECT_EQ(frame->meta.start_source, "trigger");
  // The edge's host time comes back from its 32-bit tick exactly (same clock, same host).
  EXPECT_EQ(frame->meta.exposure_start_us, t_edge);
  EXPECT_GT(frame->meta.exposure_start_us, t_call);
}

TEST_F(TriggeredSimCamera, NoTriggerWithinTheTimeoutIsATimeoutNamingTheSocket) {
  auto cam = OpenTriggered(TriggerLine(0x001, 3, 0x001, 0));
  FrameRequest r;
  r.timeout_ms = 150;
  const auto t0 = std::chrono::steady_clock::now();
  auto frame = cam->Capture(r);
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.error().code, ErrorCode::kTimeout);
  EXPECT_EQ(frame.error().where, socket_path().string());
  EXPECT_NE(frame.error().message.find("no trigger pulse"), std::string::npos) << frame.error().message;
  // Not before the timeout; 5 s is a bound for a loaded machine, not a measurement.
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(150));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
}

TEST_F(TriggeredSimCamera, AnEdgeBeforeNotBeforeIsDiscardedAsStale) {
  auto cam = OpenTriggered(TriggerLine(0x000, 1, 0x000, 0));
  Result<Frame> frame = MakeError(ErrorCode::kInternal, "not run");
  const int64_t not_before = SteadyNowUs();
  std::thread capture([&] {
    FrameRequest r;
    r.timeout_ms = 300;
    r.not_before_us = not_before;
    frame = cam->Capture(r);
  });
  ASSERT_TRUE(WaitForGets(2));
  controller_.SetReply(TriggerLine(0x001, 2, 0x001, TicksAt(not_before - 20000)));  // 20 ms early
  capture.join();
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.error().code, ErrorCode::kTimeout);
  EXPECT_NE(frame.error().message.find("1 stale edge"), std::string::npos) << frame.error().message;
}

TEST_F(TriggeredSimCamera, TwoEdgesBetweenReadsIsAnErrorNotAGuess) {
  auto cam = OpenTriggered(TriggerLine(0x000, 4, 0x000, 0));
  Result<Frame> frame = MakeError(ErrorCode::kInternal, "not run");
  std::thread capture([&] {
    FrameRequest r;
    r.timeout_ms = 5000;
    frame = cam->Capture(r);
  });
  ASSERT_TRUE(WaitForGets(2));
  controller_.SetReply(TriggerLine(0x002, 6, 0x002, TicksAt(SteadyNowUs())));
  capture.join();
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.error().code, ErrorCode::kDevice);
  EXPECT_NE(frame.error().message.find("2 trigger pulses"), std::string::npos) << frame.error().message;
}

TEST_F(TriggeredSimCamera, SimulatorWithoutTriggerFieldsIsAProtocolError) {
  auto cam = OpenTriggered(GetLine(0x001, 0x001));
  auto frame = cam->CaptureFrame(500);
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.error().code, ErrorCode::kProtocol);
  EXPECT_NE(frame.error().message.find("trig_lit"), std::string::npos) << frame.error().message;
}

TEST(SimCameraSpec, TriggerOptionFollowsTheSocketAndUnknownOptionsAreRefused) {
  auto spec = ParseSimCameraSpec("/srv/st?ck?control=/run/fw.sock&trigger=controller");
  ASSERT_TRUE(spec.ok()) << spec.error().ToString();
  EXPECT_EQ(spec->stack_dir, "/srv/st?ck");
  EXPECT_EQ(spec->control_socket, "/run/fw.sock");
  EXPECT_TRUE(spec->triggered);
  auto plain = ParseSimCameraSpec("/srv/stack?control=/run/fw.sock");
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(plain->triggered);
  auto bad = ParseSimCameraSpec("/srv/stack?control=/run/fw.sock&trigger=host");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(bad.error().message.find("trigger=host"), std::string::npos) << bad.error().message;
}

TEST(SimCameraSpec, ControlSuffixSplitsOffTheSocket) {
  auto spec = ParseSimCameraSpec("/srv/stack?control=/run/fw.sock");
  ASSERT_TRUE(spec.ok());
  EXPECT_EQ(spec->stack_dir, "/srv/stack");
  EXPECT_EQ(spec->control_socket, "/run/fw.sock");

  auto plain = ParseSimCameraSpec("/srv/what?stack");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->stack_dir, "/srv/what?stack") << "a '?' without control= is part of the directory";
  EXPECT_TRUE(plain->control_socket.empty());

  for (const char* bad : {"/srv/stack?control=", "?control=/run/fw.sock", ""}) {
    auto r = ParseSimCameraSpec(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
    EXPECT_EQ(r.error().where, bad);
    Status open = MakeSimCamera(bad)->Open();
    ASSERT_FALSE(open.ok()) << bad;
    EXPECT_EQ(open.error().where, bad);
  }
}

}  // namespace
}  // namespace impasto::capture
