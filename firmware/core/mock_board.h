// A board for the core's host tests: pins are plain fields, the clock is set by the test,
// and everything the core sends is decoded back into frames.
#pragma once

#include <cstdint>
#include <vector>

#include "firmware/core/core.h"
#include "protocol/frame.h"

namespace impasto::fw_test {

struct MockBoard {
  uint32_t now_ticks = 1000;
  uint16_t lamps = 0;
  bool trigger = false;
  bool xsync = false;
  bool door_open = false;
  uint16_t current_ma = 0;
  bool link_full = false;
  std::vector<uint8_t> tx;            // raw bytes the core wrote
  std::vector<uint16_t> lamp_writes;  // every board_set_lamps value
  int trigger_rises = 0;
};

MockBoard& Board();  // reset by Reset()
void Reset();

// Frames the core sent since the last call (CRC-checked by the real deframer).
std::vector<impasto_frame> TakeFrames();

// Builds a command frame and feeds it to the core.
void Send(fw_core* core, uint8_t seq, uint8_t msg_id, const uint8_t* payload, size_t len);

// IDENTIFY with this build's version and hash, then a HEARTBEAT: the normal session start.
void StartSession(fw_core* core, uint8_t* seq);

// Advances the mock clock in steps of `step_us`, polling the core after each.
void Advance(fw_core* core, uint32_t total_us, uint32_t step_us = 100);

}  // namespace impasto::fw_test
