// impastod end to end against impasto-fw-sim and the simulated camera: a job from the spool
// to an archive, the panel through libmodbus's client, and the fault paths (controller
// killed mid-job, stop_request, SIGTERM).  Timing bounds allow a loaded 2-core CI machine.
#include <signal.h>

#include <unistd.h>

#include <cmath>
#include <fstream>

#include "archive/archive.h"
#include "daemon/dose_ledger.h"
#include "daemon/journal.h"
#include "daemon_fixture.h"
#include "imaging/image_io.h"
#include "imaging/stack_io.h"
#include "io/modbus_panel.h"
#include "render/exports.h"
#include "rig/rig_client.h"

namespace impasto::daemon_test {
namespace {
namespace fs = std::filesystem;
using std::chrono::milliseconds;
using Regs = std::array<uint16_t, 10>;

uint32_t Completed(const Regs& r) { return (uint32_t{r[io::kRegJobsCompletedHi]} << 16) | r[io::kRegJobsCompletedLo]; }
uint32_t Failed(const Regs& r) { return (uint32_t{r[io::kRegJobsFailedHi]} << 16) | r[io::kRegJobsFailedLo]; }
bool Capturing(const Regs& r, int lamp_at_least) {
  return r[io::kRegBoothState] == static_cast<uint16_t>(io::BoothState::kCapturing) &&
         r[io::kRegCurrentLamp] >= lamp_at_least;
}

TEST_F(BoothTest, JobRunsFromSpoolToArchiveWithPanelDoseAndLampsOff) {
  ASSERT_TRUE(StartDaemon());
  DropJob("painting1");
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Completed(r) == 1; }, milliseconds(30000)))
      << "job did not complete";
  bool ok = false;
  const nlohmann::json result = WaitResult("painting1", milliseconds(5000), &ok);
  ASSERT_TRUE(ok) << result.dump(2);
  // The panel went through capturing and processing, and ends idle with nothing lit.
  const auto seen = [&](io::BoothState s) {
    return std::find(states_seen_.begin(), states_seen_.end(), static_cast<int>(s)) != states_seen_.end();
  };
  EXPECT_TRUE(seen(io::BoothState::kCapturing));
  EXPECT_TRUE(seen(io::BoothState::kProcessing));
  ASSERT_TRUE(PollPanel([](const Regs& r) { return r[io::kRegBoothState] == 0; }, milliseconds(2000)));
  EXPECT_EQ(Failed(regs_), 0u);
  EXPECT_EQ(regs_[io::kRegCurrentLamp], io::kNoLampRegister);
  EXPECT_EQ(regs_[io::kRegJobsQueued], 0);
  EXPECT_EQ(SimLamps(), 0u);

  // The archive names the bundle it was made with, and its normals match the simulator's
  // truth: `impasto reconstruct` gives 0.64° mean on this 160x120 stack and the daemon 0.72°
  // (measured): the bundle's white boards are dark-subtracted (calibrate white) and the
  // estimator subtracts the dark from them again, which costs 0.08° here.  1° is the bound.
  auto a = archive::ReadArchive(out_ / "painting1" / "painting.exr");
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  EXPECT_EQ(a->calibration_version, version_id_);
  EXPECT_EQ(result["calibration_version"], version_id_);
  const double err = MeanNormalErrorDeg(*a, stack_dir_ / "truth" / "normals.exr");
  std::printf("mean normal error %.3f deg, capture %.0f ms, estimate %.0f ms\n", err,
              result["capture_ms"].get<double>(), result["estimate_ms"].get<double>());
  // Measured 0.640° (seeded simulation, 160×120): the same as reconstructing the stack with
  // the simulator's own white boards (0.638°).  0.721° came out while the bundle's
  // dark-subtracted boards lost the dark a second time; the 0.7° bound catches that.
  EXPECT_LT(err, 0.7);
  EXPECT_TRUE(fs::exists(out_ / "painting1" / "preview.png"));

  // Dose: one line per lamp; the host held each lamp at least settle + exposure (60 + 30 ms)
  // between the controller's acknowledgements, and under 1 s even when loaded; the
  // controller counted some on-time; lux·s = E × the longer count, exactly.  (The sim's own
  // count is 86-90 ms here, but fell to 20 ms with 3 extra CPU hogs: reported, not asserted.)
  auto dose = daemon::ReadDoseLedger(out_ / "dose.jsonl");
  ASSERT_TRUE(dose.ok()) << dose.error().ToString();
  ASSERT_EQ(dose->exposures.size(), 9u);
  for (const auto& d : dose->exposures) {
    SCOPED_TRACE(d.lamp);
    EXPECT_FALSE(d.open);
    EXPECT_EQ(d.artwork, "painting1");  // a job without "artwork" counts to its name
    const double host_ms = d.on_ms;
    ASSERT_TRUE(d.controller_on_ms.has_value());
    const double ctl_ms = *d.controller_on_ms;
    const double lux = d.lamp == "TOP" ? 1000.0 : 800.0;
    EXPECT_GE(host_ms, 90.0);
    EXPECT_LT(host_ms, 1000.0);
    EXPECT_GT(ctl_ms, 0.0);
    ASSERT_TRUE(d.lux_s.has_value());
    EXPECT_DOUBLE_EQ(*d.lux_s, lux * std::max(host_ms, ctl_ms) / 1000.0);
  }
  // The journal holds the job's state changes in order.
  auto j = daemon::ReadJournal(spool_ / "journal.jsonl");
  ASSERT_TRUE(j.ok());
  std::vector<std::string> events;
  for (const auto& e : j->entries) {
    const std::string ev = e["event"];
    if (ev == "claimed" || ev == "capturing" || ev == "processing" || ev == "done") events.push_back(ev);
  }
  EXPECT_EQ(events, (std::vector<std::string>{"claimed", "capturing", "processing", "done"}));

  // After the daemon exits (SIGTERM: exit 0), the controller itself reports every lamp off.
  daemon_.Signal(SIGTERM);
  EXPECT_EQ(daemon_.Wait(milliseconds(5000)), 0);
  rig::RigOptions o;
  o.port = "unix:" + link_;
  auto rig = rig::RigClient::Connect(o);
  ASSERT_TRUE(rig.ok()) << rig.error().ToString();
  auto status = (*rig)->GetStatus();
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status->lamp_mask, 0u);
}

TEST_F(BoothTest, ControllerKilledMidJobFailsItNamingTheLinkAndTheNextJobRunsWhenItIsBack) {
  ASSERT_TRUE(StartDaemon());
  DropJob("first");
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Capturing(r, 3); }, milliseconds(30000)));
  const auto t_kill = std::chrono::steady_clock::now();
  sim_.Kill();  // SIGKILL: the USB cable pulled
  bool ok = true;
  const nlohmann::json r1 = WaitResult("first", milliseconds(10000), &ok);
  ASSERT_FALSE(r1.is_null());
  std::printf("controller killed -> job filed failed: %.0f ms\n",
              std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_kill).count());
  EXPECT_FALSE(ok);
  EXPECT_EQ(r1["error"]["where"], "unix:" + link_) << r1.dump(2);
  EXPECT_NE(r1["error"]["message"].get<std::string>().find("link"), std::string::npos);
  // The daemon is alive: the heartbeat register still moves, the state says fault.
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Failed(r) == 1; }, milliseconds(2000)));
  const uint16_t hb = regs_[io::kRegHeartbeat];
  ASSERT_TRUE(PollPanel([&](const Regs& r) { return r[io::kRegHeartbeat] != hb; }, milliseconds(2000)));
  EXPECT_EQ(regs_[io::kRegBoothState], static_cast<uint16_t>(io::BoothState::kFault));
  EXPECT_EQ(regs_[io::kRegLastError], io::PanelErrorCode(ErrorCode::kDevice));

  DropJob("second");  // waits while the controller is away
  ASSERT_TRUE(PollPanel([](const Regs& r) { return r[io::kRegJobsQueued] == 1; }, milliseconds(2000)));
  ASSERT_TRUE(StartSim());
  const nlohmann::json r2 = WaitResult("second", milliseconds(30000), &ok);
  ASSERT_FALSE(r2.is_null());
  EXPECT_TRUE(ok) << r2.dump(2);
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Completed(r) == 1 && Failed(r) == 1; }, milliseconds(2000)));
  EXPECT_EQ(SimLamps(), 0u);
}

TEST_F(BoothTest, StopRequestMidJobSwitchesLampsOffAndFailsTheJobStopped) {
  ASSERT_TRUE(StartDaemon());
  DropJob("stopme");
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Capturing(r, 2); }, milliseconds(30000)));
  unsigned lit = 0;  // a lamp is on (the sim's pins) before the stop: ~90 of every ~95 ms
  for (int i = 0; i < 100 && lit == 0; ++i) lit = SimLamps();
  EXPECT_NE(lit, 0u);
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(panel_.WriteCoil(io::kCoilStopRequest));
  // Lamps off within one poll period plus a command round trip; 1 s allows a loaded machine.
  bool dark = false;
  while (!dark && std::chrono::steady_clock::now() - t0 < milliseconds(1000)) {
    dark = SimLamps() == 0u;
    if (!dark) std::this_thread::sleep_for(milliseconds(5));
  }
  EXPECT_TRUE(dark);
  std::printf("stop_request -> lamps off (sim pins): %.0f ms\n",
              std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  bool ok = true;
  const nlohmann::json res = WaitResult("stopme", milliseconds(10000), &ok);
  ASSERT_FALSE(res.is_null());
  EXPECT_FALSE(ok);
  EXPECT_EQ(res["error"]["message"], "stopped");
  EXPECT_EQ(res["error"]["where"], "stop_request");
  EXPECT_EQ(SimLamps(), 0u);
  // A stopped booth stays stopped: the next job waits for start_request.
  DropJob("after");
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Failed(r) == 1 && r[io::kRegJobsQueued] == 1; },
                        milliseconds(2000)));
  std::this_thread::sleep_for(milliseconds(300));
  ASSERT_TRUE(panel_.Read(&regs_));
  EXPECT_EQ(regs_[io::kRegJobsQueued], 1);
  EXPECT_EQ(regs_[io::kRegLastError], 0);  // an operator's stop is not an error
  ASSERT_TRUE(panel_.WriteCoil(io::kCoilStartRequest));
  const nlohmann::json r2 = WaitResult("after", milliseconds(30000), &ok);
  EXPECT_TRUE(ok) << r2.dump(2);
}

TEST_F(BoothTest, SigtermMidJobSwitchesLampsOffFailsTheJobStoppedAndExitsZero) {
  ASSERT_TRUE(StartDaemon());
  DropJob("night");
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Capturing(r, 2); }, milliseconds(30000)));
  daemon_.Signal(SIGTERM);
  EXPECT_EQ(daemon_.Wait(milliseconds(5000)), 0);
  EXPECT_EQ(SimLamps(), 0u);
  bool ok = true;
  const nlohmann::json res = WaitResult("night", milliseconds(1000), &ok);
  ASSERT_FALSE(res.is_null());
  EXPECT_FALSE(ok);
  EXPECT_EQ(res["error"]["message"], "stopped");
  EXPECT_EQ(res["error"]["where"], "SIGTERM");
  EXPECT_FALSE(fs::exists(spool_ / "running" / "night.json"));
}

// A clipped frame fails the job at once, naming the frame: no further lamp is lit, the dose
// of the four lamps that were lit is still in the ledger, and the panel shows the error.
TEST_F(BoothTest, ClippedFrameFailsTheJobNamingTheFrameWithLampsOff) {
  auto cam = imaging::ReadStack(camera_dir_);
  ASSERT_TRUE(cam.ok());
  imaging::ImageU16& f4 = cam->frames[3].image;
  for (size_t i = 0; i < f4.sample_count() / 10; ++i) f4.data()[i] = 16383;  // 10 % at white
  ASSERT_TRUE(imaging::WriteStack(*cam, camera_dir_).ok());
  ASSERT_TRUE(StartDaemon());
  DropJob("glare");
  bool ok = true;
  const nlohmann::json res = WaitResult("glare", milliseconds(30000), &ok);
  ASSERT_FALSE(res.is_null());
  EXPECT_FALSE(ok);
  EXPECT_EQ(res["error"]["where"], "frame 4 (lamp " + cam->frames[3].lamp.name + ")") << res.dump(2);
  EXPECT_NE(res["error"]["message"].get<std::string>().find("clipped"), std::string::npos);
  EXPECT_EQ(res["frames"].size(), 5u);  // the dark frame (taken first), then lamps 1-4
  EXPECT_EQ(SimLamps(), 0u);
  auto dose = daemon::ReadDoseLedger(out_ / "dose.jsonl");
  ASSERT_TRUE(dose.ok()) << dose.error().ToString();
  EXPECT_EQ(dose->exposures.size(), 4u);
  for (const auto& d : dose->exposures) EXPECT_FALSE(d.open);
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Failed(r) == 1; }, milliseconds(2000)));
  EXPECT_EQ(regs_[io::kRegLastError], io::PanelErrorCode(ErrorCode::kOutOfRange));
  EXPECT_FALSE(fs::exists(out_ / "glare" / "painting.exr"));
}

// With auto_run off, queued jobs wait for start_request, which runs the queue to its end;
// a job queued afterwards waits for the next press.
TEST_F(BoothTest, WithoutAutoRunStartRequestRunsTheQueueThenTheBoothWaitsAgain) {
  ASSERT_TRUE(StartDaemon({{"auto_run", false}}));
  DropJob("a");
  ASSERT_TRUE(PollPanel([](const Regs& r) { return r[io::kRegJobsQueued] == 1; }, milliseconds(2000)));
  std::this_thread::sleep_for(milliseconds(300));  // 15 loop periods: it would have started
  ASSERT_TRUE(panel_.Read(&regs_));
  EXPECT_EQ(regs_[io::kRegJobsQueued], 1);
  EXPECT_EQ(regs_[io::kRegBoothState], 0);
  ASSERT_TRUE(panel_.WriteCoil(io::kCoilStartRequest));
  bool ok = false;
  EXPECT_FALSE(WaitResult("a", milliseconds(30000), &ok).is_null());
  EXPECT_TRUE(ok);
  // The panel counts the job in the same loop pass that found the queue empty and paused:
  // only a job dropped after that must wait (one dropped earlier belongs to the run).
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Completed(r) == 1; }, milliseconds(5000)));
  DropJob("b");
  ASSERT_TRUE(PollPanel([](const Regs& r) { return Completed(r) == 1 && r[io::kRegJobsQueued] == 1; },
                        milliseconds(2000)));
  std::this_thread::sleep_for(milliseconds(300));
  EXPECT_FALSE(fs::exists(spool_ / "running" / "b.json"));
  EXPECT_TRUE(fs::exists(spool_ / "incoming" / "b.json"));
}

// A typo in the configuration stops the daemon at start, naming the key (exit code 2).
TEST(ImpastodConfig, UnknownKeyStopsTheDaemonNamingIt) {
  const fs::path dir = fs::temp_directory_path() / ("impastod_cfg_" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "booth.json") << R"({"rig": "unix:x", "camera": "sim:s", "calibration": "b",
                                          "spool": "s", "output": "o", "spoool": "typo"})";
  Child d;
  ASSERT_TRUE(d.Start({IMPASTOD, "--config", (dir / "booth.json").string()}, dir / "log"));
  EXPECT_EQ(d.Wait(milliseconds(5000)), 2);
  std::ifstream in(dir / "log");
  const std::string log((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(log.find("booth.json: spoool"), std::string::npos) << log;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace impasto::daemon_test
