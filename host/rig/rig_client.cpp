#include "rig/rig_client.h"

#include <cstdio>
#include <random>

#include "protocol/names.h"
#include "rig/link.h"

namespace impasto::rig {
namespace {

template <typename Msg, typename Decode>
Result<Msg> DecodeReply(const impasto_frame& f, uint8_t want_id, Decode decode,
                        const char* what) {
  Msg m{};
  if (f.msg_id != want_id || !decode(f.payload, f.payload_len, &m)) {
    const char* got = impasto_msg_name(f.msg_id);
    return MakeError(ErrorCode::kProtocol,
                     std::string("unexpected reply ") + (got ? got : "(unknown id)"), what);
  }
  return m;
}

Status ExpectAck(const Result<impasto_frame>& r, const char* what) {
  if (!r.ok()) return r.error();
  if (r->msg_id != IMPASTO_MSG_ACK) {
    return MakeError(ErrorCode::kProtocol, "expected ACK", what);
  }
  return OkStatus();
}

}  // namespace

Result<Identity> RigClient::Impl::Identify() {
  // A fresh nonce per session: a retransmit of this IDENTIFY (same bytes) is recognised by
  // the controller as the same session, any later IDENTIFY starts a new one.
  uint32_t nonce = 0;
  while (nonce == 0) nonce = std::random_device{}();
  impasto_msg_identify m{IMPASTO_PROTOCOL_VERSION, impasto_schema_hash(), nonce, 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  IMPASTO_ASSIGN_OR_RETURN(impasto_frame f, Command(IMPASTO_MSG_IDENTIFY, p,
                                                    impasto_encode_identify(&m, p, sizeof p)));
  IMPASTO_ASSIGN_OR_RETURN(auto r, (DecodeReply<impasto_msg_identify_reply>(
                                       f, IMPASTO_MSG_IDENTIFY_REPLY,
                                       impasto_decode_identify_reply, "IDENTIFY")));
  if (r.protocol_version != IMPASTO_PROTOCOL_VERSION || r.schema_hash != impasto_schema_hash()) {
    char msg[200];
    std::snprintf(msg, sizeof msg,
                  "refusing controller: firmware speaks protocol %u schema 0x%08x, this host "
                  "protocol %u schema 0x%08x; flash firmware built from this source tree",
                  r.protocol_version, r.schema_hash, IMPASTO_PROTOCOL_VERSION,
                  impasto_schema_hash());
    return MakeError(ErrorCode::kProtocol, msg, options_.port);
  }
  if (r.session_nonce != nonce) {
    return MakeError(ErrorCode::kProtocol, "IDENTIFY_REPLY for another session (nonce mismatch)",
                     options_.port);
  }
  if (r.tick_hz == 0 || r.lamp_count != IMPASTO_LAMP_COUNT) {
    return MakeError(ErrorCode::kProtocol,
                     "controller reports tick_hz " + std::to_string(r.tick_hz) + " and " +
                     std::to_string(r.lamp_count) + " lamps; expected a nonzero rate and " +
                     std::to_string(IMPASTO_LAMP_COUNT), options_.port);
  }
  Identity id{r.protocol_version, r.schema_hash, r.tick_hz, r.firmware_version,
              r.lamp_count, r.max_steps, r.board, r.epoch};
  {
    std::lock_guard<std::mutex> lock(mu_);
    identity_ = id;
    clock_ = ClockSync(static_cast<double>(r.tick_hz));
  }
  // Baseline for gap detection: the next event the controller will number.
  IMPASTO_ASSIGN_OR_RETURN(ControllerStatus s, Status_());
  std::lock_guard<std::mutex> lock(mu_);
  expected_event_seq_ = s.next_event_seq;
  need_identify_ = false;
  return id;
}

Result<ControllerStatus> RigClient::Impl::Status_() {
  IMPASTO_ASSIGN_OR_RETURN(impasto_frame f, Command(IMPASTO_MSG_GET_STATUS, nullptr, 0));
  IMPASTO_ASSIGN_OR_RETURN(auto m, (DecodeReply<impasto_msg_status>(
                                       f, IMPASTO_MSG_STATUS, impasto_decode_status,
                                       "GET_STATUS")));
  return ControllerStatus{m.state,           m.shutdown_reason, m.shutdown_detail,
                          m.lamp_mask,       m.inputs,          m.step_index,
                          m.mcu_ticks,       m.rx_frames,       m.rx_bad_frames,
                          m.next_event_seq,  m.reset_cause,     m.tx_dropped,
                          m.lamp_current_ma, m.outputs,         m.next_cmd_seq,
                          m.epoch,           m.rx_stale,        m.rx_out_of_order,
                          m.xsync_faults};
}

Result<uint32_t> RigClient::Impl::Heartbeat() {
  int64_t sent = 0, recv = 0;
  bool first = false;
  impasto_msg_heartbeat m{static_cast<uint32_t>(HostNowUs() / 1000), 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  IMPASTO_ASSIGN_OR_RETURN(impasto_frame f,
                           Command(IMPASTO_MSG_HEARTBEAT, p,
                                   impasto_encode_heartbeat(&m, p, sizeof p), &sent, &recv,
                                   &first));
  IMPASTO_ASSIGN_OR_RETURN(auto c, (DecodeReply<impasto_msg_clock>(
                                       f, IMPASTO_MSG_CLOCK, impasto_decode_clock, "HEARTBEAT")));
  if (first) {
    std::lock_guard<std::mutex> lock(mu_);
    clock_.AddSample(sent, recv, c.mcu_ticks);
  }
  return c.mcu_ticks;
}

std::optional<RigEvent> DecodeEventFrame(const impasto_frame& f) {
  RigEvent e;
  bool ok = false;
  switch (f.msg_id) {
    case IMPASTO_MSG_STARTING: {
      impasto_msg_starting m;
      ok = impasto_decode_starting(f.payload, f.payload_len, &m);
      e.kind = RigEvent::Kind::kStarting;
      e.event_seq = m.event_seq;
      e.reset_cause = m.reset_cause;
      break;
    }
    case IMPASTO_MSG_STEP_DONE: {
      ok = impasto_decode_step_done(f.payload, f.payload_len, &e.step);
      e.kind = RigEvent::Kind::kStepDone;
      e.event_seq = e.step.event_seq;
      break;
    }
    case IMPASTO_MSG_SEQUENCE_DONE: {
      impasto_msg_sequence_done m;
      ok = impasto_decode_sequence_done(f.payload, f.payload_len, &m);
      e.kind = RigEvent::Kind::kSequenceDone;
      e.event_seq = m.event_seq;
      e.steps_done = m.steps_done;
      break;
    }
    case IMPASTO_MSG_SHUTDOWN:
      ok = impasto_decode_shutdown(f.payload, f.payload_len, &e.shutdown);
      e.kind = RigEvent::Kind::kShutdown;
      e.event_seq = e.shutdown.event_seq;
      break;
    default:
      break;
  }
  if (!ok) return std::nullopt;
  return e;
}

void RigClient::Impl::OnEvent(const impasto_frame& f) {
  std::optional<RigEvent> decoded = DecodeEventFrame(f);
  std::unique_lock<std::mutex> lock(mu_);
  if (!decoded) {
    stats_.bad_frames++;  // an event id this host does not know, or a bad payload
    return;
  }
  RigEvent e = std::move(*decoded);
  stats_.frames_received++;
  if (e.kind == RigEvent::Kind::kStarting) {
    // The MCU rebooted: its numbering restarts and a new session must be identified.  What
    // was in flight died with the old session: fail it now rather than after the retries.
    // An IDENTIFY is the exception: it may have been sent to the booting controller before
    // its UART listened, and its retransmit opens the new session.
    need_identify_ = true;
    for (auto& [seq, p] : pending_) {
      if (!p.answered && p.msg_id != IMPASTO_MSG_IDENTIFY) p.reset = true;
    }
    reply_cv_.notify_all();
    expected_event_seq_ = static_cast<uint16_t>(e.event_seq + 1);
  } else {
    if (expected_event_seq_ && *expected_event_seq_ != e.event_seq) {
      RigEvent gap;
      gap.kind = RigEvent::Kind::kEventGap;
      gap.missed = static_cast<uint16_t>(e.event_seq - *expected_event_seq_);
      gap.message = "lost " + std::to_string(gap.missed) + " controller event(s) before #" +
                    std::to_string(e.event_seq);
      stats_.event_gaps += static_cast<uint64_t>(gap.missed);
      events_.push_back(gap);
    }
    expected_event_seq_ = static_cast<uint16_t>(e.event_seq + 1);
  }
  if (e.kind == RigEvent::Kind::kStepDone) {
    e.trigger_host_us = clock_.ToHostUs(e.step.trigger_ticks);
    if (e.step.xsync_ticks != 0) e.xsync_host_us = clock_.ToHostUs(e.step.xsync_ticks);
  }
  e.message = DescribeEvent(e);
  lock.unlock();
  PushEvent(std::move(e));
}

// ---- RigClient: thin wrappers over Impl. ----

RigClient::RigClient(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RigClient::~RigClient() = default;

Result<std::unique_ptr<RigClient>> RigClient::Connect(const RigOptions& options) {
  auto impl = std::make_unique<Impl>(options);
  IMPASTO_RETURN_IF_ERROR(impl->Open());
  IMPASTO_RETURN_IF_ERROR(impl->Identify());
  if (options.heartbeat) {
    // Arm the controller now rather than one heartbeat period later, so a command issued
    // right after Connect may light lamps; this also gives the clock sync its first sample.
    IMPASTO_RETURN_IF_ERROR(impl->Heartbeat());
  }
  return std::unique_ptr<RigClient>(new RigClient(std::move(impl)));
}

Result<Identity> RigClient::Identify() {
  impl_->Alive();
  return impl_->Identify();
}
Result<ControllerStatus> RigClient::GetStatus() {
  impl_->Alive();
  return impl_->Status_();
}
Result<uint32_t> RigClient::Heartbeat() {
  impl_->Alive();
  return impl_->Heartbeat();
}
void RigClient::Alive() { impl_->Alive(); }

Status RigClient::SetLamp(int lamp, bool on) {
  impl_->Alive();
  if (lamp < 0 || lamp >= static_cast<int>(IMPASTO_LAMP_COUNT)) {
    return MakeError(ErrorCode::kOutOfRange, "lamp index must be 0-8, got " +
                     std::to_string(lamp), "lamp");
  }
  impasto_msg_set_lamp m{static_cast<uint8_t>(lamp), static_cast<uint8_t>(on), 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  return ExpectAck(
      impl_->Command(IMPASTO_MSG_SET_LAMP, p, impasto_encode_set_lamp(&m, p, sizeof p)),
      "SET_LAMP");
}

Status RigClient::LoadSequence(const std::vector<SequenceStep>& steps) {
  impl_->Alive();
  if (steps.empty() || steps.size() > IMPASTO_MAX_STEPS) {
    return MakeError(ErrorCode::kOutOfRange, "a sequence has 1-32 steps", "sequence");
  }
  for (size_t i = 0; i < steps.size(); ++i) {
    const SequenceStep& s = steps[i];
    impasto_msg_load_step m{static_cast<uint8_t>(i), s.lamp_mask, s.settle_ms,
                            s.trigger_pulse_us, s.exposure_timeout_ms, 0};
    uint8_t p[IMPASTO_MAX_PAYLOAD];
    Status st = ExpectAck(impl_->Command(IMPASTO_MSG_LOAD_STEP, p,
                                         impasto_encode_load_step(&m, p, sizeof p)),
                          "LOAD_STEP");
    if (!st.ok()) {
      Error e = st.error();
      e.where = "step " + std::to_string(i) + ": " + e.where;
      return e;
    }
  }
  return OkStatus();
}

Status RigClient::RunSequence(int step_count) {
  impl_->Alive();
  if (step_count < 1 || step_count > static_cast<int>(IMPASTO_MAX_STEPS)) {
    return MakeError(ErrorCode::kOutOfRange, "step count must be 1-32", "RUN_SEQUENCE");
  }
  impasto_msg_run_sequence m{static_cast<uint8_t>(step_count), 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  return ExpectAck(impl_->Command(IMPASTO_MSG_RUN_SEQUENCE, p,
                                  impasto_encode_run_sequence(&m, p, sizeof p)),
                   "RUN_SEQUENCE");
}

Status RigClient::Abort() {
  impl_->Alive();
  return ExpectAck(impl_->Command(IMPASTO_MSG_ABORT, nullptr, 0), "ABORT");
}

Status RigClient::ClearShutdown() {
  impl_->Alive();
  impasto_msg_clear_shutdown m{IMPASTO_CLEAR_MAGIC, 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  return ExpectAck(impl_->Command(IMPASTO_MSG_CLEAR_SHUTDOWN, p,
                                  impasto_encode_clear_shutdown(&m, p, sizeof p)),
                   "CLEAR_SHUTDOWN");
}

Result<LampDose> RigClient::GetDose(int lamp) {
  impl_->Alive();
  if (lamp < 0 || lamp >= static_cast<int>(IMPASTO_LAMP_COUNT)) {
    return MakeError(ErrorCode::kOutOfRange, "lamp index must be 0-8", "GET_DOSE");
  }
  impasto_msg_get_dose m{static_cast<uint8_t>(lamp), 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  IMPASTO_ASSIGN_OR_RETURN(
      impasto_frame f,
      impl_->Command(IMPASTO_MSG_GET_DOSE, p, impasto_encode_get_dose(&m, p, sizeof p)));
  IMPASTO_ASSIGN_OR_RETURN(auto d, (DecodeReply<impasto_msg_dose>(
                                       f, IMPASTO_MSG_DOSE, impasto_decode_dose, "GET_DOSE")));
  LampDose out;
  out.lamp = d.lamp_index;
  out.dose_ms = d.dose_ms;
  out.max_on_ms = d.max_on_ms;
  out.window_ms = d.window_ms;
  out.window_limit_ms = d.window_limit_ms;
  out.window_ceiling_ms = d.window_ceiling_ms;
  out.window_s = d.window_s;
  out.min_off_ms = d.min_off_ms;
  out.restored = (d.flags & IMPASTO_DOSE_RESTORED) != 0;
  return out;
}

Status RigClient::SetDoseLimit(const DoseLimit& limit) {
  impl_->Alive();
  if (limit.lamp < -1 || limit.lamp >= static_cast<int>(IMPASTO_LAMP_COUNT)) {
    return MakeError(ErrorCode::kOutOfRange, "lamp index must be 0-8 or -1 (all)",
                     "SET_DOSE_LIMIT");
  }
  impasto_msg_set_dose_limit m{
      static_cast<uint8_t>(limit.lamp < 0 ? IMPASTO_ALL_LAMPS : limit.lamp),
      limit.window_limit_ms, limit.max_on_ms, limit.min_off_ms, 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  return ExpectAck(impl_->Command(IMPASTO_MSG_SET_DOSE_LIMIT, p,
                                  impasto_encode_set_dose_limit(&m, p, sizeof p)),
                   "SET_DOSE_LIMIT");
}

std::optional<RigEvent> RigClient::PollEvent() {
  return impl_->PopEvent(std::chrono::milliseconds(0));
}
std::optional<RigEvent> RigClient::WaitEvent(std::chrono::milliseconds timeout) {
  return impl_->PopEvent(timeout);
}
LinkStats RigClient::Stats() const { return impl_->Stats(); }
std::optional<int64_t> RigClient::McuToHostUs(uint32_t ticks) const {
  return impl_->McuToHostUs(ticks);
}
Identity RigClient::identity() const { return impl_->identity(); }
bool RigClient::connected() const { return impl_->connected(); }
void RigClient::SetHeartbeat(bool enabled) { impl_->SetHeartbeat(enabled); }

std::string DescribeStatus(const ControllerStatus& s) {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "state=%s lamps=0x%03x current=%u mA lamp_power=%d door=%s xsync=%d trigger=%d "
                "shutdown=%s(%u) reset=%s ticks=%u rx_frames=%u rx_bad=%u tx_dropped=%u "
                "next_seq=%u epoch=%u stale=%u out_of_order=%u xsync_faults=%u",
                impasto_state_name(s.state), s.lamp_mask, s.lamp_current_ma,
                (s.outputs & IMPASTO_OUTPUT_LAMP_POWER) != 0,
                (s.inputs & IMPASTO_INPUT_DOOR_OPEN) ? "open" : "closed",
                (s.inputs & IMPASTO_INPUT_XSYNC) != 0, (s.outputs & IMPASTO_OUTPUT_TRIGGER) != 0,
                impasto_shutdown_reason_name(s.shutdown_reason), s.shutdown_detail,
                impasto_reset_cause_name(s.reset_cause), s.mcu_ticks, s.rx_frames,
                s.rx_bad_frames, s.tx_dropped, s.next_cmd_seq, s.epoch, s.rx_stale,
                s.rx_out_of_order, s.xsync_faults);
  return buf;
}

std::string DescribeEvent(const RigEvent& e) {
  char buf[256];
  switch (e.kind) {
    case RigEvent::Kind::kStarting:
      std::snprintf(buf, sizeof buf, "#%u starting (reset cause: %s)", e.event_seq,
                    impasto_reset_cause_name(e.reset_cause));
      return buf;
    case RigEvent::Kind::kStepDone:
      std::snprintf(buf, sizeof buf,
                    "#%u step %u lamps=0x%03x on=%u trigger=%u xsync=%u release=%u off=%u "
                    "current=%u mA%s%s%s%s%s",
                    e.event_seq, e.step.step_index, e.step.lamp_mask, e.step.lamp_on_ticks,
                    e.step.trigger_ticks, e.step.xsync_ticks, e.step.xsync_release_ticks,
                    e.step.lamp_off_ticks, e.step.lamp_current_ma,
                    (e.step.flags & IMPASTO_STEP_XSYNC_TIMEOUT) ? " X-SYNC TIMEOUT" : "",
                    (e.step.flags & IMPASTO_STEP_XSYNC_STUCK) ? " X-SYNC STUCK CLOSED" : "",
                    (e.step.flags & IMPASTO_STEP_XSYNC_NO_RELEASE) ? " X-SYNC NEVER RELEASED" : "",
                    (e.step.flags & IMPASTO_STEP_LAMP_DELAYED) ? " LAMP RESTED FIRST" : "",
                    (e.step.flags & IMPASTO_STEP_CURRENT_LOW) ? " CURRENT LOW" : "");
      return buf;
    case RigEvent::Kind::kSequenceDone:
      std::snprintf(buf, sizeof buf, "#%u sequence done (%d steps)", e.event_seq, e.steps_done);
      return buf;
    case RigEvent::Kind::kShutdown:
      std::snprintf(buf, sizeof buf, "#%u SHUTDOWN: %s (detail %u) at tick %u, lamps were 0x%03x",
                    e.event_seq, impasto_shutdown_reason_name(e.shutdown.reason),
                    e.shutdown.detail, e.shutdown.mcu_ticks, e.shutdown.lamp_mask_before);
      return buf;
    default:
      return e.message;
  }
}

}  // namespace impasto::rig
