#include "firmware/core/mock_board.h"

#include <cstring>

#include "firmware/core/board.h"
#include "protocol/messages.h"

namespace impasto::fw_test {
namespace {
MockBoard g_board;
alignas(8) uint8_t g_persist[4096];
}  // namespace

MockBoard& Board() { return g_board; }
void Reset(bool wipe_persist) {
  g_board = MockBoard{};
  if (wipe_persist) std::memset(g_persist, 0, sizeof g_persist);
}
uint8_t* PersistBytes() { return g_persist; }

std::vector<impasto_frame> TakeFrames() {
  impasto_deframer d;
  impasto_deframer_init(&d);
  std::vector<impasto_frame> frames;
  impasto_frame f;
  for (uint8_t b : g_board.tx) {
    if (impasto_deframer_push(&d, b, &f) == IMPASTO_DEFRAME_OK) frames.push_back(f);
  }
  g_board.tx.clear();
  return frames;
}

void Send(fw_core* core, uint16_t seq, uint8_t msg_id, const uint8_t* payload, size_t len) {
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t n = impasto_frame_encode(seq, msg_id, payload, len, buf, sizeof buf);
  fw_core_rx(core, buf, static_cast<uint32_t>(n), g_board.now_ticks);
}

void StartSession(fw_core* core, uint16_t* seq) {
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  impasto_msg_identify id{IMPASTO_PROTOCOL_VERSION, impasto_schema_hash(), 0x5E55u, 0};
  Send(core, *seq, IMPASTO_MSG_IDENTIFY, p, impasto_encode_identify(&id, p, sizeof p));
  *seq = impasto_next_seq(*seq);
  impasto_msg_heartbeat hb{1, 0};
  Send(core, *seq, IMPASTO_MSG_HEARTBEAT, p, impasto_encode_heartbeat(&hb, p, sizeof p));
  *seq = impasto_next_seq(*seq);
}

void Advance(fw_core* core, uint32_t total_us, uint32_t step_us) {
  for (uint32_t t = 0; t < total_us; t += step_us) {
    g_board.now_ticks += step_us;
    fw_core_poll(core, g_board.now_ticks);
  }
}

}  // namespace impasto::fw_test

using impasto::fw_test::Board;

extern "C" {
uint32_t board_now_ticks(void) { return Board().now_ticks; }
void board_set_lamps(uint16_t mask) {
  Board().lamps = mask;
  Board().lamp_writes.push_back(mask);
}
void board_set_trigger(bool active) {
  if (active && !Board().trigger) Board().trigger_rises++;
  Board().trigger = active;
}
bool board_xsync_active(void) { return Board().xsync; }
bool board_xsync_pop_edge(board_edge* out) {
  impasto::fw_test::MockBoard& b = Board();
  if (b.xsync != b.xsync_reported) {
    b.xsync_reported = b.xsync;
    b.edges.push_back({b.now_ticks, b.xsync});
  }
  if (b.edges.empty()) return false;
  *out = b.edges.front();
  b.edges.erase(b.edges.begin());
  return true;
}
void board_lamp_power(bool enable) {
  Board().lamp_power = enable;
  if (enable) Board().lamp_power_pulses++;
}
void* board_persist_region(size_t bytes) {
  return bytes <= sizeof impasto::fw_test::g_persist ? impasto::fw_test::g_persist : nullptr;
}
bool board_door_open(void) { return Board().door_open; }
uint16_t board_lamp_current_ma(void) {
  uint32_t lit = 0;
  for (uint16_t m = Board().lamps; m != 0; m &= static_cast<uint16_t>(m - 1u)) ++lit;
  uint32_t ma = Board().current_ma + lit * Board().ma_per_lamp;
  return static_cast<uint16_t>(ma > 0xFFFFu ? 0xFFFFu : ma);
}
bool board_link_write(const uint8_t* data, size_t len) {
  if (Board().link_full) return false;
  Board().tx.insert(Board().tx.end(), data, data + len);
  return true;
}
}
