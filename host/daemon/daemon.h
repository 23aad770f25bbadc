// The daemon's event loop (ARCHITECTURE.md "The daemon's threads"): one thread owns the
// state (spool, counters, panel snapshot) and wakes every poll_ms to take panel requests,
// publish the panel, watch the controller link and start the next job.  A job runs on one
// worker thread (the bounded pool is one job at a time; the estimator fans out inside it), so
// the loop keeps publishing while frames are captured and the estimator runs.  The rig
// client's own supervisor thread heartbeats the controller, and its reader thread is never
// blocked: events are polled.  The Modbus server has its own thread and reads a snapshot.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "daemon/config.h"
#include "daemon/job_runner.h"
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

  // Spool, journal, panel, controller link (retried later when absent), then recovery of
  // jobs left in running/ by a daemon that died: lamps off first, then each is failed
  // "interrupted" (never re-run: it may already have exposed the painting).
  Status Start();
  // The loop, until `stop` is set (SIGTERM/SIGINT): then lamps off, the running job failed
  // "stopped", everything closed.  Returns the process exit code (0).
  int Run(const std::atomic<int>& stop_signal);

 private:
  void Tick();
  void EnsureRig();
  void StartNextJob();
  void ReapJob(bool wait);
  void Stop(const std::string& cause);
  void Publish();
  void Note(const std::string& event, nlohmann::json fields = nlohmann::json::object());

  DaemonConfig config_;
  std::optional<Spool> spool_;
  Journal journal_;
  io::ModbusPanel panel_;
  bool panel_on_ = false;
  std::shared_ptr<rig::RigClient> rig_;
  std::chrono::steady_clock::time_point next_connect_{};
  bool link_reported_down_ = false;

  // The running job (owned by the loop; the worker only touches progress_ and outcome_).
  std::thread worker_;
  std::optional<ClaimedJob> job_;
  JobProgress progress_;
  JobOutcome outcome_;
  std::atomic<bool> worker_done_{false};
  std::string cancel_cause_;

  bool paused_ = false;  // true: jobs wait for start_request
  uint32_t completed_ = 0, failed_ = 0;
  uint16_t last_error_ = 0;
};

}  // namespace impasto::daemon
