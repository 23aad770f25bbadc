// Who may do what (protocol/modbus.md "Access"): reads for anyone, writes only from the
// allow-list (another loopback address, 127.0.0.2, plays the other host), read-only
// registers, functions not served; and the same seen from mbpoll, a separate Modbus master.
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <unistd.h>

#include <array>
#include <cctype>
#include <sstream>
#include <thread>

#include "io/modbus_panel.h"
#include "io/modbus_test_client.h"

namespace impasto::io {
namespace {

using std::chrono::milliseconds;
using testing::ConnectFrom;
using testing::FakeDaemonLoop;
using testing::LibmodbusClient;
using testing::ReceivePdu;
using testing::RunMbpoll;
using testing::SendPdu;
using Bytes = std::vector<uint8_t>;

modbus_t* M(LibmodbusClient& c) { return static_cast<modbus_t*>(c.ctx()); }

PanelResult AcceptAll(const PanelRequest&) { return PanelResult::kAccepted; }

TEST(ModbusAccessTest, AnotherHostReadsEverythingButItsWritesAreIllegalFunctionAndLogged) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());  // default allow-list: 127.0.0.1, ::1
  FakeDaemonLoop daemon(panel, AcceptAll);
  PanelState s;
  s.jobs_queued = 5;
  ASSERT_TRUE(panel.Publish(s).ok());
  LibmodbusClient other(panel.port(), "127.0.0.2");
  ASSERT_TRUE(other.connected());

  std::array<uint16_t, kRegisterCount> regs{};
  ASSERT_EQ(modbus_read_registers(M(other), 0, kRegisterCount, regs.data()), kRegisterCount);
  EXPECT_EQ(regs[kRegJobsQueued], 5);
  ASSERT_EQ(modbus_read_input_registers(M(other), 0, kRegisterCount, regs.data()), kRegisterCount);
  std::array<uint8_t, kCoilCount> coils{};
  ASSERT_EQ(modbus_read_bits(M(other), 0, kCoilCount, coils.data()), kCoilCount);

  EXPECT_EQ(modbus_write_register(M(other), kRegCommand, 1), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(modbus_write_bit(M(other), kCoilStopRequest, 1), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  const std::array<uint16_t, 2> two = {5, 0};
  EXPECT_EQ(modbus_write_registers(M(other), kRegCommand, 2, two.data()), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  const std::array<uint8_t, 2> bits = {1, 1};
  EXPECT_EQ(modbus_write_bits(M(other), 0, 2, bits.data()), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  // Even a write to a read-only register or past the map: the peer may not write at all.
  EXPECT_EQ(modbus_write_register(M(other), 500, 1), -1);
  EXPECT_EQ(errno, EMBXILFUN);

  std::this_thread::sleep_for(milliseconds(30));  // a daemon tick or more
  EXPECT_TRUE(daemon.seen().empty());
  const std::vector<RefusedWrite> log = panel.TakeAccessLog();
  ASSERT_EQ(log.size(), 5u);
  const std::vector<std::array<int, 3>> what = {{0x06, kRegCommand, 1},
                                                {0x05, kCoilStopRequest, 1},
                                                {0x10, kRegCommand, 2},
                                                {0x0F, 0, 2},
                                                {0x06, 500, 1}};
  for (size_t i = 0; i < log.size(); ++i) {
    EXPECT_EQ(log[i].peer.rfind("127.0.0.2:", 0), 0u) << log[i].peer;
    EXPECT_EQ((std::array<int, 3>{log[i].function, log[i].address, log[i].quantity}), what[i]);
    EXPECT_EQ(log[i].suppressed, 0u);
  }
  EXPECT_NE(log[0].ToString().find("from 127.0.0.2:"), std::string::npos) << log[0].ToString();
  EXPECT_TRUE(panel.TakeAccessLog().empty());  // taken once
  // Nothing of it reached the registers.
  ASSERT_EQ(modbus_read_registers(M(other), kRegCommand, 4, regs.data()), 4);
  EXPECT_EQ((std::array<uint16_t, 4>{regs[0], regs[1], regs[2], regs[3]}),
            (std::array<uint16_t, 4>{}));
}

TEST(ModbusAccessTest, ReadOnlyRegistersAnswerWritesWithIllegalDataAddress) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  FakeDaemonLoop daemon(panel, AcceptAll);
  LibmodbusClient client(panel.port());
  for (int address = 0; address < kRegisterCount + 2; ++address) {
    if (address == kRegCommand || address == kRegCommandArg) continue;
    EXPECT_EQ(modbus_write_register(M(client), address, 0), -1) << address;
    EXPECT_EQ(errno, EMBXILADD) << address;
  }
  // A write that spans a read-only register and the argument: refused whole.
  const std::array<uint16_t, 2> spanning = {1, 7};
  EXPECT_EQ(modbus_write_registers(M(client), kRegCommandArg, 2, spanning.data()), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_registers(M(client), kRegJobsInterrupted, 2, spanning.data()), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_bit(M(client), kCoilCount, 1), -1);  // past the coils
  EXPECT_EQ(errno, EMBXILADD);
  uint16_t arg = 0xDEAD;
  ASSERT_EQ(modbus_read_registers(M(client), kRegCommandArg, 1, &arg), 1);
  EXPECT_EQ(arg, 0);
  EXPECT_TRUE(daemon.seen().empty());
  EXPECT_TRUE(panel.TakeAccessLog().empty());  // an allowed peer's mistakes are not refusals
}

TEST(ModbusAccessTest, Function17ReportServerIdAndDiscreteInputsAreIllegalFunction) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  LibmodbusClient client(panel.port());
  std::array<uint16_t, 2> in{};
  const std::array<uint16_t, 1> out = {1};
  EXPECT_EQ(modbus_write_and_read_registers(M(client), kRegCommand, 1, out.data(), 0, 2, in.data()),
            -1);
  EXPECT_EQ(errno, EMBXILFUN);
  std::array<uint8_t, 64> id{};
  EXPECT_EQ(modbus_report_slave_id(M(client), static_cast<int>(id.size()), id.data()), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  std::array<uint8_t, 1> inputs{};
  EXPECT_EQ(modbus_read_input_bits(M(client), 0, 1, inputs.data()), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_TRUE(panel.PollRequests().empty());

  // Raw frames libmodbus would not send as-is: 0x2B (device identification), and 0x17 from
  // the other host, which is also a refused write for the log.
  const int fd = ConnectFrom("127.0.0.2", panel.port());
  ASSERT_GE(fd, 0);
  ASSERT_TRUE(SendPdu(fd, {0x2B, 0x0E, 0x01, 0x00}));
  EXPECT_EQ(ReceivePdu(fd, milliseconds(1000)), (Bytes{0xAB, 0x01}));
  ASSERT_TRUE(
      SendPdu(fd, {0x17, 0x00, 0x00, 0x00, 0x01, 0x00, 0x18, 0x00, 0x01, 0x02, 0x00, 0x01}));
  EXPECT_EQ(ReceivePdu(fd, milliseconds(1000)), (Bytes{0x97, 0x01}));
  close(fd);
  const std::vector<RefusedWrite> log = panel.TakeAccessLog();
  ASSERT_EQ(log.size(), 1u);
  EXPECT_EQ(log[0].function, 0x17);
  EXPECT_EQ(log[0].peer.rfind("127.0.0.2:", 0), 0u);
}

TEST(ModbusAccessTest, TheAccessLogHolds64RefusalsAndCountsTheRest) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  LibmodbusClient other(panel.port(), "127.0.0.2");
  for (int i = 0; i < 70; ++i) ASSERT_EQ(modbus_write_register(M(other), kRegCommand, 1), -1);
  EXPECT_EQ(panel.TakeAccessLog().size(), 64u);
  ASSERT_EQ(modbus_write_register(M(other), kRegCommand, 1), -1);
  const std::vector<RefusedWrite> log = panel.TakeAccessLog();
  ASSERT_EQ(log.size(), 1u);
  EXPECT_EQ(log[0].suppressed, 6u);
  EXPECT_NE(log[0].ToString().find("6 earlier refusals not logged"), std::string::npos);
}

TEST(ModbusAccessTest, AnEmptyAllowListMakesTheLocalHostReadOnlyToo) {
  ModbusPanel panel;
  PanelOptions o;
  o.port = 0;
  o.allow_write = {};
  ASSERT_TRUE(panel.Start(o).ok());
  LibmodbusClient client(panel.port());
  EXPECT_EQ(modbus_write_register(M(client), kRegCommand, 1), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  uint16_t version = 0;
  EXPECT_EQ(modbus_read_registers(M(client), kRegMapVersion, 1, &version), 1);
  EXPECT_EQ(version, kRegisterMapVersion);
}

// ---- mbpoll: a separate process and a second client implementation.

// The values mbpoll printed as "[ref]: \tvalue", in order.
// Parsed by hand rather than with <regex>: GCC 12 warns about its own <regex> internals
// (-Wmaybe-uninitialized) in the sanitizer build, which -Werror turns into a failure.
std::vector<long> MbpollValues(const std::string& output) {
  std::vector<long> values;
  std::istringstream lines(output);
  std::string line;
  while (std::getline(lines, line)) {
    const size_t open = line.find('[');
    const size_t close = line.find("]:", open == std::string::npos ? 0 : open);
    if (open == std::string::npos || close == std::string::npos || close == open + 1) continue;
    bool digits = true;
    for (size_t i = open + 1; i < close; ++i) digits &= std::isdigit(static_cast<unsigned char>(line[i])) != 0;
    if (!digits) continue;
    size_t at = close + 2;
    while (at < line.size() && std::isspace(static_cast<unsigned char>(line[at]))) ++at;
    size_t end = at;
    if (end < line.size() && line[end] == '-') ++end;
    while (end < line.size() && std::isdigit(static_cast<unsigned char>(line[end]))) ++end;
    if (end == at || (end == at + 1 && line[at] == '-')) continue;
    values.push_back(std::stol(line.substr(at, end - at)));
  }
  return values;
}

std::string Mbpoll(int port, const std::string& args) {
  // -0: PDU addresses; -1: poll once; -o 3: a response timeout above the 2 s command timeout.
  return "-m tcp -a 1 -0 -1 -o 3 -p " + std::to_string(port) + " " + args;
}

TEST(ModbusAccessTest, MbpollReadsEveryRegisterAndTheU32sHighWordFirst) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  if (!RunMbpoll("-V")) GTEST_SKIP() << "mbpoll is not installed";
  PanelState s;
  s.state = BoothState::kProcessing;
  s.jobs_completed = 70000;
  s.uptime_s = 123456;
  s.progress_permille = 1000;
  s.last_archive_ms = 98765;
  ASSERT_TRUE(panel.Publish(s).ok());
  for (const char* table : {"4", "3"}) {
    const auto r =
        RunMbpoll(Mbpoll(panel.port(), std::string("-t ") + table + " -r 0 -c " +
                                           std::to_string(kRegisterCount) + " 127.0.0.1"));
    ASSERT_TRUE(r);
    ASSERT_EQ(r->exit_code, 0) << r->output;
    const std::vector<long> v = MbpollValues(r->output);
    ASSERT_EQ(v.size(), static_cast<size_t>(kRegisterCount)) << r->output;
    EXPECT_EQ(v[kRegMapVersion], 2);
    EXPECT_EQ(v[kRegBoothState], 2);
    EXPECT_EQ(v[kRegProgressPermille], 1000);
    EXPECT_EQ(v[kRegControllerState], 65535);
    EXPECT_EQ(v[kRegJobsCompletedHi] * 65536 + v[kRegJobsCompletedLo], 70000);
  }
  // mbpoll's own 32-bit decoding, big-endian word order (-B), agrees.
  const auto r = RunMbpoll(
      Mbpoll(panel.port(), "-t 4:int -B -r " + std::to_string(kRegUptimeHi) + " -c 1 127.0.0.1"));
  ASSERT_EQ(r->exit_code, 0) << r->output;
  EXPECT_EQ(MbpollValues(r->output), (std::vector<long>{123456})) << r->output;
  const auto a = RunMbpoll(Mbpoll(
      panel.port(), "-t 4:int -B -r " + std::to_string(kRegLastArchiveHi) + " -c 1 127.0.0.1"));
  EXPECT_EQ(MbpollValues(a->output), (std::vector<long>{98765})) << a->output;
}

TEST(ModbusAccessTest, MbpollCommandsAreAcknowledgedOrRefusedAsTheDaemonSays) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  if (!RunMbpoll("-V")) GTEST_SKIP() << "mbpoll is not installed";
  FakeDaemonLoop daemon(panel, [](const PanelRequest& r) {
    return r.command == PanelCommand::kClearFault ? PanelResult::kBusy : PanelResult::kAccepted;
  });
  // Codes 1..5 by register (function 06), then the same five by coil (function 05).
  const std::string reg = "-t 4 -r " + std::to_string(kRegCommand) + " 127.0.0.1 ";
  for (int code = 1; code <= 5; ++code) {
    const auto r = RunMbpoll(Mbpoll(panel.port(), reg + std::to_string(code)));
    EXPECT_EQ(r->exit_code, 0) << "code " << code << ": " << r->output;
  }
  for (int coil = 0; coil <= 4; ++coil) {
    const auto r =
        RunMbpoll(Mbpoll(panel.port(), "-t 0 -r " + std::to_string(coil) + " 127.0.0.1 1"));
    EXPECT_EQ(r->exit_code, 0) << "coil " << coil << ": " << r->output;
  }
  // Code and argument in one function-16 write.
  auto r = RunMbpoll(Mbpoll(panel.port(), reg + "5 2"));
  EXPECT_EQ(r->exit_code, 0) << r->output;
  // clear_fault, refused by this daemon: exception 04, the reason readable.
  r = RunMbpoll(Mbpoll(panel.port(), reg + "6"));
  EXPECT_NE(r->exit_code, 0) << r->output;
  EXPECT_NE(r->output.find("failure"), std::string::npos) << r->output;  // exception 04
  r = RunMbpoll(
      Mbpoll(panel.port(), "-t 0 -r " + std::to_string(kCoilClearFaultRequest) + " 127.0.0.1 1"));
  EXPECT_NE(r->exit_code, 0) << r->output;
  r = RunMbpoll(
      Mbpoll(panel.port(), "-t 4 -r " + std::to_string(kRegLastCommandResult) + " -c 2 127.0.0.1"));
  EXPECT_EQ(MbpollValues(r->output), (std::vector<long>{static_cast<long>(PanelResult::kBusy), 13}))
      << r->output;
  std::vector<std::pair<int, uint16_t>> seen;
  for (const PanelRequest& q : daemon.seen()) seen.emplace_back(static_cast<int>(q.command), q.arg);
  EXPECT_EQ(seen, (std::vector<std::pair<int, uint16_t>>{{1, 0},
                                                         {2, 0},
                                                         {3, 0},
                                                         {4, 0},
                                                         {5, 0},
                                                         {1, 0},
                                                         {2, 0},
                                                         {3, 0},
                                                         {4, 0},
                                                         {5, 0},
                                                         {5, 2},
                                                         {6, 2},
                                                         {6, 2}}));
}

TEST(ModbusAccessTest, MbpollFromAnAddressNotAllowedGetsIllegalFunctionAndIsLogged) {
  ModbusPanel panel;
  PanelOptions o;
  o.port = 0;
  o.allow_write = {"127.0.0.2/32"};  // here mbpoll (from 127.0.0.1) is the other host
  ASSERT_TRUE(panel.Start(o).ok());
  if (!RunMbpoll("-V")) GTEST_SKIP() << "mbpoll is not installed";
  auto r =
      RunMbpoll(Mbpoll(panel.port(), "-t 4 -r " + std::to_string(kRegCommand) + " 127.0.0.1 1"));
  EXPECT_NE(r->exit_code, 0) << r->output;
  EXPECT_NE(r->output.find("Illegal function"), std::string::npos) << r->output;
  r = RunMbpoll(Mbpoll(panel.port(), "-t 0 -r 0 127.0.0.1 1"));
  EXPECT_NE(r->exit_code, 0) << r->output;
  r = RunMbpoll(Mbpoll(panel.port(), "-t 4 -r 0 -c 3 127.0.0.1"));  // reads still work
  EXPECT_EQ(r->exit_code, 0) << r->output;
  const std::vector<RefusedWrite> log = panel.TakeAccessLog();
  ASSERT_EQ(log.size(), 2u);
  EXPECT_EQ(log[0].peer.rfind("127.0.0.1:", 0), 0u);
  EXPECT_TRUE(panel.PollRequests().empty());
}

}  // namespace
}  // namespace impasto::io
