// impastod with the camera's trigger input wired to the lamp controller (camera_trigger
// "controller"): the real daemon, impasto-fw-sim and the triggered sim camera
// (`sim:DIR?control=SOCK&trigger=controller`), which renders each frame under the lamps lit
// at the controller's trigger edge.  Each step runs on the controller's sequencer and is
// accepted only on its STEP_DONE (trigger fired, X-sync seen, current in band).  Timing
// bounds allow a loaded 2-core machine.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>

#include "archive/archive.h"
#include "daemon/config.h"
#include "daemon_fixture.h"
#include "imaging/image_io.h"
#include "imaging/stack_io.h"
#include "render/exports.h"

namespace impasto::daemon_test {
namespace {
namespace fs = std::filesystem;
using std::chrono::milliseconds;

// The sidecars of a job's saved frames, by lamp name.
std::map<std::string, nlohmann::json> Sidecars(const fs::path& job_dir) {
  std::map<std::string, nlohmann::json> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(job_dir / "frames", ec)) {
    if (e.path().extension() != ".json") continue;
    std::ifstream in(e.path());
    nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_object()) out[j.value("lamp", "")] = j;
  }
  return out;
}

int Field(const std::string& get_line, const std::string& name) {
  const size_t at = get_line.find(" " + name + "=");
  return at == std::string::npos ? -1 : std::stoi(get_line.substr(at + name.size() + 2), nullptr, 0);
}

double Mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

class SequencerTest : public BoothTest {
 protected:
  // Settle 60 ms (the camera arms in well under 1 ms); X-sync window 300 ms against the sim's
  // shutter (closes 2 ms after the edge, releases 50 ms later).
  bool StartTriggered(nlohmann::json extra = nlohmann::json::object()) {
    nlohmann::json c = {{"camera", "sim:camera?control=" + control_ + "&trigger=controller"},
                        {"camera_trigger", "controller"},
                        {"xsync_timeout_ms", 300},
                        {"trigger_pulse_us", 1000}};
    c.update(extra);
    return StartDaemon(c);
  }
  // Waits until `job` has saved `n` frames (true) or 30 s passed.
  bool WaitFramesSaved(const std::string& job, size_t n) {
    const auto end = std::chrono::steady_clock::now() + milliseconds(30000);
    while (JournalEvents("frame_saved", job).size() < n) {
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(milliseconds(2));
    }
    return true;
  }
  // Step times (ms) from the job's frame log, lamp frames only.
  static std::vector<double> StepTimes(const nlohmann::json& result) {
    std::vector<double> t;
    for (const auto& f : result["frames"]) {
      if (f.contains("step_ms")) t.push_back(f["step_ms"].get<double>());
    }
    return t;
  }
};

// Nine lamps through the controller's sequencer: every saved frame is exactly the camera
// stack's frame for its own lamp bit (the frame of the lamps lit at the trigger edge), the
// archive is as accurate as the host-timed one (0.7° bound, BoothTest's), and each sidecar
// carries STEP_DONE's host times and the camera's metadata.
TEST_F(SequencerTest, NineLampJobRendersEachFrameUnderItsOwnLamp) {
  ASSERT_TRUE(StartTriggered());
  const int pulses_before = Field(SimControl("get"), "pulses");
  DropJob("triggered");
  bool ok = false;
  const nlohmann::json result = WaitResult("triggered", milliseconds(60000), &ok);
  ASSERT_FALSE(result.is_null()) << DaemonLog();
  ASSERT_TRUE(ok) << result.dump(2);
  EXPECT_EQ(SimLamps(), 0u);
  // The dark frame and the nine lamps: ten trigger edges, none taken twice.
  EXPECT_EQ(Field(SimControl("get"), "pulses") - pulses_before, 10);
  EXPECT_TRUE(JournalEvents("frame_invalidated", "triggered").empty());

  auto cam = imaging::ReadStack(camera_dir_);
  ASSERT_TRUE(cam.ok()) << cam.error().ToString();
  const auto sidecars = Sidecars(out_ / "triggered");
  ASSERT_EQ(sidecars.size(), 9u);
  int64_t last_sequence = -1;
  for (size_t k = 0; k < cam->frames.size(); ++k) {
    const std::string lamp = cam->frames[k].lamp.name;
    SCOPED_TRACE(lamp);
    ASSERT_TRUE(sidecars.count(lamp));
    const nlohmann::json& m = sidecars.at(lamp);
    EXPECT_EQ(m["mode"], "controller");
    EXPECT_EQ(m["rig_lamp"], static_cast<int>(k));
    const nlohmann::json& s = m["step_done"];
    EXPECT_EQ(s["lamp_mask"], 1 << k);
    EXPECT_EQ(s["lamp_current_ma"], 6250);  // the sim's default for one lamp
    EXPECT_TRUE(s["flags"].empty()) << s.dump();
    ASSERT_TRUE(s["lamp_on_host_us"].is_number() && s["trigger_host_us"].is_number() &&
                s["xsync_host_us"].is_number() && s["lamp_off_host_us"].is_number())
        << s.dump();
    // Lamp on, settle (60 ms), trigger, X-sync (the sim's 2 ms), off: in order.  1 ms of
    // slack for the clock sync's rounding; settle is the controller's own, so tight.
    const int64_t on = s["lamp_on_host_us"], trig = s["trigger_host_us"], xs = s["xsync_host_us"],
                  off = s["lamp_off_host_us"];
    EXPECT_GE(trig - on, 60000 - 1000);
    EXPECT_GT(xs, trig);
    EXPECT_GT(off, xs);
    EXPECT_EQ(m["camera"]["start_source"], "trigger");
    EXPECT_GT(m["camera"]["sequence"].get<int64_t>(), last_sequence);
    last_sequence = m["camera"]["sequence"].get<int64_t>();
    auto saved = imaging::ReadImageU16(out_ / "triggered" / "frames" / m["image"].get<std::string>());
    ASSERT_TRUE(saved.ok()) << saved.error().ToString();
    const imaging::ImageU16& want = cam->frames[k].image;
    ASSERT_TRUE(saved->SameShape(want));
    size_t differ = 0;
    for (size_t i = 0; i < want.sample_count(); ++i) differ += saved->data()[i] != want.data()[i];
    EXPECT_EQ(differ, 0u) << "frame " << lamp << " is not its own lamp's";
  }
  // The frame log in the result carries the same records.
  size_t with_step = 0;
  for (const auto& f : result["frames"]) with_step += f.contains("step_done") ? 1 : 0;
  EXPECT_EQ(with_step, 10u);  // the dark step too

  auto a = archive::ReadArchive(out_ / "triggered" / "painting.exr");
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  const double err = MeanNormalErrorDeg(*a, stack_dir_ / "truth" / "normals.exr");
  const std::vector<double> steps = StepTimes(result);
  std::printf("triggered: mean normal error %.3f deg, capture %.0f ms, per lamp step %.1f ms mean\n", err,
              result["capture_ms"].get<double>(), Mean(steps));
  EXPECT_LT(err, 0.7);
}

// The host-timed path (no trigger input): the camera is asked for a frame exposed after the
// controller acknowledged the lamp on plus its settle, and the frame's metadata goes into the
// sidecar and the frame log.
TEST_F(SequencerTest, HostTimedStepsRecordTheFreshFrameRequestAndCameraMetadata) {
  ASSERT_TRUE(StartDaemon());
  DropJob("hosted");
  bool ok = false;
  const nlohmann::json result = WaitResult("hosted", milliseconds(60000), &ok);
  ASSERT_FALSE(result.is_null()) << DaemonLog();
  ASSERT_TRUE(ok) << result.dump(2);
  const auto sidecars = Sidecars(out_ / "hosted");
  ASSERT_EQ(sidecars.size(), 9u);
  for (const auto& [lamp, m] : sidecars) {
    SCOPED_TRACE(lamp);
    EXPECT_EQ(m["mode"], "host");
    EXPECT_EQ(m["not_before_us"].get<int64_t>() - m["lamp_on_host_us"].get<int64_t>(), 60000);  // settle
    EXPECT_EQ(m["camera"]["start_source"], "render");
    // The closed-loop camera renders at its `get`, after the settle.
    EXPECT_GE(m["camera"]["exposure_start_us"].get<int64_t>(), m["not_before_us"].get<int64_t>());
    EXPECT_EQ(m["lamp_current_ma"], 6250);
  }
  std::printf("host-timed: capture %.0f ms, per lamp step %.1f ms mean\n", result["capture_ms"].get<double>(),
              Mean(StepTimes(result)));
}

// One missed X-sync (the camera did not fire on one edge) spoils that step only: it is
// retaken and the job completes.  A camera whose X-sync never comes fails the job after
// frame_retries retakes, naming the frame's lamp and the X-sync, with every lamp off.
TEST_F(SequencerTest, MissedXsyncIsRetakenAndPersistentLossFailsTheJobNamingXsync) {
  ASSERT_TRUE(StartTriggered());
  DropJob("once");
  ASSERT_TRUE(WaitFramesSaved("once", 2)) << DaemonLog();
  ASSERT_EQ(SimControl("xsync skip 1"), "ok");
  bool ok = false;
  nlohmann::json r = WaitResult("once", milliseconds(60000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_TRUE(ok) << r.dump(2);
  const auto retakes = JournalEvents("frame_invalidated", "once");
  ASSERT_EQ(retakes.size(), 1u);
  EXPECT_NE(retakes[0].value("cause", "").find("no X-sync from the camera"), std::string::npos) << retakes[0];
  EXPECT_EQ(JournalEvents("frame_saved", "once").size(), 9u);

  DropJob("never");
  ASSERT_TRUE(WaitFramesSaved("never", 1)) << DaemonLog();
  ASSERT_EQ(SimControl("xsync never"), "ok");
  r = WaitResult("never", milliseconds(60000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_FALSE(ok);
  const std::string msg = r["error"].value("message", "");
  EXPECT_NE(msg.find("X-sync"), std::string::npos) << msg;
  EXPECT_NE(msg.find("(lamp "), std::string::npos) << msg;
  EXPECT_NE(msg.find("3 time(s)"), std::string::npos) << msg;  // frame_retries 2: taken 3 times
  EXPECT_GE(JournalEvents("frame_invalidated", "never").size(), 3u);
  EXPECT_EQ(SimLamps(), 0u);
}

// A lamp current outside its band (here every lamp draws 3000 mA against the default
// 4700..7800 mA) is retaken, then fails the job naming the lamp and the current.
TEST_F(SequencerTest, LampCurrentOutsideTheBandIsRetakenThenFailsNamingLampAndCurrent) {
  ASSERT_EQ(SimControl("current 3000"), "ok");
  ASSERT_TRUE(StartTriggered());
  DropJob("weak");
  bool ok = true;
  nlohmann::json r = WaitResult("weak", milliseconds(60000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_FALSE(ok);
  auto cam = imaging::ReadStack(camera_dir_);
  ASSERT_TRUE(cam.ok());
  const std::string first = cam->frames.front().lamp.name;  // the job's first lamp
  const std::string msg = r["error"].value("message", "");
  EXPECT_NE(msg.find("lamp " + first + " drew 3000 mA, band 4700..7800 mA"), std::string::npos) << msg;
  EXPECT_EQ(JournalEvents("frame_invalidated", "weak").size(), 3u);  // taken, retaken twice
  EXPECT_TRUE(JournalEvents("frame_saved", "weak").empty());
  EXPECT_EQ(SimLamps(), 0u);
}

// Two lamps' cables swapped at the controller (rig lamps 1 and 2 feed each other's
// projector; here the camera's stack swaps their frames, which is the same light): every step
// passes the controller's checks, but the frames labelled AZ... carry the other lamp's light
// and the archive fails the accuracy check the correct job passes (0.7°).
TEST_F(SequencerTest, SwappedLampWiringFailsTheAccuracyCheck) {
  auto cam = imaging::ReadStack(camera_dir_);
  ASSERT_TRUE(cam.ok());
  std::swap(cam->frames[1].image, cam->frames[2].image);
  fs::remove_all(camera_dir_);
  ASSERT_TRUE(imaging::WriteStack(*cam, camera_dir_).ok());
  ASSERT_TRUE(StartTriggered());
  DropJob("swapped");
  bool ok = false;
  nlohmann::json r = WaitResult("swapped", milliseconds(60000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  ASSERT_TRUE(ok) << r.dump(2);
  auto a = archive::ReadArchive(out_ / "swapped" / "painting.exr");
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  const double err = MeanNormalErrorDeg(*a, stack_dir_ / "truth" / "normals.exr");
  std::printf("swapped lamps 1 and 2: mean normal error %.3f deg (bound for a correct job 0.7)\n", err);
  EXPECT_GT(err, 0.7);
}

// The configuration keys of hardware-timed steps: defaults, a per-lamp band overriding only
// what it names, and errors that name the key.
TEST(SequencerConfig, TriggerKeysParseAndBadValuesNameTheirKey) {
  const std::string base = R"("rig": "unix:/r", "camera": "sim:/c", "calibration": "/b", "spool": "/s", "output": "/o")";
  auto plain = daemon::ParseConfig("{" + base + "}", "booth.json", "/");
  ASSERT_TRUE(plain.ok()) << plain.error().ToString();
  EXPECT_EQ(plain->camera_trigger, daemon::CameraTrigger::kNone);
  EXPECT_EQ(daemon::CurrentBandFor(*plain, "TOP").min_ma, 4700);
  EXPECT_EQ(daemon::CurrentBandFor(*plain, "TOP").max_ma, 7800);
  auto c = daemon::ParseConfig("{" + base + R"(, "camera_trigger": "controller", "xsync_timeout_ms": 400,
      "lamp_current_ma": {"default": {"min": 300, "max": 700}, "AZ090": {"max": 900}}})",
                               "booth.json", "/");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ(c->camera_trigger, daemon::CameraTrigger::kController);
  EXPECT_EQ(c->xsync_timeout_ms, 400);
  EXPECT_EQ(daemon::CurrentBandFor(*c, "TOP").max_ma, 700);
  EXPECT_EQ(daemon::CurrentBandFor(*c, "AZ090").min_ma, 300);
  EXPECT_EQ(daemon::CurrentBandFor(*c, "AZ090").max_ma, 900);
  const std::pair<const char*, const char*> bad[] = {
      {R"("camera_trigger": "gpio")", "booth.json: camera_trigger"},
      {R"("trigger_pulse_us": 0)", "booth.json: trigger_pulse_us"},
      {R"("lamp_current_ma": {"TOP": {"min": 800, "max": 700}})", "booth.json: lamp_current_ma.TOP"},
      {R"("lamp_current_ma": {"default": {"mn": 1}})", "booth.json: lamp_current_ma.default: mn"},
      {R"("camera_trigger": "controller", "lamps": {"TOP": {"settle_ms": 12000}})", "booth.json: lamps.TOP"},
  };
  for (const auto& [json, where] : bad) {
    auto r = daemon::ParseConfig("{" + base + ", " + json + "}", "booth.json", "/");
    ASSERT_FALSE(r.ok()) << json;
    EXPECT_EQ(r.error().where, where) << json << ": " << r.error().ToString();
  }
}

}  // namespace
}  // namespace impasto::daemon_test
