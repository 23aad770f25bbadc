#include "daemon/rig_link.h"

#include "common/elapsed.h"

namespace impasto::daemon {

Status LampsOff(rig::RigClient* rig) {
  Status first = rig->Abort();
  auto st = rig->GetStatus();
  if (!st.ok()) return first.ok() ? Status(st.error()) : first;
  for (int k = 0; k < 16; ++k) {
    if ((st->lamp_mask >> k) & 1u) {
      Status s = rig->SetLamp(k, false);
      if (first.ok() && !s.ok()) first = s;
    }
  }
  return first;
}

RigLink::RigLink(Options options,
                 std::function<void(const std::string&, const std::string&)> note)
    : options_(std::move(options)), note_(std::move(note)) {
  loop_alive_us_ = rig::HostNowUs();
}

RigLink::~RigLink() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void RigLink::Start() { thread_ = std::thread([this] { Loop(); }); }

void RigLink::LoopAlive() { loop_alive_us_ = rig::HostNowUs(); }

ControllerSnapshot RigLink::Snapshot() const {
  std::lock_guard<std::mutex> lock(mu_);
  return snapshot_;
}

std::shared_ptr<rig::RigClient> RigLink::client() const {
  std::lock_guard<std::mutex> lock(mu_);
  return client_ && client_->connected() ? client_ : nullptr;
}

void RigLink::RequestLampsOff() {
  std::lock_guard<std::mutex> lock(mu_);
  ++posted_;
  requests_.push_back([this] {
    std::shared_ptr<rig::RigClient> c = client();
    if (c) {
      const Status s = LampsOff(c.get());
      if (!s.ok()) note_("rig_error", "lamps off failed: " + s.error().ToString());
    }
  });
  cv_.notify_all();
}

void RigLink::RequestClear(std::function<void(Status)> done) {
  std::lock_guard<std::mutex> lock(mu_);
  ++posted_;
  requests_.push_back([this, done = std::move(done)] {
    std::shared_ptr<rig::RigClient> c = client();
    if (!c) {
      done(MakeError(ErrorCode::kDevice, "lamp controller not connected", options_.rig.port));
      return;
    }
    done(c->ClearShutdown());
    ReadStatus();
  });
  cv_.notify_all();
}

bool RigLink::Drain(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mu_);
  const uint64_t target = posted_;
  return cv_.wait_for(lock, timeout, [&] { return done_ >= target || stop_; });
}

void RigLink::BeginSequence() {
  std::lock_guard<std::mutex> lock(mu_);
  step_events_.clear();
  sequence_active_ = true;
}

void RigLink::EndSequence() { sequence_active_ = false; }

std::optional<rig::RigEvent> RigLink::WaitStepEvent(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mu_);
  if (!cv_.wait_for(lock, timeout, [&] { return stop_ || !step_events_.empty(); })) return std::nullopt;
  if (step_events_.empty()) return std::nullopt;
  rig::RigEvent e = std::move(step_events_.front());
  step_events_.pop_front();
  return e;
}

void RigLink::ConnectOnce() {
  auto c = rig::RigClient::Connect(options_.rig);
  if (!c.ok()) {
    std::lock_guard<std::mutex> lock(mu_);
    snapshot_.connected = false;
    snapshot_.last_error = c.error().ToString();
    if (!down_reported_) {
      down_reported_ = true;
      note_("rig_unreachable", "lamp controller not reachable (retrying): " + snapshot_.last_error);
    }
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    client_ = std::move(c).value();
    snapshot_.connected = true;
    snapshot_.last_error.clear();
    down_reported_ = false;
  }
  note_("rig_connected", "connected to the lamp controller on " + options_.rig.port);
}

void RigLink::ReadStatus() {
  std::shared_ptr<rig::RigClient> c = client();
  if (!c) {
    std::lock_guard<std::mutex> lock(mu_);
    snapshot_.connected = false;
    snapshot_.status_known = false;
    return;
  }
  auto st = c->GetStatus();
  std::lock_guard<std::mutex> lock(mu_);
  snapshot_.connected = c->connected();
  if (!st.ok()) {
    snapshot_.last_error = st.error().ToString();
    return;
  }
  snapshot_.status_known = true;
  snapshot_.state = st->state;
  snapshot_.shutdown_reason = st->shutdown_reason;
  snapshot_.shutdown_detail = st->shutdown_detail;
  snapshot_.lamp_mask = st->lamp_mask;
  snapshot_.inputs = st->inputs;
  snapshot_.reset_cause = st->reset_cause;
  snapshot_.last_error.clear();
}

void RigLink::Loop() {
  auto next_connect = SteadyClock::now();
  auto next_status = SteadyClock::now();
  while (!stop_) {
    std::shared_ptr<rig::RigClient> c;
    {
      std::lock_guard<std::mutex> lock(mu_);
      c = client_;
    }
    if (!c && SteadyClock::now() >= next_connect) {
      next_connect = SteadyClock::now() + options_.retry_period;
      ConnectOnce();
      continue;
    }
    if (c) {
      // The loop's liveness, passed on: a loop stalled for over a second no longer vouches
      // for this process, and the client's heartbeats stop with it (protocol/README.md).
      if (rig::HostNowUs() - loop_alive_us_.load() < 1000000) c->Alive();
      while (auto e = c->PollEvent()) {
        using Kind = rig::RigEvent::Kind;
        if (e->kind == Kind::kStarting || e->kind == Kind::kShutdown ||
            e->kind == Kind::kDisconnected || e->kind == Kind::kReconnected ||
            e->kind == Kind::kEventGap) {
          disturbances_++;
          note_("rig_event", rig::DescribeEvent(*e));
        } else if (e->kind == Kind::kStepDone || e->kind == Kind::kSequenceDone) {
          std::lock_guard<std::mutex> lock(mu_);
          // Bounded: nobody waits outside a sequence, and 64 is two whole 32-step sequences.
          if (step_events_.size() >= 64) step_events_.pop_front();
          step_events_.push_back(std::move(*e));
          cv_.notify_all();
        }
      }
      if (SteadyClock::now() >= next_status) {
        next_status = SteadyClock::now() + options_.status_period;
        ReadStatus();
      }
    }
    std::function<void()> request;
    {
      std::unique_lock<std::mutex> lock(mu_);
      if (requests_.empty()) {
        const auto period = std::chrono::milliseconds(sequence_active_ ? 2 : 20);
        cv_.wait_for(lock, period, [&] { return stop_ || !requests_.empty(); });
      }
      if (!requests_.empty()) {
        request = std::move(requests_.front());
        requests_.pop_front();
      }
    }
    if (request) {
      request();
      std::lock_guard<std::mutex> lock(mu_);
      ++done_;
      cv_.notify_all();
    }
  }
}

}  // namespace impasto::daemon
