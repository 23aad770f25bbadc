// impasto-fw-sim as a child process with its control socket, and a client to it: the
// fixture of the simulator suites (sim_test.cpp, sim_safety_test.cpp).
#pragma once

#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "child_process.h"
#include "link_helpers.h"
#include "rig/rig_client.h"

namespace impasto::fw_test {

using test_support::ChildProcess;
using test_support::TempDir;
using test_support::WaitForPath;

class SimTest : public ::testing::Test {
 protected:
  void SetUp() override {
    link_ = (dir_.path() / "link.sock").string();
    control_path_ = (dir_.path() / "ctl.sock").string();
    ASSERT_TRUE(sim_.Start({IMPASTO_FW_SIM, "--link", "unix:" + link_, "--control",
                            control_path_}, dir_.path() / "sim.log"));
    ASSERT_TRUE(WaitForPath(control_path_, std::chrono::milliseconds(3000))) << "simulator did not start";
    control_ = ConnectUnix(control_path_);
    ASSERT_GE(control_, 0);
  }
  void TearDown() override {
    if (control_ >= 0) close(control_);
    sim_.Stop();
  }
  std::string Control(const std::string& cmd) {
    std::string line = cmd + "\n";
    if (write(control_, line.data(), line.size()) < 0) return "";
    std::string reply;
    char c;
    while (read(control_, &c, 1) == 1 && c != '\n') reply += c;
    return reply;
  }
  // `get`'s key=value fields as numbers (hex for 0x...).
  std::map<std::string, long> Get() {
    std::map<std::string, long> out;
    std::istringstream in(Control("get"));
    std::string kv;
    while (in >> kv) {
      size_t eq = kv.find('=');
      if (eq == std::string::npos) continue;
      out[kv.substr(0, eq)] = std::strtol(kv.c_str() + eq + 1, nullptr, 0);
    }
    return out;
  }
  unsigned SimLamps() {
    unsigned lamps = 0xFFFF;
    std::sscanf(Control("get").c_str(), "lamps=0x%x", &lamps);
    return lamps;
  }
  std::unique_ptr<rig::RigClient> Connect(rig::RigOptions o = {}) {
    o.port = "unix:" + link_;
    auto c = rig::RigClient::Connect(o);
    EXPECT_TRUE(c.ok()) << c.error().ToString();
    return c.ok() ? std::move(*c) : nullptr;
  }
  // Next event of `kind`, skipping others; nullopt after `timeout`.
  static std::optional<rig::RigEvent> Next(rig::RigClient& c, rig::RigEvent::Kind kind,
                                           std::chrono::milliseconds timeout) {
    auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      auto e = c.WaitEvent(std::chrono::milliseconds(20));
      if (e && e->kind == kind) return e;
    }
    return std::nullopt;
  }
  static std::vector<rig::SequenceStep> NineSteps(uint16_t settle_ms, uint16_t timeout_ms) {
    std::vector<rig::SequenceStep> steps;
    for (int i = 0; i < 9; ++i) {
      steps.push_back({static_cast<uint16_t>(1u << i), settle_ms, 500, timeout_ms});
    }
    return steps;
  }
  TempDir dir_;
  ChildProcess sim_;
  std::string link_, control_path_;
  int control_ = -1;
};


}  // namespace impasto::fw_test
