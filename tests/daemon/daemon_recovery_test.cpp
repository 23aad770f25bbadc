// impastod left alone at night, end to end (fw-sim, the closed-loop simulated camera, the
// panel): a kill -9 mid-capture that burns nothing and resumes by the operator's command, a
// latched controller that stops the queue instead of failing it, a mute controller that
// cannot freeze the panel, the fault latch, name collisions, the dose budget, pre-flight and
// an MCU reset mid-exposure.  Timing bounds allow a loaded 2-core CI machine.
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "archive/archive.h"
#include "daemon_fixture.h"
#include "io/modbus_panel.h"
#include "render/exports.h"

namespace impasto::daemon_test {
namespace {
namespace fs = std::filesystem;
using std::chrono::milliseconds;
using Regs = std::array<uint16_t, 10>;

std::vector<nlohmann::json> LedgerLines(const fs::path& ledger) {
  std::vector<nlohmann::json> out;
  std::ifstream in(ledger);
  std::string line;
  while (std::getline(in, line)) {
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (!j.is_discarded()) out.push_back(j);
  }
  return out;
}

// Mean and largest angle between two archives' normals over pixels valid in both, degrees.
struct NormalDifference {
  double mean_deg = 0.0, max_deg = 0.0;
};
NormalDifference CompareNormals(const archive::Archive& a, const archive::Archive& b) {
  const imaging::ImageF na = render::NormalsImage(a), nb = render::NormalsImage(b);
  NormalDifference d;
  int n = 0;
  for (int y = 0; y < na.height(); ++y) {
    for (int x = 0; x < na.width(); ++x) {
      if (a.confidence.at(x, y, 0) <= 0.0f || b.confidence.at(x, y, 0) <= 0.0f) continue;
      double dot = 0.0;
      for (int c = 0; c < 3; ++c) dot += na.at(x, y, c) * nb.at(x, y, c);
      const double deg = std::acos(std::clamp(dot, -1.0, 1.0)) * 180.0 / M_PI;
      d.max_deg = std::max(d.max_deg, deg);
      d.mean_deg += deg;
      ++n;
    }
  }
  if (n > 0) d.mean_deg /= n;
  return d;
}

// Files a crash or a refusal must never leave: temporaries of atomic writes.
std::vector<std::string> PartialFiles(const fs::path& root) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    const std::string n = e.path().filename().string();
    if (n.find(".tmp") != std::string::npos || (n.size() > 1 && n[0] == '.' && n != ".." &&
                                                 e.path().extension() != ".json")) {
      out.push_back(e.path().string());
    }
  }
  return out;
}

// kill -9 of the daemon mid-capture; on restart the queue's other jobs run, the interrupted
// job waits in interrupted/ until the operator resumes it, then takes only its missing
// frames and gives the archive an uninterrupted job gives; the ledger holds every exposure
// exactly once (the killed lamp's closed at restart), and nothing is partial.
TEST_F(BoothTest, KillMidCaptureBurnsNothingAndTheOperatorResumesIt) {
  ASSERT_TRUE(StartDaemon({{"lamps", {{"default", {{"settle_ms", 150}, {"exposure_ms", 60}}}}}}));
  DropJob("first", {{"artwork", "inv-1642"}});
  // Kill once four frames are on disk, while the fifth lamp's exposure runs.
  const auto end = std::chrono::steady_clock::now() + milliseconds(30000);
  while (JournalEvents("frame_saved", "first").size() < 4 && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(milliseconds(5));
  }
  ASSERT_GE(JournalEvents("frame_saved", "first").size(), 4u) << DaemonLog();
  DropJob("second", {{"artwork", "inv-1642"}});
  DropJob("third", {{"artwork", "inv-2000"}});
  daemon_.Kill();
  // The controller cuts what the dead daemon left lit (heartbeat rule) and may latch.
  std::this_thread::sleep_for(milliseconds(1500));
  EXPECT_EQ(SimLamps(), 0u);
  ASSERT_TRUE(StartDaemon({{"lamps", {{"default", {{"settle_ms", 150}, {"exposure_ms", 60}}}}}}));
  // A latched controller is a fault for a person: clear it as the operator would.
  if (PollPanel([](const Regs& r) { return r[io::kRegBoothState] == static_cast<uint16_t>(io::BoothState::kFault); },
                milliseconds(1500))) {
    std::string out;
    EXPECT_EQ(Cli("booth clear --spool '" + spool_.string() + "'", &out), 0) << out;
  }
  bool ok = false;
  nlohmann::json second = WaitResult("second", milliseconds(40000), &ok);
  ASSERT_FALSE(second.is_null()) << DaemonLog();
  EXPECT_TRUE(ok) << second.dump(2);
  nlohmann::json third = WaitResult("third", milliseconds(40000), &ok);
  ASSERT_FALSE(third.is_null());
  EXPECT_TRUE(ok) << third.dump(2);
  // The interrupted job was neither failed nor re-run.
  EXPECT_FALSE(fs::exists(spool_ / "failed" / "first.json"));
  EXPECT_FALSE(fs::exists(spool_ / "done" / "first.json"));
  ASSERT_TRUE(fs::exists(spool_ / "interrupted" / "first.json"));
  std::ifstream rin(spool_ / "interrupted" / "first.result.json");
  nlohmann::json rec = nlohmann::json::parse(rin, nullptr, false);
  ASSERT_TRUE(rec.is_object());
  EXPECT_GE(rec["frames_saved"].size(), 4u);
  // The operator resumes it.
  std::string out;
  ASSERT_EQ(Cli("booth resume first --spool '" + spool_.string() + "'", &out), 0) << out;
  nlohmann::json first = WaitResult("first", milliseconds(40000), &ok);
  ASSERT_FALSE(first.is_null()) << DaemonLog();
  ASSERT_TRUE(ok) << first.dump(2);
  EXPECT_GE(first["frames_reused"].size(), 4u);
  EXPECT_LE(first["frames_reused"].size(), 5u);
  // Same painting, same lamps, same camera: the resumed archive equals an uninterrupted one
  // within noise: it differs from one no more than two uninterrupted runs differ from each
  // other (the dark frame of each run is its own capture), plus 0.001 deg, and by far less
  // than the estimate's own error against the truth (0.64 deg mean in the integration test).
  auto a = archive::ReadArchive(out_ / "first" / "painting.exr");
  auto b = archive::ReadArchive(out_ / "second" / "painting.exr");
  auto c = archive::ReadArchive(out_ / "third" / "painting.exr");
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  const NormalDifference resumed = CompareNormals(*a, *c), plain = CompareNormals(*b, *c);
  EXPECT_LE(resumed.mean_deg, plain.mean_deg + 0.001);
  EXPECT_LT(resumed.max_deg, 0.1);
  std::printf("resumed vs uninterrupted normals: mean %.5f max %.4f deg (two uninterrupted runs: "
              "mean %.5f max %.4f)\n", resumed.mean_deg, resumed.max_deg, plain.mean_deg, plain.max_deg);
  // The ledger: every "on" closed exactly once; the uninterrupted jobs lit 9 lamps each; the
  // resumed job's lamps were lit once each except the one the kill cut (charged twice at
  // most: its closed-at-restart record and its retake).
  std::map<uint64_t, int> closes;
  std::map<std::string, int> ons;
  int recovered = 0;
  for (const auto& l : LedgerLines(out_ / "dose.jsonl")) {
    if (l.value("record", "") == "on") ons[l.value("job", "")]++;
    if (l.value("record", "") == "off") {
      closes[l.value("id", uint64_t{0})]++;
      if (l.contains("closed_by")) ++recovered;
    }
  }
  for (const auto& [id, n] : closes) EXPECT_EQ(n, 1) << "exposure " << id << " closed twice";
  EXPECT_EQ(ons["second"], 9);
  EXPECT_EQ(ons["third"], 9);
  EXPECT_GE(ons["first"], 9);
  EXPECT_LE(ons["first"], 10);
  EXPECT_LE(recovered, 1);
  int total_ons = 0;
  for (const auto& [job, n] : ons) total_ons += n;
  EXPECT_EQ(static_cast<int>(closes.size()), total_ons) << "an exposure left open";
  std::string dose;
  EXPECT_EQ(Cli("dose inv-1642 --ledger '" + (out_ / "dose.jsonl").string() + "'", &dose), 0) << dose;
  EXPECT_NE(dose.find("second"), std::string::npos) << dose;
  EXPECT_TRUE(PartialFiles(out_).empty()) << PartialFiles(out_).front();
  EXPECT_EQ(SimLamps(), 0u);
}

// A controller that latched (here: a lamp stuck on) puts the booth in fault and the queue
// waits, unburnt, until an operator clears it.
TEST_F(BoothTest, LatchedControllerHoldsTheQueueInFaultUntilCleared) {
  ASSERT_TRUE(StartDaemon());
  // Armed first (the lamp power on), so the stuck lamp draws current and latches.
  const auto armed_by = std::chrono::steady_clock::now() + milliseconds(5000);
  while (SimControl("get").find("relay=1") == std::string::npos && std::chrono::steady_clock::now() < armed_by) {
    std::this_thread::sleep_for(milliseconds(10));
  }
  ASSERT_EQ(SimControl("stuck 3"), "ok");
  ASSERT_TRUE(PollPanel([](const Regs& r) { return r[io::kRegBoothState] == static_cast<uint16_t>(io::BoothState::kFault); },
                        milliseconds(3000)))
      << DaemonLog();
  DropJob("waits");
  std::this_thread::sleep_for(milliseconds(1500));
  EXPECT_TRUE(fs::exists(spool_ / "incoming" / "waits.json")) << "claimed while latched";
  EXPECT_FALSE(JournalEvents("fault").empty());
  ASSERT_EQ(SimControl("stuck none"), "ok");
  std::string out;
  ASSERT_EQ(Cli("booth clear --spool '" + spool_.string() + "'", &out), 0) << out;
  bool ok = false;
  nlohmann::json r = WaitResult("waits", milliseconds(30000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_TRUE(ok) << r.dump(2);
}

// A controller that accepts the connection and never answers: the loop never blocks on it,
// the panel's heartbeat keeps counting at poll_ms and the booth shows fault.
TEST_F(BoothTest, MuteControllerCannotFreezeThePanel) {
  const std::string mute = (dir_ / "mute.sock").string();
  const int srv = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::snprintf(a.sun_path, sizeof a.sun_path, "%s", mute.c_str());
  ASSERT_EQ(bind(srv, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(listen(srv, 8), 0);
  std::atomic<bool> stop{false};
  std::thread sink([&] {  // accepts and reads everything, answers nothing
    std::vector<int> fds;
    while (!stop) {
      pollfd p{srv, POLLIN, 0};
      if (poll(&p, 1, 20) > 0) fds.push_back(accept(srv, nullptr, nullptr));
      for (int fd : fds) {
        char buf[256];
        while (recv(fd, buf, sizeof buf, MSG_DONTWAIT) > 0) {
        }
      }
    }
    for (int fd : fds) close(fd);
  });
  ASSERT_TRUE(StartDaemon({{"rig", "unix:" + mute}}));
  DropJob("never");
  uint16_t last = 0;
  auto last_change = std::chrono::steady_clock::now();
  double worst_gap_ms = 0.0;
  bool fault_seen = false;
  const auto end = std::chrono::steady_clock::now() + milliseconds(4000);
  while (std::chrono::steady_clock::now() < end) {
    Regs r{};
    if (panel_.Read(&r)) {
      const auto now = std::chrono::steady_clock::now();
      if (r[io::kRegHeartbeat] != last) {
        worst_gap_ms = std::max(worst_gap_ms, std::chrono::duration<double, std::milli>(now - last_change).count());
        last = r[io::kRegHeartbeat];
        last_change = now;
      }
      fault_seen |= r[io::kRegBoothState] == static_cast<uint16_t>(io::BoothState::kFault);
    }
    std::this_thread::sleep_for(milliseconds(10));
  }
  stop = true;
  sink.join();
  close(srv);
  // poll_ms is 20: a gap of 500 ms is 25 periods, far above scheduling noise, far below the
  // seconds one connect attempt to a mute controller takes.
  EXPECT_LT(worst_gap_ms, 500.0);
  EXPECT_TRUE(fault_seen);
  EXPECT_TRUE(fs::exists(spool_ / "incoming" / "never.json"));
  std::printf("mute controller: worst panel heartbeat gap %.0f ms\n", worst_gap_ms);
}

// The same failure on consecutive jobs (a camera that is not there) stops the queue in fault
// after fault_latch_after jobs instead of failing the whole night's queue.
TEST_F(BoothTest, SameFailureTwiceLatchesTheQueueInsteadOfBurningIt) {
  ASSERT_TRUE(StartDaemon({{"camera", "sim:no-such-camera"}, {"fault_latch_after", 2}}));
  for (const char* n : {"j1", "j2", "j3", "j4"}) DropJob(n);
  bool ok = true;
  ASSERT_FALSE(WaitResult("j1", milliseconds(20000), &ok).is_null());
  EXPECT_FALSE(ok);
  ASSERT_FALSE(WaitResult("j2", milliseconds(20000), &ok).is_null());
  EXPECT_FALSE(ok);
  std::this_thread::sleep_for(milliseconds(1500));
  EXPECT_TRUE(fs::exists(spool_ / "incoming" / "j3.json"));
  EXPECT_TRUE(fs::exists(spool_ / "incoming" / "j4.json"));
  ASSERT_TRUE(panel_.Read(&regs_));
  EXPECT_EQ(regs_[io::kRegBoothState], static_cast<uint16_t>(io::BoothState::kFault));
  EXPECT_FALSE(JournalEvents("fault").empty());
  // No lamp lit for any of them: the camera is proven by the dark frame, before any lamp.
  for (const auto& l : LedgerLines(out_ / "dose.jsonl")) EXPECT_NE(l.value("record", ""), "on");
}

// Names never collide: a second job of the same name, or a reused job file name, is refused
// and nothing of the first is touched; a budget that the job would exceed refuses it before
// any light; so does a disk without room.
TEST_F(BoothTest, CollisionsBudgetsAndPreflightRefuseBeforeAnyLight) {
  ASSERT_TRUE(StartDaemon({{"dose_budget", {{"artworks", {{"fragile", 0.01}}}}}}));
  DropJob("orig");
  bool ok = false;
  ASSERT_FALSE(WaitResult("orig", milliseconds(30000), &ok).is_null());
  ASSERT_TRUE(ok);
  const auto archive_time = fs::last_write_time(out_ / "orig" / "painting.exr");
  DropJob("orig", nlohmann::json::object(), "other-file.json");  // same name, other file
  DropJob("fresh", nlohmann::json::object(), "orig.json");       // reused file name
  DropJob("tiny", {{"artwork", "fragile"}});                       // 0.01 lux·h budget
  const auto end = std::chrono::steady_clock::now() + milliseconds(15000);
  while (std::chrono::steady_clock::now() < end && JournalEvents("refused").size() < 2) {
    std::this_thread::sleep_for(milliseconds(20));
  }
  EXPECT_EQ(JournalEvents("refused").size(), 2u);
  nlohmann::json tiny = WaitResult("tiny", milliseconds(15000), &ok);
  ASSERT_FALSE(tiny.is_null());
  EXPECT_FALSE(ok);
  const std::string msg = tiny["error"].value("message", "");
  EXPECT_NE(msg.find("fragile"), std::string::npos) << msg;
  EXPECT_EQ(fs::last_write_time(out_ / "orig" / "painting.exr"), archive_time);
  EXPECT_TRUE(fs::exists(spool_ / "done" / "orig.result.json"));
  int ons = 0;
  for (const auto& l : LedgerLines(out_ / "dose.jsonl")) ons += l.value("record", "") == "on";
  EXPECT_EQ(ons, 9) << "only the first job lit lamps";
  EXPECT_TRUE(PartialFiles(out_).empty());
}

TEST_F(BoothTest, NoRoomOnTheDiskFailsTheJobBeforeAnyLampLights) {
  ASSERT_TRUE(StartDaemon({{"min_free_mb", 1.0e9}}));
  DropJob("big");
  bool ok = true;
  nlohmann::json r = WaitResult("big", milliseconds(20000), &ok);
  ASSERT_FALSE(r.is_null());
  EXPECT_FALSE(ok);
  EXPECT_NE(r["error"].value("message", "").find("free space"), std::string::npos) << r.dump(2);
  for (const auto& l : LedgerLines(out_ / "dose.jsonl")) EXPECT_NE(l.value("record", ""), "on");
}

// An MCU reset while a lamp's exposure runs: that frame is invalid (its lamp went dark) and
// is retaken; the job completes with all nine frames taken under their lamps.
TEST_F(BoothTest, McuResetMidExposureRetakesThatFrame) {
  ASSERT_TRUE(StartDaemon({{"lamps", {{"default", {{"settle_ms", 300}, {"exposure_ms", 60}}}}}}));
  DropJob("reset");
  const auto end = std::chrono::steady_clock::now() + milliseconds(20000);
  while (JournalEvents("frame_saved", "reset").size() < 2 && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(milliseconds(5));
  }
  while ((SimLamps() == 0 || SimLamps() == 0xFFFF) && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(milliseconds(2));
  }
  ASSERT_EQ(SimControl("reset 3"), "ok");  // a software reset: not latched
  bool ok = false;
  nlohmann::json r = WaitResult("reset", milliseconds(30000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_TRUE(ok) << r.dump(2);
  EXPECT_GE(JournalEvents("frame_invalidated", "reset").size(), 1u);
  EXPECT_EQ(JournalEvents("frame_saved", "reset").size(), 9u);
}

}  // namespace
}  // namespace impasto::daemon_test

namespace impasto::daemon_test {
namespace {

// The panel's commands (protocol/modbus.md v2, coil aliases): pause holds the job between
// steps with every lamp off, resume finishes it; clear-fault lifts a latched controller.
TEST_F(BoothTest, PanelPausesBetweenStepsResumesAndClearsAFault) {
  ASSERT_TRUE(StartDaemon({{"lamps", {{"default", {{"settle_ms", 150}, {"exposure_ms", 60}}}}}}));
  DropJob("held");
  ASSERT_TRUE(PollPanel([](const Regs& r) {
    return r[io::kRegBoothState] == static_cast<uint16_t>(io::BoothState::kCapturing) &&
           r[io::kRegCurrentLamp] >= 2 && r[io::kRegCurrentLamp] != io::kNoLampRegister;
  }, milliseconds(30000)));
  ASSERT_TRUE(panel_.WriteCoil(2));  // pause_request: acknowledged once the daemon accepted it
  ASSERT_TRUE(PollPanel([](const Regs& r) { return r[io::kRegBoothState] == static_cast<uint16_t>(io::BoothState::kPaused); },
                        milliseconds(3000)))
      << DaemonLog();
  const size_t saved = JournalEvents("frame_saved", "held").size();
  std::this_thread::sleep_for(milliseconds(1000));
  EXPECT_EQ(SimLamps(), 0u) << "a paused job holds with every lamp off";
  EXPECT_EQ(JournalEvents("frame_saved", "held").size(), saved) << "no frame taken while paused";
  ASSERT_TRUE(panel_.WriteCoil(3));  // resume_request
  bool ok = false;
  nlohmann::json held = WaitResult("held", milliseconds(30000), &ok);
  ASSERT_FALSE(held.is_null()) << DaemonLog();
  EXPECT_TRUE(ok) << held.dump(2);
  EXPECT_FALSE(JournalEvents("paused", "held").empty());
  // A latched controller, then the panel's clear-fault once the cause is gone.
  ASSERT_EQ(SimControl("stuck 4"), "ok");
  ASSERT_TRUE(PollPanel([](const Regs& r) { return r[io::kRegBoothState] == static_cast<uint16_t>(io::BoothState::kFault); },
                        milliseconds(3000)));
  ASSERT_EQ(SimControl("stuck none"), "ok");
  ASSERT_TRUE(panel_.WriteCoil(5));  // clear_fault_request
  EXPECT_TRUE(PollPanel([](const Regs& r) { return r[io::kRegBoothState] == 0; }, milliseconds(3000)))
      << DaemonLog();
  EXPECT_TRUE(WaitJournalEvent("controller_cleared", milliseconds(2000))) << DaemonLog();
}

}  // namespace
}  // namespace impasto::daemon_test

namespace impasto::daemon_test {
namespace {

// A lamp that draws no current once lit (blown, or the controller's current sensor dead,
// which would blind its stuck-lamp guard) fails the job at that lamp, lamps off.
TEST_F(BoothTest, LitLampWithoutCurrentFailsTheJobNamingIt) {
  ASSERT_EQ(SimControl("current 0"), "ok");
  ASSERT_TRUE(StartDaemon());
  DropJob("dark_lamp");
  bool ok = true;
  nlohmann::json r = WaitResult("dark_lamp", milliseconds(20000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_FALSE(ok);
  const std::string msg = r["error"].value("message", "");
  EXPECT_NE(msg.find("0 mA"), std::string::npos) << msg;
  EXPECT_NE(msg.find("current sensor"), std::string::npos) << msg;
  EXPECT_EQ(SimLamps(), 0u);
}

}  // namespace
}  // namespace impasto::daemon_test

namespace impasto::daemon_test {
namespace {

// A kill -9 between the two steps of moving an interrupted job (its result written into
// interrupted/, the job file still in running/) must not stop the next start: the booth comes
// up, says so in the journal, and leaves that job where it is, unclaimed.
TEST_F(BoothTest, HalfMovedInterruptedJobDoesNotStopTheNextStart) {
  fs::create_directories(spool_ / "running");
  fs::create_directories(spool_ / "interrupted");
  std::ofstream(spool_ / "running" / "torn.json") << R"({"name": "torn"})";
  std::ofstream(spool_ / "interrupted" / "torn.result.json") << R"({"interrupted": "earlier"})";
  ASSERT_TRUE(StartDaemon()) << DaemonLog();
  EXPECT_FALSE(JournalEvents("interrupt_failed").empty());
  EXPECT_TRUE(fs::exists(spool_ / "running" / "torn.json"));
  DropJob("after");
  bool ok = false;
  ASSERT_FALSE(WaitResult("after", milliseconds(30000), &ok).is_null()) << DaemonLog();
  EXPECT_TRUE(ok);
  EXPECT_TRUE(fs::exists(spool_ / "running" / "torn.json"));
}

}  // namespace
}  // namespace impasto::daemon_test

namespace impasto::daemon_test {
namespace {

pid_t DeadPid() {
  const pid_t pid = fork();
  if (pid == 0) _exit(0);
  waitpid(pid, nullptr, 0);
  return pid;
}

// A kill -9 after the archive was written and before the job was filed (found by the soak):
// the restarted daemon moves the job to interrupted/ and removes the temporary the kill left
// beside the archive; resumed, the job reuses all its frames, writes its archive again and is
// filed done, not refused as "a job of that name completed".
TEST_F(BoothTest, KilledAfterItsArchiveTheResumedJobIsFiledDone) {
  ASSERT_TRUE(StartDaemon());
  DropJob("whole");
  bool ok = false;
  ASSERT_FALSE(WaitResult("whole", milliseconds(30000), &ok).is_null()) << DaemonLog();
  ASSERT_TRUE(ok);
  daemon_.Stop();
  // The state the kill leaves: every frame and the archive on disk, the job still running.
  fs::copy(out_ / "whole", out_ / "late", fs::copy_options::recursive);
  const fs::path temp = out_ / "late" / (".painting.tmp" + std::to_string(DeadPid()) + "_7.exr");
  std::ofstream(temp) << "half an archive";
  const fs::path live_temp = out_ / "late" / (".painting.tmp" + std::to_string(::getpid()) + "_8.exr");
  std::ofstream(live_temp) << "a writer at work";
  fs::create_directories(spool_ / "running");
  std::ofstream(spool_ / "running" / "late.json") << R"({"name": "late"})";
  ASSERT_TRUE(StartDaemon()) << DaemonLog();
  EXPECT_TRUE(fs::exists(spool_ / "interrupted" / "late.json"));
  EXPECT_FALSE(fs::exists(temp)) << "the temporary a kill left must be removed";
  EXPECT_TRUE(fs::exists(live_temp)) << "a live process's temporary is not ours to remove";
  fs::remove(live_temp);
  std::string out;
  ASSERT_EQ(Cli("booth resume late --spool '" + spool_.string() + "'", &out), 0) << out;
  nlohmann::json r = WaitResult("late", milliseconds(30000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_TRUE(ok) << r.dump(2);
  EXPECT_EQ(r["frames_reused"].size(), 9u) << r.dump(2);
  EXPECT_TRUE(fs::exists(out_ / "late" / "painting.exr"));
}

// An MCU reset right after a lamp switched off makes the retake's lamp rest its minimum
// off-time first (found by the soak with a short settle): the retake waits it out instead of
// failing the job, and the spoilt attempt's exposure is closed in the ledger, not left open.
TEST_F(BoothTest, RetakeAfterAResetWaitsOutTheLampsRest) {
  ASSERT_TRUE(StartDaemon({{"lamps", {{"default", {{"settle_ms", 40}, {"exposure_ms", 30}}}}}}));
  DropJob("rest");
  const auto end = std::chrono::steady_clock::now() + milliseconds(20000);
  while (JournalEvents("frame_saved", "rest").size() < 2 && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(milliseconds(2));
  }
  ASSERT_EQ(SimControl("reset 3"), "ok");
  bool ok = false;
  nlohmann::json r = WaitResult("rest", milliseconds(30000), &ok);
  ASSERT_FALSE(r.is_null()) << DaemonLog();
  EXPECT_TRUE(ok) << r.dump(2) << DaemonLog();
  daemon_.Stop();
  // Every "on" has its "off" after a clean stop.
  std::set<int64_t> open;
  for (const auto& l : LedgerLines(out_ / "dose.jsonl")) {
    if (l.value("record", "") == "on") open.insert(l.value("id", int64_t{0}));
    if (l.value("record", "") == "off") open.erase(l.value("id", int64_t{0}));
  }
  EXPECT_TRUE(open.empty()) << open.size() << " exposure(s) left open";
}

}  // namespace
}  // namespace impasto::daemon_test
