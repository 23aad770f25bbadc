// The daemon's event loop (ARCHITECTURE.md "The daemon's threads"): one thread owns the
// state (spool, counters, panel snapshot) and wakes every poll_ms to take panel requests,
// publish the panel, read the controller's state and start the next job.  A job runs on one
// worker thread (the bounded pool is one job at a time; the estimator fans out inside it), so
// the loop keeps publishing while frames are captured and the estimator runs.  Everything
// that can block on the controller (connecting, status, events, lamps off) runs on the
// RigLink's thread (rig_link.h): the loop never waits for a device or the disk beyond a
// directory scan.  The Modbus server has its own thread and reads a snapshot.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "daemon/config.h"
#include "daemon/dose_ledger.h"
#include "daemon/job_runner.h"
#include "daemon/rig_link.h"
#include "daemon/journal.h"
#include "daemon/spool.h"
#include "io/modbus_panel.h"
#include "rig/rig_client.h"

namespace impasto::daemon {

class Daemon {
 public:
  explicit Daemon(DaemonConfig config);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Spool, journal, dose ledger, panel, controller link (its own thread, retrying), then
  // recovery after a daemon that died: open dose records closed (charged up to now), lamps
  // off, and each job left in running/ moved to interrupted/ with the frames it has (never
  // re-run by itself: it may already have exposed the painting; `impasto booth resume`).
  Status Start();
  // The loop, until `stop` is set (SIGTERM/SIGINT): then lamps off, the running job failed
  // "stopped", everything closed.  Returns the process exit code (0).
  int Run(const std::atomic<int>& stop_signal);

 private:
  void Tick();
  void TakeRequests();
  // Clears the daemon's fault latch and, when latched, the controller's shutdown.
  void ClearFault(const std::string& by);
  io::PanelResult OnPanelCommand(const io::PanelRequest& r);
  void RefreshArtworkDose();
  void StartNextJob();
  // Whether a job may be claimed now; sets fault_reason_ when the booth is in fault.
  bool ReadyForJob();
  void RecordOutcome(const JobOutcome& out);
  void ReapJob(bool wait);
  void Stop(const std::string& cause);
  void Publish();
  void Note(const std::string& event, nlohmann::json fields = nlohmann::json::object());

  DaemonConfig config_;
  std::optional<Spool> spool_;
  Journal journal_;
  DoseLedger ledger_;
  io::ModbusPanel panel_;
  bool panel_on_ = false;
  std::unique_ptr<RigLink> link_;

  // The running job (owned by the loop; the worker only touches progress_ and outcome_).
  std::thread worker_;
  std::optional<ClaimedJob> job_;
  JobProgress progress_;
  JobOutcome outcome_;
  std::atomic<bool> worker_done_{false};
  std::string cancel_cause_;

  bool paused_ = false;  // true: jobs wait for start_request
  uint32_t completed_ = 0, failed_ = 0, interrupted_ = 0;
  uint16_t last_error_ = 0;
  // Fault: the booth takes no job until an operator clears it (spool/requests/clear_fault,
  // `impasto booth clear`).  Set by a latched controller or by the same failure cause on
  // fault_latch_after consecutive jobs.
  std::string fault_reason_;
  bool fault_latched_ = false;  // the daemon's own latch (the controller's is read live)
  std::string last_cause_;
  int same_cause_count_ = 0;
  // After a requeue, no claim until the controller's state has been read again.
  std::chrono::steady_clock::time_point hold_claims_until_{};
  // Panel figures (protocol/modbus.md v2).
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
  uint32_t last_archive_ms_ = 0;
  std::string artwork_;  // the current (else the last) job's artwork
  double artwork_dose_lux_s_ = 0.0;
  std::chrono::steady_clock::time_point dose_refreshed_{};
};

}  // namespace impasto::daemon
