// The booth in a temporary directory for impastod's integration tests: a small simulated
// painting (`impasto simulate`, 160x120), a calibration bundle made from the simulator's own
// lamps, white boards and dark frame (calib::WriteBundle), a camera stack replaying the nine
// lamp frames and then the dark frame in capture order, the lamp controller (impasto-fw-sim
// on a unix socket) and impastod itself with a Modbus panel on loopback.
#pragma once

#include <sys/types.h>

#include <array>
#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "archive/archive.h"
#include "child_process.h"

namespace impasto::daemon_test {

using Child = test_support::ChildProcess;  // stopped by its own pid only

// libmodbus client of the daemon's panel (protocol/modbus.md).
class PanelClient {
 public:
  ~PanelClient();
  bool Connect(int port, std::chrono::milliseconds timeout);
  // Registers 0..9, or false when the read failed.
  bool Read(std::array<uint16_t, 10>* regs);
  bool WriteCoil(int address);

 private:
  void* ctx_ = nullptr;  // modbus_t*, kept out of this header
};

// Mean angle (degrees) between an archive's normals and the simulator's truth normals
// (truth_exr) over the archive's valid pixels; 180 when the truth cannot be read.
double MeanNormalErrorDeg(const archive::Archive& a, const std::filesystem::path& truth_exr);

class BoothTest : public ::testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;

  bool StartSim();                    // impasto-fw-sim on link_ / control_
  bool StartDaemon(const nlohmann::json& overrides = nlohmann::json::object());
  void DropJob(const std::string& name, const nlohmann::json& extra = nlohmann::json::object(),
               const std::string& file = "");
  // The job's result JSON once it appears in done/ or failed/ (null on timeout).
  nlohmann::json WaitResult(const std::string& name, std::chrono::milliseconds timeout,
                            bool* ok = nullptr);
  // The sim's physical lamp outputs (`get` on its control socket); 0xFFFF when unreadable.
  unsigned SimLamps();
  // One line to the sim's control socket, its one-line answer ("" when unreachable).
  std::string SimControl(const std::string& command);
  // Journal entries with this event (and, when given, this "job" or "job_file" field).
  std::vector<nlohmann::json> JournalEvents(const std::string& event, const std::string& job = "");
  // Polls the journal until `event` appears (true) or the timeout passes: a controller event
  // is journalled from the link's thread, so it may land just after the panel shows its effect.
  bool WaitJournalEvent(const std::string& event, std::chrono::milliseconds timeout);
  // Runs `impasto ARGS...` and returns its exit status; its output goes to *out.
  int Cli(const std::string& args, std::string* out = nullptr);
  // Polls the panel until `pred` holds (true) or the timeout passes; remembers every
  // booth_state seen in states_seen_.
  template <typename Pred>
  bool PollPanel(Pred pred, std::chrono::milliseconds timeout);
  std::string DaemonLog() const;

  // The simulated painting's size: a fixture deriving from this one may set it in its
  // constructor (SetUp reads it).
  std::string sim_size_ = "160x120";
  std::filesystem::path dir_;
  std::filesystem::path stack_dir_, camera_dir_, bundle_root_, spool_, out_;
  std::string version_id_;
  std::string link_, control_;
  int panel_port_ = 0;
  Child sim_, daemon_;
  PanelClient panel_;
  std::array<uint16_t, 10> regs_{};
  std::vector<int> states_seen_;
};

template <typename Pred>
bool BoothTest::PollPanel(Pred pred, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (panel_.Read(&regs_)) {
      if (states_seen_.empty() || states_seen_.back() != regs_[1]) states_seen_.push_back(regs_[1]);
      if (pred(regs_)) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

}  // namespace impasto::daemon_test
