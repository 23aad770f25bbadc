// A Modbus TCP server that shows the booth's state to an operator panel (HMI/PLC) and takes
// its start/stop requests.  The register map is documented in protocol/modbus.md; the
// constants below are that map.
//
// The server runs on its own thread.  Publish() and PollCommands() only take a short lock on
// a snapshot, so the daemon's loop never waits on the network.  libmodbus types stay inside
// modbus_panel.cpp (STYLE.md rule 4).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"

namespace impasto::io {

// Register addresses (0-based PDU addresses), protocol/modbus.md.  The same block is served
// as input registers (function 04) and holding registers (function 03).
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
inline constexpr int kRegisterCount = 10;
inline constexpr uint16_t kRegisterMapVersion = 1;

// Coils (function 01 read, 05/15 write).  Writing 1 queues a request; the coil reads back 0
// once the server has taken it, so a panel button can simply write 1 on each press.
inline constexpr int kCoilStartRequest = 0;
inline constexpr int kCoilStopRequest = 1;
inline constexpr int kCoilCount = 2;

enum class BoothState : uint16_t {
  kIdle = 0,
  kCapturing = 1,
  kProcessing = 2,
  kFault = 3,
  kStopping = 4,
};

// Lamp register value meaning "no lamp on"; lamps 0..8 are served as 1..9.
inline constexpr uint16_t kNoLampRegister = 0;

struct PanelState {
  BoothState state = BoothState::kIdle;
  int current_lamp = -1;           // 0-based lamp index, -1 when all lamps are off
  uint16_t last_error_code = 0;    // 0: none; see PanelErrorCode()
  uint32_t jobs_completed = 0;
  uint32_t jobs_failed = 0;
  uint16_t jobs_queued = 0;
};

// Register value for an impasto ErrorCode: 1 + its enumerator position (0 means "no error").
uint16_t PanelErrorCode(ErrorCode code);

enum class PanelCommand { kStart, kStop };

class ModbusPanel {
 public:
  ModbusPanel();
  ~ModbusPanel();  // stops the server thread and closes every connection
  ModbusPanel(const ModbusPanel&) = delete;
  ModbusPanel& operator=(const ModbusPanel&) = delete;

  // True when this build has the libmodbus backend (CMake option IMPASTO_WITH_MODBUS).
  static bool Built();

  // Listens on `address` ("127.0.0.1", "0.0.0.0") and `port` (0: an ephemeral port, see
  // port()) and starts serving.  Errors name the address and port.
  Status Start(const std::string& address, int port);
  // Stops serving; idempotent.  Start() may be called again afterwards.
  void Stop();
  // The port actually bound (useful after Start(..., 0)); 0 before Start().
  int port() const;

  // Replaces the snapshot the server answers with and bumps the heartbeat register by one
  // (mod 65536), so a panel can tell a live daemon from a hung one.  kOutOfRange when
  // current_lamp is below -1 or above 65533 (not representable in the lamp register).
  Status Publish(const PanelState& state);
  // Requests written to the coils since the last call, oldest first.  A request is queued
  // just after its Modbus reply is sent, so it can appear a moment after the panel saw the
  // acknowledgement.
  std::vector<PanelCommand> PollCommands();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace impasto::io
