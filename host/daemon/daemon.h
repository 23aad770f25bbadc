// The daemon's event loop (ARCHITECTURE.md "The daemon's threads"): one thread owns the
// state (spool, counters, panel snapshot) and wakes every poll_ms to take panel requests,
// publish the panel, read the controller's state and start the next job.  A job's capture
// runs on the capture worker and its processing on the processing worker (the estimator fans
// out inside it), so job k is processed while job k+1 captures, at most one of each; the loop
// keeps publishing meanwhile.  Everything that can block on the controller (connecting,
// status, events, lamps off) runs on the RigLink's thread (rig_link.h): the loop never waits
// for a device or the disk beyond a directory scan.  The Modbus server has its own thread and reads a snapshot.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "daemon/booth_gpio.h"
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
  void SweepJobOutput(const std::string& job_name);
  bool ReadyForJob();
  void RecordOutcome(const JobOutcome& out);
  // The capture worker's job: a failure is filed; a captured one the capture worker has
  // already handed to the processing worker itself (HandOver).
  void ReapJob(bool wait);
  // On the capture worker: waits until no job processes (the loop has filed the last one),
  // then starts the processing worker.  False when the daemon is being destroyed.
  bool HandOver(const ClaimedJob& job, std::shared_ptr<CapturedJob> captured);
  // Files the processed job once the processing worker is done, and frees its slot.
  void ReapProcessing();
  bool Processing() const { return processing_active_.load(); }
  // done/ or failed/ (or back to the queue), the journal, the panel's counters.
  void FileOutcome(const ClaimedJob& job, JobOutcome out);
  void Stop(const std::string& cause);
  void Publish();
  // The booth's GPIO (booth_gpio.h), when configured: opened after the controller link (a
  // door opening posts lamps-off to it), its light off when the daemon stops.
  Status StartGpio();
  void OnDoor(bool open);  // BoothGpio's thread
  bool DoorOpen() const { return gpio_ && gpio_->door_open(); }
  // booth_state as the panel and the status light show it.
  io::BoothState State() const;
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
  // The job processing while the next one captures (docs/daemon.md "Processing as frames
  // arrive"): at most one, so at most two jobs' frames are held.  A stop or a signal does not
  // cancel it: it lights nothing and its frames' light is already spent.
  // processing_mu_ guards processor_, processing_job_ and closing_ between the capture worker
  // (HandOver) and the loop (ReapProcessing); processing_outcome_ is the processor's until
  // processor_done_.
  std::mutex processing_mu_;
  std::condition_variable processing_free_;
  std::thread processor_;
  std::optional<ClaimedJob> processing_job_;
  JobProgress processing_progress_;
  JobOutcome processing_outcome_;
  std::atomic<bool> processor_done_{false};
  std::atomic<bool> processing_active_{false};  // the panel's and the shutdown's view
  std::atomic<bool> handed_over_{false};        // the capture worker's job went to processing
  bool closing_ = false;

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
  // Last member: destroyed first, so its thread never outlives link_ or progress_.
  std::unique_ptr<BoothGpio> gpio_;
};

}  // namespace impasto::daemon
