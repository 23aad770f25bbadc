// The Modbus panel server on loopback, exercised by libmodbus's own client (an independent
// implementation of the client side of the Modbus Application Protocol v1.1b3).
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <thread>

#include "io/modbus_panel.h"

#if IMPASTO_WITH_MODBUS
#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>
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

// protocol/modbus.md tabulates these codes; a reordering of ErrorCode must show up here.
TEST(ModbusPanelTest, ErrorCodesMatchTheDocumentedTable) {
  EXPECT_EQ(PanelErrorCode(ErrorCode::kInvalidArgument), 1);
  EXPECT_EQ(PanelErrorCode(ErrorCode::kIo), 3);
  EXPECT_EQ(PanelErrorCode(ErrorCode::kDevice), 8);
  EXPECT_EQ(PanelErrorCode(ErrorCode::kTimeout), 10);
  EXPECT_EQ(PanelErrorCode(ErrorCode::kInternal), 11);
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

// Commands queued so far, waiting at most 2 s for the first one (a loose bound: the server
// queues a request microseconds after replying to it).
std::vector<PanelCommand> WaitForCommands(ModbusPanel& panel) {
  std::vector<PanelCommand> commands;
  const auto deadline = steady_clock::now() + milliseconds(2000);
  while (commands.empty() && steady_clock::now() < deadline) {
    commands = panel.PollCommands();
    if (commands.empty()) std::this_thread::sleep_for(milliseconds(1));
  }
  return commands;
}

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
  // The server queues the request just after sending its reply, so poll, bounded at 2 s.
  std::vector<PanelCommand> commands = WaitForCommands(panel);
  EXPECT_EQ(commands, std::vector<PanelCommand>{PanelCommand::kStart});
  EXPECT_TRUE(panel.PollCommands().empty());  // taken once

  // The coil is self-clearing: it reads back 0 after the request was taken.
  std::array<uint8_t, kCoilCount> coils{1, 1};
  ASSERT_EQ(modbus_read_bits(client.ctx(), 0, kCoilCount, coils.data()), kCoilCount);
  EXPECT_EQ(coils, (std::array<uint8_t, kCoilCount>{0, 0}));

  // Writing 0 requests nothing; the stop coil queues kStop.
  ASSERT_EQ(modbus_write_bit(client.ctx(), kCoilStartRequest, 0), 1);
  ASSERT_EQ(modbus_write_bit(client.ctx(), kCoilStopRequest, 1), 1);
  EXPECT_EQ(WaitForCommands(panel), std::vector<PanelCommand>{PanelCommand::kStop});
}

TEST(ModbusPanelTest, HeartbeatWrapsModulo65536) {
  ModbusPanel panel;
  for (int i = 0; i < 65537; ++i) ASSERT_TRUE(panel.Publish(PanelState{}).ok());
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  Client client(panel.port());
  ASSERT_TRUE(client.connected());
  uint16_t heartbeat = 0xFFFF;
  ASSERT_EQ(modbus_read_input_registers(client.ctx(), kRegHeartbeat, 1, &heartbeat), 1);
  EXPECT_EQ(heartbeat, 1);  // 65537 mod 65536
}

TEST(ModbusPanelTest, StalledPanelBlocksNeitherPublishNorOtherPanels) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  // A raw client that sends 3 bytes of a 7-byte MBAP header and then goes silent.
  const int raw = socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(raw, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(panel.port()));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(connect(raw, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  const uint8_t partial[3] = {0x00, 0x01, 0x00};
  ASSERT_EQ(send(raw, partial, sizeof(partial), 0), 3);
  std::this_thread::sleep_for(milliseconds(20));  // let the server start on it

  // Publish only takes the snapshot lock, never held across network I/O, so 100 calls take
  // microseconds while the server sits in its 200 ms byte timeout; 100 ms is a loose bound
  // that still fails if Publish waited for the server.
  const auto t0 = steady_clock::now();
  PanelState state;
  state.jobs_queued = 42;
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(panel.Publish(state).ok());
  EXPECT_LT(steady_clock::now() - t0, milliseconds(100));

  // Another panel is served once the 200 ms byte timeout drops the stalled one (its own
  // response timeout is 1 s).
  Client client(panel.port());
  ASSERT_TRUE(client.connected());
  uint16_t queued = 0;
  ASSERT_EQ(modbus_read_input_registers(client.ctx(), kRegJobsQueued, 1, &queued), 1)
      << modbus_strerror(errno);
  EXPECT_EQ(queued, 42);
  close(raw);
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
  // Stop() wakes the server through a pipe, so it takes microseconds; 40 ms is below the
  // 50 ms select() interval, so a missing wake-up fails this.
  EXPECT_LT(steady_clock::now() - t0, milliseconds(40));
  EXPECT_EQ(first.port(), 0);
  Client refused(port);
  EXPECT_FALSE(refused.connected());
}

#endif  // IMPASTO_WITH_MODBUS

}  // namespace
}  // namespace impasto::io
