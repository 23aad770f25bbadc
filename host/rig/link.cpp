#include "rig/link.h"

#include <algorithm>
#include <cmath>

#include "protocol/names.h"

namespace impasto::rig {
namespace {
constexpr size_t kMaxQueuedEvents = 4096;  // a stalled consumer loses the oldest, counted
}  // namespace

int64_t HostNowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

RigClient::Impl::Impl(RigOptions options) : options_(std::move(options)) {
  heartbeat_ = options_.heartbeat;
  last_owner_us_ = HostNowUs();
  stats_.rto_ms = static_cast<double>(options_.initial_rto.count());
}

RigClient::Impl::~Impl() {
  {
    std::lock_guard<std::mutex> lock(stop_mu_);  // no lost wake-up for the supervisor
    stop_ = true;
  }
  stop_cv_.notify_all();
  {
    std::lock_guard<std::mutex> lock(mu_);  // callers blocked on a reply or a slot return now
    reply_cv_.notify_all();
    window_cv_.notify_all();
    event_cv_.notify_all();
  }
  {
    std::lock_guard<std::mutex> lock(transport_mu_);
    if (transport_) transport_->Interrupt();
  }
  if (supervisor_.joinable()) supervisor_.join();
  if (reader_.joinable()) reader_.join();
}

Status RigClient::Impl::Open() {
  IMPASTO_ASSIGN_OR_RETURN(PortSpec spec, ParsePort(options_.port));
  IMPASTO_ASSIGN_OR_RETURN(std::unique_ptr<Transport> t, OpenTransport(spec));
  {
    std::lock_guard<std::mutex> lock(transport_mu_);
    transport_ = std::move(t);
  }
  connected_ = true;
  reader_ = std::thread([this] { ReaderLoop(); });
  supervisor_ = std::thread([this] { SupervisorLoop(); });
  return OkStatus();
}

Status RigClient::Impl::Reopen() {
  IMPASTO_ASSIGN_OR_RETURN(PortSpec spec, ParsePort(options_.port));
  IMPASTO_ASSIGN_OR_RETURN(std::unique_ptr<Transport> t, OpenTransport(spec));
  std::lock_guard<std::mutex> lock(transport_mu_);
  transport_ = std::move(t);
  return OkStatus();
}

void RigClient::Impl::UpdateRto(double rtt_ms) {
  // RFC 6298 §2: alpha 1/8, beta 1/4, RTO = SRTT + 4 RTTVAR, clamped to [min, max].
  if (!rtt_valid_) {
    stats_.srtt_ms = rtt_ms;
    rttvar_ms_ = rtt_ms / 2;
    rtt_valid_ = true;
  } else {
    rttvar_ms_ = 0.75 * rttvar_ms_ + 0.25 * std::abs(stats_.srtt_ms - rtt_ms);
    stats_.srtt_ms = 0.875 * stats_.srtt_ms + 0.125 * rtt_ms;
  }
  stats_.last_rtt_ms = rtt_ms;
  stats_.min_rtt_ms = stats_.min_rtt_ms == 0 ? rtt_ms : std::min(stats_.min_rtt_ms, rtt_ms);
  stats_.rto_ms = std::clamp(stats_.srtt_ms + 4 * rttvar_ms_,
                             static_cast<double>(options_.min_rto.count()),
                             static_cast<double>(options_.max_rto.count()));
}

Result<impasto_frame> RigClient::Impl::Command(uint8_t msg_id, const uint8_t* payload,
                                               size_t len, int64_t* sent_us, int64_t* recv_us,
                                               bool* first_try) {
  const char* name = impasto_msg_name(msg_id);
  std::string what = name ? name : "message";
  if (msg_id != IMPASTO_MSG_IDENTIFY && msg_id != IMPASTO_MSG_GET_STATUS &&
      msg_id != IMPASTO_MSG_ABORT) {
    // After an MCU reset or a reconnect the controller refuses everything until a new
    // IDENTIFY: do it now, on the caller's thread, rather than fail this command.
    bool need;
    {
      std::lock_guard<std::mutex> lock(mu_);
      need = need_identify_;
    }
    if (need) IMPASTO_RETURN_IF_ERROR(Identify());
  }
  {
    std::unique_lock<std::mutex> lock(mu_);
    window_cv_.wait(lock, [&] { return pending_.size() + reserved_ < options_.window || stop_; });
    if (stop_) return MakeError(ErrorCode::kIo, "client is closing", options_.port);
    ++reserved_;
  }
  uint16_t seq = 0;
  int64_t t_send = 0;
  {
    // Seq allocation and the first write under one lock: the wire carries commands in seq
    // order, which is the only order the controller executes them in.
    std::lock_guard<std::mutex> tlock(transport_mu_);
    uint8_t buf[IMPASTO_MAX_ENCODED];
    size_t n;
    {
      std::lock_guard<std::mutex> lock(mu_);
      --reserved_;
      seq = next_seq_;
      do {  // skip sequence numbers still in flight (only possible with a huge window)
        next_seq_ = impasto_next_seq(next_seq_);
      } while (pending_.count(next_seq_) != 0);
      n = impasto_frame_encode(seq, msg_id, payload, len, buf, sizeof buf);
      if (n == 0) {
        window_cv_.notify_one();
        return MakeError(ErrorCode::kInternal, "payload too large", what);
      }
      Pending p;
      p.msg_id = msg_id;
      p.bytes.assign(buf, buf + n);
      pending_[seq] = std::move(p);
      order_.push_back(seq);
    }
    t_send = HostNowUs();
    if (transport_ && connected_ && transport_->Write(buf, n).ok()) {
      std::lock_guard<std::mutex> lock(mu_);
      stats_.frames_sent++;
    }
  }
  auto finish = [&](Result<impasto_frame> r) {
    std::lock_guard<std::mutex> lock(mu_);
    pending_.erase(seq);
    order_.erase(std::remove(order_.begin(), order_.end(), seq), order_.end());
    window_cv_.notify_all();
    return r;
  };
  for (int attempt = 1; attempt <= options_.max_attempts && !stop_; ++attempt) {
    if (attempt > 1) Retransmit(0);
    std::unique_lock<std::mutex> lock(mu_);
    auto rto = std::chrono::microseconds(static_cast<int64_t>(stats_.rto_ms * 1000 *
                                                              std::pow(2.0, attempt - 1)));
    rto = std::min<std::chrono::microseconds>(rto, options_.max_rto);
    bool got = reply_cv_.wait_for(lock, rto, [&] {
      const Pending& p = pending_[seq];
      return p.answered || p.reset || stop_;
    });
    if (!got || stop_) continue;
    Pending p = pending_[seq];
    if (p.reset) {
      lock.unlock();
      return finish(MakeError(ErrorCode::kDevice,
                              "the controller restarted before answering; not executed",
                              what + " on " + options_.port));
    }
    double rtt_ms = static_cast<double>(p.recv_us - t_send) / 1000.0;
    if (attempt == 1) UpdateRto(rtt_ms);  // Karn's rule: no samples from retransmits
    lock.unlock();
    if (sent_us) *sent_us = t_send;
    if (recv_us) *recv_us = p.recv_us;
    if (first_try) *first_try = attempt == 1;
    if (p.reply.msg_id == IMPASTO_MSG_NAK) {
      impasto_msg_nak nak{};
      impasto_decode_nak(p.reply.payload, p.reply.payload_len, &nak);
      {
        std::lock_guard<std::mutex> l(mu_);
        stats_.naks++;
        if (nak.reason == IMPASTO_NAK_STALE) stats_.stale++;
      }
      return finish(MakeError(ErrorCode::kDevice,
                              std::string("controller refused: ") +
                                  impasto_nak_reason_name(nak.reason) + " (detail " +
                                  std::to_string(nak.detail) + ")",
                              what));
    }
    return finish(p.reply);
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    stats_.timeouts++;
  }
  return finish(MakeError(ErrorCode::kTimeout,
                          "no reply after " + std::to_string(options_.max_attempts) +
                              " attempts", what + " on " + options_.port));
}

void RigClient::Impl::Retransmit(uint16_t before) {
  std::lock_guard<std::mutex> tlock(transport_mu_);
  std::vector<std::vector<uint8_t>> frames;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const int64_t now = HostNowUs();
    if (before == 0) {
      // Several callers time out together when one frame was lost: one go-back-N pass per
      // half RTO is enough (the rest would be duplicates the controller re-answers).
      if (now - last_go_back_us_ < static_cast<int64_t>(stats_.rto_ms * 500)) return;
      last_go_back_us_ = now;
    }
    for (uint16_t s : order_) {
      if (before != 0 && s == before) break;
      const Pending& p = pending_[s];
      if (!p.answered && !p.reset) frames.push_back(p.bytes);
    }
    stats_.retransmits += frames.size();
  }
  if (!transport_ || !connected_) return;
  for (const auto& f : frames) {
    if (!transport_->Write(f.data(), f.size()).ok()) return;
  }
}

void RigClient::Impl::ReaderLoop() {
  impasto_deframer d;
  impasto_deframer_init(&d);
  uint8_t buf[512];
  while (!stop_) {
    std::shared_ptr<Transport> t;
    {
      std::lock_guard<std::mutex> lock(transport_mu_);
      t = transport_;
    }
    if (!connected_ || !t) {
      if (!options_.reconnect) return;
      std::unique_lock<std::mutex> lock(stop_mu_);
      stop_cv_.wait_for(lock, std::chrono::milliseconds(100), [&] { return stop_.load(); });
      lock.unlock();
      if (stop_) return;
      if (Reopen().ok()) {
        impasto_deframer_init(&d);
        connected_ = true;
        std::lock_guard<std::mutex> l(mu_);
        stats_.reconnects++;
        need_identify_ = true;
        RigEvent e;
        e.kind = RigEvent::Kind::kReconnected;
        e.message = "reconnected to " + options_.port;
        events_.push_back(e);
        event_cv_.notify_all();
      }
      continue;
    }
    Result<size_t> got = t->Read(buf, sizeof buf, std::chrono::milliseconds(50));
    if (!got.ok()) {
      connected_ = false;
      RigEvent e;
      e.kind = RigEvent::Kind::kDisconnected;
      e.message = got.error().ToString();
      PushEvent(e);
      continue;
    }
    for (size_t i = 0; i < *got; ++i) {
      impasto_frame f;
      impasto_deframe_result r = impasto_deframer_push(&d, buf[i], &f);
      if (r == IMPASTO_DEFRAME_OK) {
        OnFrame(f);
      } else if (r >= IMPASTO_DEFRAME_TOO_LONG) {
        std::lock_guard<std::mutex> lock(mu_);
        stats_.bad_frames++;
      }
    }
  }
}

void RigClient::Impl::OnFrame(const impasto_frame& f) {
  int64_t now = HostNowUs();
  if (f.seq == 0) {
    OnEvent(f);
    return;
  }
  bool earlier_unanswered = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    stats_.frames_received++;
    auto it = pending_.find(f.seq);
    if (it == pending_.end() || it->second.answered) {
      stats_.late_replies++;  // a retransmit's second answer, or one we gave up on
      return;
    }
    it->second.answered = true;
    it->second.reply = f;
    it->second.recv_us = now;
    reply_cv_.notify_all();
    // Replies are cumulative: the controller runs commands in seq order, so an unanswered
    // command sent before this one already ran and its reply was lost.
    for (uint16_t s : order_) {
      if (s == f.seq) break;
      const Pending& p = pending_[s];
      if (!p.answered && !p.reset) earlier_unanswered = true;
    }
  }
  if (earlier_unanswered) Retransmit(f.seq);  // their cached replies, now, not after an RTO
}

void RigClient::Impl::PushEvent(RigEvent e) {
  std::lock_guard<std::mutex> lock(mu_);
  if (events_.size() >= kMaxQueuedEvents) {
    events_.pop_front();
    stats_.event_gaps++;
  }
  events_.push_back(std::move(e));
  event_cv_.notify_all();
}

std::optional<RigEvent> RigClient::Impl::PopEvent(std::chrono::milliseconds timeout) {
  Alive();  // an owner reading events is making progress
  std::unique_lock<std::mutex> lock(mu_);
  if (timeout.count() > 0) {
    event_cv_.wait_for(lock, timeout, [&] { return !events_.empty() || stop_; });
  }
  if (events_.empty()) return std::nullopt;
  RigEvent e = std::move(events_.front());
  events_.pop_front();
  return e;
}

void RigClient::Impl::SupervisorLoop() {
  while (!stop_) {
    {
      std::unique_lock<std::mutex> lock(stop_mu_);
      stop_cv_.wait_for(lock, options_.heartbeat_period, [&] { return stop_.load(); });
    }
    if (stop_ || !connected_) continue;
    bool identify;
    {
      std::lock_guard<std::mutex> lock(mu_);
      identify = need_identify_;
    }
    if (identify) {
      // After a reconnect or an MCU reset: a new session; a failure is retried next period.
      [[maybe_unused]] auto r = Identify();
      continue;
    }
    if (!heartbeat_) continue;
    if (options_.owner_timeout.count() > 0 &&
        HostNowUs() - last_owner_us_.load() > options_.owner_timeout.count() * 1000) {
      // The owner stopped making progress (a wedged daemon): no proof of life is sent on
      // its behalf, so the controller disarms, and shuts down anything lit, in 1 s.
      std::lock_guard<std::mutex> lock(mu_);
      stats_.heartbeats_withheld++;
      continue;
    }
    [[maybe_unused]] auto r = Heartbeat();
  }
}

LinkStats RigClient::Impl::Stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  LinkStats s = stats_;
  s.clock_rate_ppm = clock_.RateErrorPpm();
  s.clock_uncertainty_ms = static_cast<double>(clock_.UncertaintyUs()) / 1000.0;
  return s;
}

std::optional<int64_t> RigClient::Impl::McuToHostUs(uint32_t ticks) const {
  std::lock_guard<std::mutex> lock(mu_);
  return clock_.ToHostUs(ticks);
}

Identity RigClient::Impl::identity() const {
  std::lock_guard<std::mutex> lock(mu_);
  return identity_;
}

}  // namespace impasto::rig
