// BoothGpio: debouncing and the light's pattern as pure functions, then the poll thread on
// in-memory and file-backed fake lines (polarity, glitches, the light, trigger pulses).
#include "daemon/booth_gpio.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

namespace impasto::daemon {
namespace {

using std::chrono::milliseconds;
using BS = io::BoothState;

template <typename Pred>
bool WaitFor(Pred pred, milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(milliseconds(1));
  }
  return true;
}

TEST(DebouncerTest, GlitchShorterThanTheDebounceNeverCounts) {
  Debouncer d(/*initial=*/false, /*debounce_ms=*/20);
  // High for 15 ms (samples every 5 ms, the poll period), then low again.
  for (int t = 0; t <= 15; t += 5) EXPECT_FALSE(d.Update(true, t)) << "t=" << t;
  EXPECT_FALSE(d.Update(false, 20));
  // A second glitch starts the count afresh: 15 ms more high is still not 20 ms.
  for (int t = 25; t <= 40; t += 5) EXPECT_FALSE(d.Update(true, t)) << "t=" << t;
  EXPECT_FALSE(d.Update(false, 45));
}

TEST(DebouncerTest, LevelHeldForTheDebounceCountsOnBothEdges) {
  Debouncer d(false, 20);
  EXPECT_FALSE(d.Update(true, 100));
  EXPECT_FALSE(d.Update(true, 119));  // 19 ms: not yet
  EXPECT_TRUE(d.Update(true, 120));   // 20 ms held
  EXPECT_TRUE(d.Update(false, 130));  // the closing edge is debounced the same way
  EXPECT_TRUE(d.Update(false, 149));
  EXPECT_FALSE(d.Update(false, 150));
  Debouncer raw(false, 0);  // 0 ms: follows every sample
  EXPECT_TRUE(raw.Update(true, 0));
  EXPECT_FALSE(raw.Update(false, 0));
}

TEST(LightPatternTest, EachStateHasItsPatternAtKnownTimes) {
  // (state, t_ms, lit): steady idle; 1 Hz for a job; 4 Hz for fault and door open.
  const std::vector<std::tuple<BS, int64_t, bool>> cases = {
      {BS::kIdle, 0, true},          {BS::kIdle, 499, true},        {BS::kIdle, 777777, true},
      {BS::kCapturing, 0, true},     {BS::kCapturing, 499, true},   {BS::kCapturing, 500, false},
      {BS::kCapturing, 999, false},  {BS::kCapturing, 1000, true},  {BS::kProcessing, 1500, false},
      {BS::kPaused, 250, true},      {BS::kStopping, 750, false},   {BS::kFault, 0, true},
      {BS::kFault, 124, true},       {BS::kFault, 125, false},      {BS::kFault, 249, false},
      {BS::kDoorOpen, 250, true},    {BS::kDoorOpen, 375, false},   {BS::kDoorOpen, -100, false},
      {BS::kDoorOpen, -200, true},
  };
  for (const auto& [state, t, lit] : cases) {
    EXPECT_EQ(LightOn(state, t), lit) << "state " << static_cast<int>(state) << " t " << t;
  }
  EXPECT_FALSE(LightOn(LightPattern::kOff, 0));
}

// Counts the light's edges over 10 s sampled every millisecond: 1 Hz has 2 per second,
// 4 Hz 8, steady none.  A pattern at the wrong rate fails by a factor of 4 or more.
int EdgesIn10s(BS state) {
  int edges = 0;
  bool last = LightOn(state, 0);
  for (int64_t t = 1; t < 10000; ++t) {
    const bool now = LightOn(state, t);
    edges += now != last;
    last = now;
  }
  return edges;
}

TEST(LightPatternTest, BlinkRatesAreOneAndFourHertz) {
  EXPECT_EQ(EdgesIn10s(BS::kIdle), 0);
  EXPECT_EQ(EdgesIn10s(BS::kCapturing), 19);  // 20 edges in [0, 10 s), the first at t = 500
  EXPECT_EQ(EdgesIn10s(BS::kProcessing), 19);
  EXPECT_EQ(EdgesIn10s(BS::kFault), 79);
  EXPECT_EQ(EdgesIn10s(BS::kDoorOpen), 79);
}

// A BoothGpio on in-memory fakes; the raw pointers stay valid while `gpio` lives.
struct Rig {
  io::FakeInputLine* door = nullptr;
  io::FakeOutputLine* light = nullptr;
  io::FakeOutputLine* trigger = nullptr;
  std::vector<bool> door_events;  // written on the poll thread; read after WaitFor
  std::mutex mu;
  std::unique_ptr<BoothGpio> gpio;  // last: its thread stops before mu and door_events go
};

void MakeRig(Rig* r, BoothGpioOptions o, bool door_high) {
  BoothLines lines;
  auto door = std::make_unique<io::FakeInputLine>("door", door_high);
  auto light = std::make_unique<io::FakeOutputLine>("light", o.light_active_low);
  auto trigger = std::make_unique<io::FakeOutputLine>("trigger", o.trigger_active_low);
  r->door = door.get();
  r->light = light.get();
  r->trigger = trigger.get();
  lines.door = std::move(door);
  lines.light = std::move(light);
  lines.trigger = std::move(trigger);
  r->gpio = std::make_unique<BoothGpio>(std::move(lines), o);
}

Status StartRig(Rig* r) {
  BoothGpio::Callbacks cb;
  cb.door = [r](bool open) {
    std::lock_guard<std::mutex> lock(r->mu);
    r->door_events.push_back(open);
  };
  return r->gpio->Start(cb);
}

std::vector<bool> Events(Rig* r) {
  std::lock_guard<std::mutex> lock(r->mu);
  return r->door_events;
}

TEST(BoothGpioTest, ActiveLowDoorOpensWhenTheLineGoesLow) {
  Rig r;
  BoothGpioOptions o;
  o.door_active_low = true;
  MakeRig(&r, o, /*door_high=*/true);  // high: an active-low switch that is closed
  ASSERT_TRUE(StartRig(&r).ok());
  EXPECT_FALSE(r.gpio->door_open());
  EXPECT_TRUE(Events(&r).empty()) << "a door closed at start is the assumed state, not an event";
  r.door->SetLevel(false);
  ASSERT_TRUE(WaitFor([&] { return r.gpio->door_open(); }, milliseconds(2000)));
  r.door->SetLevel(true);
  ASSERT_TRUE(WaitFor([&] { return !r.gpio->door_open(); }, milliseconds(2000)));
  EXPECT_EQ(Events(&r), (std::vector<bool>{true, false}));
  EXPECT_GT(r.door->reads(), 3) << "the poll thread reads the line";
}

TEST(BoothGpioTest, ActiveHighDoorReadsTheSameLevelAsOpen) {
  Rig r;
  MakeRig(&r, BoothGpioOptions{}, /*door_high=*/true);  // active high: high = open
  ASSERT_TRUE(StartRig(&r).ok());
  EXPECT_TRUE(r.gpio->door_open());
  EXPECT_EQ(Events(&r), std::vector<bool>{true}) << "open at start is reported";
}

TEST(BoothGpioTest, GlitchShorterThanTheDebounceDoesNotOpenTheDoor) {
  Rig r;
  BoothGpioOptions o;
  o.door_active_low = true;
  // 300 ms debounce against a ~20 ms glitch: a wide margin for a loaded machine's sleeps.
  o.debounce_ms = 300;
  MakeRig(&r, o, true);
  ASSERT_TRUE(StartRig(&r).ok());
  const int reads_before = r.door->reads();
  r.door->SetLevel(false);
  std::this_thread::sleep_for(milliseconds(20));
  r.door->SetLevel(true);
  std::this_thread::sleep_for(milliseconds(600));
  EXPECT_GT(r.door->reads(), reads_before) << "the glitch was sampled, not missed";
  EXPECT_FALSE(r.gpio->door_open());
  EXPECT_TRUE(Events(&r).empty());
  // Held past the debounce it does open.
  r.door->SetLevel(false);
  EXPECT_TRUE(WaitFor([&] { return r.gpio->door_open(); }, milliseconds(3000)));
}

// Half-periods of the light's writes after `from` (a sequence of toggles).
std::vector<int64_t> HalfPeriodsMs(const io::FakeOutputLine& light, size_t from) {
  const std::vector<int64_t> t = light.write_times_us();
  std::vector<int64_t> out;
  for (size_t i = from + 1; i < t.size(); ++i) out.push_back((t[i] - t[i - 1]) / 1000);
  return out;
}

int64_t Median(std::vector<int64_t> v) {
  if (v.empty()) return -1;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TEST(BoothGpioTest, LightIsSteadyWhenIdleBlinksFastForTheDoorAndGoesDarkAtStop) {
  Rig r;
  BoothGpioOptions o;
  o.light_active_low = true;  // lit = low
  MakeRig(&r, o, false);
  ASSERT_TRUE(StartRig(&r).ok());
  ASSERT_TRUE(WaitFor([&] { return !r.light->writes().empty(); }, milliseconds(1000)));
  std::this_thread::sleep_for(milliseconds(400));
  EXPECT_EQ(r.light->writes(), std::vector<bool>{false}) << "idle: lit (low), steady";
  const size_t idle_writes = r.light->writes().size();
  r.gpio->SetState(BS::kDoorOpen);
  std::this_thread::sleep_for(milliseconds(1300));
  const std::vector<int64_t> half = HalfPeriodsMs(*r.light, idle_writes);
  ASSERT_GE(half.size(), 5u) << "4 Hz for 1.3 s: about 10 toggles";
  // 4 Hz = 125 ms half-periods; a 5 ms poll and a loaded machine's wake-ups: +-40 ms on the
  // median.  1 Hz would give 500, steady none.
  EXPECT_NEAR(static_cast<double>(Median(half)), 125.0, 40.0);
  r.gpio->Stop();
  EXPECT_TRUE(r.light->level()) << "stopped: dark (high, active low)";
}

TEST(BoothGpioTest, PulseAssertsTheTriggerForTheWidthAsked) {
  for (const bool active_low : {false, true}) {
    Rig r;
    BoothGpioOptions o;
    o.trigger_active_low = active_low;
    MakeRig(&r, o, false);
    auto width = r.gpio->Pulse(2000);
    ASSERT_TRUE(width.ok()) << width.error().ToString();
    EXPECT_EQ(r.trigger->writes(), (std::vector<bool>{!active_low, active_low}));
    const std::vector<int64_t> t = r.trigger->write_times_us();
    ASSERT_EQ(t.size(), 2u);
    // Never short (a camera would miss it); long by at most a scheduler hiccup (50 ms).
    EXPECT_GE(t[1] - t[0], 2000);
    EXPECT_LT(t[1] - t[0], 2000 + 50000);
    EXPECT_GE(*width, 2000);
    EXPECT_LT(*width, 2000 + 50000);
    EXPECT_EQ(r.trigger->level(), active_low) << "released afterwards";
  }
}

TEST(BoothGpioTest, PulseWithoutATriggerLineOrOutOfRangeIsRefused) {
  BoothGpio none(BoothLines{}, BoothGpioOptions{});
  auto p = none.Pulse(100);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().code, ErrorCode::kNotFound);
  EXPECT_EQ(p.error().where, "gpio.trigger");
  Rig r;
  MakeRig(&r, BoothGpioOptions{}, false);
  EXPECT_EQ(r.gpio->Pulse(0).error().code, ErrorCode::kOutOfRange);
  EXPECT_EQ(r.gpio->Pulse(2000000).error().code, ErrorCode::kOutOfRange);
  EXPECT_TRUE(r.trigger->writes().empty());
}

// ---- The file-backed fake chip the daemon tests use ("fake:DIR").

class FileChipTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (std::filesystem::temp_directory_path() / "impasto_gpio_XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  void SetLine(unsigned n, const std::string& text) {
    const auto tmp = dir_ / ".t";
    std::ofstream(tmp) << text;
    std::filesystem::rename(tmp, dir_ / std::to_string(n));
  }
  std::vector<std::pair<int64_t, int>> Log(unsigned n) {
    std::ifstream in(dir_ / (std::to_string(n) + ".log"));
    std::vector<std::pair<int64_t, int>> out;
    int64_t t = 0;
    int level = 0;
    while (in >> t >> level) out.emplace_back(t, level);
    return out;
  }
  GpioConfig Config() {
    GpioConfig c;
    c.chip = "fake:" + dir_.string();
    c.door = GpioLine{c.chip, 17, true};
    c.light = GpioLine{c.chip, 27, false};
    c.trigger = GpioLine{c.chip, 22, false};
    return c;
  }
  std::filesystem::path dir_;
};

TEST_F(FileChipTest, DoorLineMissingIsNamedByItsRole) {
  auto g = BoothGpio::Open(Config());
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.error().message.find("gpio.door"), std::string::npos) << g.error().ToString();
  EXPECT_NE(g.error().where.find("17"), std::string::npos) << g.error().ToString();
}

TEST_F(FileChipTest, DoorFollowsTheFileAndTheTriggerPulseIsLogged) {
  SetLine(17, "1\n");  // active low: high = closed
  auto g = BoothGpio::Open(Config());
  ASSERT_TRUE(g.ok()) << g.error().ToString();
  ASSERT_TRUE((*g)->Start({}).ok());
  EXPECT_FALSE((*g)->door_open());
  SetLine(17, "0");
  EXPECT_TRUE(WaitFor([&] { return (*g)->door_open(); }, milliseconds(2000)));
  auto width = (*g)->Pulse(5000);
  ASSERT_TRUE(width.ok()) << width.error().ToString();
  const auto log = Log(22);
  ASSERT_EQ(log.size(), 3u) << "opened low, then the pulse's two edges";
  EXPECT_EQ(log[0].second, 0);
  EXPECT_EQ(log[1].second, 1);
  EXPECT_EQ(log[2].second, 0);
  EXPECT_GE(log[2].first - log[1].first, 5000);
  EXPECT_LT(log[2].first - log[1].first, 5000 + 50000);
  (*g)->Stop();
  const auto light = Log(27);
  ASSERT_FALSE(light.empty());
  EXPECT_EQ(light.back().second, 0) << "the light is dark after Stop";
}

TEST_F(FileChipTest, UnreadableDoorCountsAsOpenAndIsReportedOnce) {
  SetLine(17, "1");
  GpioConfig c = Config();
  c.light.reset();
  c.trigger.reset();
  auto g = BoothGpio::Open(c);
  ASSERT_TRUE(g.ok()) << g.error().ToString();
  std::mutex mu;
  std::vector<std::string> errors;
  BoothGpio::Callbacks cb;
  cb.error = [&](const std::string& e) {
    std::lock_guard<std::mutex> lock(mu);
    errors.push_back(e);
  };
  ASSERT_TRUE((*g)->Start(cb).ok());
  SetLine(17, "maybe");
  EXPECT_TRUE(WaitFor([&] { return (*g)->door_open(); }, milliseconds(2000)));
  std::this_thread::sleep_for(milliseconds(100));
  (*g)->Stop();
  std::lock_guard<std::mutex> lock(mu);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_NE(errors[0].find("17"), std::string::npos) << errors[0];
}

// ---- The configuration's gpio section (config.cpp).

Result<DaemonConfig> ParseWithGpio(const std::string& gpio) {
  const std::string text = R"({"rig": "unix:/run/fw.sock", "camera": "sim:cam", "calibration": "b",
                               "spool": "s", "output": "o")" +
                           (gpio.empty() ? std::string() : ", \"gpio\": " + gpio) + "}";
  return ParseConfig(text, "booth.json", "/etc/impasto");
}

TEST(GpioConfigTest, NoSectionMeansNoGpio) {
  auto c = ParseWithGpio("");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_FALSE(c->gpio.has_value());
}

TEST(GpioConfigTest, LinesInheritTheChipAndDefaultsApply) {
  auto c = ParseWithGpio(R"({"chip": "gpiochip0", "door": {"line": 17, "active_low": true},
                             "light": {"line": 27, "chip": "fake:lines"}})");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  ASSERT_TRUE(c->gpio && c->gpio->door && c->gpio->light);
  EXPECT_EQ(c->gpio->door->chip, "gpiochip0");
  EXPECT_EQ(c->gpio->door->line, 17u);
  EXPECT_TRUE(c->gpio->door->active_low);
  EXPECT_EQ(c->gpio->light->chip, "fake:/etc/impasto/lines")
      << "a fake chip's folder resolves like a path";
  EXPECT_FALSE(c->gpio->light->active_low);
  EXPECT_FALSE(c->gpio->trigger.has_value());
  EXPECT_EQ(c->gpio->poll_ms, 5);
  EXPECT_EQ(c->gpio->door_debounce_ms, 20);
  EXPECT_EQ(c->gpio->door_open_limit_s, 600);
}

TEST(GpioConfigTest, MistakesAreNamedByTheirKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"chip": "gpiochip0", "door": {"line": 17, "activ_low": true}})",
       "booth.json: gpio.door: activ_low"},
      {R"({"chip": "gpiochip0", "door": {"active_low": true}})", "booth.json: gpio.door: line"},
      {R"({"door": {"line": 17}})", "booth.json: gpio.door: chip"},
      {R"({"chip": "gpiochip0", "door": {"line": -1}})", "booth.json: gpio.door: line"},
      {R"({"chip": "gpiochip0", "door": {"line": 4, "open_limit_s": 0}})",
       "booth.json: gpio.door: open_limit_s"},
      {R"({"chip": "gpiochip0", "poll_ms": 0, "light": {"line": 4}})", "booth.json: gpio: poll_ms"},
      {R"({"chip": "gpiochip0", "door": {"line": 4}, "trigger": {"line": 4}})",
       "booth.json: gpio.trigger"},
      {R"({"chip": "gpiochip0"})", "booth.json: gpio"},
      {R"({"chip": "gpiochip0", "lamp": {"line": 4}})", "booth.json: gpio: lamp"},
  };
  for (const auto& [gpio, where] : cases) {
    auto c = ParseWithGpio(gpio);
    ASSERT_FALSE(c.ok()) << gpio;
    EXPECT_EQ(c.error().where, where) << gpio << " -> " << c.error().ToString();
  }
}

}  // namespace
}  // namespace impasto::daemon
