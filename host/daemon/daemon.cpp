// The event loop.
#include "daemon/daemon.h"

#include <algorithm>
#include <cstdio>

#include "common/atomic_file.h"
#include "daemon/frame_store.h"
#include "daemon/log.h"
#include "protocol/messages.h"
#include "protocol/names.h"

namespace impasto::daemon {
namespace {

// Panel code for "the controller is latched" (booth_state fault): a device error.
uint16_t ControllerFaultCode() { return io::PanelErrorCode(ErrorCode::kDevice); }

// What makes two failures "the same cause" for the fault latch: the code and where it
// happened (a missing camera device, a calibration folder), not the frame-specific message.
std::string CauseOf(const Error& e) { return std::string(ErrorCodeName(e.code)) + "|" + e.where; }

}  // namespace

void Daemon::Note(const std::string& event, nlohmann::json fields) {
  const Status s = journal_.Append(event, std::move(fields));
  // The journal is the record of what happened overnight: a failure is loud, not fatal (the
  // lamps' safety does not depend on it).
  if (!s.ok()) log::Error("journal: " + s.error().ToString());
}

Daemon::Daemon(DaemonConfig config) : config_(std::move(config)), paused_(!config_.auto_run) {}

Daemon::~Daemon() {
  {
    std::lock_guard<std::mutex> lock(processing_mu_);
    closing_ = true;  // a capture worker waiting to hand over gives up: the job stays in running/
  }
  processing_free_.notify_all();
  if (worker_.joinable()) {
    progress_.cancel = true;
    worker_.join();
  }
  if (processor_.joinable()) {
    processing_progress_.cancel = true;  // ProcessCapture writes nothing after it
    processor_.join();
  }
}

Status Daemon::Start() {
  IMPASTO_ASSIGN_OR_RETURN(Spool spool, Spool::Open(config_.spool));
  spool_ = std::move(spool);
  std::error_code ec;
  std::filesystem::create_directories(config_.output, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create the output folder: " + ec.message(), config_.output.string());
  std::filesystem::create_directories(config_.spool / "requests", ec);
  IMPASTO_RETURN_IF_ERROR(journal_.Open(config_.spool / "journal.jsonl"));
  IMPASTO_RETURN_IF_ERROR(ledger_.Open(config_.output / "dose.jsonl"));
  Note("daemon_started", {{"config", config_.source.string()}, {"rig", config_.rig},
                          {"camera", config_.camera}});
  // A lamp the dead daemon had lit is charged up to now: the ledger over-counts, never under.
  const int64_t now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                             std::chrono::system_clock::now().time_since_epoch()).count();
  auto closed = ledger_.CloseOpenExposures(now_ms, "daemon restarted");
  if (!closed.ok()) return closed.error();
  if (*closed > 0) {
    Note("dose_recovered", {{"open_exposures_closed", *closed}});
    log::Warn(std::to_string(*closed) + " lamp exposure(s) left open by a crash were closed at restart");
  }
  RigLink::Options lo;
  lo.rig.port = config_.rig;
  lo.rig.heartbeat_period = std::chrono::milliseconds(config_.heartbeat_ms);
  lo.rig.max_attempts = config_.rig_max_attempts;
  link_ = std::make_unique<RigLink>(lo, [this](const std::string& event, const std::string& line) {
    Note(event, {{"message", line}});
    log::Info("controller: " + line);
  });
  link_->Start();
  IMPASTO_RETURN_IF_ERROR(StartGpio());
  const std::vector<ClaimedJob> left = spool_->Running();
  if (!left.empty()) {
    // Safety first: the dead daemon may have left a lamp lit.  (The controller cuts it on its
    // own 1 s after the heartbeats stopped: firmware/README.md.)
    link_->RequestLampsOff();
    for (const ClaimedJob& j : left) {
      nlohmann::json result = {{"job_file", j.file}, {"interrupted", UtcNow()},
                               {"error", ErrorJson(MakeError(ErrorCode::kInternal, "interrupted",
                                                             "daemon restarted during the job"))}};
      // What the job already has and what the painting already received, for the operator
      // who decides whether to resume it.
      auto spec = ReadJobFile(j.path, j.file);
      if (spec.ok()) {
        SweepJobOutput(spec->name);  // what the dead daemon was writing is no file
        result["name"] = spec->name;
        result["artwork"] = spec->artwork;
        result["frames_saved"] = SavedFrameLamps(config_.output / spec->name);
        auto dose = ledger_.Artwork(spec->artwork);
        if (dose.ok()) result["artwork_dose_lux_s"] = dose->total_lux_s;
      }
      // A kill between Interrupt's two steps (result written, job not yet moved) makes the
      // next attempt find the result already there.  The booth must still start: the job
      // stays in running/, which is never claimed, for a person to sort out.
      if (const Status moved = spool_->Interrupt(j, result); !moved.ok()) {
        Note("interrupt_failed", {{"job_file", j.file}, {"error", ErrorJson(moved.error())}});
        log::Error("job " + j.file + " left in running/: " + moved.error().ToString());
        continue;
      }
      Note("interrupted", result);
      log::Warn("job " + j.file + " was interrupted by a restart: moved to interrupted/ (resume it with `impasto booth resume`)");
      ++interrupted_;
    }
  }
  // The panel opens last: a panel that answers means start-up recovery is done and journalled.
  if (config_.modbus_port != 0) {
    io::PanelOptions po;
    po.address = config_.modbus_address;
    po.port = config_.modbus_port;
    po.allow_write = config_.modbus_allow_write;
    po.max_connections = config_.modbus_max_connections;
    po.idle_timeout = std::chrono::seconds(config_.modbus_idle_timeout_s);
    IMPASTO_RETURN_IF_ERROR(panel_.Start(po));
    panel_on_ = true;
  }
  Publish();
  return OkStatus();
}

Status Daemon::StartGpio() {
  if (!config_.gpio) return OkStatus();
  IMPASTO_ASSIGN_OR_RETURN(gpio_, BoothGpio::Open(*config_.gpio));
  BoothGpio::Callbacks cb;
  cb.door = [this](bool open) { OnDoor(open); };
  cb.error = [this](const std::string& line) {
    Note("gpio_error", {{"message", line}});
    log::Error("gpio: " + line);
  };
  return gpio_->Start(std::move(cb));
}

// On BoothGpio's thread, so the lamps go dark without waiting for the loop's next tick; the
// worker sees door_open within 10 ms and holds (job_runner.cpp), the loop stops claiming.
void Daemon::OnDoor(bool open) {
  if (open) {
    progress_.door_opened_ms = io::MonotonicUs() / 1000;  // before door_open: never stale
    progress_.door_open = true;
    progress_.door_openings++;
    link_->RequestLampsOff();
  } else {
    progress_.door_open = false;
  }
  Note(open ? "door_opened" : "door_closed", {{"line", gpio_->DescribeDoor()}});
  log::Warn(std::string("booth door ") + (open ? "opened: lamps off, capture held" : "closed"));
}

// A kill -9 in the middle of an atomic write leaves its temporary (".painting.tmpPID_N.exr")
// beside the real name; a job's folders are swept when it is found interrupted and before it
// runs, so no partial file outlives the crash that made it.
void Daemon::SweepJobOutput(const std::string& job_name) {
  const std::filesystem::path job_dir = config_.output / job_name;
  for (const std::filesystem::path& dir : {job_dir, FramesDir(job_dir)}) {
    auto removed = RemoveAbandonedTemporaries(dir);
    if (!removed.ok()) {
      log::Warn("cannot sweep " + dir.string() + ": " + removed.error().ToString());
    } else if (*removed > 0) {
      Note("temporaries_removed", {{"dir", dir.string()}, {"count", *removed}});
      log::Info(std::to_string(*removed) + " temporary file(s) a crash left in " + dir.string() + " removed");
    }
  }
}

bool Daemon::ReadyForJob() {
  const ControllerSnapshot c = link_->Snapshot();
  if (fault_latched_) return false;
  if (!c.connected || !c.status_known) {
    fault_reason_ = c.last_error.empty() ? "lamp controller not connected"
                                         : "lamp controller: " + c.last_error;
    return false;
  }
  if (c.state == IMPASTO_STATE_SHUTDOWN) {
    // The controller latched (watchdog, door, over-time, stuck lamp, a crash's heartbeat
    // loss): nothing is claimed until a person has looked and cleared it.
    const std::string reason = std::string("lamp controller shut down: ") +
                               impasto_shutdown_reason_name(c.shutdown_reason) + " (detail " +
                               std::to_string(c.shutdown_detail) + "); clear it with `impasto booth clear`";
    if (reason != fault_reason_) {
      Note("fault", {{"reason", reason}});
      log::Error(reason);
    }
    fault_reason_ = reason;
    last_error_ = ControllerFaultCode();
    return false;
  }
  fault_reason_.clear();
  return !DoorOpen();  // an open door: nothing is claimed until it closes
}

void Daemon::StartNextJob() {
  if (job_ || paused_ || std::chrono::steady_clock::now() < hold_claims_until_ || !ReadyForJob()) return;
  std::shared_ptr<rig::RigClient> rig = link_->client();
  if (!rig) return;
  auto claimed = spool_->ClaimNext();
  if (!claimed.ok()) {
    log::Error(claimed.error().ToString());
    last_error_ = io::PanelErrorCode(claimed.error().code);
    return;
  }
  if (!claimed->has_value()) {
    if (!config_.auto_run) paused_ = true;  // start_request ran the queue to its end
    return;
  }
  const ClaimedJob job = **claimed;
  // Names never collide: a job file or an output name already used is refused, never run.
  std::string collision;
  auto spec = ReadJobFile(job.path, job.file);
  if (spool_->FileUsed(job.file)) {
    collision = "a job file named " + job.file + " was already run (see done/, failed/, interrupted/)";
  } else if (spec.ok()) {
    collision = OutputCollision(config_.output / spec->name, spec->resume);
  }
  if (collision.empty() && spec.ok()) SweepJobOutput(spec->name);
  if (!collision.empty()) {
    const Error e = MakeError(ErrorCode::kInvalidArgument, "refused: " + collision, job.file);
    const Status s = spool_->Refuse(job, {{"job_file", job.file}, {"error", ErrorJson(e)}});
    if (!s.ok()) log::Error("cannot file the refused job: " + s.error().ToString());
    Note("refused", {{"job_file", job.file}, {"error", ErrorJson(e)}});
    log::Error("job " + job.file + " " + e.message);
    ++failed_;
    last_error_ = io::PanelErrorCode(e.code);
    return;
  }
  job_ = job;
  if (spec.ok()) artwork_ = spec->artwork;
  RefreshArtworkDose();
  const ControllerSnapshot cs = link_->Snapshot();
  Note("claimed", {{"job_file", job_->file}, {"controller_state", cs.state},
                   {"controller_reason", cs.shutdown_reason}});
  log::Info("job " + job_->file + " started");
  progress_.phase = JobPhase::kQueued;
  progress_.cancel = false;
  progress_.pause = false;
  progress_.held = false;
  progress_.current_lamp = -1;
  progress_.lamps_done = 0;
  progress_.lamps_total = 0;
  worker_done_ = false;
  cancel_cause_.clear();
  const JobContext ctx{&config_, rig.get(), &journal_, &progress_, link_.get(), &ledger_};
  // The worker holds its own reference: the client outlives the job whatever the link does.
  worker_ = std::thread([this, ctx, rig, job = *job_] {
    (void)rig;
    JobOutcome out = CaptureJob(job, ctx);
    if (out.captured) {
      // Straight to the processing worker, without waiting for the loop's next tick; while the
      // previous job still processes, this one waits here, shown as processing.
      progress_.phase = JobPhase::kProcessing;
      handed_over_ = HandOver(job, std::move(out.captured));
    }
    outcome_ = std::move(out);
    worker_done_ = true;
  });
}

// On the capture worker.  The context of the processing has no controller: it lights nothing.
bool Daemon::HandOver(const ClaimedJob& job, std::shared_ptr<CapturedJob> captured) {
  std::unique_lock<std::mutex> lock(processing_mu_);
  processing_free_.wait(lock, [&] { return !processing_job_ || closing_; });
  if (closing_) return false;
  processing_job_ = job;
  processing_progress_.phase = JobPhase::kProcessing;
  processing_progress_.cancel = false;
  processor_done_ = false;
  processing_active_ = true;
  JobContext ctx;
  ctx.config = &config_;
  ctx.journal = &journal_;
  ctx.progress = &processing_progress_;
  ctx.ledger = &ledger_;
  processor_ = std::thread([this, ctx, captured = std::move(captured)]() mutable {
    processing_outcome_ = ProcessJob(std::move(captured), ctx);  // frees the frames on return
    processor_done_ = true;
  });
  return true;
}

void Daemon::RecordOutcome(const JobOutcome& out) {
  if (out.ok || out.error.message == "stopped") {
    last_cause_.clear();
    same_cause_count_ = 0;
    return;
  }
  const std::string cause = CauseOf(out.error);
  same_cause_count_ = cause == last_cause_ ? same_cause_count_ + 1 : 1;
  last_cause_ = cause;
  if (same_cause_count_ >= config_.fault_latch_after) {
    // The same failure on every job in turn (a bad camera path, a hanging camera, a missing
    // calibration) would burn the night's queue: stop and wait for a person.
    fault_latched_ = true;
    fault_reason_ = "the same failure on " + std::to_string(same_cause_count_) +
                    " consecutive jobs: " + out.error.ToString() + "; clear with `impasto booth clear`";
    Note("fault", {{"reason", fault_reason_}});
    log::Error("queue stopped: " + fault_reason_);
  }
}

void Daemon::ReapJob(bool wait) {
  if (!job_ || (!wait && !worker_done_.load())) return;
  worker_.join();
  progress_.phase = JobPhase::kFinished;
  progress_.current_lamp = -1;
  JobOutcome out = std::move(outcome_);
  outcome_ = JobOutcome{};
  const ClaimedJob job = *job_;
  job_.reset();  // the capture slot is free: the next job may be claimed
  if (handed_over_.exchange(false)) return;  // the processing worker has it
  if (!out.ok && !cancel_cause_.empty() && out.error.message == "stopped") {
    out.error.where = cancel_cause_;
    out.result["error"] = ErrorJson(out.error);
  }
  FileOutcome(job, std::move(out));
}

void Daemon::ReapProcessing() {
  if (!processor_done_.load()) return;
  ClaimedJob job;
  {
    std::lock_guard<std::mutex> lock(processing_mu_);
    if (!processing_job_) return;
    processor_.join();  // done: its last act was processor_done_
    job = *processing_job_;
  }
  // Filed before the slot frees, so the journal has this job's done before the next one's
  // processing.
  FileOutcome(job, std::move(processing_outcome_));
  processing_outcome_ = JobOutcome{};
  processing_progress_.phase = JobPhase::kFinished;
  {
    std::lock_guard<std::mutex> lock(processing_mu_);
    processing_job_.reset();
    processor_done_ = false;
    processing_active_ = false;
  }
  processing_free_.notify_all();
}

void Daemon::FileOutcome(const ClaimedJob& job, JobOutcome out) {
  if (out.requeue) {
    // The controller latched between the claim and the first lamp: back to the queue,
    // untouched; the booth shows the fault at the next tick.
    const Status u = spool_->Unclaim(job);
    if (u.ok()) {
      Note("requeued", {{"job_file", job.file}, {"reason", out.error.message}});
      hold_claims_until_ = std::chrono::steady_clock::now() + std::chrono::seconds(1);
      log::Warn("job " + job.file + " not started (" + out.error.message + "): back in the queue");
      return;
    }
    log::Error("cannot put the job back in the queue: " + u.error().ToString());
  }
  out.result["finished"] = UtcNow();
  const Status s = spool_->Finish(job, out.ok, out.result);
  if (!s.ok()) log::Error("cannot file the job's result: " + s.error().ToString());
  RefreshArtworkDose();
  if (out.ok) {
    ++completed_;
    last_archive_ms_ = static_cast<uint32_t>(out.result.value("last_frame_to_archive_ms", 0.0));
    Note("done", {{"job_file", job.file}, {"archive", out.result.value("archive", "")},
                  {"last_frame_to_archive_ms", out.result.value("last_frame_to_archive_ms", 0.0)}});
    log::Info("job " + job.file + " done: " + out.result.value("archive", ""));
  } else {
    ++failed_;
    // Belt and braces: the worker switched the lamps off on its way out; say it again from
    // the link's thread in case its last command was lost.
    link_->RequestLampsOff();
    if (out.error.message != "stopped") last_error_ = io::PanelErrorCode(out.error.code);
    Note("failed", {{"job_file", job.file}, {"error", ErrorJson(out.error)}});
    log::Error("job " + job.file + " failed: " + out.error.ToString());
  }
  RecordOutcome(out);
}

void Daemon::Stop(const std::string& cause) {
  if (!job_) return;
  cancel_cause_ = cause;
  progress_.cancel = true;
  // Lamps off now, without waiting for the worker to notice; the worker's own clean-up
  // switches them off again after its last command (firmware/core/link.c: ABORT clears the
  // sequence and the manual mask, and runs ahead of any command still in flight).
  link_->RequestLampsOff();
  Note("stop_requested", {{"job_file", job_->file}, {"cause", cause}});
}

void Daemon::RefreshArtworkDose() {
  dose_refreshed_ = std::chrono::steady_clock::now();
  if (artwork_.empty()) return;
  auto d = ledger_.Artwork(artwork_);
  if (d.ok()) artwork_dose_lux_s_ = d->total_lux_s;
}

io::BoothState Daemon::State() const {
  if (job_ && progress_.cancel.load()) return io::BoothState::kStopping;
  if (DoorOpen()) return io::BoothState::kDoorOpen;
  if (!job_ && Processing()) return io::BoothState::kProcessing;  // nothing captures meanwhile
  if (!job_) return fault_reason_.empty() ? io::BoothState::kIdle : io::BoothState::kFault;
  if (progress_.held.load()) return io::BoothState::kPaused;  // paused, the current step done
  return progress_.phase.load() == JobPhase::kProcessing ? io::BoothState::kProcessing
                                                         : io::BoothState::kCapturing;
}

void Daemon::Publish() {
  const io::BoothState state = State();
  if (gpio_) gpio_->SetState(state);  // the status light follows booth_state
  if (!panel_on_) return;
  io::PanelState st;
  st.state = state;
  if (job_) {
    // Capture is 90 % of the bar (frames done of the job's lamps), processing the rest.
    const int total = progress_.lamps_total.load(), done = progress_.lamps_done.load();
    if (progress_.phase.load() == JobPhase::kProcessing) st.progress_permille = 900;
    else if (total > 0) st.progress_permille = std::clamp(900 * done / total, 0, 900);
    // The ledger is re-read at most once a second while a job runs (it is a whole file).
    if (std::chrono::steady_clock::now() - dose_refreshed_ > std::chrono::seconds(1)) RefreshArtworkDose();
  } else if (Processing()) {
    st.progress_permille = 900;  // the last job processes, nothing captures
  }
  st.current_lamp = progress_.current_lamp.load();
  st.last_error_code = last_error_;
  st.jobs_completed = completed_;
  st.jobs_failed = failed_;
  const size_t queued = spool_ ? spool_->Pending().size() : 0;
  st.jobs_queued = static_cast<uint16_t>(std::min<size_t>(queued, 65535));
  st.uptime_s = static_cast<uint32_t>(
      std::chrono::duration_cast<std::chrono::seconds>(std::chrono::steady_clock::now() - started_).count());
  const ControllerSnapshot c = link_->Snapshot();
  if (c.connected && c.status_known) {
    st.controller_state = c.state;
    st.door = (c.inputs & IMPASTO_INPUT_DOOR_OPEN) ? io::DoorState::kOpen : io::DoorState::kClosed;
    if (c.state == IMPASTO_STATE_SHUTDOWN) st.controller_reason = c.shutdown_reason;
  }
  if (gpio_ && gpio_->has_door()) {  // either door switch open: open (protocol/modbus.md)
    if (gpio_->door_open()) st.door = io::DoorState::kOpen;
    else if (st.door == io::DoorState::kUnknown) st.door = io::DoorState::kClosed;
  }
  if (fault_latched_) st.fault_cause = io::FaultCause::kRepeatedFailure;
  else if (!fault_reason_.empty()) {
    st.fault_cause = c.connected && c.status_known ? io::FaultCause::kControllerShutdown
                                                   : io::FaultCause::kControllerUnreachable;
  }
  st.jobs_interrupted = static_cast<uint16_t>(std::min<size_t>(spool_ ? spool_->Interrupted().size() : 0, 65535));
  st.last_archive_ms = last_archive_ms_;
  st.artwork_dose_lux_s = artwork_dose_lux_s_;
  if (!artwork_.empty()) {
    if (auto b = config_.BudgetLuxH(artwork_)) st.artwork_budget_lux_s = *b * kLuxSecondsPerLuxHour;
  }
  (void)panel_.Publish(st);
}

// Operator requests dropped as files into spool/requests/ by `impasto booth clear` (the
// daemon owns the controller's port exclusively, so the CLI cannot clear it directly).
void Daemon::TakeRequests() {
  const std::filesystem::path clear = config_.spool / "requests" / "clear_fault";
  std::error_code ec;
  if (!std::filesystem::exists(clear, ec)) return;
  std::filesystem::remove(clear, ec);
  ClearFault("impasto booth clear");
}

void Daemon::ClearFault(const std::string& by) {
  Note("clear_requested", {{"fault", fault_reason_}, {"by", by}});
  log::Info("clear-fault requested by " + by + (fault_reason_.empty() ? std::string() : ": " + fault_reason_));
  fault_latched_ = false;
  last_cause_.clear();
  same_cause_count_ = 0;
  if (link_->Snapshot().state == IMPASTO_STATE_SHUTDOWN) {
    link_->RequestClear([this](Status s) {
      if (s.ok()) Note("controller_cleared");
      else Note("controller_clear_failed", {{"error", ErrorJson(s.error())}});
      log::Info(s.ok() ? "controller shutdown cleared" : "controller clear failed: " + s.error().ToString());
    });
  }
  fault_reason_.clear();
}

// One panel command, accepted or refused with its reason (protocol/modbus.md v2): the
// panel's write is answered only once this has decided.
io::PanelResult Daemon::OnPanelCommand(const io::PanelRequest& r) {
  using R = io::PanelResult;
  switch (r.command) {
    case io::PanelCommand::kStart:
      paused_ = false;
      Note("start_requested", {{"peer", r.peer}});
      return R::kAccepted;
    case io::PanelCommand::kStop:
      paused_ = true;  // a stopped booth stays stopped until the next start
      if (job_) Stop("stop_request");
      else Note("stop_requested", {{"cause", "stop_request"}, {"peer", r.peer}});
      return R::kAccepted;
    case io::PanelCommand::kPause:
      if (!job_ || progress_.cancel.load() || progress_.phase.load() != JobPhase::kCapturing) {
        return R::kWrongState;
      }
      // After the current step: the worker holds before its next lamp, every lamp off.
      progress_.pause = true;
      paused_ = true;
      Note("pause_requested", {{"job_file", job_->file}, {"peer", r.peer}});
      return R::kAccepted;
    case io::PanelCommand::kResume:
      if (!progress_.pause.load() && !paused_) return R::kWrongState;
      progress_.pause = false;
      paused_ = false;
      Note("resume_requested", {{"peer", r.peer}});
      return R::kAccepted;
    case io::PanelCommand::kResumeInterrupted: {
      const std::vector<ClaimedJob> waiting = spool_->Interrupted();
      if (r.arg >= waiting.size()) return R::kBadArgument;
      const Status s = spool_->Resume(waiting[r.arg].file);
      Note("resume_interrupted", {{"job_file", waiting[r.arg].file}, {"peer", r.peer},
                                  {"ok", s.ok()}});
      if (!s.ok()) {
        log::Error("panel resume of " + waiting[r.arg].file + ": " + s.error().ToString());
        return R::kFailed;
      }
      return R::kAccepted;
    }
    case io::PanelCommand::kClearFault:
      if (job_) return R::kBusy;
      if (fault_reason_.empty() && !fault_latched_ && link_->Snapshot().state != IMPASTO_STATE_SHUTDOWN) {
        return R::kWrongState;
      }
      ClearFault("panel " + r.peer);
      return R::kAccepted;
  }
  return R::kUnknownCommand;
}

void Daemon::Tick() {
  if (panel_on_) {
    for (const io::RefusedWrite& w : panel_.TakeAccessLog()) {
      Note("panel_write_refused", {{"peer", w.peer}, {"function", w.function}, {"address", w.address},
                                   {"quantity", w.quantity}, {"suppressed", w.suppressed}});
      log::Warn("panel: " + w.ToString());
    }
    for (const io::PanelRequest& r : panel_.PollRequests()) {
      const io::PanelResult res = OnPanelCommand(r);
      Note("panel_command", {{"command", static_cast<int>(r.command)}, {"arg", r.arg},
                             {"peer", r.peer}, {"result", static_cast<int>(res)}});
      panel_.Complete(r.id, res);
    }
  }
  // Proof of progress for the controller's heartbeat: a loop that stops ticking (a wedged
  // daemon) stops the heartbeats, and the controller disarms on its own.
  link_->LoopAlive();
  TakeRequests();
  ReapProcessing();
  ReapJob(false);
  StartNextJob();
  Publish();
}

int Daemon::Run(const std::atomic<int>& stop_signal) {
  log::Info("running: spool " + config_.spool.string() +
            (panel_on_ ? ", panel " + config_.modbus_address + ":" + std::to_string(panel_.port()) : ""));
  while (stop_signal.load() == 0) {
    Tick();
    std::this_thread::sleep_for(std::chrono::milliseconds(config_.poll_ms));
  }
  const std::string cause = stop_signal.load() == 15 ? "SIGTERM" : "SIGINT";
  Stop(cause);
  // The capturing job stops at its next check, lamps off; a job already captured is processed
  // to its end (it lights nothing, and its light is spent): docs/daemon.md.
  while (job_ || Processing()) {
    Publish();  // the panel shows "stopping" while the capture winds down
    link_->LoopAlive();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    ReapProcessing();
    ReapJob(false);
  }
  link_->RequestLampsOff();
  if (!link_->Drain(std::chrono::milliseconds(3000))) log::Warn("lamps-off at exit not confirmed");
  if (gpio_) gpio_->Stop();  // the status light goes dark with the daemon
  Note("daemon_stopped", {{"cause", cause}});
  log::Info("stopped (" + cause + ")");
  panel_.Stop();
  return 0;
}

}  // namespace impasto::daemon
