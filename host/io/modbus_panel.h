// A Modbus TCP server that shows the booth's state to an operator panel (HMI/PLC) and takes
// its commands.  The register map is protocol/modbus.md (version 2); kRegisterMap below is
// that table, and modbus_panel_map_test.cpp reads the Markdown table back against it.
//
// The server runs on its own thread (modbus_server.h: poll(), per-connection buffers, so a
// slow or idle panel never delays another).  Publish(), PollRequests() and Complete() only take
// a short lock, so the daemon's loop never waits on the network.  A command write is answered
// only after the daemon has called Complete() for it (or after PanelOptions::command_timeout,
// with exception 06), so the panel's write returns the daemon's verdict.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace impasto::io {

// ---- Register map (0-based PDU addresses).  Served as holding (03) and input (04) registers.
inline constexpr uint16_t kRegisterMapVersion = 2;

inline constexpr int kRegMapVersion = 0;
inline constexpr int kRegBoothState = 1;
inline constexpr int kRegHeartbeat = 2;
inline constexpr int kRegCurrentLamp = 3;
inline constexpr int kRegLastError = 4;
inline constexpr int kRegJobsCompletedHi = 5;
inline constexpr int kRegJobsCompletedLo = 6;
inline constexpr int kRegJobsFailedHi = 7;
inline constexpr int kRegJobsFailedLo = 8;
inline constexpr int kRegJobsQueued = 9;
// Version 2.
inline constexpr int kRegProgressPermille = 10;
inline constexpr int kRegUptimeHi = 11;
inline constexpr int kRegUptimeLo = 12;
inline constexpr int kRegControllerState = 13;
inline constexpr int kRegControllerReason = 14;
inline constexpr int kRegDoorState = 15;
inline constexpr int kRegArtworkDoseHi = 16;
inline constexpr int kRegArtworkDoseLo = 17;
inline constexpr int kRegArtworkBudgetHi = 18;
inline constexpr int kRegArtworkBudgetLo = 19;
inline constexpr int kRegFaultCause = 20;
inline constexpr int kRegJobsInterrupted = 21;
inline constexpr int kRegLastArchiveHi = 22;
inline constexpr int kRegLastArchiveLo = 23;
inline constexpr int kRegCommand = 24;     // writable (06, 16)
inline constexpr int kRegCommandArg = 25;  // writable (06, 16)
inline constexpr int kRegLastCommandResult = 26;
inline constexpr int kRegCommandCount = 27;
inline constexpr int kRegisterCount = 28;

enum class RegisterAccess { kRead, kReadWrite };

// One row of protocol/modbus.md's register table.  `word` is "high"/"low" for the halves of a
// u32 (high word at the lower address), "-" for a u16.
struct RegisterInfo {
  int address;
  std::string_view name;
  RegisterAccess access;
  std::string_view type;   // "u16", "u16 enum", "u32"
  std::string_view units;  // "-" when none
  std::string_view word;
};

inline constexpr std::array<RegisterInfo, kRegisterCount> kRegisterMap = {{
    {kRegMapVersion, "map_version", RegisterAccess::kRead, "u16", "-", "-"},
    {kRegBoothState, "booth_state", RegisterAccess::kRead, "u16 enum", "-", "-"},
    {kRegHeartbeat, "heartbeat", RegisterAccess::kRead, "u16", "count", "-"},
    {kRegCurrentLamp, "current_lamp", RegisterAccess::kRead, "u16", "lamp + 1", "-"},
    {kRegLastError, "last_error", RegisterAccess::kRead, "u16 enum", "-", "-"},
    {kRegJobsCompletedHi, "jobs_completed_hi", RegisterAccess::kRead, "u32", "jobs", "high"},
    {kRegJobsCompletedLo, "jobs_completed_lo", RegisterAccess::kRead, "u32", "jobs", "low"},
    {kRegJobsFailedHi, "jobs_failed_hi", RegisterAccess::kRead, "u32", "jobs", "high"},
    {kRegJobsFailedLo, "jobs_failed_lo", RegisterAccess::kRead, "u32", "jobs", "low"},
    {kRegJobsQueued, "jobs_queued", RegisterAccess::kRead, "u16", "jobs", "-"},
    {kRegProgressPermille, "progress_permille", RegisterAccess::kRead, "u16", "‰", "-"},
    {kRegUptimeHi, "uptime_s_hi", RegisterAccess::kRead, "u32", "s", "high"},
    {kRegUptimeLo, "uptime_s_lo", RegisterAccess::kRead, "u32", "s", "low"},
    {kRegControllerState, "controller_state", RegisterAccess::kRead, "u16 enum", "-", "-"},
    {kRegControllerReason, "controller_reason", RegisterAccess::kRead, "u16 enum", "-", "-"},
    {kRegDoorState, "door_state", RegisterAccess::kRead, "u16 enum", "-", "-"},
    {kRegArtworkDoseHi, "artwork_dose_lux_s_hi", RegisterAccess::kRead, "u32", "lux·s", "high"},
    {kRegArtworkDoseLo, "artwork_dose_lux_s_lo", RegisterAccess::kRead, "u32", "lux·s", "low"},
    {kRegArtworkBudgetHi, "artwork_budget_lux_s_hi", RegisterAccess::kRead, "u32", "lux·s", "high"},
    {kRegArtworkBudgetLo, "artwork_budget_lux_s_lo", RegisterAccess::kRead, "u32", "lux·s", "low"},
    {kRegFaultCause, "fault_cause", RegisterAccess::kRead, "u16 enum", "-", "-"},
    {kRegJobsInterrupted, "jobs_interrupted", RegisterAccess::kRead, "u16", "jobs", "-"},
    {kRegLastArchiveHi, "last_archive_ms_hi", RegisterAccess::kRead, "u32", "ms", "high"},
    {kRegLastArchiveLo, "last_archive_ms_lo", RegisterAccess::kRead, "u32", "ms", "low"},
    {kRegCommand, "command", RegisterAccess::kReadWrite, "u16 enum", "-", "-"},
    {kRegCommandArg, "command_arg", RegisterAccess::kReadWrite, "u16", "-", "-"},
    {kRegLastCommandResult, "last_command_result", RegisterAccess::kRead, "u16 enum", "-", "-"},
    {kRegCommandCount, "command_count", RegisterAccess::kRead, "u16", "count", "-"},
}};

// ---- Coils (01 read, 05/15 write): an alias of the command register.  Writing 1 to coil n
// issues command code n + 1 (resume_interrupted takes command_arg as its argument); coils
// read back 0.  There are no discrete inputs.
inline constexpr int kCoilStartRequest = 0;
inline constexpr int kCoilStopRequest = 1;
inline constexpr int kCoilPauseRequest = 2;
inline constexpr int kCoilResumeRequest = 3;
inline constexpr int kCoilResumeInterruptedRequest = 4;
inline constexpr int kCoilClearFaultRequest = 5;
inline constexpr int kCoilCount = 6;

enum class BoothState : uint16_t {
  kIdle = 0,
  kCapturing = 1,
  kProcessing = 2,
  kFault = 3,
  kStopping = 4,
  kPaused = 5,  // v2: a job held by a pause command, lamps off
  // v2, appended: the booth's door switch (the daemon's gpio.door) is open: lamps off, a
  // running capture held, no job claimed.  Wins over every state but stopping.
  kDoorOpen = 6,
};

// Lamp register value meaning "no lamp on"; lamps 0..8 are served as 1..9.
inline constexpr uint16_t kNoLampRegister = 0;
// controller_state when no controller status is known (not connected, or not read yet).
inline constexpr uint16_t kControllerStateUnknown = 0xFFFF;

enum class DoorState : uint16_t { kUnknown = 0, kClosed = 1, kOpen = 2 };

// Why the booth is in fault (booth_state 3); codes in protocol/modbus.md.
enum class FaultCause : uint16_t {
  kNone = 0,
  kControllerUnreachable = 1,  // no link, or no status read yet
  kControllerShutdown = 2,     // the controller latched: controller_reason says why
  kRepeatedFailure = 3,        // the daemon's latch: one cause on fault_latch_after jobs
};

// Command codes (register `command`, coil n = code n + 1).  Code 0 is "no command".
enum class PanelCommand : uint16_t {
  kStart = 1,              // run the queue (auto_run false: until it is empty)
  kStop = 2,               // abort the current job: lamps off, job failed "stopped"
  kPause = 3,              // hold the current job after its current step, lamps off
  kResume = 4,             // continue a paused job
  kResumeInterrupted = 5,  // arg: position in spool/interrupted/, oldest first, 0-based
  kClearFault = 6,         // the operator's clear (as `impasto booth clear`)
};
inline constexpr uint16_t kMaxCommandCode = 6;

// last_command_result.  The daemon answers Complete() with kAccepted or one of the refusal
// codes; the server itself sets kUnknownCommand and kTimedOut.
enum class PanelResult : uint16_t {
  kAccepted = 0,
  kUnknownCommand = 1,  // server: a command code outside 1..6 (answered exception 03)
  kBadArgument = 2,     // e.g. no interrupted job at that position
  kWrongState = 3,      // nothing to do now: resume while not paused, pause with no job, ...
  kBusy = 4,            // a job is running (resume_interrupted, clear_fault mid-job)
  kInFault = 5,         // the booth is in fault: clear it first
  kUnsupported = 6,     // this daemon does not implement the command
  kFailed = 7,          // the daemon tried and failed (the journal says why)
  kTimedOut = 8,        // server: the daemon did not answer within command_timeout
};

struct PanelState {
  BoothState state = BoothState::kIdle;
  int current_lamp = -1;         // 0-based lamp index, -1 when all lamps are off
  uint16_t last_error_code = 0;  // 0: none; see PanelErrorCode()
  uint32_t jobs_completed = 0;
  uint32_t jobs_failed = 0;
  uint16_t jobs_queued = 0;
  // Version 2.
  int progress_permille = 0;                // the running job, 0..1000; 0 when none runs
  uint32_t uptime_s = 0;                    // since the daemon started
  std::optional<uint8_t> controller_state;  // impasto_state (protocol/messages.h); none: unknown
  uint8_t controller_reason = 0;  // impasto_shutdown_reason latched by the controller, 0 none
  DoorState door = DoorState::kUnknown;
  double artwork_dose_lux_s = 0;  // the current (else last) job's artwork, ledger total
  std::optional<double> artwork_budget_lux_s;  // its budget; none: no budget (served as 0)
  FaultCause fault_cause = FaultCause::kNone;
  uint16_t jobs_interrupted = 0;  // jobs waiting in spool/interrupted/
  uint32_t last_archive_ms = 0;   // last frame -> archive written, of the last job done
};

// Register value for an impasto ErrorCode: 1 + its enumerator position (0 means "no error").
uint16_t PanelErrorCode(ErrorCode code);

struct PanelOptions {
  std::string address = "127.0.0.1";  // IPv4 or IPv6 literal; "::" is dual-stack
  int port = 1502;                    // 0: an ephemeral port (tests), see port()
  // Peers that may write (05, 06, 15, 16); IP or CIDR strings.  Empty: a read-only panel.
  std::vector<std::string> allow_write = {"127.0.0.1/32", "::1/128"};
  int max_connections = 16;  // at the limit a new client evicts the longest-idle one
  std::chrono::milliseconds idle_timeout{60000};    // no complete request for this long
  std::chrono::milliseconds request_timeout{1000};  // first byte to last of one request
  std::chrono::milliseconds command_timeout{2000};  // write -> Complete(), else exception 06
};

// A command written by a panel, for the daemon's loop.  Answer each with Complete(id, ...).
struct PanelRequest {
  uint64_t id = 0;
  PanelCommand command = PanelCommand::kStart;
  uint16_t arg = 0;  // command_arg as of the write (used by kResumeInterrupted)
  std::string peer;  // "10.0.0.7:50312", "[::1]:50312"
};

// A write refused because its peer is not on the allow-list (answered exception 01).
struct RefusedWrite {
  std::string peer;
  uint8_t function = 0;
  uint16_t address = 0;
  uint16_t quantity = 0;
  uint64_t suppressed = 0;  // refusals not logged just before this one (the log was full)

  std::string ToString() const;  // "write (function 0x06, address 24, 1 item) from 127.0.0.2:..."
};

class ModbusPanel {
 public:
  ModbusPanel();
  ~ModbusPanel();  // stops the server thread and closes every connection
  ModbusPanel(const ModbusPanel&) = delete;
  ModbusPanel& operator=(const ModbusPanel&) = delete;

  // True when this build has the panel server (CMake option IMPASTO_WITH_MODBUS).
  static bool Built();

  // Listens and starts serving.  Errors name the address and port (or the allow-list entry).
  Status Start(const PanelOptions& options);
  // PanelOptions{} with this address and port.
  Status Start(const std::string& address, int port);
  // Stops serving; idempotent.  Requests not yet completed are dropped.  Start() may follow.
  void Stop();
  // The port actually bound (useful after port 0); 0 before Start().
  int port() const;

  // Replaces the snapshot the server answers with and bumps the heartbeat register by one
  // (mod 65536).  kOutOfRange (nothing changed) when current_lamp is below -1 or above 65533,
  // progress_permille outside 0..1000, or a dose/budget negative or NaN; doses above the u32
  // range are served as 4294967295.
  Status Publish(const PanelState& state);

  // Commands written since the last call, oldest first.  Each must be answered with
  // Complete(); until then (at most command_timeout) the panel's write waits for its reply.
  std::vector<PanelRequest> PollRequests();
  // The daemon's verdict on request `id`: kAccepted -> the normal write reply; anything else
  // -> exception 04.  Either way last_command_result, command and command_count are updated.
  // Unknown ids are ignored.  Thread-safe; never blocks on the network.
  void Complete(uint64_t id, PanelResult result);

  // Deprecated (the v1 API, kept until the daemon calls PollRequests): takes the pending
  // requests, completes kStart and kStop as accepted and returns them, and refuses every
  // other command with kUnsupported.
  std::vector<PanelCommand> PollCommands();

  // Writes refused since the last call (peer not allowed), for the journal, oldest first.
  // At most 64 are held; further ones are counted in the next entry's `suppressed`.
  std::vector<RefusedWrite> TakeAccessLog();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace impasto::io
