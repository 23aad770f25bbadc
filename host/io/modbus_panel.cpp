// The operator panel: the register snapshot, the command queue between the Modbus server's
// thread and the daemon's loop, and the access rules of protocol/modbus.md.
//
// Threads: the server thread (modbus_server.cpp) calls the hooks below; the daemon's loop calls
// Publish(), PollRequests(), Complete() and TakeAccessLog().  Everything shared sits behind
// `mu`, held only for copies, never across a socket call.
#include "io/modbus_panel.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <mutex>
#include <unordered_map>

#include "io/ip_network.h"
#include "io/modbus_pdu.h"
// Declarations only; modbus_server.cpp is compiled and linked with IMPASTO_WITH_MODBUS.
#include "io/modbus_server.h"

namespace impasto::io {
namespace {

constexpr size_t kAccessLogCapacity = 64;

std::string Where(const std::string& address, int port) {
  return "modbus tcp " + address + ":" + std::to_string(port);
}

// lux·s as a u32 register pair: rounded to the nearest, saturating at the top of the range.
uint32_t LuxSeconds(double v) {
  if (v >= 4294967295.0) return 0xFFFFFFFFu;
  return static_cast<uint32_t>(std::llround(v));
}

void PutU32(std::array<uint16_t, kRegisterCount>& r, int hi, uint32_t v) {
  // High word at the lower address ("ABCD" word order), protocol/modbus.md.
  r[static_cast<size_t>(hi)] = static_cast<uint16_t>(v >> 16);
  r[static_cast<size_t>(hi) + 1] = static_cast<uint16_t>(v & 0xFFFFu);
}

}  // namespace

uint16_t PanelErrorCode(ErrorCode code) {
  return static_cast<uint16_t>(static_cast<int>(code) + 1);
}

std::string RefusedWrite::ToString() const {
  char fc[8];
  std::snprintf(fc, sizeof(fc), "0x%02X", function);
  std::string s = "write refused (function " + std::string(fc) + ", address " +
                  std::to_string(address) + ", " + std::to_string(quantity) +
                  (quantity == 1 ? " item" : " items") + ") from " + peer +
                  ": not on modbus.allow_write";
  if (suppressed > 0) s += " (" + std::to_string(suppressed) + " earlier refusals not logged)";
  return s;
}

struct ModbusPanel::Impl {
  // One deferred Modbus reply: the write's commands and the reply to send once all are done.
  struct Ticket {
    std::vector<uint64_t> ids;
    size_t completed = 0;
    bool refused = false;
    uint8_t function = 0;
    std::vector<uint8_t> ok_reply;
  };
  struct Open {
    uint64_t ticket = 0;  // 0: the write was answered already (timed out, or its client left)
    PanelCommand command = PanelCommand::kStart;
  };

  std::mutex mu;
  std::array<uint16_t, kRegisterCount> registers{};
  std::deque<PanelRequest> queued;          // written, not yet taken by PollRequests()
  std::unordered_map<uint64_t, Open> open;  // request id -> until Complete()
  std::unordered_map<uint64_t, Ticket> tickets;
  std::vector<RefusedWrite> access_log;
  uint64_t suppressed = 0;
  uint64_t next_id = 1;
  uint64_t next_ticket = 1;
  IpAllowList allow;  // set by Start() before the server thread runs; read only there
#if IMPASTO_WITH_MODBUS
  ModbusServer server;
#endif

  // Under mu: the result registers after a command's verdict.
  void SetResultLocked(uint16_t code, PanelResult result) {
    registers[kRegCommand] = code;
    registers[kRegLastCommandResult] = static_cast<uint16_t>(result);
    registers[kRegCommandCount] = static_cast<uint16_t>(registers[kRegCommandCount] + 1u);
  }

  void CompleteLocked(uint64_t id, PanelResult result) {
    const auto it = open.find(id);
    if (it == open.end()) return;
    SetResultLocked(static_cast<uint16_t>(it->second.command), result);
    const auto t = tickets.find(it->second.ticket);
    if (t != tickets.end()) {
      ++t->second.completed;
      t->second.refused = t->second.refused || result != PanelResult::kAccepted;
    }
    open.erase(it);
  }

  void LogRefusal(const ModbusPeer& peer, std::span<const uint8_t> pdu) {
    RefusedWrite w;
    w.peer = peer.text;
    w.function = pdu[0];
    if (pdu.size() >= 3) w.address = static_cast<uint16_t>(pdu[1] << 8 | pdu[2]);
    const bool single = w.function == modbus::kWriteSingleCoil ||
                        w.function == modbus::kWriteSingleRegister ||
                        w.function == modbus::kMaskWriteRegister;
    if (single) {
      w.quantity = 1;
    } else if (pdu.size() >= 5) {
      w.quantity = static_cast<uint16_t>(pdu[3] << 8 | pdu[4]);
    }
    std::lock_guard<std::mutex> lock(mu);
    if (access_log.size() >= kAccessLogCapacity) {
      ++suppressed;
      return;
    }
    w.suppressed = suppressed;
    suppressed = 0;
    access_log.push_back(std::move(w));
  }

  // Queues `commands` for the daemon; the reply waits for all of them.
  ModbusReply Submit(const std::vector<PanelCommand>& commands, const ModbusPeer& peer,
                     const modbus::Request& request) {
    std::lock_guard<std::mutex> lock(mu);
    const uint64_t ticket = next_ticket++;
    Ticket& t = tickets[ticket];
    t.function = request.function;
    t.ok_reply = modbus::WriteReply(request);
    for (PanelCommand c : commands) {
      const uint64_t id = next_id++;
      queued.push_back(PanelRequest{id, c, registers[kRegCommandArg], peer.text});
      open[id] = Open{ticket, c};
      t.ids.push_back(id);
    }
    return ModbusReply{{}, ticket};
  }

  ModbusReply WriteCoils(const modbus::Request& r, const ModbusPeer& peer) {
    std::vector<PanelCommand> commands;
    for (size_t i = 0; i < r.values.size(); ++i) {
      if (r.values[i] != 0) commands.push_back(static_cast<PanelCommand>(r.address + i + 1));
    }
    if (commands.empty()) return ModbusReply{modbus::WriteReply(r), 0};  // 0 requests nothing
    return Submit(commands, peer, r);
  }

  ModbusReply WriteRegisters(const modbus::Request& r, const ModbusPeer& peer) {
    const int first = r.address, last = r.address + r.quantity - 1;
    if (first < kRegCommand || last > kRegCommandArg) {
      return ModbusReply{modbus::ExceptionPdu(r.function, modbus::kIllegalDataAddress), 0};
    }
    const bool has_code = first <= kRegCommand;
    const bool has_arg = last >= kRegCommandArg;
    const uint16_t code = has_code ? r.values[static_cast<size_t>(kRegCommand - first)] : 0;
    std::unique_lock<std::mutex> lock(mu);
    if (code > kMaxCommandCode) {
      // Nothing of this write takes effect, the argument included.
      SetResultLocked(code, PanelResult::kUnknownCommand);
      return ModbusReply{modbus::ExceptionPdu(r.function, modbus::kIllegalDataValue), 0};
    }
    if (has_arg) registers[kRegCommandArg] = r.values[static_cast<size_t>(kRegCommandArg - first)];
    lock.unlock();
    if (code == 0) return ModbusReply{modbus::WriteReply(r), 0};  // "no command"
    return Submit({static_cast<PanelCommand>(code)}, peer, r);
  }

  ModbusReply OnRequest(const ModbusPeer& peer, std::span<const uint8_t> pdu) {
    const uint8_t function = pdu.empty() ? 0 : pdu[0];
    if (modbus::IsWriteFunction(function) && !allow.Allows(peer.address)) {
      LogRefusal(peer, pdu);
      return ModbusReply{modbus::ExceptionPdu(function, modbus::kIllegalFunction), 0};
    }
    auto decoded = modbus::Decode(pdu, kCoilCount, kRegisterCount);
    if (auto* ex = std::get_if<std::vector<uint8_t>>(&decoded)) return ModbusReply{*ex, 0};
    const modbus::Request& r = std::get<modbus::Request>(decoded);
    switch (r.function) {
      case modbus::kReadCoils:
        return ModbusReply{modbus::ReadCoilsReply(r.quantity), 0};
      case modbus::kReadHoldingRegisters:
      case modbus::kReadInputRegisters: {
        std::array<uint16_t, kRegisterCount> copy;
        {
          std::lock_guard<std::mutex> lock(mu);
          copy = registers;
        }
        return ModbusReply{
            modbus::ReadRegistersReply(
                r.function, std::span<const uint16_t>(copy).subspan(r.address, r.quantity)),
            0};
      }
      case modbus::kWriteSingleCoil:
      case modbus::kWriteMultipleCoils:
        return WriteCoils(r, peer);
      default:  // 06, 16
        return WriteRegisters(r, peer);
    }
  }

  std::optional<std::vector<uint8_t>> PollDeferred(uint64_t ticket, bool timed_out) {
    std::lock_guard<std::mutex> lock(mu);
    const auto it = tickets.find(ticket);
    if (it == tickets.end()) {
      return modbus::ExceptionPdu(0, modbus::kServerDeviceFailure);  // not reached: a bug
    }
    Ticket& t = it->second;
    if (t.completed == t.ids.size()) {
      std::vector<uint8_t> reply =
          t.refused ? modbus::ExceptionPdu(t.function, modbus::kServerDeviceFailure) : t.ok_reply;
      tickets.erase(it);
      return reply;
    }
    if (!timed_out) return std::nullopt;
    // The daemon did not answer in time.  A command it has not taken yet is withdrawn (it will
    // never run); one it has taken may still take effect, and its Complete() still sets the
    // result registers.
    uint16_t code = 0;
    for (uint64_t id : t.ids) {
      const auto o = open.find(id);
      if (o == open.end()) continue;
      code = static_cast<uint16_t>(o->second.command);
      const auto q = std::find_if(queued.begin(), queued.end(),
                                  [id](const PanelRequest& p) { return p.id == id; });
      if (q != queued.end()) {
        queued.erase(q);
        open.erase(o);
      } else {
        o->second.ticket = 0;
      }
    }
    SetResultLocked(code, PanelResult::kTimedOut);
    const uint8_t function = t.function;
    tickets.erase(it);
    return modbus::ExceptionPdu(function, modbus::kServerDeviceBusy);
  }

  void DropDeferred(uint64_t ticket) {
    // The client left; its commands still reach the daemon (the write was received).
    std::lock_guard<std::mutex> lock(mu);
    const auto it = tickets.find(ticket);
    if (it == tickets.end()) return;
    for (uint64_t id : it->second.ids) {
      const auto o = open.find(id);
      if (o != open.end()) o->second.ticket = 0;
    }
    tickets.erase(it);
  }

  void Wake() {
#if IMPASTO_WITH_MODBUS
    server.Wake();
#endif
  }
};

ModbusPanel::ModbusPanel() : impl_(std::make_unique<Impl>()) {
  impl_->registers[kRegMapVersion] = kRegisterMapVersion;
  impl_->registers[kRegControllerState] = kControllerStateUnknown;
}

ModbusPanel::~ModbusPanel() { Stop(); }

Status ModbusPanel::Publish(const PanelState& state) {
  const auto out_of_range = [](const std::string& message, const std::string& field) {
    return MakeError(ErrorCode::kOutOfRange, message, "PanelState." + field);
  };
  if (state.current_lamp < -1 || state.current_lamp > 65533) {
    return out_of_range("current_lamp " + std::to_string(state.current_lamp) +
                            " is not -1 (off) or a lamp index 0..65533",
                        "current_lamp");
  }
  if (state.progress_permille < 0 || state.progress_permille > 1000) {
    return out_of_range(
        "progress_permille " + std::to_string(state.progress_permille) + " is outside 0..1000",
        "progress_permille");
  }
  if (!(state.artwork_dose_lux_s >= 0)) {  // also NaN
    return out_of_range("artwork_dose_lux_s must be a number >= 0", "artwork_dose_lux_s");
  }
  if (state.artwork_budget_lux_s && !(*state.artwork_budget_lux_s > 0)) {
    return out_of_range("artwork_budget_lux_s must be > 0 (nullopt: no budget)",
                        "artwork_budget_lux_s");
  }
  std::lock_guard<std::mutex> lock(impl_->mu);
  auto& r = impl_->registers;
  r[kRegBoothState] = static_cast<uint16_t>(state.state);
  // Unsigned wrap-around is the intended heartbeat behaviour (protocol/modbus.md).
  r[kRegHeartbeat] = static_cast<uint16_t>(r[kRegHeartbeat] + 1u);
  r[kRegCurrentLamp] =
      state.current_lamp < 0 ? kNoLampRegister : static_cast<uint16_t>(state.current_lamp + 1);
  r[kRegLastError] = state.last_error_code;
  PutU32(r, kRegJobsCompletedHi, state.jobs_completed);
  PutU32(r, kRegJobsFailedHi, state.jobs_failed);
  r[kRegJobsQueued] = state.jobs_queued;
  r[kRegProgressPermille] = static_cast<uint16_t>(state.progress_permille);
  PutU32(r, kRegUptimeHi, state.uptime_s);
  r[kRegControllerState] =
      state.controller_state ? *state.controller_state : kControllerStateUnknown;
  r[kRegControllerReason] = state.controller_reason;
  r[kRegDoorState] = static_cast<uint16_t>(state.door);
  PutU32(r, kRegArtworkDoseHi, LuxSeconds(state.artwork_dose_lux_s));
  // A budget below 0.5 lux·s still reads 1, never 0 ("no budget").
  PutU32(r, kRegArtworkBudgetHi,
         state.artwork_budget_lux_s ? std::max<uint32_t>(1, LuxSeconds(*state.artwork_budget_lux_s))
                                    : 0);
  r[kRegFaultCause] = static_cast<uint16_t>(state.fault_cause);
  r[kRegJobsInterrupted] = state.jobs_interrupted;
  PutU32(r, kRegLastArchiveHi, state.last_archive_ms);
  return OkStatus();
}

std::vector<PanelRequest> ModbusPanel::PollRequests() {
  std::lock_guard<std::mutex> lock(impl_->mu);
  std::vector<PanelRequest> out(impl_->queued.begin(), impl_->queued.end());
  impl_->queued.clear();
  return out;
}

void ModbusPanel::Complete(uint64_t id, PanelResult result) {
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    impl_->CompleteLocked(id, result);
  }
  impl_->Wake();
}

std::vector<PanelCommand> ModbusPanel::PollCommands() {
  std::vector<PanelCommand> out;
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    std::deque<PanelRequest> taken;
    taken.swap(impl_->queued);
    for (const PanelRequest& r : taken) {
      const bool v1 = r.command == PanelCommand::kStart || r.command == PanelCommand::kStop;
      if (v1) out.push_back(r.command);
      impl_->CompleteLocked(r.id, v1 ? PanelResult::kAccepted : PanelResult::kUnsupported);
    }
  }
  impl_->Wake();
  return out;
}

std::vector<RefusedWrite> ModbusPanel::TakeAccessLog() {
  std::lock_guard<std::mutex> lock(impl_->mu);
  std::vector<RefusedWrite> out;
  out.swap(impl_->access_log);
  return out;
}

Status ModbusPanel::Start(const std::string& address, int port) {
  PanelOptions o;
  o.address = address;
  o.port = port;
  return Start(o);
}

#if IMPASTO_WITH_MODBUS

bool ModbusPanel::Built() { return true; }

Status ModbusPanel::Start(const PanelOptions& options) {
  const std::string where = Where(options.address, options.port);
  auto allow = IpAllowList::Parse(options.allow_write);
  if (!allow.ok()) {
    return MakeError(ErrorCode::kInvalidArgument, allow.error().message,
                     where + ": allow_write " + allow.error().where);
  }
  if (options.idle_timeout.count() <= 0 || options.request_timeout.count() <= 0 ||
      options.command_timeout.count() <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "timeouts must be positive", where);
  }
  if (port() != 0) {
    return MakeError(ErrorCode::kInvalidArgument, "the panel server is already running", where);
  }
  impl_->allow = std::move(*allow);
  ModbusServerOptions so;
  so.address = options.address;
  so.port = options.port;
  so.max_connections = options.max_connections;
  so.idle_timeout = options.idle_timeout;
  so.request_timeout = options.request_timeout;
  so.deferred_timeout = options.command_timeout;
  Impl* impl = impl_.get();
  ModbusServerHooks hooks;
  hooks.on_request = [impl](const ModbusPeer& peer, std::span<const uint8_t> pdu) {
    return impl->OnRequest(peer, pdu);
  };
  hooks.poll_deferred = [impl](uint64_t ticket, bool timed_out) {
    return impl->PollDeferred(ticket, timed_out);
  };
  hooks.drop_deferred = [impl](uint64_t ticket) { impl->DropDeferred(ticket); };
  return impl_->server.Start(so, std::move(hooks));
}

void ModbusPanel::Stop() {
  impl_->server.Stop();
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->queued.clear();
  impl_->open.clear();
  impl_->tickets.clear();
}

int ModbusPanel::port() const { return impl_->server.port(); }

#else  // !IMPASTO_WITH_MODBUS

bool ModbusPanel::Built() { return false; }

Status ModbusPanel::Start(const PanelOptions& options) {
  return MakeError(ErrorCode::kUnsupported,
                   "this build has no Modbus panel (configure with -DIMPASTO_WITH_MODBUS=ON)",
                   Where(options.address, options.port));
}

void ModbusPanel::Stop() {}

int ModbusPanel::port() const { return 0; }

#endif  // IMPASTO_WITH_MODBUS

}  // namespace impasto::io
