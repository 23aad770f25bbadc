// The booth's door switch wired to the host (docs/daemon.md "Door, status light, trigger"):
// impastod with `gpio` on the file-backed fake chip ("fake:DIR", io/gpio_lines.h), whose door
// line the test sets from outside the daemon's process.  What the lamps did is read from the
// controller simulator (`get` on its control socket), never from the daemon.
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>

#include "daemon_fixture.h"
#include "io/modbus_panel.h"

namespace impasto::daemon_test {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;
using Regs = std::array<uint16_t, 10>;

// Active low: low = open (the door's switch pulls the line to ground when it opens).
constexpr unsigned kDoorLine = 17;
constexpr unsigned kLightLine = 27;  // active high
constexpr uint16_t kDoorOpenState = static_cast<uint16_t>(io::BoothState::kDoorOpen);
// AZ090 is bundle (and rig) lamp 3.  Its long settle keeps it lit for 3 s, so a lamp found
// dark well before that was switched off by the door, not by the end of its step.
constexpr unsigned kAz090Mask = 1u << 3;
constexpr int kAz090SettleMs = 3000;

class DoorTest : public BoothTest {
 protected:
  void SetUp() override {
    BoothTest::SetUp();
    if (HasFatalFailure()) return;
    gpio_ = dir_ / "gpio";
    fs::create_directories(gpio_);
    SetDoor(false);
  }

  // The door as the switch would present it: active low, so open = "0".
  void SetDoor(bool open) {
    const fs::path tmp = gpio_ / ".door.tmp";
    std::ofstream(tmp) << (open ? "0\n" : "1\n");
    fs::rename(tmp, gpio_ / std::to_string(kDoorLine));
  }

  // The configuration's gpio section plus `extra` (top-level keys, e.g. lamp timings).
  nlohmann::json Config(int open_limit_s = 600,
                        const nlohmann::json& extra = nlohmann::json::object()) {
    nlohmann::json c = {
        {"gpio", {{"chip", "fake:" + gpio_.string()}, {"poll_ms", 5},
                  {"door", {{"line", kDoorLine}, {"active_low", true}, {"debounce_ms", 20},
                            {"open_limit_s", open_limit_s}}},
                  {"light", {{"line", kLightLine}}}}}};
    c.update(extra);
    return c;
  }
  static nlohmann::json LongAz090() {
    return {{"lamps", {{"default", {{"settle_ms", 60}, {"exposure_ms", 30}}},
                       {"AZ090", {{"settle_ms", kAz090SettleMs}}}}}};
  }

  // The light line's log: (MonotonicUs, level) per write.
  std::vector<std::pair<int64_t, int>> LightLog() {
    std::ifstream in(gpio_ / (std::to_string(kLightLine) + ".log"));
    std::vector<std::pair<int64_t, int>> out;
    int64_t t = 0;
    int level = 0;
    while (in >> t >> level) out.emplace_back(t, level);
    return out;
  }
  std::string LightLevel() {
    std::ifstream in(gpio_ / std::to_string(kLightLine));
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

  // Waits until the sim lights exactly `mask`.
  bool WaitLamps(unsigned mask, milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (SimLamps() == mask) return true;
      std::this_thread::sleep_for(milliseconds(2));
    }
    return false;
  }

  // Opens the door while AZ090 is lit and returns how long the sim took to show every lamp
  // off, in ms (-1 when it never did within 2 s).
  double OpenDoorUnderAz090() {
    EXPECT_TRUE(WaitLamps(kAz090Mask, milliseconds(30000))) << DaemonLog();
    std::this_thread::sleep_for(milliseconds(100));  // well inside its 3 s settle
    EXPECT_EQ(SimLamps(), kAz090Mask) << "still lit just before the door opens";
    const auto t0 = std::chrono::steady_clock::now();
    SetDoor(true);
    if (!WaitLamps(0, milliseconds(2000))) return -1.0;
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  fs::path gpio_;
};

// The door opened during a lamp's step: the sim shows every lamp off within a fraction of the
// step, the panel shows door open, nothing lights or is saved while it stays open, and once
// it closes the spoilt frame is retaken and the job completes with all nine frames.
TEST_F(DoorTest, DoorOpenedMidCaptureDarkensTheLampsHoldsAndRetakesTheFrame) {
  ASSERT_TRUE(StartDaemon(Config(600, LongAz090())));
  DropJob("door");
  const double latency_ms = OpenDoorUnderAz090();
  ASSERT_GE(latency_ms, 0.0) << "the lamp stayed lit with the door open\n" << DaemonLog();
  std::printf("door open -> every lamp off (sim): %.1f ms\n", latency_ms);
  RecordProperty("lamp_off_latency_ms", std::to_string(latency_ms));
  // The lamp would otherwise stay lit for the rest of its 3 s settle.  Expected: the 20 ms
  // debounce, up to a 5 ms poll, one controller round trip; the bound leaves room for a
  // loaded 2-core machine and still lies far below the step's own end.
  EXPECT_LT(latency_ms, 1000.0);
  ASSERT_TRUE(PollPanel([](const Regs& r) { return r[io::kRegBoothState] == kDoorOpenState; },
                        milliseconds(2000)))
      << "booth_state " << regs_[io::kRegBoothState];
  // Held: for 1.5 s with the door open no lamp lights and no frame is saved.
  const size_t saved = JournalEvents("frame_saved", "door").size();
  const auto end = std::chrono::steady_clock::now() + milliseconds(1500);
  while (std::chrono::steady_clock::now() < end) {
    ASSERT_EQ(SimLamps(), 0u) << "a lamp lit while the door was open";
    std::this_thread::sleep_for(milliseconds(20));
  }
  EXPECT_EQ(JournalEvents("frame_saved", "door").size(), saved);
  EXPECT_EQ(JournalEvents("door_opened").size(), 1u);
  bool door_invalidated = false;
  for (const auto& e : JournalEvents("frame_invalidated", "door")) {
    door_invalidated |= e.value("cause", "").find("door") != std::string::npos &&
                        e.value("frame", "").find("AZ090") != std::string::npos;
  }
  EXPECT_TRUE(door_invalidated) << "the AZ090 frame the door spoilt is invalidated";
  SetDoor(false);
  bool ok = false;
  nlohmann::json r = WaitResult("door", milliseconds(60000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_TRUE(ok) << r.dump(2);
  EXPECT_EQ(JournalEvents("frame_saved", "door").size(), 9u) << "all nine frames, AZ090 retaken";
  EXPECT_EQ(JournalEvents("door_closed").size(), 1u);
  EXPECT_EQ(SimLamps(), 0u);
}

// Open while idle: no job is claimed until it closes; the light blinks at 4 Hz meanwhile, is
// steady when idle, and goes dark when the daemon stops.
TEST_F(DoorTest, DoorOpenWhileIdleHoldsTheQueueAndTheLightShowsIt) {
  ASSERT_TRUE(StartDaemon(Config()));
  ASSERT_TRUE(
      PollPanel([](const Regs& r) { return r[io::kRegBoothState] == 0; }, milliseconds(5000)));
  std::this_thread::sleep_for(milliseconds(600));
  const auto idle = LightLog();
  ASSERT_FALSE(idle.empty());
  EXPECT_EQ(idle.back().second, 1) << "idle: lit";
  EXPECT_LE(idle.size(), 2u) << "idle: steady (its opening write and one switch-on at most)";
  SetDoor(true);
  ASSERT_TRUE(PollPanel([](const Regs& r) { return r[io::kRegBoothState] == kDoorOpenState; },
                        milliseconds(2000)));
  DropJob("after_door");
  std::this_thread::sleep_for(milliseconds(1500));
  EXPECT_TRUE(JournalEvents("claimed").empty()) << "a job was claimed with the door open";
  EXPECT_EQ(SimLamps(), 0u);
  ASSERT_TRUE(panel_.Read(&regs_));
  EXPECT_EQ(regs_[io::kRegBoothState], kDoorOpenState);
  const auto blink = LightLog();
  std::vector<int64_t> half_ms;
  for (size_t i = idle.size() + 1; i < blink.size(); ++i) {
    half_ms.push_back((blink[i].first - blink[i - 1].first) / 1000);
  }
  ASSERT_GE(half_ms.size(), 6u) << "4 Hz for 1.5 s is about 12 toggles";
  std::sort(half_ms.begin(), half_ms.end());
  // 4 Hz: 125 ms half-periods; +-40 ms on the median for a 5 ms poll on a loaded machine.
  EXPECT_NEAR(static_cast<double>(half_ms[half_ms.size() / 2]), 125.0, 40.0);
  SetDoor(false);
  bool ok = false;
  nlohmann::json r = WaitResult("after_door", milliseconds(30000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_TRUE(ok) << r.dump(2);
  EXPECT_EQ(JournalEvents("door_opened").size(), 1u);
  EXPECT_EQ(JournalEvents("door_closed").size(), 1u);
  daemon_.Signal(SIGTERM);
  EXPECT_EQ(daemon_.Wait(milliseconds(10000)), 0);
  EXPECT_EQ(LightLevel(), "0\n") << "the light is dark once the daemon has stopped";
}

// Held open past gpio.door.open_limit_s: the job fails, naming the door, every lamp off; the
// queue still waits for the door.
TEST_F(DoorTest, DoorHeldOpenPastItsLimitFailsTheJobNamingTheDoor) {
  ASSERT_TRUE(StartDaemon(Config(/*open_limit_s=*/1, LongAz090())));
  DropJob("left_open");
  ASSERT_GE(OpenDoorUnderAz090(), 0.0) << DaemonLog();
  bool ok = true;
  nlohmann::json r = WaitResult("left_open", milliseconds(20000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_FALSE(ok);
  const std::string msg = r["error"].value("message", "");
  const std::string where = r["error"].value("where", "");
  EXPECT_NE(msg.find("door stayed open for more than 1 s"), std::string::npos) << msg;
  EXPECT_NE(where.find("gpio.door"), std::string::npos) << where;
  EXPECT_NE(where.find("line 17"), std::string::npos) << where;
  EXPECT_LT(JournalEvents("frame_saved", "left_open").size(), 9u);
  EXPECT_EQ(SimLamps(), 0u);
  ASSERT_TRUE(PollPanel([](const Regs& g) { return g[io::kRegBoothState] == kDoorOpenState; },
                        milliseconds(2000)));
}

}  // namespace
}  // namespace impasto::daemon_test
