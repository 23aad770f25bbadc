// The Modbus panel server on loopback, exercised by libmodbus's own client (an independent
// implementation of the client side of the Modbus Application Protocol v1.1b3).
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <thread>

#include "io/modbus_panel.h"

#if IMPASTO_WITH_MODBUS
#include <modbus/modbus.h>
#endif

namespace impasto::io {
namespace {

using std::chrono::milliseconds;
using std::chrono::steady_clock;

TEST(ModbusPanelTest, PublishRejectsLampOutsideRegisterRange) {
  ModbusPanel panel;
  PanelState state;
  state.current_lamp = -2;
  const Status s = panel.Publish(state);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kOutOfRange);
  EXPECT_EQ(s.error().where, "PanelState.current_lamp");
}

TEST(ModbusPanelTest, RejectsAnAddressThatIsNotIpv4) {
  if (!ModbusPanel::Built()) GTEST_SKIP() << "built with IMPASTO_WITH_MODBUS=OFF";
  ModbusPanel panel;
  const Status s = panel.Start("not-an-address", 0);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(s.error().message.find("not-an-address"), std::string::npos);
}

#if IMPASTO_WITH_MODBUS

// A libmodbus client connected to the panel; every call bounded by a 1 s response timeout.
class Client {
 public:
  explicit Client(int port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    if (ctx_ == nullptr) return;
    modbus_set_response_timeout(ctx_, 1, 0);
    connected_ = modbus_connect(ctx_) == 0;
  }
  ~Client() {
    if (ctx_ == nullptr) return;
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  bool connected() const { return connected_; }
  modbus_t* ctx() { return ctx_; }

 private:
  modbus_t* ctx_;
  bool connected_ = false;
};

TEST(ModbusPanelTest, LoopbackClientReadsPublishedRegistersAndStartCoilReachesPoll) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  ASSERT_GT(panel.port(), 0);

  PanelState state;
  state.state = BoothState::kCapturing;
  state.current_lamp = 4;                // served as 5 (1-based, 0 = off)
  state.last_error_code = PanelErrorCode(ErrorCode::kTimeout);
  state.jobs_completed = 0x00012345u;   // needs both words: 0x0001, 0x2345
  state.jobs_failed = 7;
  state.jobs_queued = 3;
  ASSERT_TRUE(panel.Publish(state).ok());
  ASSERT_TRUE(panel.Publish(state).ok());  // second publish: heartbeat 2

  Client client(panel.port());
  ASSERT_TRUE(client.connected()) << modbus_strerror(errno);

  // Exact equality: registers are integers, no tolerance applies.
  std::array<uint16_t, kRegisterCount> holding{};
  ASSERT_EQ(modbus_read_registers(client.ctx(), 0, kRegisterCount, holding.data()),
            kRegisterCount) << modbus_strerror(errno);
  const std::array<uint16_t, kRegisterCount> expected = {
      kRegisterMapVersion, 1 /*kCapturing*/, 2 /*heartbeat*/, 5 /*lamp 4*/,
      static_cast<uint16_t>(static_cast<int>(ErrorCode::kTimeout) + 1),
      0x0001, 0x2345, 0, 7, 3};
  EXPECT_EQ(holding, expected);

  std::array<uint16_t, kRegisterCount> input{};
  ASSERT_EQ(modbus_read_input_registers(client.ctx(), 0, kRegisterCount, input.data()),
            kRegisterCount) << modbus_strerror(errno);
  EXPECT_EQ(input, expected);

  // A snapshot published after connecting is what the next read sees.
  state.current_lamp = -1;
  state.state = BoothState::kIdle;
  ASSERT_TRUE(panel.Publish(state).ok());
  std::array<uint16_t, 3> head{};
  ASSERT_EQ(modbus_read_input_registers(client.ctx(), kRegBoothState, 3, head.data()), 3);
  EXPECT_EQ(head, (std::array<uint16_t, 3>{0, 3, kNoLampRegister}));

  // Reading past the map is a Modbus exception (illegal data address), not garbage.
  std::array<uint16_t, 2> beyond{};
  EXPECT_EQ(modbus_read_registers(client.ctx(), kRegisterCount - 1, 2, beyond.data()), -1);
  EXPECT_EQ(errno, EMBXILADD);

  EXPECT_TRUE(panel.PollCommands().empty());
  ASSERT_EQ(modbus_write_bit(client.ctx(), kCoilStartRequest, 1), 1) << modbus_strerror(errno);
  // The reply is sent after the command is queued, so it is visible already; the loop only
  // guards against a scheduler hiccup, bounded at 2 s.
  std::vector<PanelCommand> commands;
  const auto deadline = steady_clock::now() + milliseconds(2000);
  while (commands.empty() && steady_clock::now() < deadline) {
    commands = panel.PollCommands();
    if (commands.empty()) std::this_thread::sleep_for(milliseconds(5));
  }
  EXPECT_EQ(commands, std::vector<PanelCommand>{PanelCommand::kStart});
  EXPECT_TRUE(panel.PollCommands().empty());  // taken once

  // The coil is self-clearing: it reads back 0 after the request was taken.
  std::array<uint8_t, kCoilCount> coils{1, 1};
  ASSERT_EQ(modbus_read_bits(client.ctx(), 0, kCoilCount, coils.data()), kCoilCount);
  EXPECT_EQ(coils, (std::array<uint8_t, kCoilCount>{0, 0}));

  // Writing 0 requests nothing; the stop coil queues kStop.
  ASSERT_EQ(modbus_write_bit(client.ctx(), kCoilStartRequest, 0), 1);
  ASSERT_EQ(modbus_write_bit(client.ctx(), kCoilStopRequest, 1), 1);
  EXPECT_EQ(panel.PollCommands(), std::vector<PanelCommand>{PanelCommand::kStop});
}

TEST(ModbusPanelTest, StopClosesTheServerAndAPortInUseIsNamed) {
  ModbusPanel first;
  ASSERT_TRUE(first.Start("127.0.0.1", 0).ok());
  const int port = first.port();
  {
    Client client(port);
    ASSERT_TRUE(client.connected());
  }
  ModbusPanel second;
  const Status busy = second.Start("127.0.0.1", port);
  ASSERT_FALSE(busy.ok());
  EXPECT_EQ(busy.error().where, "modbus tcp 127.0.0.1:" + std::to_string(port));

  const auto t0 = steady_clock::now();
  first.Stop();
  // Stop() waits for one select() interval (50 ms) plus teardown; 1 s is a loose bound.
  EXPECT_LT(steady_clock::now() - t0, milliseconds(1000));
  EXPECT_EQ(first.port(), 0);
  Client refused(port);
  EXPECT_FALSE(refused.connected());
}

#endif  // IMPASTO_WITH_MODBUS

}  // namespace
}  // namespace impasto::io
