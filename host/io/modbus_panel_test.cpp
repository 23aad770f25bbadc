// The panel on loopback, read and commanded through libmodbus's client (an independent
// implementation of the client side of the Modbus Application Protocol v1.1b3): every
// register, every command by register and by coil, the daemon's verdicts, a hung daemon.
#include "io/modbus_panel.h"

#include <gtest/gtest.h>
#include <modbus/modbus.h>

#include <array>
#include <chrono>
#include <cmath>
#include <future>
#include <thread>

#include "io/modbus_test_client.h"
#include "protocol/messages.h"

namespace impasto::io {
namespace {

using std::chrono::milliseconds;
using std::chrono::steady_clock;
using testing::FakeDaemonLoop;
using testing::LibmodbusClient;

modbus_t* M(LibmodbusClient& c) { return static_cast<modbus_t*>(c.ctx()); }

std::array<uint16_t, kRegisterCount> ReadAll(LibmodbusClient& c, bool input = false) {
  std::array<uint16_t, kRegisterCount> r{};
  const int n = input ? modbus_read_input_registers(M(c), 0, kRegisterCount, r.data())
                      : modbus_read_registers(M(c), 0, kRegisterCount, r.data());
  EXPECT_EQ(n, kRegisterCount) << modbus_strerror(errno);
  return r;
}

uint16_t Read1(LibmodbusClient& c, int address) {
  uint16_t v = 0xDEAD;
  EXPECT_EQ(modbus_read_registers(M(c), address, 1, &v), 1) << modbus_strerror(errno);
  return v;
}

// Every request the panel has queued within `within`, waiting for at least `count`.
std::vector<PanelRequest> WaitForRequests(ModbusPanel& panel, size_t count,
                                          milliseconds within = milliseconds(2000)) {
  std::vector<PanelRequest> out;
  const auto deadline = steady_clock::now() + within;
  while (out.size() < count && steady_clock::now() < deadline) {
    for (PanelRequest& r : panel.PollRequests()) out.push_back(std::move(r));
    std::this_thread::sleep_for(milliseconds(1));
  }
  return out;
}

PanelResult AcceptAll(const PanelRequest&) { return PanelResult::kAccepted; }

TEST(ModbusPanelTest, PublishRejectsValuesOutsideTheirRegistersNamingTheField) {
  ModbusPanel panel;
  const auto field_of = [&](const PanelState& s) {
    const Status st = panel.Publish(s);
    EXPECT_FALSE(st.ok());
    if (st.ok()) return std::string();
    EXPECT_EQ(st.error().code, ErrorCode::kOutOfRange);
    return st.error().where;
  };
  PanelState s;
  s.current_lamp = -2;
  EXPECT_EQ(field_of(s), "PanelState.current_lamp");
  s = PanelState{};
  s.progress_permille = 1001;
  EXPECT_EQ(field_of(s), "PanelState.progress_permille");
  s = PanelState{};
  s.artwork_dose_lux_s = std::nan("");
  EXPECT_EQ(field_of(s), "PanelState.artwork_dose_lux_s");
  s.artwork_dose_lux_s = -1;
  EXPECT_EQ(field_of(s), "PanelState.artwork_dose_lux_s");
  s = PanelState{};
  s.artwork_budget_lux_s = 0.0;  // "no budget" is nullopt, not 0
  EXPECT_EQ(field_of(s), "PanelState.artwork_budget_lux_s");
}

// protocol/modbus.md tabulates these codes; a reordering of ErrorCode must show up here.
TEST(ModbusPanelTest, ErrorCodesMatchTheDocumentedTable) {
  EXPECT_EQ(PanelErrorCode(ErrorCode::kInvalidArgument), 1);
  EXPECT_EQ(PanelErrorCode(ErrorCode::kIo), 3);
  EXPECT_EQ(PanelErrorCode(ErrorCode::kDevice), 8);
  EXPECT_EQ(PanelErrorCode(ErrorCode::kTimeout), 10);
  EXPECT_EQ(PanelErrorCode(ErrorCode::kInternal), 11);
}

TEST(ModbusPanelTest, StartRejectsAnAddressThatIsNotAnIpLiteralAndABadAllowListEntry) {
  ModbusPanel panel;
  Status s = panel.Start("not-an-address", 0);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(s.error().message.find("not-an-address"), std::string::npos);
  PanelOptions o;
  o.port = 0;
  o.allow_write = {"127.0.0.1", "10.0.0.0/40"};
  s = panel.Start(o);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().where, "modbus tcp 127.0.0.1:0: allow_write [1] 10.0.0.0/40");
  EXPECT_EQ(panel.port(), 0);
}

TEST(ModbusPanelTest, LibmodbusReadsEveryRegisterOfThePublishedSnapshot) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  LibmodbusClient client(panel.port());
  ASSERT_TRUE(client.connected());

  // Before the first Publish: the version, and the controller unknown.
  std::array<uint16_t, kRegisterCount> initial{};
  initial[kRegMapVersion] = 2;
  initial[kRegControllerState] = 0xFFFF;
  EXPECT_EQ(ReadAll(client), initial);

  PanelState s;
  s.state = BoothState::kCapturing;
  s.current_lamp = 4;  // served as 5
  s.last_error_code = PanelErrorCode(ErrorCode::kTimeout);
  s.jobs_completed = 0x00012345u;  // both words used: 0x0001, 0x2345
  s.jobs_failed = 7;
  s.jobs_queued = 3;
  s.progress_permille = 417;
  s.uptime_s = 0x0002A301u;  // 172,801 s: two days and a second
  s.controller_state = IMPASTO_STATE_SHUTDOWN;
  s.controller_reason = IMPASTO_SHUTDOWN_DOOR_OPEN;
  s.door = DoorState::kOpen;
  s.artwork_dose_lux_s = 98765.4;        // rounds to 98765 = 0x0001'81CD
  s.artwork_budget_lux_s = 50.0 * 3600;  // 50 lux·h = 180000 lux·s = 0x0002'BF20
  s.fault_cause = FaultCause::kControllerShutdown;
  s.jobs_interrupted = 2;
  s.last_archive_ms = 70123;  // above a u16: 0x0001'11EB
  ASSERT_TRUE(panel.Publish(s).ok());
  ASSERT_TRUE(panel.Publish(s).ok());  // heartbeat 2

  // Exact equality: registers are integers, no tolerance applies.
  const std::array<uint16_t, kRegisterCount> expected = {
      2,      1,      2,      5,      10, 0x0001, 0x2345, 0, 7, 3,  // v1
      417,    0x0002, 0xA301, 4,      2,  2,  // progress, uptime, controller, door
      0x0001, 0x81CD, 0x0002, 0xBF20,         // dose, budget
      2,      2,      0x0001, 0x11EB,         // fault cause, interrupted, archive ms
      0,      0,      0,      0};             // command block untouched
  EXPECT_EQ(ReadAll(client), expected);
  EXPECT_EQ(ReadAll(client, /*input=*/true), expected);

  // The state goes back to idle with nothing known; the next read shows it.
  ASSERT_TRUE(panel.Publish(PanelState{}).ok());
  std::array<uint16_t, 3> head{};
  ASSERT_EQ(modbus_read_input_registers(M(client), kRegBoothState, 3, head.data()), 3);
  EXPECT_EQ(head, (std::array<uint16_t, 3>{0, 3, kNoLampRegister}));
  EXPECT_EQ(Read1(client, kRegControllerState), kControllerStateUnknown);
  EXPECT_EQ(Read1(client, kRegArtworkBudgetLo), 0);  // no budget

  // Past the map: exception 02, not garbage.
  std::array<uint16_t, 2> beyond{};
  EXPECT_EQ(modbus_read_registers(M(client), kRegisterCount - 1, 2, beyond.data()), -1);
  EXPECT_EQ(errno, EMBXILADD);
  std::array<uint8_t, kCoilCount> coils{1, 1, 1, 1, 1, 1};
  ASSERT_EQ(modbus_read_bits(M(client), 0, kCoilCount, coils.data()), kCoilCount);
  EXPECT_EQ(coils, (std::array<uint8_t, kCoilCount>{}));
}

TEST(ModbusPanelTest, DoseAndBudgetRoundToTheNearestLuxSecondAndSaturate) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  LibmodbusClient client(panel.port());
  PanelState s;
  s.artwork_dose_lux_s = 5e9;    // beyond u32: 4294967295
  s.artwork_budget_lux_s = 0.2;  // a real budget never reads as 0 ("none")
  ASSERT_TRUE(panel.Publish(s).ok());
  std::array<uint16_t, 4> r{};
  ASSERT_EQ(modbus_read_registers(M(client), kRegArtworkDoseHi, 4, r.data()), 4);
  EXPECT_EQ(r, (std::array<uint16_t, 4>{0xFFFF, 0xFFFF, 0, 1}));
  s.artwork_dose_lux_s = 2.5;  // half away from zero: 3
  ASSERT_TRUE(panel.Publish(s).ok());
  ASSERT_EQ(modbus_read_registers(M(client), kRegArtworkDoseHi, 2, r.data()), 2);
  EXPECT_EQ(r[1], 3);
}

TEST(ModbusPanelTest, HeartbeatWrapsModulo65536) {
  ModbusPanel panel;
  for (int i = 0; i < 65537; ++i) ASSERT_TRUE(panel.Publish(PanelState{}).ok());
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  LibmodbusClient client(panel.port());
  EXPECT_EQ(Read1(client, kRegHeartbeat), 1);  // 65537 mod 65536
}

TEST(ModbusPanelTest, EachCommandCodeReachesTheDaemonWithItsPeerAndIsAcknowledged) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  FakeDaemonLoop daemon(panel, AcceptAll);
  LibmodbusClient client(panel.port());
  for (uint16_t code = 1; code <= kMaxCommandCode; ++code) {
    ASSERT_EQ(modbus_write_register(M(client), kRegCommand, code), 1)
        << "code " << code << ": " << modbus_strerror(errno);
    // Answered only after the daemon's verdict: the result registers already show it.
    std::array<uint16_t, 4> block{};
    ASSERT_EQ(modbus_read_registers(M(client), kRegCommand, 4, block.data()), 4);
    EXPECT_EQ(block, (std::array<uint16_t, 4>{code, 0, 0, code}));
  }
  const std::vector<PanelRequest> seen = daemon.seen();
  ASSERT_EQ(seen.size(), 6u);
  for (size_t i = 0; i < seen.size(); ++i) {
    EXPECT_EQ(static_cast<uint16_t>(seen[i].command), i + 1);
    EXPECT_EQ(seen[i].peer.rfind("127.0.0.1:", 0), 0u) << seen[i].peer;
  }
  // Code 0 is "no command": answered at once, nothing queued, nothing changed.
  ASSERT_EQ(modbus_write_register(M(client), kRegCommand, 0), 1);
  EXPECT_EQ(Read1(client, kRegCommandCount), 6);
  EXPECT_EQ(daemon.seen().size(), 6u);
}

TEST(ModbusPanelTest, TheWriteIsAnsweredOnlyAfterTheDaemonCompletesIt) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  LibmodbusClient client(panel.port());
  auto write = std::async(std::launch::async, [&] {
    return modbus_write_register(M(client), kRegCommand,
                                 static_cast<uint16_t>(PanelCommand::kPause));
  });
  const std::vector<PanelRequest> taken = WaitForRequests(panel, 1);
  ASSERT_EQ(taken.size(), 1u);
  EXPECT_EQ(taken[0].command, PanelCommand::kPause);
  // The daemon holds it: no reply yet (200 ms is far beyond a loopback round trip).
  EXPECT_EQ(write.wait_for(milliseconds(200)), std::future_status::timeout);
  const auto t0 = steady_clock::now();
  panel.Complete(taken[0].id, PanelResult::kAccepted);
  ASSERT_EQ(write.wait_for(milliseconds(1000)), std::future_status::ready);
  EXPECT_EQ(write.get(), 1);
  // Complete() wakes the server thread: the reply follows in well under a poll interval.
  EXPECT_LT(steady_clock::now() - t0, milliseconds(50));
  panel.Complete(taken[0].id, PanelResult::kFailed);  // a second verdict is ignored
  EXPECT_EQ(Read1(client, kRegLastCommandResult), 0);
}

TEST(ModbusPanelTest, ResumeInterruptedTakesItsArgumentFromOneFunction16Write) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  FakeDaemonLoop daemon(panel, AcceptAll);
  LibmodbusClient client(panel.port());
  const std::array<uint16_t, 2> code_and_arg = {
      static_cast<uint16_t>(PanelCommand::kResumeInterrupted), 3};
  ASSERT_EQ(modbus_write_registers(M(client), kRegCommand, 2, code_and_arg.data()), 2)
      << modbus_strerror(errno);
  EXPECT_EQ(Read1(client, kRegCommandArg), 3);
  // The argument alone is stored at once; the coil alias uses it.
  ASSERT_EQ(modbus_write_register(M(client), kRegCommandArg, 9), 1);
  ASSERT_EQ(modbus_write_bit(M(client), kCoilResumeInterruptedRequest, 1), 1)
      << modbus_strerror(errno);
  const std::vector<PanelRequest> seen = daemon.seen();
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].command, PanelCommand::kResumeInterrupted);
  EXPECT_EQ(seen[0].arg, 3);
  EXPECT_EQ(seen[1].command, PanelCommand::kResumeInterrupted);
  EXPECT_EQ(seen[1].arg, 9);
}

TEST(ModbusPanelTest, ARefusedCommandIsException04WithItsReasonInLastCommandResult) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  FakeDaemonLoop daemon(panel, [](const PanelRequest& r) {
    return r.command == PanelCommand::kResume ? PanelResult::kWrongState : PanelResult::kAccepted;
  });
  LibmodbusClient client(panel.port());
  EXPECT_EQ(
      modbus_write_register(M(client), kRegCommand, static_cast<uint16_t>(PanelCommand::kResume)),
      -1);
  EXPECT_EQ(errno, EMBXSFAIL);
  std::array<uint16_t, 4> block{};
  ASSERT_EQ(modbus_read_registers(M(client), kRegCommand, 4, block.data()), 4);
  EXPECT_EQ(block,
            (std::array<uint16_t, 4>{4, 0, static_cast<uint16_t>(PanelResult::kWrongState), 1}));
  // The coil alias is refused the same way.
  EXPECT_EQ(modbus_write_bit(M(client), kCoilResumeRequest, 1), -1);
  EXPECT_EQ(errno, EMBXSFAIL);
  // Several coils in one write: answered once both are done; one refusal makes it 04.
  const std::array<uint8_t, 4> start_stop = {1, 1, 0, 0};
  ASSERT_EQ(modbus_write_bits(M(client), 0, 2, start_stop.data()), 2) << modbus_strerror(errno);
  EXPECT_EQ(modbus_write_bits(M(client), 2, 2, start_stop.data()), -1);  // pause, resume
  EXPECT_EQ(errno, EMBXSFAIL);
  std::vector<PanelCommand> order;
  for (const PanelRequest& r : daemon.seen()) order.push_back(r.command);
  EXPECT_EQ(order, (std::vector<PanelCommand>{PanelCommand::kResume, PanelCommand::kResume,
                                              PanelCommand::kStart, PanelCommand::kStop,
                                              PanelCommand::kPause, PanelCommand::kResume}));
}

TEST(ModbusPanelTest, AnUnknownCommandCodeIsIllegalDataValueAndNeverReachesTheDaemon) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  LibmodbusClient client(panel.port());
  EXPECT_EQ(modbus_write_register(M(client), kRegCommand, kMaxCommandCode + 1), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  const std::array<uint16_t, 2> bad = {0x1234, 77};
  EXPECT_EQ(modbus_write_registers(M(client), kRegCommand, 2, bad.data()), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  std::array<uint16_t, 4> block{};
  ASSERT_EQ(modbus_read_registers(M(client), kRegCommand, 4, block.data()), 4);
  // The argument of the refused write was not stored.
  EXPECT_EQ(block, (std::array<uint16_t, 4>{0x1234, 0, 1, 2}));
  EXPECT_TRUE(panel.PollRequests().empty());
}

TEST(ModbusPanelTest, AHungDaemonGetsException06AndAnUntakenCommandIsWithdrawn) {
  ModbusPanel panel;
  PanelOptions o;
  o.port = 0;
  o.command_timeout = milliseconds(300);
  ASSERT_TRUE(panel.Start(o).ok());
  LibmodbusClient client(panel.port());
  const auto t0 = steady_clock::now();
  EXPECT_EQ(modbus_write_register(M(client), kRegCommand, 1), -1);
  EXPECT_EQ(errno, EMBXSBUSY);
  const auto waited = steady_clock::now() - t0;
  EXPECT_GE(waited, milliseconds(290));
  EXPECT_LT(waited, milliseconds(800));
  EXPECT_TRUE(panel.PollRequests().empty());  // withdrawn: it will never run
  EXPECT_EQ(Read1(client, kRegLastCommandResult), static_cast<uint16_t>(PanelResult::kTimedOut));

  // Taken but never completed in time: 06 too; a late verdict still lands in the registers.
  auto write = std::async(std::launch::async,
                          [&] { return modbus_write_register(M(client), kRegCommand, 6); });
  const std::vector<PanelRequest> taken = WaitForRequests(panel, 1);
  ASSERT_EQ(taken.size(), 1u);
  EXPECT_EQ(write.get(), -1);
  EXPECT_EQ(Read1(client, kRegLastCommandResult), static_cast<uint16_t>(PanelResult::kTimedOut));
  panel.Complete(taken[0].id, PanelResult::kAccepted);
  std::array<uint16_t, 4> block{};
  ASSERT_EQ(modbus_read_registers(M(client), kRegCommand, 4, block.data()), 4);
  EXPECT_EQ(block, (std::array<uint16_t, 4>{6, 0, 0, 3}));
}

TEST(ModbusPanelTest, PollCommandsShimAcceptsStartAndStopAndRefusesTheRest) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  LibmodbusClient client(panel.port());
  std::atomic<bool> stop{false};
  std::vector<PanelCommand> got;
  std::thread v1_loop([&] {
    while (!stop.load()) {
      for (PanelCommand c : panel.PollCommands()) got.push_back(c);
      std::this_thread::sleep_for(milliseconds(5));
    }
  });
  EXPECT_EQ(modbus_write_bit(M(client), kCoilStartRequest, 1), 1);
  EXPECT_EQ(modbus_write_bit(M(client), kCoilStopRequest, 1), 1);
  EXPECT_EQ(modbus_write_bit(M(client), kCoilPauseRequest, 1), -1);
  EXPECT_EQ(errno, EMBXSFAIL);
  EXPECT_EQ(Read1(client, kRegLastCommandResult), static_cast<uint16_t>(PanelResult::kUnsupported));
  stop = true;
  v1_loop.join();
  EXPECT_EQ(got, (std::vector<PanelCommand>{PanelCommand::kStart, PanelCommand::kStop}));
}

TEST(ModbusPanelTest, Ipv6LoopbackAndADualStackSocketServeAndCheckTheAllowList) {
  ModbusPanel v6;
  if (!v6.Start("::1", 0).ok()) GTEST_SKIP() << "no IPv6 loopback here";
  {
    FakeDaemonLoop daemon(v6, AcceptAll);
    LibmodbusClient client(v6.port(), "::1", milliseconds(3000), "::1");
    ASSERT_TRUE(client.connected());
    EXPECT_EQ(Read1(client, kRegMapVersion), 2);
    ASSERT_EQ(modbus_write_register(M(client), kRegCommand, 1), 1) << modbus_strerror(errno);
    ASSERT_EQ(daemon.seen().size(), 1u);
    EXPECT_EQ(daemon.seen()[0].peer.rfind("[::1]:", 0), 0u) << daemon.seen()[0].peer;
  }
  ModbusPanel dual;
  PanelOptions o;
  o.address = "::";
  o.port = 0;
  ASSERT_TRUE(dual.Start(o).ok());
  FakeDaemonLoop daemon(dual, AcceptAll);
  LibmodbusClient mapped(dual.port());  // arrives as ::ffff:127.0.0.1: allowed as 127.0.0.1
  ASSERT_EQ(modbus_write_register(M(mapped), kRegCommand, 1), 1) << modbus_strerror(errno);
  EXPECT_EQ(daemon.seen().at(0).peer.rfind("127.0.0.1:", 0), 0u) << daemon.seen()[0].peer;
  LibmodbusClient other(dual.port(), "127.0.0.2");
  EXPECT_EQ(modbus_write_register(M(other), kRegCommand, 1), -1);
  EXPECT_EQ(errno, EMBXILFUN);
}

TEST(ModbusPanelTest, StopClosesTheServerAndAPortInUseIsNamed) {
  ModbusPanel first;
  ASSERT_TRUE(first.Start("127.0.0.1", 0).ok());
  const int port = first.port();
  {
    LibmodbusClient client(port);
    ASSERT_TRUE(client.connected());
  }
  ModbusPanel second;
  const Status busy = second.Start("127.0.0.1", port);
  ASSERT_FALSE(busy.ok());
  EXPECT_EQ(busy.error().where, "modbus tcp 127.0.0.1:" + std::to_string(port));

  const auto t0 = steady_clock::now();
  first.Stop();
  // Stop() wakes the server through its eventfd, so it takes microseconds; 40 ms is far
  // below the 1 s poll() ceiling, so a missing wake-up fails this.
  EXPECT_LT(steady_clock::now() - t0, milliseconds(40));
  EXPECT_EQ(first.port(), 0);
  LibmodbusClient refused(port);
  EXPECT_FALSE(refused.connected());
  ASSERT_TRUE(first.Start("127.0.0.1", port).ok());  // and it starts again
}

}  // namespace
}  // namespace impasto::io
