// The event loop.
#include "daemon/daemon.h"

#include <cstdio>

namespace impasto::daemon {
namespace {

void Log(const std::string& line) {
  std::fprintf(stderr, "%s impastod: %s\n", UtcNow().c_str(), line.c_str());
}

}  // namespace

void Daemon::Note(const std::string& event, nlohmann::json fields) {
  const Status s = journal_.Append(event, std::move(fields));
  // The journal is the record of what happened overnight: a failure is loud, not fatal (the
  // lamps' safety does not depend on it).
  if (!s.ok()) Log("journal: " + s.error().ToString());
}

Daemon::Daemon(DaemonConfig config) : config_(std::move(config)), paused_(!config_.auto_run) {}

Daemon::~Daemon() {
  if (worker_.joinable()) {
    progress_.cancel = true;
    worker_.join();
  }
}

Status Daemon::Start() {
  IMPASTO_ASSIGN_OR_RETURN(Spool spool, Spool::Open(config_.spool));
  spool_ = std::move(spool);
  std::error_code ec;
  std::filesystem::create_directories(config_.output, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create the output folder: " + ec.message(), config_.output.string());
  IMPASTO_RETURN_IF_ERROR(journal_.Open(config_.spool / "journal.jsonl"));
  if (config_.modbus_port != 0) {
    IMPASTO_RETURN_IF_ERROR(panel_.Start(config_.modbus_address, config_.modbus_port));
    panel_on_ = true;
  }
  Note("daemon_started", {{"config", config_.source.string()}, {"rig", config_.rig},
                                           {"camera", config_.camera}});
  Publish();
  EnsureRig();
  const std::vector<ClaimedJob> left = spool_->Running();
  if (!left.empty()) {
    // Safety first: the dead daemon may have left a lamp lit.  (Had the link been down, the
    // controller already switched it off: 4 missed heartbeats, firmware/README.md.)
    if (rig_ && rig_->connected()) {
      const Status off = LampsOff(rig_.get());
      if (!off.ok()) Log("lamps off after restart failed: " + off.error().ToString());
    }
    for (const ClaimedJob& j : left) {
      const Error e = MakeError(ErrorCode::kInternal, "interrupted", "daemon restarted during the job");
      nlohmann::json result = {{"job_file", j.file}, {"error", ErrorJson(e)}, {"recovered", UtcNow()}};
      IMPASTO_RETURN_IF_ERROR(spool_->Finish(j, false, result));
      Note("failed", {{"job_file", j.file}, {"error", ErrorJson(e)}});
      Log("job " + j.file + " was interrupted by a restart: failed");
      ++failed_;
    }
  }
  return OkStatus();
}

void Daemon::EnsureRig() {
  const auto now = std::chrono::steady_clock::now();
  if (rig_ || now < next_connect_) return;
  next_connect_ = now + std::chrono::seconds(1);
  rig::RigOptions o;
  o.port = config_.rig;
  o.heartbeat_period = std::chrono::milliseconds(config_.heartbeat_ms);
  o.max_attempts = config_.rig_max_attempts;
  auto c = rig::RigClient::Connect(o);
  if (!c.ok()) {
    if (!link_reported_down_) Log("lamp controller not reachable (retrying): " + c.error().ToString());
    link_reported_down_ = true;
    return;
  }
  rig_ = std::move(c).value();
  link_reported_down_ = false;
  Note("rig_connected", {{"rig", config_.rig}});
  Log("connected to the lamp controller on " + config_.rig);
}

void Daemon::StartNextJob() {
  if (job_ || paused_ || !rig_ || !rig_->connected()) return;
  auto claimed = spool_->ClaimNext();
  if (!claimed.ok()) {
    Log(claimed.error().ToString());
    last_error_ = io::PanelErrorCode(claimed.error().code);
    return;
  }
  if (!claimed->has_value()) {
    if (!config_.auto_run) paused_ = true;  // start_request ran the queue to its end
    return;
  }
  job_ = **claimed;
  Note("claimed", {{"job_file", job_->file}});
  Log("job " + job_->file + " started");
  progress_.phase = JobPhase::kQueued;
  progress_.cancel = false;
  progress_.current_lamp = -1;
  worker_done_ = false;
  cancel_cause_.clear();
  const JobContext ctx{&config_, rig_.get(), &journal_, &progress_};
  // The worker holds its own reference: the loop never drops the client under a running job.
  worker_ = std::thread([this, ctx, rig = rig_, job = *job_] {
    (void)rig;
    outcome_ = RunJob(job, ctx);
    worker_done_ = true;
  });
}

void Daemon::ReapJob(bool wait) {
  if (!job_ || (!wait && !worker_done_.load())) return;
  worker_.join();
  progress_.phase = JobPhase::kFinished;
  progress_.current_lamp = -1;
  JobOutcome out = std::move(outcome_);
  if (!out.ok && !cancel_cause_.empty() && out.error.message == "stopped") {
    out.error.where = cancel_cause_;
    out.result["error"] = ErrorJson(out.error);
  }
  out.result["finished"] = UtcNow();
  const Status s = spool_->Finish(*job_, out.ok, out.result);
  if (!s.ok()) Log("cannot file the job's result: " + s.error().ToString());
  if (out.ok) {
    ++completed_;
    Note("done", {{"job_file", job_->file}, {"archive", out.result.value("archive", "")}});
    Log("job " + job_->file + " done: " + out.result.value("archive", ""));
  } else {
    ++failed_;
    // Belt and braces: the worker switched the lamps off on its way out; say it again from
    // the loop in case its last command was lost.
    if (rig_ && rig_->connected()) (void)LampsOff(rig_.get());
    if (out.error.message != "stopped") last_error_ = io::PanelErrorCode(out.error.code);
    Note("failed", {{"job_file", job_->file}, {"error", ErrorJson(out.error)}});
    Log("job " + job_->file + " failed: " + out.error.ToString());
  }
  job_.reset();
}

void Daemon::Stop(const std::string& cause) {
  if (!job_) return;
  cancel_cause_ = cause;
  progress_.cancel = true;
  // Lamps off now, from the loop, without waiting for the worker to notice; the worker's own
  // clean-up switches them off again after its last command (firmware/core/link.c: ABORT
  // clears the sequence and the manual mask).
  if (rig_ && rig_->connected()) (void)LampsOff(rig_.get());
  Note("stop_requested", {{"job_file", job_->file}, {"cause", cause}});
}

void Daemon::Publish() {
  if (!panel_on_) return;
  io::PanelState st;
  if (job_) {
    if (progress_.cancel.load()) {
      st.state = io::BoothState::kStopping;
    } else {
      st.state = progress_.phase.load() == JobPhase::kProcessing ? io::BoothState::kProcessing
                                                                  : io::BoothState::kCapturing;
    }
  } else {
    st.state = rig_ && rig_->connected() ? io::BoothState::kIdle : io::BoothState::kFault;
  }
  st.current_lamp = progress_.current_lamp.load();
  st.last_error_code = last_error_;
  st.jobs_completed = completed_;
  st.jobs_failed = failed_;
  const size_t queued = spool_ ? spool_->Pending().size() : 0;
  st.jobs_queued = static_cast<uint16_t>(std::min<size_t>(queued, 65535));
  (void)panel_.Publish(st);
}

void Daemon::Tick() {
  if (panel_on_) {
    for (io::PanelCommand c : panel_.PollCommands()) {
      if (c == io::PanelCommand::kStart) {
        paused_ = false;
        Note("start_requested");
      } else {
        paused_ = true;  // a stopped booth stays stopped until the next start_request
        if (job_) Stop("stop_request");
        else Note("stop_requested", {{"cause", "stop_request"}});
      }
    }
  }
  EnsureRig();
  if (rig_) {
    // Proof of progress for the controller's heartbeat: a loop that stops ticking (a wedged
    // daemon) stops the heartbeats, and the controller disarms on its own.
    rig_->Alive();
    while (auto e = rig_->PollEvent()) {
      if (e->kind == rig::RigEvent::Kind::kShutdown || e->kind == rig::RigEvent::Kind::kDisconnected ||
          e->kind == rig::RigEvent::Kind::kReconnected || e->kind == rig::RigEvent::Kind::kStarting) {
        Note("rig_event", {{"message", rig::DescribeEvent(*e)}});
        Log("controller: " + rig::DescribeEvent(*e));
      }
    }
  }
  ReapJob(false);
  StartNextJob();
  Publish();
}

int Daemon::Run(const std::atomic<int>& stop_signal) {
  Log("running: spool " + config_.spool.string() +
      (panel_on_ ? ", panel " + config_.modbus_address + ":" + std::to_string(panel_.port()) : ""));
  while (stop_signal.load() == 0) {
    Tick();
    std::this_thread::sleep_for(std::chrono::milliseconds(config_.poll_ms));
  }
  const std::string cause = stop_signal.load() == 15 ? "SIGTERM" : "SIGINT";
  Stop(cause);
  while (job_ && !worker_done_.load()) {
    Publish();  // the panel shows "stopping" while the worker winds down
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ReapJob(true);
  if (rig_ && rig_->connected()) (void)LampsOff(rig_.get());
  Note("daemon_stopped", {{"cause", cause}});
  Log("stopped (" + cause + ")");
  panel_.Stop();
  return 0;
}

}  // namespace impasto::daemon
