// The host side of the lamp-controller link (protocol/README.md), for the daemon and the CLI.
//
// Thread-safe: any thread may call the command methods (at most `window` commands are in
// flight; each is retransmitted with an adaptive timeout until its reply arrives).  A reader
// thread owns the transport; controller events are queued and taken with PollEvent (never
// blocks) or WaitEvent, so no callback ever runs on the reader thread.  A supervisor thread
// sends heartbeats (keeping the controller armed), feeds the clock sync, and after a lost
// connection or an MCU reset reconnects and re-identifies.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "protocol/frame.h"
#include "protocol/messages.h"
#include "rig/sequence_file.h"

namespace impasto::rig {

struct RigOptions {
  std::string port;  // "/dev/ttyACM0", "unix:PATH", "tcp:HOST:PORT"
  size_t window = 4;  // commands in flight; the firmware caches 8 replies
  std::chrono::milliseconds initial_rto{200};
  // 50 ms floor: a 115200 baud link moves a 72-byte frame in 6 ms each way, and an MCU or
  // emulator can stall briefly; 8 tries with doubling give up after about 7 s.
  std::chrono::milliseconds min_rto{50};
  std::chrono::milliseconds max_rto{2000};
  int max_attempts = 8;
  bool heartbeat = true;  // off: the controller disarms and will not light lamps
  std::chrono::milliseconds heartbeat_period{250};  // the firmware allows 4 missed
  bool reconnect = true;
  // Heartbeats are proof that the owner is alive, not just this library: they stop when no
  // command, event read or Alive() came from the owner for this long, and the controller
  // then disarms (and shuts down anything lit) within 1 s.  0 = heartbeat unconditionally.
  std::chrono::milliseconds owner_timeout{2000};
};

struct Identity {
  uint16_t protocol_version = 0;
  uint32_t schema_hash = 0;
  uint32_t tick_hz = 0;
  uint16_t firmware_version = 0;
  int lamp_count = 0;
  int max_steps = 0;
  int board = 0;  // impasto_board
  uint16_t epoch = 0;  // the controller's session/ABORT epoch at this IDENTIFY
};

struct ControllerStatus {
  uint8_t state = 0;  // impasto_state
  uint8_t shutdown_reason = 0;
  uint8_t shutdown_detail = 0;
  uint16_t lamp_mask = 0;
  uint8_t inputs = 0;  // IMPASTO_INPUT_*
  uint8_t step_index = 0;
  uint32_t mcu_ticks = 0;
  uint32_t rx_frames = 0;
  uint32_t rx_bad_frames = 0;
  uint16_t next_event_seq = 0;
  uint8_t reset_cause = 0;
  uint32_t tx_dropped = 0;  // frames the controller could not queue (its TX ring was full)
  uint16_t lamp_current_ma = 0;  // measured summed lamp current
  uint8_t outputs = 0;           // IMPASTO_OUTPUT_*
  uint16_t next_cmd_seq = 0;
  uint16_t epoch = 0;
  uint16_t rx_stale = 0;
  uint16_t rx_out_of_order = 0;
  uint16_t xsync_faults = 0;
};

struct LampDose {
  int lamp = 0;
  uint32_t dose_ms = 0;            // total on-time since the counters were created
  uint32_t max_on_ms = 0;          // per switch-on
  uint32_t window_ms = 0;          // on-time in the rolling window
  uint32_t window_limit_ms = 0;    // budget in the window (lowered by the host or compiled)
  uint32_t window_ceiling_ms = 0;  // the compiled ceiling of that budget
  uint32_t window_s = 0;           // the window's length
  uint32_t min_off_ms = 0;         // minimum off-time between switch-ons
  bool restored = false;           // counters survived a reset (backup RAM)
};

// SET_DOSE_LIMIT: each value within the firmware's compiled bounds (DOSE reports them).
struct DoseLimit {
  int lamp = -1;  // -1: every lamp
  uint32_t window_limit_ms = 0;
  uint32_t max_on_ms = 0;
  uint32_t min_off_ms = 0;
};

struct LinkStats {
  uint64_t frames_sent = 0;
  uint64_t frames_received = 0;
  uint64_t retransmits = 0;
  uint64_t bad_frames = 0;   // CRC, COBS, length failures seen by the host
  uint64_t naks = 0;
  uint64_t timeouts = 0;     // commands that exhausted their attempts
  uint64_t late_replies = 0; // replies to commands already answered or abandoned
  uint64_t event_gaps = 0;   // events lost, counted from event_seq jumps
  uint64_t reconnects = 0;
  uint64_t stale = 0;                // NAK STALE: superseded by an ABORT or a new session
  uint64_t heartbeats_withheld = 0;  // periods without owner progress
  double last_rtt_ms = 0;
  double min_rtt_ms = 0;
  double srtt_ms = 0;
  double rto_ms = 0;
  double clock_rate_ppm = 0;
  double clock_uncertainty_ms = 0;
};

struct RigEvent {
  enum class Kind { kStarting, kStepDone, kSequenceDone, kShutdown, kEventGap, kDisconnected,
                    kReconnected };
  Kind kind = Kind::kStarting;
  uint16_t event_seq = 0;
  uint8_t reset_cause = 0;          // kStarting
  impasto_msg_step_done step{};     // kStepDone
  std::optional<int64_t> trigger_host_us;  // kStepDone, host steady clock (clock sync)
  std::optional<int64_t> xsync_host_us;
  int steps_done = 0;               // kSequenceDone
  impasto_msg_shutdown shutdown{};  // kShutdown
  int missed = 0;                   // kEventGap
  std::string message;              // one human-readable line
};

// Host steady-clock microseconds (the time base of *_host_us).
int64_t HostNowUs();

class RigClient {
 public:
  // Opens the port and identifies; fails when the firmware's protocol version or schema
  // hash differ from this build's.
  static Result<std::unique_ptr<RigClient>> Connect(const RigOptions& options);
  ~RigClient();
  RigClient(const RigClient&) = delete;
  RigClient& operator=(const RigClient&) = delete;

  Result<Identity> Identify();
  Result<ControllerStatus> GetStatus();
  Status SetLamp(int lamp, bool on);
  // Loads steps 0..n-1 and checks each against the firmware's limits first.
  Status LoadSequence(const std::vector<SequenceStep>& steps);
  Status RunSequence(int step_count);
  Status Abort();
  Status ClearShutdown();
  Result<LampDose> GetDose(int lamp);
  Status SetDoseLimit(const DoseLimit& limit);
  // The owner is alive (see RigOptions::owner_timeout); every other call counts too.
  void Alive();
  // One HEARTBEAT/CLOCK round trip (the supervisor sends these on its own too).
  Result<uint32_t> Heartbeat();

  // Pauses or resumes the supervisor's heartbeats.  Paused, the controller shuts down any
  // lit lamp after 4 missed periods: tests use it to play a dead host.
  void SetHeartbeat(bool enabled);

  std::optional<RigEvent> PollEvent();
  std::optional<RigEvent> WaitEvent(std::chrono::milliseconds timeout);

  LinkStats Stats() const;
  std::optional<int64_t> McuToHostUs(uint32_t ticks) const;
  Identity identity() const;
  bool connected() const;

  class Impl;

 private:
  explicit RigClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Decodes an event frame (seq 0: STARTING, STEP_DONE, SEQUENCE_DONE, SHUTDOWN); nullopt for
// any other id or a payload of the wrong length.  Host times are not filled in.
std::optional<RigEvent> DecodeEventFrame(const impasto_frame& f);

// Human-readable one-liners for the CLI and logs.
std::string DescribeStatus(const ControllerStatus& s);
std::string DescribeEvent(const RigEvent& e);

}  // namespace impasto::rig
