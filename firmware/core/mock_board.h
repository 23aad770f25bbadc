// A board for the core's host tests: pins are plain fields, the clock is set by the test,
// and everything the core sends is decoded back into frames.
#pragma once

#include <cstdint>
#include <vector>

#include "firmware/core/board.h"
#include "firmware/core/core.h"
#include "protocol/frame.h"

namespace impasto::fw_test {

struct MockBoard {
  uint32_t now_ticks = 1000;
  uint16_t lamps = 0;
  bool trigger = false;
  // X-sync: tests set the level; the mock turns each change into an edge stamped with the
  // clock at the next pop (as an EXTI interrupt would), or tests push edges themselves.
  bool xsync = false;
  bool xsync_reported = false;
  std::vector<board_edge> edges;
  bool lamp_power = false;
  uint32_t lamp_power_pulses = 0;  // calls with enable = true
  bool door_open = false;
  uint16_t current_ma = 0;   // read as the lamp current, plus ma_per_lamp per lit lamp
  uint16_t ma_per_lamp = 0;
  bool link_full = false;
  std::vector<uint8_t> tx;            // raw bytes the core wrote
  std::vector<uint16_t> lamp_writes;  // every board_set_lamps value
  int trigger_rises = 0;
};

MockBoard& Board();  // reset by Reset()
// Resets the pins and clock.  The persistent region (backup RAM) survives unless `wipe`.
void Reset(bool wipe_persist = true);
// The persistent region, for tests that corrupt it.
uint8_t* PersistBytes();

// Frames the core sent since the last call (CRC-checked by the real deframer).
std::vector<impasto_frame> TakeFrames();

// Builds a command frame and feeds it to the core.
void Send(fw_core* core, uint16_t seq, uint8_t msg_id, const uint8_t* payload, size_t len);

// IDENTIFY with this build's version and hash, then a HEARTBEAT: the normal session start.
void StartSession(fw_core* core, uint16_t* seq);

// Advances the mock clock in steps of `step_us`, polling the core after each.
void Advance(fw_core* core, uint32_t total_us, uint32_t step_us = 100);

}  // namespace impasto::fw_test
