// Serving under abuse: a slowloris client, a crowd of idle ones, a client that never reads,
// a hung daemon; the connection limit's eviction, the idle and request timeouts, pipelining.
// The latency bound everywhere is 100 ms per request (loopback round trips take ~0.1 ms; the
// bound fails if one client's stall delayed another's reply).
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <future>
#include <iostream>
#include <thread>

#include "io/modbus_panel.h"
#include "io/modbus_test_client.h"

namespace impasto::io {
namespace {

using std::chrono::milliseconds;
using std::chrono::steady_clock;
using testing::ClosedByPeer;
using testing::ConnectFrom;
using testing::LibmodbusClient;
using testing::ReceivePdu;
using testing::SendPdu;
using Bytes = std::vector<uint8_t>;

modbus_t* M(LibmodbusClient& c) { return static_cast<modbus_t*>(c.ctx()); }

const Bytes kReadVersion = {0x03, 0x00, 0x00, 0x00, 0x01};

struct Latency {
  double max_ms = 0;
  double median_ms = 0;
  int reads = 0;
  int failures = 0;
};

// Reads of the whole map by a libmodbus client, one every `gap` for `span`, each timed.
Latency TimeReads(LibmodbusClient& client, milliseconds span, milliseconds gap) {
  std::vector<double> ms;
  Latency out;
  std::array<uint16_t, kRegisterCount> regs{};
  const auto end = steady_clock::now() + span;
  while (steady_clock::now() < end) {
    const auto t0 = steady_clock::now();
    if (modbus_read_registers(M(client), 0, kRegisterCount, regs.data()) != kRegisterCount)
      ++out.failures;
    ms.push_back(std::chrono::duration<double, std::milli>(steady_clock::now() - t0).count());
    std::this_thread::sleep_for(gap);
  }
  std::sort(ms.begin(), ms.end());
  out.reads = static_cast<int>(ms.size());
  out.max_ms = ms.back();
  out.median_ms = ms[ms.size() / 2];
  return out;
}

// A request whose header announces a 254-byte PDU, then sent one byte every `gap`, so it never
// completes in time; reconnects whenever dropped, until `stop`, counting the drops.
void Slowloris(int port, milliseconds gap, const std::atomic<bool>& stop, std::atomic<int>* drops) {
  const Bytes header = {0x00, 0x01, 0x00, 0x00, 0x00, 0xFE, 0x01, 0x10};
  while (!stop.load()) {
    const int fd = ConnectFrom("127.0.0.1", port);
    if (fd < 0) return;
    for (size_t i = 0; !stop.load(); ++i) {
      const uint8_t byte = i < header.size() ? header[i] : 0;
      if (send(fd, &byte, 1, MSG_NOSIGNAL) != 1) break;
      if (ClosedByPeer(fd, gap)) break;
    }
    if (!stop.load()) ++*drops;
    close(fd);
  }
}

void RunCrowdScenario(int max_connections, bool expect_all_idle_kept) {
  ModbusPanel panel;
  PanelOptions o;
  o.port = 0;
  o.max_connections = max_connections;
  ASSERT_TRUE(panel.Start(o).ok());
  std::vector<int> idle;
  for (int i = 0; i < 32; ++i) {
    idle.push_back(ConnectFrom(i % 2 ? "127.0.0.2" : "127.0.0.1", panel.port()));
    ASSERT_GE(idle.back(), 0);
  }
  std::atomic<bool> stop{false};
  std::atomic<int> drops{0};
  std::thread loris(Slowloris, panel.port(), milliseconds(50), std::cref(stop), &drops);
  std::this_thread::sleep_for(milliseconds(100));  // the crowd is in place
  LibmodbusClient active(panel.port(), "127.0.0.1", milliseconds(1000));
  ASSERT_TRUE(active.connected());
  // 2.5 s: long enough for the slowloris to be dropped (1 s request timeout) and come back.
  const Latency l = TimeReads(active, milliseconds(2500), milliseconds(1));
  stop = true;
  loris.join();
  std::cout << "[ latency ] max_connections " << max_connections << ": 32 idle + slowloris ("
            << drops.load() << " drops): " << l.reads << " reads, median " << l.median_ms
            << " ms, max " << l.max_ms << " ms\n";
  EXPECT_EQ(l.failures, 0);
  EXPECT_LT(l.max_ms, 100.0);
  EXPECT_GE(drops.load(), 2);  // the request timeout did drop it, repeatedly
  int open = 0;
  for (int fd : idle) {
    if (!ClosedByPeer(fd, milliseconds(0))) ++open;
    close(fd);
  }
  if (expect_all_idle_kept) {
    EXPECT_EQ(open, 32);
  } else {
    // The limit holds: the active client, the slowloris and the newest idle ones fill it.
    EXPECT_LE(open, max_connections - 1);
  }
}

TEST(ModbusServerTest, SlowlorisAnd32IdleClientsLeaveAThirdClientUnder100msAtTheDefaultLimit) {
  RunCrowdScenario(PanelOptions{}.max_connections, /*expect_all_idle_kept=*/false);
}

TEST(ModbusServerTest, SlowlorisAnd32IdleClientsLeaveAThirdClientUnder100msWithRoomForAll) {
  RunCrowdScenario(64, /*expect_all_idle_kept=*/true);
}

TEST(ModbusServerTest, ARequestTrickledPastTheRequestTimeoutDropsItsConnection) {
  ModbusPanel panel;
  PanelOptions o;
  o.port = 0;
  o.request_timeout = milliseconds(300);
  ASSERT_TRUE(panel.Start(o).ok());
  // Slow but whole within the timeout: answered.
  const Bytes adu = {0x00, 0x07, 0x00, 0x00, 0x00, 0x06, 0x01, 0x03, 0x00, 0x00, 0x00, 0x01};
  int fd = ConnectFrom("127.0.0.1", panel.port());
  for (uint8_t b : adu) {
    ASSERT_EQ(send(fd, &b, 1, MSG_NOSIGNAL), 1);
    std::this_thread::sleep_for(milliseconds(10));
  }
  uint16_t txn = 0;
  EXPECT_EQ(ReceivePdu(fd, milliseconds(1000), &txn), (Bytes{0x03, 0x02, 0x00, 0x02}));
  EXPECT_EQ(txn, 7);
  // Half a header, then silence: dropped after ~300 ms.
  const auto t0 = steady_clock::now();
  ASSERT_EQ(send(fd, adu.data(), 3, MSG_NOSIGNAL), 3);
  EXPECT_TRUE(ClosedByPeer(fd, milliseconds(2000)));
  const auto took = steady_clock::now() - t0;
  EXPECT_GE(took, milliseconds(290));
  EXPECT_LT(took, milliseconds(800));
  close(fd);
}

TEST(ModbusServerTest, AnIdleConnectionIsClosedAfterTheIdleTimeoutAndAnActiveOneIsNot) {
  ModbusPanel panel;
  PanelOptions o;
  o.port = 0;
  o.idle_timeout = milliseconds(300);
  ASSERT_TRUE(panel.Start(o).ok());
  const int quiet = ConnectFrom("127.0.0.1", panel.port());
  const int busy = ConnectFrom("127.0.0.1", panel.port());
  const auto t0 = steady_clock::now();
  for (int i = 0; i < 6; ++i) {  // a request every 100 ms, 600 ms in all
    ASSERT_TRUE(SendPdu(busy, kReadVersion));
    ASSERT_TRUE(ReceivePdu(busy, milliseconds(1000)));
    std::this_thread::sleep_for(milliseconds(100));
  }
  EXPECT_TRUE(ClosedByPeer(quiet, milliseconds(0)));
  EXPECT_GE(steady_clock::now() - t0, milliseconds(300));
  ASSERT_TRUE(SendPdu(busy, kReadVersion));
  EXPECT_TRUE(ReceivePdu(busy, milliseconds(1000)));
  close(quiet);
  close(busy);
}

TEST(ModbusServerTest, AtTheLimitANewClientEvictsTheLongestIdleButNotOneAwaitingTheDaemon) {
  ModbusPanel panel;
  PanelOptions o;
  o.port = 0;
  o.max_connections = 3;
  ASSERT_TRUE(panel.Start(o).ok());
  const int a = ConnectFrom("127.0.0.1", panel.port());
  std::this_thread::sleep_for(milliseconds(5));
  const int b = ConnectFrom("127.0.0.1", panel.port());
  std::this_thread::sleep_for(milliseconds(5));
  const int c = ConnectFrom("127.0.0.1", panel.port());
  std::this_thread::sleep_for(milliseconds(5));
  ASSERT_TRUE(SendPdu(a, kReadVersion));  // a is now the most recently active
  ASSERT_TRUE(ReceivePdu(a, milliseconds(1000)));
  const int d = ConnectFrom("127.0.0.1", panel.port());  // evicts b, idle since it connected
  ASSERT_TRUE(SendPdu(d, kReadVersion));
  EXPECT_EQ(ReceivePdu(d, milliseconds(1000)), (Bytes{0x03, 0x02, 0x00, 0x02}));
  EXPECT_TRUE(ClosedByPeer(b, milliseconds(500)));
  EXPECT_FALSE(ClosedByPeer(a, milliseconds(0)));
  EXPECT_FALSE(ClosedByPeer(c, milliseconds(0)));

  // c writes a command the daemon has not answered: it is not idle.  Open: a, c, d; the next
  // client evicts a (idle longest of the others), then d, never c.
  ASSERT_TRUE(SendPdu(c, {0x06, 0x00, kRegCommand, 0x00, 0x01}));
  std::this_thread::sleep_for(milliseconds(20));
  const int e = ConnectFrom("127.0.0.1", panel.port());
  const int f = ConnectFrom("127.0.0.1", panel.port());
  EXPECT_TRUE(ClosedByPeer(a, milliseconds(500)));
  EXPECT_TRUE(ClosedByPeer(d, milliseconds(500)));
  const std::vector<PanelRequest> pending = panel.PollRequests();
  ASSERT_EQ(pending.size(), 1u);
  panel.Complete(pending[0].id, PanelResult::kAccepted);
  EXPECT_EQ(ReceivePdu(c, milliseconds(1000)), (Bytes{0x06, 0x00, kRegCommand, 0x00, 0x01}));
  for (int fd : {a, b, c, d, e, f}) close(fd);
}

TEST(ModbusServerTest, AClientThatNeverReadsItsRepliesAndAHungCommandDoNotDelayOthers) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  // 20,000 pipelined reads of the whole map, never read back: ~1.3 MB of replies that fill
  // both socket buffers; the server stops reading that client instead of buffering for it.
  const int hog = ConnectFrom("127.0.0.1", panel.port());
  std::thread flood([&] {
    const Bytes read_all = {0x03, 0x00, 0x00, 0x00, kRegisterCount};
    for (int i = 0; i < 20000; ++i) {
      if (!SendPdu(hog, read_all, static_cast<uint16_t>(i))) break;  // blocks once buffers fill
    }
  });
  // Another client's command waits for a daemon that never answers (2 s, then 06).
  LibmodbusClient waiting(panel.port());
  auto command = std::async(std::launch::async, [&] {
    const int rc = modbus_write_register(M(waiting), kRegCommand, 1);
    return std::make_pair(rc, errno);  // errno is the async thread's own
  });
  std::this_thread::sleep_for(milliseconds(100));
  LibmodbusClient third(panel.port(), "127.0.0.2", milliseconds(1000));
  const Latency l = TimeReads(third, milliseconds(1000), milliseconds(1));
  std::cout << "[ latency ] beside a non-reading flood and a pending command: " << l.reads
            << " reads, median " << l.median_ms << " ms, max " << l.max_ms << " ms\n";
  EXPECT_EQ(l.failures, 0);
  EXPECT_LT(l.max_ms, 100.0);
  EXPECT_EQ(command.get(), std::make_pair(-1, static_cast<int>(EMBXSBUSY)));
  shutdown(hog, SHUT_RDWR);
  flood.join();
  close(hog);
}

TEST(ModbusServerTest, PipelinedRequestsAreAnsweredInOrderAndABadHeaderClosesTheConnection) {
  ModbusPanel panel;
  ASSERT_TRUE(panel.Start("127.0.0.1", 0).ok());
  const int fd = ConnectFrom("127.0.0.1", panel.port());
  // Three requests in one segment, transaction ids 11, 12, 13.
  Bytes burst;
  for (uint16_t txn : {11, 12, 13}) {
    const Bytes adu = {0x00, static_cast<uint8_t>(txn),      0x00, 0x00, 0x00, 0x06, 0x09, 0x04,
                       0x00, static_cast<uint8_t>(txn - 11), 0x00, 0x01};
    burst.insert(burst.end(), adu.begin(), adu.end());
  }
  ASSERT_EQ(send(fd, burst.data(), burst.size(), MSG_NOSIGNAL), static_cast<ssize_t>(burst.size()));
  for (uint16_t want : {11, 12, 13}) {
    uint16_t txn = 0;
    ASSERT_TRUE(ReceivePdu(fd, milliseconds(1000), &txn));
    EXPECT_EQ(txn, want);
  }
  // Protocol id 1 is not Modbus: the connection is closed rather than guessed at.
  const Bytes bad = {0x00, 0x01, 0x00, 0x01, 0x00, 0x06, 0x01, 0x03, 0x00, 0x00, 0x00, 0x01};
  ASSERT_EQ(send(fd, bad.data(), bad.size(), MSG_NOSIGNAL), static_cast<ssize_t>(bad.size()));
  EXPECT_TRUE(ClosedByPeer(fd, milliseconds(1000)));
  close(fd);
}

}  // namespace
}  // namespace impasto::io
